"""Which engine runs a diagram, and the run: numpy (the reference) or fused (compiled).

"auto" takes the fused engine where it is exact and pays: a compiler is installed (llvmlite
or numba, blocksim.backends.modules), every block on the way has a fused form, the solver
is fixed-step, and its estimated time, compiling (or loading machine code kept on disk)
included, is below the numpy engine's, measured from its derivative at the start. The two
agree to 1e-12 (tests/test_engines.py, tests/test_differential.py). A diagram that cannot
be compiled (outside the compiler's subset and no numba, machine code that does not link) or
whose compiled run fails is run by the numpy engine with an EngineWarning, and its Result's
`fallback` (run.json's) says why; with engine "fused", one that cannot be compiled is a
DiagramError.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings

import numpy as np

from ..errors import DiagramError, Interrupted, SimulationError
from ..framework.block import bound
from ..framework.events import Crossings
from ..simulation.result import Result
from ..simulation.traces import Traces
from ..solvers import FIXED_STEP, TABLEAUX
from . import modules, numpy as numpy_engine
from .fused import Program
from .modules import EngineWarning

ENGINES = ("auto", "numpy", "fused")
# Seconds, measured on a 2-core machine (benchmarks/run.py), for the estimates:
NUMPY_CALL = 2e-6        # a block call of the numpy loop (0.5 us a Gain, 10 us a robot's)
NUMPY_ELEMENT = 8e-9     # and each element of each variant's signals, per stage
NUMPY_STEP = 1e-5        # the solver's own arithmetic in a step of the numpy loop
FUSED_LINE = 6e-10       # a line of the fused stage, per variant and stage, on one core
FUSED_LANES = 2          # faster written for four lanes (blocksim.backends.lanes)
NATIVE_CACHED = 0.05     # the native compiler (blocksim.backends.native): loading a module,
NATIVE_COMPILE = 0.12    # compiling one: this, and this per line as written (less than
NATIVE_LINE = 5e-4       # the 0.4 to 0.6 s measured under 400 lines: a module compiled
                         # once is loaded after, so auto leans to compiling)
NUMBA_START = 0.6        # importing numba and its first use in a process
CACHED = 0.06            # loading a module's machine code from numba's cache
COMPILE = 1.0            # compiling a module: about this, and this per line of stage and hit
COMPILE_LINE = 4e-3      # (as written: a stage for four variants at once has four times more)
SEARCH = {"native": 1.3,  # compiling the event search (blocksim.backends.search) with a
          "numba": 16.0}  # module that has events: its loops cost far more than its lines
LOCATED = 0.4            # the share of a batch's steps where some variant's event is
LOCATING = 10            # located (the ball's 1000 restitutions: 43%), each costing this many
                         # steps more (measured: 2.75 s against 0.55 s for their steps alone)
TRIVIAL = 0.01           # a numpy run this short is not worth generating code for
clock = time.perf_counter  # what measured_numpy_time times the numpy engine by (the tests'
                           # own: no test depends on the machine's speed)
MAX_LINES = {"native": 20000, "numba": 4000}  # a longer stage is not compiled (over 10 s,
                                              # numba's over 20 s)


def run(diagram, settings, kept, engine: str = "auto", progress=None) -> Result:
    """The run of `diagram` (checked `settings`, the signals `kept`) by `engine`."""
    if engine not in ENGINES:
        raise DiagramError(f"unknown engine {engine!r}", file=diagram.file,
                           hint=f"engines: {', '.join(ENGINES)}")
    fixed = settings.solver in FIXED_STEP
    if diagram.batch and not fixed:  # adaptive: each variant its own steps
        return _one_by_one(diagram, settings, kept, engine, progress)
    if diagram.batch and diagram._rates_differ:
        return _by_rates(diagram, settings, kept, engine, progress)
    program = choose(diagram, settings, kept, engine)
    fallback = None
    if program is not None:
        result = _fused(diagram, program, settings, kept, progress, engine)
        if isinstance(result, Result):
            return result
        fallback = result
    traces = Traces(kept, settings.grid(), settings.log_every)
    try:
        result = numpy_engine.run(diagram, settings, traces, progress)
    except SimulationError as error:  # it names the block and the time: that says it all
        if getattr(error, "partial", None) is not None:
            error.partial.fallback = None if fallback is None else str(fallback)
        raise
    if isinstance(fallback, _RunFailed):  # the compiled run failed where numpy's did not
        _fall_back(fallback)
    result.fallback = None if fallback is None else str(fallback)
    return result


class _RunFailed(str):
    """Why the compiled run failed: said only if the numpy engine's run does not fail too."""


