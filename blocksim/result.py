"""Traces of a run and the Result users get back: `t`, `result["block.port"]`, save(), plot()."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import platform
from pathlib import Path

import numpy as np

from .errors import DiagramError, Interrupted, SimulationError
from .files import atomic_paths
from .spec import suggest

MAX_STEPS = 2 ** 52        # beyond, k dt and (k + 1) dt are no longer different floats
IMPLICIT = ("radau", "bdf", "lsoda")  # they keep n x n Jacobians (and factors) of the state
CSV_ROWS = 10_000          # rows of traces.csv formatted at a time


def available_memory() -> int | None:
    """Bytes a run may still allocate: the system's MemAvailable, within any cgroup limit."""
    found = []
    try:
        with open("/proc/meminfo") as handle:
            found += [int(line.split()[1]) * 1024 for line in handle
                      if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            found.append(int(limit) - int(Path("/sys/fs/cgroup/memory.current").read_text()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def _size(count: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{count:.0f} bytes"


def check_memory(settings, signals, x0, batch=(), force: bool = False, file=None) -> None:
    """DiagramError, before anything is allocated, for a run that cannot keep what it computes.

    A run keeps its time grid, and at every kept sample its state and the kept signals, as
    float64: (steps + 1 + samples (states + values)) 8 bytes, plus the n x n Jacobians of an
    implicit solver. More than the memory available is refused unless `force`; more than
    MAX_STEPS steps always is.
    """
    steps = settings.t_final / settings.dt
    if not steps < MAX_STEPS:
        raise DiagramError(f"simulation: t_final / dt = {steps:.3g} steps are too many (at most "
                           f"{MAX_STEPS:.3g})", file=file,
                           hint="give a longer dt or a shorter t_final")
    samples = math.ceil(steps) // settings.log_every + 1
    values = math.prod(batch) * sum(math.prod(s.shape) for s in signals) + np.size(x0)
    jacobians = 3 * np.size(x0) ** 2 if settings.solver in IMPLICIT else 0
    needed = 8 * (steps + 1 + samples * values + jacobians)
    available = available_memory()
    if force or available is None or needed <= available:
        return
    every = settings.log_every * math.ceil(8 * samples * values / max(available / 2, 1))
    raise DiagramError(
        f"the run would keep {_size(needed)}: {samples} samples of {values} values, "
        f"8 bytes each; only {_size(available)} of memory is available", file=file,
        hint=f"keep every {every}-th sample with --log-every {every} (log_every: {every} under "
             "simulation:), shorten t_final, or run it anyway with --force")


class Traces:
    """The kept signals at the sample instants, filled a block of consecutive samples at a time."""

    def __init__(self, signals, grid, log_every: int = 1):
        self.signals = signals
        self.log_every = log_every
        self.times = grid[::log_every]
        self.arrays: list[np.ndarray] | None = None
        self.count = 0

    def extend(self, columns, check: bool = True) -> None:
        """Keep the next samples: one array (samples, *batch, *shape) per signal, in order."""
        if self.arrays is None:
            self.arrays = [np.empty((len(self.times),) + column.shape[1:]) for column in columns]
        if check:
            self._check(columns)
        for array, column in zip(self.arrays, columns):
            array[self.count:self.count + len(column)] = column
        self.count += len(columns[0]) if columns else 0

    def adopt(self, arrays, count: int) -> None:
        """Keep `arrays`, one per signal in order, (samples, *batch, *shape), filled and checked
        up to sample `count`, as the traces themselves (no copy)."""
        self.arrays, self.count = list(arrays), count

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
    """The traces of one run: `t`, `result["block.port"]` of shape (samples, *signal shape);
    of a batched run (a sweep, `batch` the shape of its variants), (samples, *batch, *shape)."""

    def __init__(self, diagram, settings, traces: Traces, wall_time: float, error=None,
                 fused: bool = False):
        self.diagram = diagram
        self.fused = fused  # computed by the fused mode's compiled loop
        self.settings = settings
        self.t = traces.times[:traces.count]
        self.traces = traces.as_dict()
        self.shapes = {s.name: s.shape for s in diagram.signals}
        self.scopes = diagram.scopes
        self.batch = diagram.batch
        self.wall_time = wall_time
        self.error = error
        self.status = ("done" if error is None else
                       "interrupted" if isinstance(error, Interrupted) else "failed")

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
            **({"batch": list(self.batch)} if self.batch else {}),
            **({"fused": True} if self.fused else {}),
            "signals": {name: list(shape) for name, shape in self.shapes.items()},
            "status": self.status,
            "error": None if self.error is None else str(self.error),
            "wall_time": round(self.wall_time, 6),
            "blocksim_version": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
        }

    def table(self, rows=slice(None)) -> tuple[list[str], np.ndarray]:
        """Column names and a (samples, columns) array: t, then every signal component (of the
        samples `rows`, all by default)."""
        t = self.t[rows]
        names, columns = ["t"], [t[:, None]]
        for name, trace in self.traces.items():
            names += column_names(name, self.shapes[name])
            columns.append(trace[rows].reshape(len(t), int(np.prod(self.shapes[name]))))
        return names, np.hstack(columns)

    def save(self, out) -> Path:
        """traces.csv, traces.npz and run.json into `out` (a batched run: traces.npz and
        run.json; its rows would not fit a table). All are written under temporary names, then
        renamed into place, run.json last: a failure on the way leaves the files there were."""
        out = Path(out)
        names = ["traces.npz", "run.json"] if self.batch else [
            "traces.csv", "traces.npz", "run.json"]
        info = json.dumps(self.info(), indent=2) + "\n"
        with atomic_paths(*(out / name for name in names)) as paths:
            files = dict(zip(names, paths))
            if "traces.csv" in files:
                with open(files["traces.csv"], "w", newline="") as handle:
                    csv.writer(handle).writerow(self.table(slice(0))[0])
                    for start in range(0, len(self.t), CSV_ROWS):  # a copy of CSV_ROWS at a time
                        rows = self.table(slice(start, start + CSV_ROWS))[1]
                        np.savetxt(handle, rows, fmt="%.17g", delimiter=",")
            with open(files["traces.npz"], "wb") as handle:
                np.savez(handle, t=self.t, **self.traces)
            files["run.json"].write_text(info, encoding="utf-8")
        return out

    def plot(self, names=None, out=None):
        """Plot the named signals (all by default); into `out` as PNGs, else return the figure."""
        from . import plotting
        return plotting.plot(self, names, out)
