"""Parameter sweeps: many variants of one diagram in one vectorised run, and their metrics.

The variants of a chunk run as one batched diagram (blocksim.files.batch). `grid` turns `--grid NAME=SPEC` items into such arrays (an outer product, flattened to one
batch axis of variants), `run` runs them in chunks and reduces each variant's traces to the
metrics of `sweep.csv`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import DiagramError, suggest
from ..files import expr
from ..files.batch import own_shape, prepare, shown_value
from ..files.spec import DiagramSpec
from ..framework.diagram import Diagram
from ..simulation.traces import column_names

BUDGET = 1 << 27  # floats of states and kept traces in one chunk of variants (1 GiB)
SETTLE = 0.02     # the settling band: a fraction of the largest error


@dataclass
class Grid:
    """Swept values as one batch axis of variants: `values[name]` is (variants, *shape)."""

    names: list[str]
    values: dict[str, np.ndarray]
    points: tuple[int, ...]
    texts: dict[str, str] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return math.prod(self.points)

    def chunk(self, start: int, stop: int) -> dict[str, np.ndarray]:
        return {name: value[start:stop] for name, value in self.values.items()}


def grid(spec: DiagramSpec, base: Diagram, items) -> Grid:
    """`NAME=VALUES` items as the outer product of their points (the first varies slowest).

    VALUES is START:STOP:COUNT (COUNT evenly spaced values, both ends included; START and
    STOP may be vectors), or an expression whose leading axis lists the points, e.g.
    `[1, 2, 5]`, `linspace(1, 20, 100)`, `[[0.3, 1.2], [0.5, 1.0]]` for a vector parameter.
    """
    names, points, texts = [], [], {}
    for item in items:
        name, equals, text = str(item).partition("=")
        name, text = name.strip(), text.strip()
        if not equals or not name or not text:
            raise DiagramError(f"--grid {item!r}: expected NAME=VALUES",
                               hint="e.g. --grid Gamma=1:20:1000 or "
                                    "--grid 'robot.q0=[[0.3, 1.2], [0.5, 1.0]]'")
        if name in texts:
            raise DiagramError(f"--grid {name}: given twice", hint="give each parameter one --grid")
        shape = own_shape(spec, base, name)
        names.append(name)
        texts[name] = text
        points.append(_points(name, text, shape, base.parameters))
    counts = tuple(len(p) for p in points)
    values = {}
    for axis, (name, value) in enumerate(zip(names, points)):
        placed = value.reshape((1,) * axis + (len(value),) + (1,) * (len(names) - axis - 1)
                               + value.shape[1:])
        values[name] = np.broadcast_to(placed, counts + value.shape[1:]).reshape(
            (math.prod(counts),) + value.shape[1:])
    return Grid(names, values, counts, texts)


def _points(name: str, text: str, shape: tuple, parameters) -> np.ndarray:
    """The points of one grid, (count, *shape); DiagramError naming the grid when wrong."""
    parts = text.split(":")
    example = "[[0.3, 1.2], [0.5, 1.0]]" if shape else "[1, 2, 5]"
    try:
        if len(parts) == 3:
            start, stop, count = (expr.evaluate_value(p.strip(), parameters) for p in parts)
            if np.ndim(count) or count != int(count) or count < 1:
                raise DiagramError(f"COUNT must be a whole number >= 1, not {shown_value(count)}")
            for which, end in (("START", start), ("STOP", stop)):
                if np.shape(end) != shape:
                    raise DiagramError(f"{which} has shape {np.shape(end)}, but '{name}' has shape "
                                       f"{shape}")
            return np.linspace(start, stop, int(count))
        if len(parts) != 1:
            raise DiagramError("expected START:STOP:COUNT or a list of values")
        value = np.asarray(expr.evaluate_value(text, parameters), dtype=float)
    except DiagramError as error:
        raise DiagramError(f"--grid {name}={text}: {error.message}",
                           hint=error.hint or f"e.g. --grid {name}=1:20:100 or --grid "
                                              f"'{name}={example}'") from None
    if value.shape == shape:
        return value[None]
    if value.ndim == len(shape) + 1 and value.shape[1:] == shape and len(value):
        return value
    wanted = f"a value of shape {shape}" if shape else "a number"
    raise DiagramError(f"--grid {name}: values of shape {value.shape} are not a list of "
                       f"{wanted} (the shape of '{name}')",
                       hint=f"give one {'row' if shape else 'number'} per point, e.g. "
                            f"--grid '{name}={example if shape else '1:20:100'}'")


def error_signal(diagram: Diagram, name: str | None = None) -> str:
    """The signal whose size the metrics measure: `name`, else the output of the first Sum
    that takes a TrajectoryPlanner's `pos` (the tracking error of the lecture's schemes)."""
    known = {s.name for s in diagram.signals}
    if name is not None:
        if name not in known:
            raise DiagramError(f"--metric-signal {name}: the diagram has no signal '{name}'",
                               file=diagram.file,
                               hint=suggest(name, known) or f"signals: {', '.join(sorted(known))}")
        return name
    planners = {n for n, b in diagram.blocks.items() if "planner" in b.roles}
    for block in diagram.blocks:
        if "sum" in diagram.blocks[block].roles and any(
                w.target == block and w.source in planners and w.source_port == "pos"
                for w in diagram.wires):
            return f"{block}.out"
    raise DiagramError("no error signal to measure: no Sum block takes a TrajectoryPlanner's pos",
                       file=diagram.file, hint="name one with --metric-signal BLOCK.PORT")


def speed_signal(diagram: Diagram) -> str | None:
    """The joint velocity command: the signal into the first RobotKinematics' qdot, if any."""
    for w in diagram.wires:
        if "robot" in diagram.blocks[w.target].roles and w.target_port == "qdot":
            return w.source_signal
    return None


