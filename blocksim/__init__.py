"""blocksim: the kinematic-control block diagrams of a robotics course, from YAML to traces."""

from .backends.engine import EngineWarning
from .errors import (AlgebraicLoopError, BlockFailure, BlocksimError, DiagramError, Interrupted,
                     SimulationError)
from .files.load import load
from .framework.block import Block, Event, Param, Port
from .framework.diagram import Diagram
from .library import register
from .robotics.entries import robot
from .simulation.result import Result
from .solvers import StiffWarning
from .version import __version__

__all__ = ["load", "Diagram", "Result", "Block", "Port", "Param", "Event", "register", "robot",
           "BlocksimError", "DiagramError", "AlgebraicLoopError", "SimulationError",
           "BlockFailure", "Interrupted", "EngineWarning", "StiffWarning", "__version__"]
