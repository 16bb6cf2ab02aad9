"""Fixed-step solvers on the sample grid 0, dt, ..., t_final: Euler and classic RK4.

Each calls `observe(k, t_k, x_k)` once per sample, in order, right after evaluating
f(t_k, x_k), and evaluates f only at the times `stage_times` lists, so a caller may compute
whatever depends on time alone ahead of the loop. `x` may carry leading batch axes,
`(*batch, n)`; nothing here writes into an array it was given.
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError

FIXED_STEP = ("euler", "rk4")


def _finite(x) -> bool:
    return bool(np.isfinite(x).all())


def stage_times(method: str, grid) -> np.ndarray:
    """Every time at which `fixed_step` evaluates f on `grid`, sorted, each once."""
    t, h = grid[:-1], np.diff(grid)
    if method == "euler":
        return t.copy()
    return np.unique(np.concatenate((t, t + 0.5 * h, t + h)))


def _euler(f, t, x, h, k1):
    return x + h * k1


def _rk4(f, t, x, h, k1):
    half = 0.5 * h
    k2 = f(t + half, x + half * k1)
    k3 = f(t + half, x + half * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def fixed_step(method: str, f, x0, grid, observe, f_checked=None):
    """Euler or classic RK4 with the exact steps of `grid` (each time as a Python float).

    When a step makes the state non-finite it is taken again with `f_checked`, which raises
    naming the block at fault; failing that, SimulationError names the time and carries the
    state (`.state`) so the caller can name the block whose state it is.
    """
    step = _rk4 if method == "rk4" else _euler
    x, last = x0, len(grid) - 1
    for k in range(last):
        t = float(grid[k])
        h = float(grid[k + 1]) - t
        k1 = f(t, x)
        observe(k, t, x)
        x_next = step(f, t, x, h, k1)
        if not _finite(x_next):
            if f_checked is not None:
                step(f_checked, t, x, h, f_checked(t, x))
            error = SimulationError("the state became non-finite", time=float(grid[k + 1]))
            error.state = x_next
            raise error
        x = x_next
    observe(last, float(grid[last]), x)
