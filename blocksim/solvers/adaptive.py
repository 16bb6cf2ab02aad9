"""Adaptive solvers: scipy's OdeSolver classes stepped to t_final, sampled on the dt grid.

`observe(k, t_k, x_k)` is called once per sample, in order, from the solver's dense output.
scipy.integrate is imported only when an adaptive solver runs (it takes a third of a second).
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError

ADAPTIVE = {"rk45": "RK45", "rk23": "RK23", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF",
            "lsoda": "LSODA"}  # names of scipy.integrate.OdeSolver classes
MAX_STEPS_PER_SAMPLE = 10_000  # adaptive steps between two samples before a run is stopped
STUCK = ("the system is stiff or not smooth here: use a stiff solver (radau, bdf), loosen rtol "
         "and atol, or use a fixed-step solver (rk4) with a small dt")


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


def adaptive(method: str, f, x0, grid, observe, rtol: float, atol: float, f_checked=None):
    """An adaptive scipy solver stepped to t_final; samples interpolated by its dense output."""
    from scipy import integrate

    shape = np.shape(x0)

    def flat(t, y):
        return np.reshape(f(t, np.reshape(y, shape)), -1)

    solver = getattr(integrate, ADAPTIVE[method])(flat, 0.0, np.reshape(x0, -1).astype(float),
                                                  grid[-1], rtol=rtol, atol=atol)
    observe(0, grid[0], x0)
    k, steps = 1, 0
    while k < len(grid):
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
        end = int(np.searchsorted(grid, solver.t, side="right"))
        if end > k:
            states = solver.dense_output()(grid[k:end])
            for j in range(k, end):
                observe(j, grid[j], np.reshape(states[:, j - k], shape))
            k, steps = end, 0
        elif steps >= MAX_STEPS_PER_SAMPLE:  # else a stiff diagram would run for days
            raise SimulationError(f"solver {method} took {steps} steps without reaching the next "
                                  f"sample (t = {grid[k]:g} s): its step is down to "
                                  f"{solver.step_size:.3g} s", time=float(solver.t), hint=STUCK)
