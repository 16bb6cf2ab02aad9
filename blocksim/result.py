"""Traces of a run and the Result users get back: `t`, `result["block.port"]`, save(), plot()."""

from __future__ import annotations

import csv
import hashlib
import json
import platform
from pathlib import Path

import numpy as np

from .errors import SimulationError
from .files import atomic_path, write_text
from .spec import suggest

CHUNK = 1024


class Traces:
    """Every signal at the sample instants, filled in chunks from the values a run computed."""

    def __init__(self, signals, grid, log_every: int = 1):
        self.signals = signals
        self.log_every = log_every
        self.times = grid[::log_every]
        self.arrays: list[np.ndarray] | None = None
        self.count = 0
        self.pending: list[tuple] = []

    def add(self, k: int, values) -> None:
        """Keep the values of sample k (references: blocks never change arrays they return)."""
        if k % self.log_every:
            return
        self.pending.append(tuple(values))
        if len(self.pending) >= CHUNK:
            self._flush(check=True)

    def _flush(self, check: bool) -> None:
        if not self.pending:
            return
        if self.arrays is None:
            self.arrays = [np.empty((len(self.times),) + np.shape(v)) for v in self.pending[0]]
        rows, self.pending = self.pending, []
        columns = [np.stack([row[j] for row in rows]) for j in range(len(self.arrays))]
        if check:
            self._check(columns)
        for array, column in zip(self.arrays, columns):
            array[self.count:self.count + len(column)] = column
        self.count += len(rows)

    def _check(self, columns) -> None:
        """SimulationError at the first sample where a signal is not finite (first in order)."""
        first, culprit = None, None
        for signal, column in zip(self.signals, columns):
            bad = ~np.isfinite(column.reshape(len(column), -1)).all(axis=1)
            if bad.any() and (first is None or bad.argmax() < first):
                first, culprit = int(bad.argmax()), signal
        if culprit is None:
            return
        for array, column in zip(self.arrays, columns):
            array[self.count:self.count + first] = column[:first]
        self.count += first
        raise SimulationError(f"block '{culprit.block}': signal '{culprit.name}' is not finite",
                              block=culprit.block, port=culprit.port,
                              time=float(self.times[self.count]),
                              hint="the traces up to that instant are kept")

    def finish(self, check: bool = True) -> None:
        self._flush(check)

    def last_time(self) -> float | None:
        done = self.count + len(self.pending)
        return float(self.times[done - 1]) if done else None

    def as_dict(self) -> dict[str, np.ndarray]:
        if self.arrays is None:
            return {s.name: np.empty((0,) + s.shape) for s in self.signals}
        return {s.name: a[:self.count] for s, a in zip(self.signals, self.arrays)}


def column_names(name: str, shape: tuple) -> list[str]:
    """`block.port`, `block.port[i]` or `block.port[i,j]` for each component."""
    if not shape:
        return [name]
    return [f"{name}[{','.join(map(str, index))}]" for index in np.ndindex(*shape)]


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


class Result:
    """The traces of one run: `t`, `result["block.port"]` of shape (samples, *signal shape)."""

    def __init__(self, diagram, settings, traces: Traces, wall_time: float, error=None):
        self.diagram = diagram
        self.settings = settings
        self.t = traces.times[:traces.count]
        self.traces = traces.as_dict()
        self.shapes = {s.name: s.shape for s in diagram.signals}
        self.scopes = diagram.scopes
        self.wall_time = wall_time
        self.error = error
        self.status = ("done" if error is None else
                       "interrupted" if type(error).__name__ == "Interrupted" else "failed")

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.traces:
            hint = suggest(name, self.traces)
            raise KeyError(f"no signal '{name}'" + (f"; {hint}" if hint else ""))
        return self.traces[name]

    def __contains__(self, name) -> bool:
        return name in self.traces

    def __iter__(self):
        return iter(self.traces)

    @property
    def names(self) -> list[str]:
        return list(self.traces)

    def info(self) -> dict:
        """What run.json holds: the diagram and its sha256, parameters, solver, steps, timing."""
        from . import __version__
        spec = self.diagram.spec
        text = spec.text if spec.text is not None else ""
        settings = self.settings
        return {
            "diagram": spec.file,
            "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
            "title": self.diagram.title,
            "parameters": {k: _jsonable(v) for k, v in self.diagram.parameters_used.items()},
            "solver": settings.solver,
            "dt": settings.dt,
            "t_final": settings.t_final,
            "rtol": settings.rtol,
            "atol": settings.atol,
            "log_every": settings.log_every,
            "steps": len(settings.grid()) - 1,
            "samples": int(len(self.t)),
            "signals": {name: list(shape) for name, shape in self.shapes.items()},
            "status": self.status,
            "error": None if self.error is None else str(self.error),
            "wall_time": round(self.wall_time, 6),
            "blocksim_version": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
        }

    def table(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (samples, columns) array: t, then every signal component."""
        names, columns = ["t"], [self.t[:, None]]
        for name, trace in self.traces.items():
            names += column_names(name, self.shapes[name])
            columns.append(trace.reshape(len(self.t), int(np.prod(self.shapes[name]))))
        return names, np.hstack(columns) if columns else np.empty((0, 1))

    def save(self, out) -> Path:
        """traces.csv, traces.npz and run.json into `out`, each written atomically."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        names, table = self.table()
        with atomic_path(out / "traces.csv") as path:
            with open(path, "w", newline="") as handle:
                csv.writer(handle).writerow(names)
                np.savetxt(handle, table, fmt="%.17g", delimiter=",")
        with atomic_path(out / "traces.npz") as path:
            with open(path, "wb") as handle:
                np.savez(handle, t=self.t, **self.traces)
        write_text(out / "run.json", json.dumps(self.info(), indent=2) + "\n")
        return out

    def plot(self, names=None, out=None):
        """Plot the named signals (all by default); into `out` as PNGs, else return the figure."""
        from . import plotting
        return plotting.plot(self, names, out)
