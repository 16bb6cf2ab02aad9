"""Fixed-step solvers on the sample grid 0, dt, ..., t_final: Euler and classic RK4, each
taken from its tableau (blocksim.solvers.tableau).

Each calls `observe(k, t_k, x_k)` once per sample, in order, right after evaluating
f(t_k, x_k), and evaluates f only at the times `stage_times` lists, so a caller may compute
whatever depends on time alone ahead of the loop. At each of the `hits`, `(t, event)` pairs
at grid times in order, `jump(event, t, x)` comes first: f and observe see what it changed
(the held outputs of the blocks with a sample time). No step straddles one of the `breaks`
(sorted times where f jumps or kinks): one off the grid splits its step in two, and a step
ending at one evaluates its last stage at the left limit. With `crossings`
(blocksim.solvers.events) a step that an event function crosses ends at the crossing, the
events fire, and the step goes on from there; in a batch, a variant that a terminal event
ended keeps its state (`crossings.hold`) while the rest go on. `x` may carry leading batch
axes, `(*batch, n)`; nothing here writes into an array it was given.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from .events import MAX_PER_STEP, crossed, locate, zeno
from .tableau import TABLEAUX

FIXED_STEP = tuple(TABLEAUX)
NO_HIT = (math.inf, None)


def _time(t):
    """A time as a Python float where it is one time (the numpy loop looks times up), else
    the array of each variant's (an event's)."""
    return float(t) if np.ndim(t) == 0 else t


def _finite(x) -> bool:
    return bool(np.isfinite(x).all())


def stage_times(method: str, grid, breaks=()) -> np.ndarray:
    """Every time at which `fixed_step` evaluates f on `grid` cut at `breaks` (events aside),
    sorted, each once."""
    steps, left = cut(grid, breaks)
    return _unique(TABLEAUX[method].stage_times(steps, left))


def _unique(values) -> np.ndarray:
    """np.unique of floats, without its import of numpy.ma (18 ms of a start)."""
    values = np.sort(values, axis=None)
    return values[np.concatenate(([True], values[1:] != values[:-1]))]


def cut(grid, breaks=()):
    """The solver's steps: `grid` with the `breaks` inside it put in, and for each step
    whether it ends at a break (its last stage then sees the left limit)."""
    inside = np.asarray([b for b in breaks if grid[0] < b < grid[-1]], dtype=float)
    steps = (_unique(np.concatenate((grid, inside))) if len(inside) else
             np.asarray(grid, dtype=float))
    return steps, np.isin(steps[1:], inside)


def fixed_step(method: str, f, x0, grid, observe, f_checked=None, hits=(), jump=None, breaks=(),
               crossings=None):
    """The method's steps on `grid` exactly (each time as a Python float), cut at `breaks`.

    When a step makes the state non-finite it is taken again with `f_checked`, which raises
    naming the block at fault; failing that, SimulationError names the time and carries the
    state (`.state`) so the caller can name the block whose state it is. A terminal event
    raises Stopped (blocksim.solvers.events) with the time and state where it happened.
    """
    tableau = TABLEAUX[method]
    x, last = x0, len(grid) - 1
    hits = iter(hits)
    when, event = next(hits, NO_HIT)
    cuts = iter(b for b in breaks if grid[0] < b < grid[last])
    after = next(cuts, math.inf)
    ref = crossings.start(float(grid[0]), x) if crossings is not None else None
    if ref is not None:
        x, ref = ref
    fresh = False  # the step starts where f jumped: events may fire there at once
    for k in range(last):
        t, end = float(grid[k]), float(grid[k + 1])
        if t == when:
            jump(event, t, x)
            when, event = next(hits, NO_HIT)
            fresh = True
        if fresh and crossings is not None:
            x, ref = crossings.at(t, x, ref)
        k1 = f(t, x)
        observe(k, t, x)
        start = x
        while after < end:  # a break off the grid: the step in two
            x, ref = _span(tableau, f, t, x, after, k1, True, crossings, ref)
            t, after = after, next(cuts, math.inf)
            if crossings is not None:
                x, ref = crossings.at(t, crossings.hold(x), ref)
            k1 = f(t, x)
        fresh = after == end
        if fresh:
            after = next(cuts, math.inf)
        x_next, ref = _span(tableau, f, t, x, end, k1, fresh, crossings, ref)
        if crossings is not None:
            x_next = crossings.hold(x_next)
        if not _finite(x_next):
            if f_checked is not None:
                t0 = float(grid[k])
                tableau.step(f_checked, t0, start, end - t0, f_checked(t0, start))
            error = SimulationError("the state became non-finite", time=end)
            error.state = x_next
            raise error
        x = x_next
    if float(grid[last]) == when:
        jump(event, when, x)
        if crossings is not None:
            x, ref = crossings.at(when, x, ref)
    observe(last, float(grid[last]), x)


def _span(tableau, f, t, x, end: float, k1, left: bool, crossings, ref):
    """x at `end` from (t, x), k1 = f(t, x), and the event functions' sides there: one step,
    cut where an event function crosses (guessed on the method's dense output, confirmed by
    re-integrating from the step's start), the events fired there, and on to `end`."""
    stage_end = float(np.nextafter(end, -np.inf)) if left else None
    if crossings is None:
        return tableau.step(f, t, x, end - t, k1, stage_end), ref
    for _ in range(MAX_PER_STEP):
        h = _time(end - t)
        x_end = tableau.step(f, t, x, h, k1, stage_end)
        g_end = crossings.g(end if stage_end is None else stage_end, x_end)
        fired, side = crossed(ref, g_end, crossings.directions)
        if not fired.any():
            return x_end, side
        t0, x0, k0 = t, x, k1
        guess = tableau.dense(x0, k0, x_end, lambda: f(end if stage_end is None else stage_end,
                                                         x_end), h)
        theta, x, fired, ref = locate(
            lambda theta: tableau.step(f, t0, x0, _time(theta * h), k0),
            crossings.g, lambda theta: _time(t0 + theta * h), h, x0, x_end,
            crossings.g(t0, x0), g_end, ref, crossings.directions, crossings.tol, guess)
        t = _time(np.where(theta == 1.0, end, t0 + theta * h))
        fresh = crossings.fire(t, x, fired, ref)
        k1 = f(t, fresh)
        x, ref = crossings.at(t, fresh, ref, fired, k1)
        if np.all(theta == 1.0):
            return x, ref
        if x is not fresh:  # more events fired at t
            k1 = f(t, x)
    raise zeno(f"{MAX_PER_STEP} events without time moving on", t, crossings.culprit(fired))
