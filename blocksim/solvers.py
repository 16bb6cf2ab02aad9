"""Time integration of dx/dt = f(t, x) on the sample grid 0, dt, ..., t_final.

Solvers know no blocks. Each calls `observe(k, t_k, x_k)` once per sample, in order; the
fixed-step ones call it right after evaluating f(t_k, x_k), and evaluate f only at the times
`stage_times` lists, so a caller may compute whatever depends on time alone ahead of the loop.
`x` may carry leading batch axes, `(*batch, n)`; nothing here writes into an array it was given.
scipy.integrate is imported only when an adaptive solver runs (it takes a third of a second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import DiagramError, SimulationError
from .spec import suggest

FIXED_STEP = ("euler", "rk4")
ADAPTIVE = {"rk45": "RK45", "rk23": "RK23", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF",
            "lsoda": "LSODA"}  # names of scipy.integrate.OdeSolver classes
SOLVERS = FIXED_STEP + tuple(ADAPTIVE)
MAX_STEPS_PER_SAMPLE = 10_000  # adaptive steps between two samples before a run is stopped
STUCK = ("the system is stiff or not smooth here: use a stiff solver (radau, bdf), loosen rtol "
         "and atol, or use a fixed-step solver (rk4) with a small dt")


@dataclass(frozen=True)
class Settings:
    """How to run: horizon, step (and sample interval), solver and its tolerances."""

    t_final: float = 10.0
    dt: float = 1e-3
    solver: str = "rk4"
    rtol: float = 1e-8
    atol: float = 1e-10
    log_every: int = 1

    @classmethod
    def from_mapping(cls, values: dict, file: str | None = None, lines=None) -> "Settings":
        """Checked settings; DiagramError naming the key that is wrong."""
        lines = lines or {}
        known = cls.__dataclass_fields__
        fields = {}
        for key, value in values.items():
            line = lines.get(key)
            if key not in known:
                raise DiagramError(f"simulation: unknown setting '{key}'", file=file, line=line,
                                   hint=suggest(key, known) or f"settings: {', '.join(known)}")
            fields[key] = _setting(key, value, file, line)
        settings = cls(**fields)
        if settings.dt > settings.t_final:
            raise DiagramError(f"simulation: dt = {settings.dt:g} is longer than t_final = "
                               f"{settings.t_final:g}", file=file, line=lines.get("dt"))
        return settings

    def grid(self) -> np.ndarray:
        """Sample times k dt, k = 0 ... N, the last exactly t_final (a shorter step if need be)."""
        steps = self.t_final / self.dt
        count = round(steps) if abs(steps - round(steps)) < 1e-9 * max(1.0, steps) else math.ceil(steps)
        grid = np.arange(count + 1) * self.dt
        grid[-1] = self.t_final
        return grid


def _setting(key, value, file, line):
    if key == "solver":
        if value not in SOLVERS:
            raise DiagramError(f"simulation: unknown solver {value!r}", file=file, line=line,
                               hint=suggest(value, SOLVERS) or f"solvers: {', '.join(SOLVERS)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DiagramError(f"simulation: {key} must be a number, not {value!r}", file=file, line=line)
    if abs(value) >= 2 ** 1024:  # an int such as 10**400, past the largest float
        value = math.inf if value > 0 else -math.inf
    if not math.isfinite(value) or value <= 0:
        raise DiagramError(f"simulation: {key} must be a finite number > 0, not {value:g}",
                           file=file, line=line)
    if key == "log_every":
        if value != int(value):
            raise DiagramError(f"simulation: log_every must be a whole number, not {value:g}",
                               file=file, line=line)
        return int(value)
    return float(value)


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
