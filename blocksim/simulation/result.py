"""The Result users get back: `t`, `result["block.port"]`, save(), plot()."""

from __future__ import annotations

import hashlib
import json
import os
import platform
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..atomic import atomic_paths
from ..errors import Interrupted, suggest
from .traces import column_names, write_csv


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _includes(spec, folder: Path | None = None) -> dict[str, str]:
    """The sha256 of every subsystem file the diagram includes, directly or not, by its path
    from the diagram's folder."""
    folder = folder or Path(spec.file).resolve().parent
    found = {}
    for block in spec.blocks.values():
        inner = getattr(block, "inner", None)
        if inner is not None and block.params.get("file"):
            path = os.path.relpath(Path(inner.file).resolve(), folder)
            found[path] = hashlib.sha256((inner.text or "").encode("utf-8")).hexdigest()
            found.update(_includes(inner, folder))
    return found


EVENTS_KEPT = 10_000  # events run.json lists (it counts them all)


class Result:
    """The traces of one run: `t`, `result["block.port"]` of shape (samples, *signal shape);
    of a batched run (a sweep, `batch` the shape of its variants), (samples, *batch, *shape).

    Also: `names` (every traced signal), `shapes` (each signal's shape), `status` ("done",
    "failed" or "interrupted") and `error`, `engine` ("numpy" or "fused"), `wall_time` (s),
    `settings` and `diagram`. `save` writes the trace files, `plot` draws them, `to_pandas`
    gives a DataFrame; in Jupyter it shows a summary. A failed run's Result is
    SimulationError's `partial`: its traces up to the failure.
    """

    # A run with sensitivities (blocksim.analysis.sensitivity) sets these: parameter ->
    # signal -> derivative, and the arrays whose tangents were extrapolated (not exact).
    sensitivities: Mapping = MappingProxyType({})
    approximate: tuple = ()

    def __init__(self, diagram, settings, traces, wall_time: float, error=None,
                 engine: str = "numpy", events=(), stopped: float | None = None):
        self.diagram = diagram
        self.engine = engine  # which engine computed it: "numpy" or "fused" (blocksim.backends)
        self.fallback = None  # why the numpy engine ran it where the fused one was to
        self.settings = settings
        self.t = traces.times[:traces.count]
        self.traces = traces.as_dict()
        self.shapes = {s.name: s.shape for s in diagram.signals}
        self.scopes = diagram.scopes
        self.batch = diagram.batch
        self.wall_time = wall_time
        self.error = error
        self.events = list(events)  # {"t", "block", "kind"} of each event, in order (SPEC 7.2)
        self.stopped = stopped      # the time a Stop ended the run at, or None
        self.status = ("failed" if error is not None and not isinstance(error, Interrupted)
                       else "interrupted" if error is not None
                       else "stopped" if stopped is not None else "done")

    def __getitem__(self, name: str) -> np.ndarray:
        """The trace of the signal `name`, "block.port"; KeyError with a did-you-mean."""
        if name not in self.traces:
            hint = suggest(name, self.traces)
            raise KeyError(f"no signal '{name}'" + (f"; {hint}" if hint else ""))
        return self.traces[name]

    def sensitivity(self, signal: str, parameter: str) -> np.ndarray:
        """d signal / d parameter at the samples, the trace's shape and one more axis for a
        vector parameter, of a run with `sensitivities=[parameter, ...]`."""
        computed = self.sensitivities
        if parameter not in computed:
            shown = ", ".join(computed) or "none"
            raise KeyError(f"no sensitivity to '{parameter}' (computed: {shown}); run with "
                           f"sensitivities=[{parameter!r}]")
        if signal not in computed[parameter]:
            hint = suggest(signal, computed[parameter])
            raise KeyError(f"no signal '{signal}'" + (f"; {hint}" if hint else ""))
        return computed[parameter][signal]

    def __contains__(self, name) -> bool:
        return name in self.traces

    def __iter__(self):
        return iter(self.traces)

    @property
    def fused(self) -> bool:
        """Whether the fused engine's compiled loop computed it."""
        return self.engine == "fused"

    @property
    def names(self) -> list[str]:
        """Every traced signal, "block.port", in the order of the diagram's evaluation."""
        return list(self.traces)

    def info(self) -> dict:
        """What run.json holds: the diagram and its sha256 (and its subsystem files'),
        parameters, solver, steps, timing."""
        from ..version import __version__
        spec = self.diagram.spec
        text = spec.text if spec.text is not None else ""
        settings = self.settings
        return {
            "diagram": spec.file,
            "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
            "includes": _includes(spec),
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
            "engine": self.engine,
            "fallback": self.fallback,
            "signals": {name: list(shape) for name, shape in self.shapes.items()},
            "status": self.status,
            "events": self.events[:EVENTS_KEPT],
            "event_count": len(self.events),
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
                    write_csv(handle, self.table(slice(0))[0], lambda rows: self.table(rows)[1],
                              len(self.t))
            with open(files["traces.npz"], "wb") as handle:
                np.savez(handle, t=self.t, **self.traces)
            files["run.json"].write_text(info, encoding="utf-8")
        return out

    def to_pandas(self):
        """The traces as a pandas DataFrame indexed by t, traces.csv's columns (blocksim[pandas])."""
        from .frames import to_pandas
        return to_pandas(self)

    def _repr_html_(self):
        """Jupyter shows a result as a short table: settings, each signal's final value and range."""
        from ..present.notebook import result_html
        return result_html(self)

    def plot(self, names=None, out=None):
        """Plot the named signals (all by default); into `out` as PNGs, else return the figure."""
        if out is not None:
            from ..present import painting
            return painting.draw(self, out, names)
        from ..present import plotting
        return plotting.plot(self, names)