def choose(diagram, settings, kept, engine: str = "auto"):
    """The fused program (blocksim.backends.fused.Program) that runs this, or None for the
    numpy engine. With engine "fused", DiagramError when it cannot (a block without a fused
    form, an adaptive solver)."""
    plan = diagram.plan
    if engine == "numpy" or not plan.x0.size:
        return None
    beyond = _beyond_fused(diagram, settings)
    if beyond is not None:
        if engine == "fused":
            raise beyond
        return None
    if engine == "auto" and (settings.solver not in FIXED_STEP or numpy_time(
            plan, settings) < TRIVIAL or not modules.available()):
        return None
    try:
        program = _program(diagram, settings.solver, kept)
    except DiagramError:
        if engine == "fused":
            raise
        return None
    limit = MAX_LINES[modules.used()]
    if program.lines > limit:
        if engine == "fused":
            warnings.warn(EngineWarning(
                f"the fused engine does not compile this diagram: its stage has {program.lines} "
                f"lines (at most {limit}); the numpy engine runs it"), stacklevel=4)
        return None
    if engine == "auto" and fused_time(program, settings) >= measured_numpy_time(plan,
                                                                                settings):
        return None
    return program


def _beyond_fused(diagram, settings) -> DiagramError | None:
    """Why the fused engine cannot run this (it steps on the dt grid, and locates events with
    fixed-step solvers only), or None: a block with events under an adaptive solver, or a
    breakpoint off the grid (SPEC 7.1)."""
    plan, grid = diagram.plan, settings.grid()
    for step in plan.event_steps:
        if settings.solver not in FIXED_STEP:
            return DiagramError(f"block '{step.name}' ({step.block.type_name}) has events, which "
                                "the fused engine locates with a fixed-step solver only",
                                file=diagram.file, line=diagram._lines.get(step.name),
                                block=step.name, hint="use solver: rk4, or run it with --engine "
                                "numpy (engine=\"numpy\"), which locates every event")
    breaks = plan.breakpoints(grid)  # sorted, as the grid is (np.setdiff1d imports numpy.ma)
    at = np.minimum(np.searchsorted(grid, breaks), len(grid) - 1)
    off = breaks[grid[at] != breaks]
    if len(off):
        step = next(s for s in plan.computed if off[0] in np.ravel(s.block.breakpoints(
            float(grid[-1]))))
        return DiagramError(f"block '{step.name}' ({step.block.type_name}) switches at t = "
                            f"{off[0]:.10g} s, off the dt grid, where the fused engine cannot "
                            "end a step", file=diagram.file, line=diagram._lines.get(step.name),
                            block=step.name,
                            hint="choose a dt that divides that time, or run it with --engine "
                                 "numpy, which splits the step there")
    return None


def _program(diagram, solver: str, kept) -> Program:
    """The diagram's program for `solver` and the signals `kept`, made once per diagram."""
    key = (solver, tuple(s.slot for s in kept))
    if key not in diagram._programs:
        diagram._programs[key] = Program(diagram, solver, kept)
    return diagram._programs[key]


def numpy_time(plan, settings) -> float:
    """The numpy engine's run, estimated: its block calls, and their elements per variant."""
    steps = len(settings.grid()) - 1
    stages = len(TABLEAUX[settings.solver].c)
    elements = sum(math.prod(s.shape) for s in plan.signals)
    calls = len(plan.path) + len(plan.stateful)
    return steps * stages * (calls * NUMPY_CALL + _variants(plan) * elements * NUMPY_ELEMENT)


