"""Adaptive solvers: scipy's OdeSolver classes stepped to t_final, sampled on the dt grid.

`observe(k, t_k, x_k)` is called once per sample, in order, from the solver's dense output.
scipy.integrate is imported only when an adaptive solver runs (it takes a third of a second).
An explicit method that crawls (CRAWL steps between two samples: the system is stiff there)
says so once, early, by a StiffWarning, and goes on; past MAX_STEPS_PER_SAMPLE it stops.
"""

from __future__ import annotations

import heapq
import itertools
import warnings

import numpy as np

from ..errors import SimulationError
from .events import crossed, locate

ADAPTIVE = {"rk45": "RK45", "rk23": "RK23", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF",
            "lsoda": "LSODA"}  # names of scipy.integrate.OdeSolver classes
EXPLICIT = ("rk45", "rk23", "dop853")  # a stiff system makes these crawl
CRAWL = 100  # steps between two samples past which an explicit method warns that it crawls
MAX_STEPS_PER_SAMPLE = 10_000  # adaptive steps between two samples before a run is stopped
BREAK = "break"  # a stop at a break of f, not a sample hit
STUCK = ("the system is stiff or not smooth here: use a stiff solver (radau, bdf), loosen rtol "
         "and atol, or use a fixed-step solver (rk4) with a small dt")


class StiffWarning(RuntimeWarning):
    """An explicit solver crawls: at `time` (s), about `per_sample` steps per sample."""

    def __init__(self, method: str, time: float, per_sample: float, step: float):
        super().__init__(f"solver {method} crawls at t = {time:.6g} s: about {per_sample:,.0f} "
                         f"steps per sample (its step is down to {step:.3g} s); the system looks "
                         "stiff: a stiff solver (--solver radau or bdf) takes far fewer")
        self.time, self.per_sample = time, per_sample
        self.short = f"stiff: ~{per_sample:,.0f} steps/sample, try radau"  # for a progress bar


def _watch(method: str, dt: float):
    """watch(steps, solver): warns once per run when `steps` since the last sample reach CRAWL
    (explicit methods only)."""
    warned = [method not in EXPLICIT]

    def watch(steps, solver):
        if steps >= CRAWL and not warned[0]:
            warned[0] = True
            step = max(float(solver.step_size or 0.0), np.finfo(float).tiny)
            warnings.warn(StiffWarning(method, float(solver.t), dt / step, step), stacklevel=2)
    return watch


def _finite(x) -> bool:
    return bool(np.isfinite(x).all())


def _blame(f_checked, solver, shape) -> None:
    """Raise the error of `f_checked` (it names the block at fault) at the solver's state, if
    it raises anywhere in the step that failed: at the earliest such time, found by bisection."""
    if f_checked is None:
        return
    y = np.reshape(solver.y, shape)
    f_checked(solver.t_old or 0.0, y)
    low = float(solver.t)
    end = min(low + getattr(solver, "h_abs", 0), solver.t_bound)   # of the step that failed
    high = float(max(np.nextafter(low, np.inf), end))
    try:
        f_checked(high, y)
        return
    except SimulationError:
        pass
    while np.nextafter(low, np.inf) < high:
        middle = low + (high - low) / 2
        try:
            f_checked(middle, y)
            low = middle
        except SimulationError:
            high = middle
    f_checked(high, y)


def adaptive(method: str, f, x0, grid, observe, rtol: float, atol: float, f_checked=None,
             hits=(), jump=None, breaks=(), crossings=None):
    """An adaptive scipy solver stepped to t_final; samples interpolated by its dense output.

    It stops at each of the `hits`, `(t, event)` pairs in order, calls `jump(event, t, x)`
    there and starts afresh: f jumps at a hit (a held output changes), and a step across it
    would smear the jump over the step. The samples before a hit see the state before it. It
    stops and starts afresh at each of the `breaks` too, the steps before one seeing f's left
    limit there; and, with `crossings` (blocksim.solvers.events), where an event function
    crosses zero, located on the dense output, the events fired there.
    """
    from scipy import integrate

    kind = getattr(integrate, ADAPTIVE[method])
    t, x, k, last = 0.0, x0, 0, len(grid) - 1
    watch = _watch(method, float(grid[1] - grid[0]) if last else 1.0)
    ref = None
    if crossings is not None:
        x, ref = crossings.start(t, x)
    stops = heapq.merge(hits, ((float(b), BREAK) for b in breaks if 0.0 < b < grid[last]),
                        key=lambda stop: stop[0])
    for when, event in itertools.chain(stops, [(float(grid[last]), None)]):
        if when < t:
            continue
        while True:
            x, k, t, ref = _segment(kind, method, f, x, t, when, grid, k, observe, rtol, atol,
                                    f_checked, watch, event is BREAK, crossings, ref)
            if t >= when:
                break
        t = when
        if event is not None and event is not BREAK:
            jump(event, t, x)
        if event is not None and crossings is not None:
            x, ref = crossings.at(t, x, ref)
    observe(last, float(grid[last]), x)


