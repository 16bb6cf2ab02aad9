"""The block catalogue: every block type a diagram file may name."""

from .continuous import Integrator, RobotKinematics
from .ik import InverseKinematics
from .math import Demux, Gain, Mux, Saturation, Sum
from .orientation import OrientationError, PoseError
from .redundancy import JointLimits, Manipulability
from .robot import ForwardKinematics, Jacobian, JacobianInverse
from .sinks import Scope
from .sources import Clock, Constant, Step, TrajectoryPlanner

CATALOGUE = {cls.type_name: cls for cls in (
    TrajectoryPlanner, ForwardKinematics, Sum, Gain, Integrator, JacobianInverse,
    RobotKinematics, Constant, Step, Clock, Jacobian, Saturation, Mux, Demux, Scope,
    InverseKinematics, OrientationError, PoseError, Manipulability, JointLimits)}

__all__ = ["CATALOGUE", *CATALOGUE]
