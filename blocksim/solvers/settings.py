"""How a run is set up: horizon, step (and sample interval), solver and tolerances."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DiagramError, suggest
from .adaptive import ADAPTIVE
from .fixed import FIXED_STEP

SOLVERS = FIXED_STEP + tuple(ADAPTIVE)
MATLAB = {"ode45": "rk45", "ode23": "rk23", "ode15s": "bdf"}  # MATLAB's names for them


@dataclass(frozen=True)
class Settings:
    """How to run: horizon, step (and sample interval), solver and its tolerances."""

    t_final: float = 10.0
    dt: float = 1e-3
    solver: str = "rk4"
    rtol: float = 1e-8
    atol: float = 1e-10
    log_every: int = 1
    event_tol: float = 1e-10     # s: the time to which an event's crossing is located
    max_events: int = 100_000    # events in a run past which it is Zeno (exit 1)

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
        count = steps_in(self.t_final, self.dt)
        if count is None:
            count = math.ceil(self.t_final / self.dt)
        grid = np.arange(count + 1) * self.dt
        grid[-1] = self.t_final
        return grid


def steps_in(duration: float, dt: float) -> int | None:
    """duration / dt when it is a whole number (within rounding), else None."""
    steps = duration / dt
    return round(steps) if abs(steps - round(steps)) < 1e-9 * max(1.0, steps) else None


def _setting(key, value, file, line):
    if key == "solver":
        if value not in SOLVERS:
            ours = MATLAB.get(str(value).lower())
            hint = (f"did you mean '{ours}'? ({value} is MATLAB's name for it)" if ours else
                    suggest(value, SOLVERS) or f"solvers: {', '.join(SOLVERS)}")
            raise DiagramError(f"simulation: unknown solver {value!r}", file=file, line=line,
                               hint=hint)
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DiagramError(f"simulation: {key} must be a number, not {value!r}", file=file, line=line)
    if abs(value) >= 2 ** 1024:  # an int such as 10**400, past the largest float
        value = math.inf if value > 0 else -math.inf
    if not math.isfinite(value) or value <= 0:
        raise DiagramError(f"simulation: {key} must be a finite number > 0, not {value:g}",
                           file=file, line=line)
    if key in ("log_every", "max_events"):
        if value != int(value):
            raise DiagramError(f"simulation: {key} must be a whole number, not {value:g}",
                               file=file, line=line)
        return int(value)
    return float(value)
