"""blocksim: the kinematic-control block diagrams of a robotics course, from YAML to traces.

The names below are imported at their first use (PEP 562), so that `import blocksim` and a
command that needs little (`blocksim --help`) do not pay for numpy, networkx and the block
library."""

import importlib

from .version import __version__

_WHERE = {  # each public name -> the module that defines it
    "load": ".files.load",
    "Diagram": ".framework.diagram",
    "Result": ".simulation.result",
    "Block": ".framework.block",
    "Port": ".framework.block",
    "Param": ".framework.block",
    "Event": ".framework.block",
    "register": ".library",
    "robot": ".robotics.entries",
    "BlocksimError": ".errors",
    "DiagramError": ".errors",
    "AlgebraicLoopError": ".errors",
    "SimulationError": ".errors",
    "BlockFailure": ".errors",
    "Interrupted": ".errors",
    "EngineWarning": ".backends.engine",
    "StiffWarning": ".solvers",
}

__all__ = [*_WHERE, "__version__"]


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'blocksim' has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name], __name__), name)
    globals()[name] = value  # found here from now on
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
