"""blocksim: the kinematic-control block diagrams of a robotics course, from YAML to traces."""

__version__ = "0.1.0"

from .block import Block, Param, Port
from .diagram import Diagram, load
from .errors import AlgebraicLoopError, BlocksimError, DiagramError, Interrupted, SimulationError
from .result import Result

__all__ = ["load", "Diagram", "Result", "Block", "Port", "Param", "BlocksimError",
           "DiagramError", "AlgebraicLoopError", "SimulationError", "Interrupted", "__version__"]