def measured_numpy_time(plan, settings) -> float:
    """The numpy engine's run from its derivative measured at the start (the least of two
    calls), for each of the run's stages, its event functions once a step, and the solver's
    arithmetic for each step; a batch with events locates some variant's crossing in a
    share of its steps, each costing a few steps more. The estimate (numpy_time) where the
    derivative cannot be computed there. A robot's block math on a sweep's variants costs
    far more than its signals' elements tell."""
    grid = settings.grid()
    held = plan.hits.start().values
    try:
        f = numpy_engine.loop_function(plan, settings.solver, grid[:2], [None] * len(
            plan.signals), (), held)
        crossings = Crossings(plan, held, settings.event_tol, settings.max_events)
        calls = [lambda: f(grid[0], plan.x0)] + ([lambda: crossings.g(grid[0], plan.x0)]
                                                 if crossings else [])
        with np.errstate(all="ignore"):
            f(grid[0], plan.x0)  # its tables of time alone
            took = [min(_timed(call) for _ in range(2)) for call in calls]
    except Exception:  # a block's check at the start: the run will report it
        return numpy_time(plan, settings)
    steps = len(grid) - 1
    located = 1 + LOCATED * LOCATING if len(took) > 1 and plan.batch else 1
    return steps * located * (len(TABLEAUX[settings.solver].c) * took[0] + sum(took[1:])
                              + NUMPY_STEP)


def _timed(call) -> float:
    started = clock()
    call()
    return clock() - started


def fused_time(program, settings) -> float:
    """The fused engine's run, estimated: compiling it (or loading it), then its steps."""
    variants = _variants(program.plan)
    status, lines = program.status(), program.lines * program.width
    search = SEARCH[modules.used()] if program.events else 0.0
    if modules.native():
        start = {"loaded": 0.0, "cached": NATIVE_CACHED,
                 "new": NATIVE_COMPILE + lines * NATIVE_LINE + search}[status]
    else:
        start = 0.0 if "numba.np.arraymath" in sys.modules else NUMBA_START  # its first use
        if status == "cached":
            start += CACHED
        elif status == "new":
            start += COMPILE + lines * COMPILE_LINE + search
    steps = (len(settings.grid()) - 1) * len(program.tableau.c)
    cores = min(variants, os.cpu_count() or 1)
    line = FUSED_LINE / (FUSED_LANES if program.width > 1 else 1)
    return start + steps * variants * max(program.lines, 1) * line / cores


def _fused(diagram, program, settings, kept, progress, engine: str = "auto") -> Result | str:
    """The run by the compiled loop, or why the numpy engine must run it instead (the module
    could not be compiled, or its run failed: an EngineWarning says so). A module that cannot
    be compiled is a DiagramError under engine "fused"."""
    traces = Traces(kept, settings.grid(), settings.log_every)
    started = time.perf_counter()
    try:
        try:
            program.compile(settings)
        except KeyboardInterrupt:
            raise
        except DiagramError as error:  # outside the subset, and no numba
            if engine == "fused":
                raise
            return _fall_back(f"the fused engine cannot compile this diagram: {error.message}")
        except Exception as error:  # the compiler's own errors, or a RecursionError
            return _fall_back(f"the fused engine cannot compile this diagram ("
                              f"{type(error).__name__}: {' '.join(str(error).split())[:120]})")
        events, stopped = program.run(settings, traces, progress)
    except KeyboardInterrupt:  # while compiling
        error = Interrupted("interrupted")
    except Interrupted as interrupted:
        error = interrupted
    except SimulationError as failed:  # the numpy engine says which block, and why
        return _RunFailed("the fused engine's run failed" + (
            "" if failed.time is None else f" at t = {failed.time:g} s"))
    except DiagramError:
        raise
    except (IndexError, ValueError) as failed:  # the compiled code's own (native.Entry)
        return _fall_back(f"the fused engine's run failed ({type(failed).__name__}: {failed})")
    else:
        return Result(diagram, settings, traces, time.perf_counter() - started, engine="fused",
                      events=events, stopped=stopped)
    error.partial = Result(diagram, settings, traces, time.perf_counter() - started, error,
                           engine="fused", events=getattr(error, "events", ()))
    raise error


def _fall_back(reason: str) -> str:
    """`reason`, said in an EngineWarning that the numpy engine runs the diagram."""
    warnings.warn(EngineWarning(f"{reason}; the numpy engine runs it"), stacklevel=5)
    return str(reason)


