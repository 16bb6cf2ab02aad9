"""Fixed-step solvers on the sample grid 0, dt, ..., t_final: Euler and classic RK4, each
taken from its tableau (blocksim.solvers.tableau).

Each calls `observe(k, t_k, x_k)` once per sample, in order, right after evaluating
f(t_k, x_k), and evaluates f only at the times `stage_times` lists, so a caller may compute
whatever depends on time alone ahead of the loop. At each of the `hits`, `(t, event)` pairs
at grid times in order, `jump(event, t, x)` comes first: f and observe see what it changed
(the held outputs of the blocks with a sample time). `x` may carry leading batch axes,
`(*batch, n)`; nothing here writes into an array it was given.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from .tableau import TABLEAUX

FIXED_STEP = tuple(TABLEAUX)
NO_HIT = (math.inf, None)


def _finite(x) -> bool:
    return bool(np.isfinite(x).all())


def stage_times(method: str, grid) -> np.ndarray:
    """Every time at which `fixed_step` evaluates f on `grid`, sorted, each once."""
    return np.unique(TABLEAUX[method].stage_times(grid))


def fixed_step(method: str, f, x0, grid, observe, f_checked=None, hits=(), jump=None):
    """The method's steps on `grid` exactly (each time as a Python float).

    When a step makes the state non-finite it is taken again with `f_checked`, which raises
    naming the block at fault; failing that, SimulationError names the time and carries the
    state (`.state`) so the caller can name the block whose state it is.
    """
    tableau = TABLEAUX[method]
    x, last = x0, len(grid) - 1
    hits = iter(hits)
    when, event = next(hits, NO_HIT)
    for k in range(last):
        t = float(grid[k])
        if t == when:
            jump(event, t, x)
            when, event = next(hits, NO_HIT)
        h = float(grid[k + 1]) - t
        k1 = f(t, x)
        observe(k, t, x)
        x_next = tableau.step(f, t, x, h, k1)
        if not _finite(x_next):
            if f_checked is not None:
                tableau.step(f_checked, t, x, h, f_checked(t, x))
            error = SimulationError("the state became non-finite", time=float(grid[k + 1]))
            error.state = x_next
            raise error
        x = x_next
    if float(grid[last]) == when:
        jump(event, when, x)
    observe(last, float(grid[last]), x)
