"""Time integration of dx/dt = f(t, x): solvers know no blocks, only f, x0 and the grid."""

from .adaptive import ADAPTIVE, EXPLICIT, StiffWarning, adaptive
from .events import Stopped
from .fixed import FIXED_STEP, cut, fixed_step, stage_times
from .settings import SOLVERS, Settings, steps_in
from .tableau import TABLEAUX, Tableau

__all__ = ["ADAPTIVE", "EXPLICIT", "FIXED_STEP", "SOLVERS", "Settings", "StiffWarning",
           "Stopped", "TABLEAUX", "Tableau", "adaptive", "cut", "fixed_step", "stage_times",
           "steps_in"]