def metrics(t, error, speed=None, settle: float = SETTLE) -> dict[str, np.ndarray]:
    """Per variant, from traces (samples, variants, *shape): the size |e| of the error at the
    end, its RMS over time, its largest value, the settling time (from then on |e| stays
    within `settle` of its largest value; nan when it never does), and the peak joint speed."""
    samples, variants = error.shape[:2]
    flat = error.reshape(samples, variants, -1)
    square = np.einsum("svi,svi->sv", flat, flat)  # |e|^2 (a sum over a short last axis is slow)
    norm = np.sqrt(square)
    largest = norm.max(axis=0)
    outside = norm > settle * largest
    last = samples - 1 - np.argmax(outside[::-1], axis=0)
    settling = np.where(~outside.any(axis=0), t[0], t[np.minimum(last + 1, samples - 1)])
    settling = np.where(outside[-1], np.nan, settling)
    table = {"final_error": norm[-1], "rms_error": np.sqrt(square.mean(axis=0)),
             "max_error": largest, "settling_time": settling}
    if speed is not None:
        flat = speed.reshape(samples, variants, -1)  # max |qdot| without a copy of |qdot|
        table["peak_joint_speed"] = np.maximum(flat.max(axis=0), -flat.min(axis=0)).max(axis=-1)
    return table


@dataclass(frozen=True)
class Job:
    """What every chunk of a sweep runs: the diagram, its fixed overrides, the run settings."""

    spec: DiagramSpec
    overrides: dict
    settings: dict
    error: str
    speed: str | None
    keep_traces: bool = False


def run_chunk(job: Job, values: Mapping[str, np.ndarray], progress=None, diagram=None) -> dict:
    """One chunk of variants in one batched run (of `diagram`, if already prepared for them):
    its metrics and, if kept, its traces."""
    diagram = diagram or prepare(job.spec, {**job.overrides, **values})
    keep = None if job.keep_traces else [s for s in (job.error, job.speed) if s]
    result = diagram.run(**job.settings, progress=progress, signals=keep)
    speed = result[job.speed] if job.speed else None
    return {"t": result.t, "metrics": metrics(result.t, result[job.error], speed),
            "traces": dict(result.traces) if job.keep_traces else None,
            "wall_time": result.wall_time, "engine": result.engine}