def _by_rates(diagram, settings, kept, engine, progress) -> Result:
    """The variants of a batch grouped by their blocks' sample times and offsets (their hits),
    each group in one batched pass, their traces put back in variant order. A group whose
    blocks cannot batch (rule 11) runs one by one."""
    started = time.perf_counter()
    names = [s.name for s in kept]
    swept = list(diagram._variants[0])  # the blocks the sweep made for every variant
    groups: dict[tuple, list[int]] = {}
    for j, blocks in enumerate(diagram._variants):
        key = tuple((blocks[name].sample_time, blocks[name].offset) for name in swept)
        groups.setdefault(key, []).append(j)
    grid = settings.grid()
    stacked = {s.name: np.empty((len(Traces(kept, grid, settings.log_every).times),
                                 math.prod(diagram.batch)) + s.shape) for s in kept}
    engines, done, events = set(), 0, []
    for members in groups.values():
        variants = [diagram._variants[j] for j in members]
        blocks = {name: bound(variants[0][name].batched, diagram.signatures[name])(
                      [v[name] for v in variants], (len(members),)) for name in swept}
        if all(block is not None for block in blocks.values()):
            runs = [(members, diagram.batched(blocks, (len(members),), variants))]
        else:  # a block that cannot batch: the group's variants one by one
            runs = [([j], diagram.batched(v, ())) for j, v in zip(members, variants)]
        for indices, part in runs:
            try:
                ran = part.run(settings.t_final, settings.dt, settings.solver, None,
                               settings.rtol, settings.atol, settings.log_every, signals=names,
                               engine=engine)
            except SimulationError as error:
                error.message = f"variants {', '.join(map(str, indices))}: {error.message}"
                raise
            for name in names:
                stacked[name][:, indices] = ran[name].reshape(stacked[name][:, indices].shape)
            events += [{**e, "variant": indices[e.get("variant", 0)]} for e in ran.events]
            engines.add(ran.engine)
        done += len(members)
        if progress is not None:
            progress(done, len(diagram._variants))
    traces = Traces(kept, grid, settings.log_every)
    traces.extend([stacked[s.name].reshape((len(traces.times),) + diagram.batch + s.shape)
                   for s in kept], check=False)
    return Result(diagram, settings, traces, time.perf_counter() - started,
                  engine=engines.pop() if len(engines) == 1 else "numpy",
                  events=sorted(events, key=lambda e: e["t"]))


def _one_by_one(diagram, settings, kept, engine, progress) -> Result:
    """The variants of a batch one by one, their traces stacked; a failure names the variant.
    (Adaptive solvers: a shared step size would tie every variant's error to the rest.)"""
    started = time.perf_counter()
    names = [s.name for s in kept]
    runs = []
    for j, blocks in enumerate(diagram._variants):
        variant = diagram.batched(blocks, ())
        try:
            runs.append(variant.run(settings.t_final, settings.dt, settings.solver, None,
                                    settings.rtol, settings.atol, settings.log_every,
                                    signals=names, engine=engine))
        except SimulationError as error:
            error.message = f"variant {j}: {error.message}"
            raise
        if progress is not None:
            progress(j + 1, len(diagram._variants))
    traces = Traces(kept, settings.grid(), settings.log_every)
    counts = [_on_grid(r, traces.times) for r in runs]  # a Stop ends each at its own time
    samples = max(counts)
    traces.times = traces.times[:samples]
    traces.extend([np.stack([_held(r[s.name], n, samples) for r, n in zip(runs, counts)],
                            axis=1).reshape((samples,) + diagram.batch + s.shape)
                   for s in kept], check=False)
    engines = {r.engine for r in runs}
    events = [{**e, "variant": j} for j, r in enumerate(runs) for e in r.events]
    stops = [r.stopped for r in runs if r.stopped is not None]
    return Result(diagram, settings, traces, time.perf_counter() - started,
                  engine=engines.pop() if len(engines) == 1 else "numpy", events=events,
                  stopped=max(stops) if len(stops) == len(runs) else None)


def _on_grid(result, times) -> int:
    """How many of a run's samples are the grid's: all, but for a Stop's last off it."""
    n = len(result.t)
    return n - 1 if n and result.stopped is not None and result.t[-1] != times[n - 1] else n


def _held(trace, count: int, samples: int) -> np.ndarray:
    """A variant's first `count` samples, NaN after them up to `samples` (it had stopped)."""
    out = np.full((samples,) + trace.shape[1:], np.nan)
    out[:count] = trace[:count]
    return out


def _variants(plan) -> int:
    return max(1, math.prod(plan.batch))
