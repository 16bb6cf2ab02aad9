"""The block contract: ports, parameters, and the pure (t, x, u) math every block provides.

Rules every block follows (the simulator relies on each):

1. `inputs` and `outputs` are tuples of `Port`, fixed when the block is constructed.
2. Parameters are fixed at construction and checked there (raise `ParameterError`); a block
   keeps no run state and stores nothing after construction, so one block object serves many
   diagrams and runs.
3. `shapes(inputs)` maps each input's shape to each output's shape, or raises `ShapeError`
   naming the input; it runs when the diagram is built and stores nothing. A block without
   feedthrough is asked first with `inputs == {}` (its output shapes follow from its
   parameters), then with all. The shapes found make the block's `Signature`.
4. A method that needs the shapes (any of rules 6, 8, 9, 11) declares a keyword parameter
   `sig`; the diagram then passes the block's resolved `Signature` to it. The shapes are
   passed in, never kept on the block.
5. An output port declared `feedthrough=False` depends on the state only, never on `u`; a
   block's outputs are either all direct feedthrough or none (loops close through the latter).
6. `output(t, x, u)` returns `{output name: array}`; `u` is `{input name: array}` and `x` the
   block's state, shape `(*batch, state_size)`: its continuous state, or its discrete state
   for a block that has one. A block has continuous or discrete state, never both.
7. Continuous state: `initial_state()` and `derivative(t, x, u)`, dx/dt of x's shape.
8. Discrete state and sample times: every block has `sample_time` (None: continuous) and
   `offset`, set by `with_rate`; its hits are offset + k sample_time. At a hit the blocks that
   hit compute their outputs in the order of the signal flow, then `update(t, x, u)` gives
   each one's next discrete state (from `initial_discrete()` on). Between hits the outputs
   of a block with a sample time hold, whether it has state or not.
9. Arrays carry leading batch axes: a signal is `(*batch, *shape)`. Block math broadcasts over
   them (`...`, `@`, `einsum`). `t` is a float or an array that broadcasts against the batch axes;
   a block with no inputs and no state returns outputs of shape `(*t.shape, *shape)`.
10. A block never writes into its inputs, its state, or its parameters; it may return views.
11. `batched(variants, batch)` (optional) returns one block that computes all `variants` of
   this one (the same type, made with other parameter values: a sweep) at once, their
   parameters stacked with batch axes `batch` in front; None (the default) when it cannot,
   and the simulator then evaluates the variants one by one.
12. `fused(e, x, u)`, `fused_derivative(e, x, u)` and `fused_update(e, x, u)` (optional) give
   the same math as straight-line scalar code for the fused mode (blocksim.backends.fused):
   `u` maps each input to the names of its elements (C order), `x` lists the state's; they
   return the output (or derivative, or next state) elements as expressions on those names,
   made with `e.let`, numbers read with `e.param` and checks with `e.check`. Only names,
   `math.` functions and numbers the block's own code writes go into an expression; a block
   of time alone (no inputs, no state) may read the time as the name `t`. None (the default):
   the block has no fused form. A block with events (rule 15) gives them too:
   `fused_guards(e, x, u)` its event functions, `fused_on_event(e, x, u, fired)` the state
   after them (`fired`: one name per declared event, its +1, -1 or 0) and `fused_start(e, x,
   u)`; the numpy forms work on whole batches with broadcasting, these on one variant's
   scalars, so each is written twice, in a line or two.
13. `roles` names what the block is, for the analysis and the pictures (laws, metrics,
   notation, drawing), which ask for a role, never for a type name: see ROLES. `symbols`
   names outputs in the lecture's notation, for the wire labels of a drawn diagram;
   `glyph()` draws the box's textbook symbol, `port_texts()` marks ports inside it.
14. Breakpoints: `breakpoints(t_final)` lists the times in (0, t_final) at which the block's
   outputs jump or kink, known before the run (a Step's time, a Pulse's edges); a batched
   block lists every variant's. No solver step straddles one: the step that ends at a
   breakpoint t_b evaluates its last stage at the float just below t_b (the left limit), the
   next starts at t_b, where the output is its right limit (switch with `t >= time`).
15. Events: `events()` gives a tuple of `Event` (a method that may take `sig`, rule 4:
   one per component of a vector input), and `guards(t, x, u)` their functions, shape
   (*batch, len(events)); an event happens where one crosses zero in its direction,
   located by the solver to `event_tol` at the ends of its steps (never between stages).
   `on_event(t, x, u, fired)` gives the state after the events `fired` ((*batch,
   len(events)): +1 where one crossed rising, -1 falling, 0 where it did not fire), from the
   state and inputs just before them; a block without state has only
   events that end a step where its mode changes (so no step straddles a kink), and returns x.
   A mode is a continuous state whose derivative is zero, changed only by its events (a
   relay's on or off), so the derivative is smooth between events. `start(t, x, u)` gives the
   state at t = 0 from the inputs there (a relay starts on when its input is past `on`). An
   Event that is `terminal` ends the run where it happens. `event_inputs` names the inputs
   that only these methods read, never `derivative` nor an output (an Integrator's `reset`
   and `reset_value`, a relay's `in`): the solver's stages do not compute what feeds them,
   only the event functions do.
"""