def chunk_size(diagram: Diagram, job: Job, variants: int) -> int:
    """Variants per chunk: as many as keep their states and kept traces within BUDGET floats."""
    settings = {**{k: getattr(diagram.settings, k) for k in ("t_final", "dt", "log_every")},
                **{k: v for k, v in job.settings.items() if v is not None and
                   k in ("t_final", "dt", "log_every")}}
    samples = int(settings["t_final"] / settings["dt"]) // int(settings["log_every"]) + 2
    kept = [s for s in diagram.signals if job.keep_traces or s.name in (job.error, job.speed)]
    per_variant = samples * (diagram.x0.shape[-1] + sum(math.prod(s.shape) for s in kept))
    return max(1, min(variants, BUDGET // max(1, per_variant)))


def gather(parts: list[dict], grid: Grid) -> dict:
    """The chunks' results, in order, as one table of variants (and traces, if kept)."""
    table = {"variant": np.arange(grid.size)}
    for name in grid.names:
        value = grid.values[name]
        for column, index in zip(column_names(name, value.shape[1:]), np.ndindex(*value.shape[1:])):
            table[column] = value[(slice(None),) + index]
    for key in parts[0]["metrics"]:
        table[key] = np.concatenate([p["metrics"][key] for p in parts])
    traces = None
    if parts[0]["traces"] is not None:
        traces = {"t": parts[0]["t"], **{name: np.concatenate([p["traces"][name] for p in parts],
                                                              axis=1)
                                         for name in parts[0]["traces"]}}
    return {"table": table, "traces": traces}


def write(out, table: dict, traces: dict | None, info: dict):
    """sweep.csv (one row per variant), sweep.json and, if kept, traces.npz, each atomically."""
    import json
    from pathlib import Path

    from ..atomic import atomic_path, write_text
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if traces is not None:
        with atomic_path(out / "traces.npz") as path:
            with open(path, "wb") as handle:
                np.savez(handle, **traces)
    names = list(table)
    with atomic_path(out / "sweep.csv") as path:
        with open(path, "w", newline="") as handle:
            handle.write(",".join(names) + "\n")
            columns = [table[n].tolist() for n in names]  # floats as repr: shortest exact text
            handle.writelines(",".join(map(repr, row)) + "\n" for row in zip(*columns))
    write_text(out / "sweep.json", json.dumps(info, indent=2) + "\n")
    return out


def run(diagram: Diagram, items, settings: Mapping[str, Any] | None = None,
        metric_signal: str | None = None, keep_traces: bool = False, chunk: int | None = None,
        address: str | None = None, workers: int | None = None, progress=None) -> dict:
    """Sweep `diagram` over the `--grid` items: every variant's parameters and metrics in
    `table` (one entry per variant, in grid order), `traces` when kept, and `info`.

    Locally the variants run in chunks that fit in memory (one, usually); with `address` or
    `workers`, chunks run on a dask.distributed cluster (see blocksim.distributed).
    `progress(done, total, unit)` is told how the run advances ("step" or "variant").
    """
    import hashlib
    import time

    from ..version import __version__
    points = grid(diagram.spec, diagram, items)
    settings = {k: v for k, v in (settings or {}).items() if v is not None}
    job = Job(diagram.spec, dict(diagram.overrides), settings, error_signal(diagram, metric_signal),
              speed_signal(diagram), keep_traces)
    whole = prepare(diagram.spec, {**job.overrides, **points.values})  # every variant checked
    size = chunk or chunk_size(diagram, job, points.size)
    started = time.perf_counter()
    if address or workers:
        from . import distributed as dask
        client = dask.client(address, workers)
        try:
            if not chunk:  # four chunks per worker, so that a slow or lost one costs little
                size = min(size, -(-points.size // (4 * max(1, len(client.nthreads())))))
            bounds = [(a, min(a + size, points.size)) for a in range(0, points.size, size)]
            done = [0]

            def tick(count):
                done[0] += count
                if progress is not None:
                    progress(done[0], points.size, "variant")
            parts = dask.map_chunks(client, run_chunk, job, [points.chunk(a, b) for a, b in bounds],
                                    tick)
        finally:
            dask.close(client)
    elif size >= points.size:
        bounds = [(0, points.size)]
        steps = None if progress is None else (lambda k, total: progress(k, total, "step"))
        parts = [run_chunk(job, points.values, steps, whole)]
    else:
        bounds = [(a, min(a + size, points.size)) for a in range(0, points.size, size)]
        parts = []
        for a, b in bounds:
            parts.append(run_chunk(job, points.chunk(a, b)))
            if progress is not None:
                progress(b, points.size, "variant")
    wall = time.perf_counter() - started
    gathered = gather(parts, points)
    text = diagram.spec.text or ""
    gathered["info"] = {
        "diagram": diagram.spec.file, "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        "grids": points.texts, "points": list(points.points), "variants": points.size,
        "overrides": {k: str(v) for k, v in job.overrides.items()},
        "settings": {k: getattr(whole.settings, k) for k in ("t_final", "dt", "solver", "rtol",
                                                             "atol", "log_every")} | settings,
        "metric_signal": job.error, "speed_signal": job.speed, "settle_band": SETTLE,
        "chunks": len(bounds), "engine": "/".join(sorted({p["engine"] for p in parts})),
        "cluster": address or (f"local, {workers} workers" if workers else None),
        "wall_time": round(wall, 6), "blocksim_version": __version__}
    return gathered
