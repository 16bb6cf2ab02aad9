"""The block catalogue: every block type a diagram file may name, from blocksim, from
`register`, and from installed packages' entry points in the group `blocksim.blocks`."""

from collections.abc import Mapping

from ..errors import DiagramError
from ..framework.block import Block
from .continuous import Integrator, RobotKinematics
from .custom import ODE, Function
from .discrete import DiscreteIntegrator, UnitDelay, ZeroOrderHold
from .hybrid import DeadZone, HitCrossing, Relay, Sign, Stop, Switch
from .dynamics import Coriolis, Gravity, Inertia, InverseDynamics, JacobianDot, RobotDynamics
from .ik import InverseKinematics
from .linear import DiscreteStateSpace, DiscreteTransferFunction, StateSpace, TransferFunction
from .math import Demux, Gain, Mux, Saturation, Sum
from .orientation import OrientationError, PoseError
from .pid import PID
from .products import Product
from .redundancy import JointLimits, Manipulability
from .robot import ForwardKinematics, Jacobian, JacobianInverse
from .signals import FromFile, Noise, Pulse, Ramp, Sine
from .sinks import Scope
from .sources import Clock, Constant, Step, TrajectoryPlanner
from .subsystem import Inport, Outport

GROUP = "blocksim.blocks"  # entry points `TypeName = module:Class` of installed packages


class Registry(Mapping):
    """Block types by name: blocksim's and the registered ones, then the installed plugins'.

    The entry points are listed on the first lookup the others cannot answer (or the first
    listing), and each is imported on its own first lookup, once. A plugin that cannot be
    loaded, or clashes with another type, is a one-line DiagramError naming its entry point.
    """

    def __init__(self, types):
        self._types = {cls.type_name: cls for cls in types}
        self._plugins: dict | None = None             # type name -> entry point, found once
        self._broken: dict[str, DiagramError] = {}    # type name -> why its plugin failed

    def register(self, cls):
        """Make the Block subclass `cls` a type diagram files may name, by its class name;
        returns it (a decorator too).

        The type is in `blocksim blocks` with origin "register", in this process only (an
        installed package makes its types known everywhere by an entry point in the group
        `blocksim.blocks`). TypeError for anything but a Block subclass; ValueError when the
        name is taken by another type.
        """
        if not (isinstance(cls, type) and issubclass(cls, Block)) or cls is Block:
            raise TypeError(f"blocksim.register takes a subclass of blocksim.Block, not {cls!r}")
        name = cls.type_name
        if self._types.get(name) is cls:
            return cls
        if name in self._types or name in self._entry_points():
            raise ValueError(f"block type '{name}' is taken by {self._owner(name)}; give your "
                             "class another name")
        cls.origin = "register"
        self._types[name] = cls
        return cls

    def __getitem__(self, name):
        if name in self._types:
            return self._types[name]
        if name in self._broken:
            raise self._broken[name]
        entry = self._entry_points().get(name)
        if entry is None:
            raise KeyError(name)
        self._types[name] = self._load(name, entry)
        return self._types[name]

    def __contains__(self, name):
        return name in self._types or name in self._entry_points()

    def __iter__(self):
        return iter([*self._types, *(name for name in self._entry_points() if name not in self._types)])

    def __len__(self):
        return len(list(iter(self)))

    def _entry_points(self) -> dict:
        """The installed plugins' entry points by type name, listed once (none imported)."""
        if self._plugins is None:
            from importlib import metadata  # 20 ms of imports a run of built-in types needs not
            self._plugins = {}
            for entry in metadata.entry_points(group=GROUP):
                if entry.name in self._types or entry.name in self._plugins:
                    owner, self._plugins = self._owner(entry.name), None
                    raise DiagramError(f"the {_shown(entry)} names block type '{entry.name}', "
                                       f"which is taken by {owner}",
                                       hint=f"uninstall one of them (pip uninstall {entry.dist.name})")
                self._plugins[entry.name] = entry
        return self._plugins

    def _owner(self, name: str) -> str:
        """What a taken type name belongs to, for messages."""
        if name in self._types:
            cls = self._types[name]
            return f"{cls.__module__}.{cls.__qualname__} (from {cls.origin})"
        return f"the {_shown(self._plugins[name])}"

    def _load(self, name: str, entry):
        """The class a plugin's entry point names, checked; its origin is its distribution."""
        try:
            cls = entry.load()
        except Exception as error:  # a plugin's import may fail in any way: one line, no traceback
            problem = f"cannot be loaded: {type(error).__name__}: {' '.join(str(error).split())}"
        else:
            if not (isinstance(cls, type) and issubclass(cls, Block)):
                problem = f"gives {cls!r}, not a subclass of blocksim.Block"
            elif name != cls.type_name:
                problem = f"gives the block type '{cls.type_name}', not '{name}'"
            else:
                cls.origin = entry.dist.name
                return cls
        self._broken[name] = DiagramError(f"block type '{name}': the {_shown(entry)} {problem}",
                                          hint=f"fix or uninstall {entry.dist.name}")
        raise self._broken[name]


def _shown(entry) -> str:
    return f"entry point '{entry.name} = {entry.value}' of {entry.dist.name}"


CATALOGUE = Registry((
    TrajectoryPlanner, ForwardKinematics, Sum, Gain, Integrator, JacobianInverse,
    RobotKinematics, Constant, Step, Clock, Jacobian, Saturation, Mux, Demux, Scope,
    ZeroOrderHold, UnitDelay, DiscreteIntegrator,
    InverseKinematics, OrientationError, PoseError, Manipulability, JointLimits, Inport, Outport,
    Function, ODE,
    StateSpace, TransferFunction, DiscreteStateSpace, DiscreteTransferFunction, PID, Product,
    Sine, Ramp, Pulse, Noise, FromFile,
    RobotDynamics, InverseDynamics, Gravity, Inertia, Coriolis, JacobianDot,
    HitCrossing, Stop, Relay, Switch, Sign, DeadZone))
register = CATALOGUE.register

__all__ = ["CATALOGUE", "GROUP", "Registry", "register", *CATALOGUE._types]
