"""Time integration of dx/dt = f(t, x) on the sample grid 0, dt, ..., t_final.

Solvers know no blocks. Each calls `observe(k, t_k, x_k)` once per sample, in order; the
fixed-step ones call it right after evaluating f(t_k, x_k), so the caller can record the
signals that evaluation computed instead of computing them again. `x` may carry leading
batch axes, `(*batch, n)`; nothing here writes into an array it was given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from .errors import DiagramError, SimulationError
from .spec import suggest

FIXED_STEP = ("euler", "rk4")
ADAPTIVE = {"rk45": integrate.RK45, "rk23": integrate.RK23, "dop853": integrate.DOP853,
            "radau": integrate.Radau, "bdf": integrate.BDF, "lsoda": integrate.LSODA}
SOLVERS = FIXED_STEP + tuple(ADAPTIVE)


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


def _euler(f, t, x, h, k1):
    return x + h * k1


def _rk4(f, t, x, h, k1):
    half = 0.5 * h
    k2 = f(t + half, x + half * k1)
    k3 = f(t + half, x + half * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def fixed_step(method: str, f, x0, grid, observe, f_checked=None):
    """Euler or classic RK4 with the exact steps of `grid`.

    When a step makes the state non-finite it is taken again with `f_checked`, which raises
    naming the block at fault; failing that, SimulationError names the time.
    """
    step = _rk4 if method == "rk4" else _euler
    x = x0
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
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
    observe(len(grid) - 1, grid[-1], x)


def adaptive(method: str, f, x0, grid, observe, rtol: float, atol: float, f_checked=None):
    """An adaptive scipy solver stepped to t_final; samples interpolated by its dense output."""
    shape = np.shape(x0)

    def flat(t, y):
        return np.reshape(f(t, np.reshape(y, shape)), -1)

    solver = ADAPTIVE[method](flat, 0.0, np.reshape(x0, -1).astype(float), grid[-1],
                              rtol=rtol, atol=atol)
    observe(0, grid[0], x0)
    k = 1
    while k < len(grid):
        message = solver.step()
        if solver.status == "failed" or not _finite(solver.y):
            if f_checked is not None:
                f_checked(solver.t_old or 0.0, np.reshape(solver.y, shape))
            raise SimulationError(f"solver {method} failed: {message or 'the state became non-finite'}",
                                  time=float(solver.t),
                                  hint="loosen rtol and atol, or try a fixed-step solver (rk4)")
        end = np.searchsorted(grid, solver.t, side="right")
        if end > k:
            dense = solver.dense_output()
            for j in range(k, end):
                observe(j, grid[j], np.reshape(dense(grid[j]), shape))
            k = end
