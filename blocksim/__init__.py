"""blocksim: the kinematic-control block diagrams of a robotics course, from YAML to traces."""

from .errors import AlgebraicLoopError, BlocksimError, DiagramError, Interrupted, SimulationError
from .files.load import load
from .framework.block import Block, Param, Port
from .framework.diagram import Diagram
from .library import register
from .robotics.robots import robot
from .simulation.result import Result
from .version import __version__

__all__ = ["load", "Diagram", "Result", "Block", "Port", "Param", "register", "robot", "BlocksimError",
           "DiagramError", "AlgebraicLoopError", "SimulationError", "Interrupted", "__version__"]