def _segment(kind, method, f, x, start, end, grid, k, observe, rtol, atol, f_checked, watch,
             left=False, crossings=None, ref=None):
    """x from `start` to `end`, observing samples k, ... before `end`; the state where it
    stopped (at `end`, or at an event before it), the next sample's index, that time and
    the event functions' sides. `watch(steps, solver)` is told the steps since the last
    sample; `left`: f is read at its left limit at `end` (a break)."""
    stop = int(np.searchsorted(grid, end, side="left"))
    if k < stop and grid[k] == start:  # the state itself, not its interpolation
        observe(k, float(grid[k]), x)
        k += 1
    if end <= start or not np.size(x):  # nothing to integrate
        for j in range(k, stop):
            observe(j, float(grid[j]), x)
        return x, stop, end, ref
    if left:
        limit, plain = float(np.nextafter(end, -np.inf)), f

        def f(t, y):
            return plain(min(t, limit), y)
    shape = np.shape(x)

    def flat(t, y):
        return np.reshape(f(t, np.reshape(y, shape)), -1)

    solver = kind(flat, start, np.reshape(x, -1).astype(float), end, rtol=rtol, atol=atol)
    steps = 0
    while solver.status == "running":
        try:
            message = solver.step()
        except (ArithmeticError, ValueError) as exc:  # e.g. radau's LU of a non-finite Jacobian
            _blame(f_checked, solver, shape)
            raise SimulationError(f"solver {method} failed: {exc}", time=float(solver.t),
                                  hint=STUCK) from None
        steps += 1
        if solver.status == "failed" or not _finite(solver.y):
            _blame(f_checked, solver, shape)
            if solver.status == "failed" and not np.all(np.abs(solver.y) < 1e150):
                raise SimulationError(f"solver {method} failed: the state grows without bound "
                                      f"(max |x| = {np.max(np.abs(solver.y)):.3g})",
                                      time=float(solver.t), hint="check the signs and gains of "
                                      "the loops: a stable loop has negative feedback")
            if solver.status == "failed":
                raise SimulationError(f"solver {method} cannot meet its tolerance (rtol = "
                                      f"{rtol:g}, atol = {atol:g}): {str(message).rstrip('.')}",
                                      time=float(solver.t), hint=STUCK)
            raise SimulationError(f"solver {method} failed: the state became non-finite",
                                  time=float(solver.t),
                                  hint="loosen rtol and atol, or try a fixed-step solver (rk4)")
        watch(steps, solver)
        if crossings is not None:
            found, ref = _crossing(solver, shape, crossings, ref, end, left)
            if found is not None:
                t_event, x_event, fired = found
                reached = int(np.searchsorted(grid, t_event, side="left"))
                if reached > k:
                    states = solver.dense_output()(grid[k:reached])
                    for j in range(k, reached):
                        observe(j, grid[j], np.reshape(states[:, j - k], shape))
                x = crossings.fire(t_event, x_event, fired, ref)
                x, ref = crossings.at(t_event, x, ref, fired, f(t_event, x))
                return x, max(k, reached), t_event, ref
        reached = min(int(np.searchsorted(grid, solver.t, side="right")), stop)
        if reached > k:
            states = solver.dense_output()(grid[k:reached])
            for j in range(k, reached):
                observe(j, grid[j], np.reshape(states[:, j - k], shape))
            k, steps = reached, 0
        elif steps >= MAX_STEPS_PER_SAMPLE:  # else a stiff diagram would run for days
            raise SimulationError(f"solver {method} took {steps} steps without reaching the next "
                                  f"sample (t = {grid[k]:g} s): its step is down to "
                                  f"{solver.step_size:.3g} s", time=float(solver.t), hint=STUCK)
    return np.reshape(solver.y, shape).copy(), k, end, ref


def _seen(t, end, left):
    """The time f is read at: the left limit at `end` when it is a break."""
    return float(np.nextafter(end, -np.inf)) if left and t >= end else float(t)


def _crossing(solver, shape, crossings, ref, end, left):
    """((t, x, fired), sides) of the first crossing in the solver's last step, on its dense
    output, or (None, the functions' sides at the step's end) when none crossed."""
    x_end = np.reshape(solver.y, shape)
    g_end = crossings.g(_seen(solver.t, end, left), x_end)
    fired, side = crossed(ref, g_end, crossings.directions)
    if not fired.any():
        return None, side
    t0, h = float(solver.t_old), float(solver.t - solver.t_old)
    dense = solver.dense_output()
    x0 = np.reshape(dense(t0), shape)
    theta, x, fired, side = locate(
        lambda theta: np.reshape(dense(t0 + float(theta) * h), shape),
        crossings.g, lambda theta: t0 + float(theta) * h, h, x0, x_end, crossings.g(t0, x0),
        g_end, ref, crossings.directions, crossings.tol)
    t = float(solver.t) if theta == 1.0 else t0 + float(theta) * h
    return (t, x, fired), side
