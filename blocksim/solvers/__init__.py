"""Time integration of dx/dt = f(t, x): solvers know no blocks, only f, x0 and the grid."""

from .adaptive import ADAPTIVE, adaptive
from .fixed import FIXED_STEP, fixed_step, stage_times
from .settings import SOLVERS, Settings

__all__ = ["ADAPTIVE", "FIXED_STEP", "SOLVERS", "Settings", "adaptive", "fixed_step",
           "stage_times"]