from __future__ import annotations

import copy
import functools
import inspect
import math
import types
import weakref
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError

REQUIRED = object()
MAX_PORTS = 1000  # inputs or outputs of one block
ROLES = {
    "planner": "a desired path: outputs pos, vel, acc (vel and acc its derivatives)",
    "sum": "a signed sum of its inputs; has `signs`",
    "gain": "a linear gain out = K in; has `gain`",
    "integrator": "out = x0 + integral of in (continuous, or discrete at its sample time)",
    "robot": "the robot at kinematic level: qdot -> q; has `robot`",
    "robot_dynamics": "the robot at dynamic level: tau -> q, qdot; has `robot`",
    "forward_kinematics": "mu = k(q): q -> mu; has `robot`",
    "inverse_jacobian": "joint speeds from a task-space command: q, v -> qdot; has `robot`, and "
                        "`method` 'inverse' or 'pinv' where J qdot = v exactly",
    "task_space": "reads task-space signals (mu, mu_dot) on its inputs",
    "scope": "draws its inputs together (desired against actual)",
    "hold": "a held copy of its input at its sample hits",
    "keeps_space": "its output lives where its input does (joint space in, joint space out)",
}


@dataclass(frozen=True)
class Port:
    """A named input or output; `feedthrough` (outputs only): depends on the inputs at the same instant."""

    name: str
    feedthrough: bool = True
    doc: str = ""


@dataclass(frozen=True)
class Event:
    """An event function a block declares (rule 15): its kind (what run.json records), the
    crossings it reacts to ("rising", "falling" or "either"), and whether it ends the run."""

    kind: str
    direction: str = "either"
    terminal: bool = False
    fixed_step: bool = True  # False: only adaptive solvers locate it (a kink they would smear)


DIRECTIONS = ("rising", "falling", "either")


@dataclass(frozen=True)
class Signature:
    """A block's resolved shapes in one diagram: input and output name -> shape (rule 4)."""

    inputs: dict[str, tuple[int, ...]]
    outputs: dict[str, tuple[int, ...]]


@dataclass(frozen=True)
class Param:
    """A constructor parameter as the diagram file gives it.

    kind: "number" (a number, list, matrix or expression, passed as a float ndarray; or one
    of the words in `choices`, passed as the word: `reset_value: external`),
    "text" (a string), "choice" (one of `choices`), "robot" (a name in `robots:`, passed as
    the model), "flag" (true or false), "any" (passed as the file gives it, e.g. a list of
    names), "expression" (an expression over the block's signals and the parameters, or a
    mapping of names to such expressions, passed as a blocksim.files.formula.Formula that the
    block compiles: the file layer reads the text, the block never imports it), "file" (a data
    file's name, relative to the diagram's folder and inside it, passed as a pathlib.Path).
    """

    name: str
    doc: str
    default: Any = REQUIRED
    kind: str = "number"
    choices: tuple[str, ...] = ()

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


class Block:
    """Base of every block; subclasses set `params` and build their ports in `__init__`.

    A subclass follows the numbered rules of this module's docstring: `params` (Param), ports
    made in `__init__` (`inputs`, `outputs`: Port), `shapes(inputs)`, `output(t, x, u)`; with
    continuous state `initial_state()` and `derivative(t, x, u)`, with discrete state
    `initial_discrete()` and `update(t, x, u)`; optionally `batched`, the `fused` forms,
    `roles`, `symbols` and `label`. Its docstring's first line and `Ports: inputs -> outputs`
    line, its `equation` and its params' docs are what `blocksim blocks` prints.
    """

    type_name: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()
    equation: ClassVar[str] = ""
    roles: ClassVar[frozenset[str]] = frozenset()
    event_inputs: frozenset[str] = frozenset()  # rule 15: inputs only its events read
    symbols: ClassVar[dict[str, str]] = {}  # output -> its mathtext symbol in pictures ("\\mu")
    origin: ClassVar[str] = "blocksim"   # where the type comes from: a plugin's name, "register"
    sample_time: float | None = None     # rule 8; set by with_rate
    offset: float = 0.0

    inputs: tuple[Port, ...] = ()
    outputs: tuple[Port, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.type_name = cls.__name__

    @property
    def state_size(self) -> int:
        return int(np.size(self.initial_state()))

    @property
    def feedthrough(self) -> bool:
        """True when the outputs depend on the inputs at the same instant (rule 4)."""
        return any(port.feedthrough for port in self.outputs)

    @property
    def discrete_size(self) -> int:
        return int(np.size(self.initial_discrete()))

    def initial_state(self) -> np.ndarray:
        return np.zeros(0)

    def initial_discrete(self) -> np.ndarray:
        """The discrete state at the first hit (rule 8); none by default."""
        return np.zeros(0)

    def update(self, t, x, u) -> np.ndarray:
        """The next discrete state at a hit (rule 8), x's shape."""
        return x

    def with_rate(self, sample_time, offset=0.0) -> "Block":
        """A copy of this block that runs at `sample_time` from `offset` (rule 8)."""
        block = copy.copy(self)
        block.sample_time, block.offset = checked_rate(sample_time, offset)
        return block

    def shapes(self, inputs: dict[str, tuple[int, ...]]) -> dict[str, tuple[int, ...]]:
        raise NotImplementedError

    def output(self, t, x, u) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def derivative(self, t, x, u) -> np.ndarray:
        return np.zeros_like(x)

    def port_texts(self) -> dict[str, str]:
        """Text (mathtext) the drawing writes inside the box by some of its ports (rule 13),
        as a textbook marks a reset port; none by default."""
        return {}

    def breakpoints(self, t_final: float):
        """The times in (0, t_final) at which the outputs jump or kink (rule 14)."""
        return ()

    def events(self) -> tuple[Event, ...]:
        """The events this block declares (rule 15); none by default."""
        return ()

    def guards(self, t, x, u) -> np.ndarray:
        """The event functions at (t, x, u), (*batch, len(events)) (rule 15)."""
        raise NotImplementedError

    def on_event(self, t, x, u, fired):
        """The state after the events `fired` (rule 15); x unchanged by default."""
        return x

    def start(self, t, x, u):
        """The state at t = 0 given the inputs there (rule 15); x by default."""
        return x

    def fused(self, e, x, u) -> dict[str, list[str]] | None:
        """This block's outputs as scalar expressions (rule 12), or None."""
        return None

    def fused_derivative(self, e, x, u) -> list[str] | None:
        """dx/dt as scalar expressions (rule 12) of a block with state, or None."""
        return None

    def fused_update(self, e, x, u) -> list[str] | None:
        """The next discrete state as scalar expressions (rule 12), or None."""
        return None

    def fused_guards(self, e, x, u) -> list[str] | None:
        """The event functions as scalar expressions (rules 12, 15), or None."""
        return None

    def fused_on_event(self, e, x, u, fired) -> list[str] | None:
        """The state after the events `fired` as scalar expressions (rules 12, 15)."""
        return x

    def fused_start(self, e, x, u) -> list[str] | None:
        """The state at t = 0 as scalar expressions (rules 12, 15)."""
        return x

    def label(self) -> str:
        """What the block computes, in a few characters of matplotlib mathtext, for pictures
        (e.g. '$J^{-1}(q)$')."""
        return self.type_name

    def glyph(self):
        """The block's symbol as lines, each a list of (x, y) in the box's [-1, 1] square (a
        relay's hysteresis loop), drawn in place of `label`'s text; None: the text."""
        return None

    def batched(self, variants: list["Block"], batch: tuple[int, ...]) -> "Block | None":
        """One block computing every variant of this one at once (rule 11), or None."""
        return None


def wants_sig(method) -> bool:
    """Whether a block method takes the resolved Signature (rule 4); known once a function
    (a plan of 200 blocks asks 800 times, and inspect.signature took half its building)."""
    function = getattr(method, "__func__", method)
    if not isinstance(function, types.FunctionType):
        return _takes_sig(method)
    if function not in _WANTS_SIG:
        _WANTS_SIG[function] = _takes_sig(method)
    return _WANTS_SIG[function]


_WANTS_SIG = weakref.WeakKeyDictionary()  # function -> wants_sig


def _takes_sig(method) -> bool:
    try:
        return "sig" in inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False


def bound(method, sig: Signature):
    """`method` with the block's Signature passed in when it asks for it (rule 4)."""
    return functools.partial(method, sig=sig) if wants_sig(method) else method


def checked_rate(sample_time, offset=0.0) -> tuple[float, float]:
    """(sample_time, offset) as floats (rule 8); ParameterError naming the one that is wrong."""
    period, start = _seconds("sample_time", sample_time), _seconds("offset", offset, zero=True)
    if start >= period:
        raise ParameterError("offset", f"offset must be less than sample_time "
                                       f"({start:g} >= {period:g})",
                             hint="an offset delays the first hit within one period")
    return period, start


def _seconds(name: str, value, zero: bool = False) -> float:
    """A sample time or offset as a float; ParameterError when it is not one."""
    value = np.asarray(value, dtype=float)
    if value.ndim or not math.isfinite(float(value)) or float(value) < 0 or (
            not zero and float(value) == 0):
        shown = value.tolist() if value.ndim else f"{float(value):g}"
        raise ParameterError(name, f"{name} must be a number {'>= 0' if zero else '> 0'}, "
                                   f"not {shown}", hint="in seconds, e.g. sample_time: 0.01")
    return float(value)


def numbered_ports(prefix: str, count: int, **kwargs) -> tuple[Port, ...]:
    """`in1 ... inN` (or `out1 ...`): the ports of blocks with a variable number of them."""
    if count > MAX_PORTS:  # a diagram file is untrusted: 10**7 ports would take minutes
        raise ParameterError(None, f"{count} ports '{prefix}1 ...' are too many "
                                   f"(at most {MAX_PORTS})")
    return tuple(Port(f"{prefix}{i}", **kwargs) for i in range(1, count + 1))
