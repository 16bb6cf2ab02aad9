"""The block contract: ports, parameters, and the pure (t, x, u) math every block provides.

Rules every block follows (the simulator relies on each):

1. `inputs` and `outputs` are tuples of `Port`, fixed when the block is constructed.
2. Parameters are fixed at construction and checked there (raise `ParameterError`); a block
   keeps no run state, so one compiled diagram serves many runs.
3. `shapes(inputs)` maps each input's shape to each output's shape, or raises `ShapeError`
   naming the input; it runs when the diagram is built. A block without feedthrough is asked
   first with `inputs == {}` (its output shapes follow from its parameters), then with all.
4. An output port declared `feedthrough=False` depends on the state only, never on `u`; a
   block's outputs are either all direct feedthrough or none (loops close through the latter).
5. `output(t, x, u)` returns `{output name: array}`; `u` is `{input name: array}` and `x` the
   block's state, shape `(*batch, state_size)`. `derivative(t, x, u)` returns dx/dt, same shape.
6. Arrays carry leading batch axes: a signal is `(*batch, *shape)`. Block math broadcasts over
   them (`...`, `@`, `einsum`). `t` is a float or an array that broadcasts against the batch axes;
   a block with no inputs and no state returns outputs of shape `(*t.shape, *shape)`.
7. A block never writes into its inputs, its state, or its parameters; it may return views.
8. `batched(variants, batch)` (optional) returns one block that computes all `variants` of
   this one (the same type, made with other parameter values: a sweep) at once, their
   parameters stacked with batch axes `batch` in front; None (the default) when it cannot,
   and the simulator then evaluates the variants one by one.
9. `fused(e, x, u)` and `fused_derivative(e, x, u)` (optional) give the same math as
   straight-line scalar code for the fused mode (blocksim.fused): `u` maps each input to the
   names of its elements (C order), `x` lists the state's; they return the output (or
   derivative) elements as expressions on those names, made with `e.let`, numbers read with
   `e.param` and checks with `e.check`. Only names, `math.` functions and numbers the block's
   own code writes go into an expression. None (the default): the block has no fused form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .errors import ParameterError

REQUIRED = object()
MAX_PORTS = 1000  # inputs or outputs of one block


@dataclass(frozen=True)
class Port:
    """A named input or output; `feedthrough` (outputs only): depends on the inputs at the same instant."""

    name: str
    feedthrough: bool = True
    doc: str = ""


@dataclass(frozen=True)
class Param:
    """A constructor parameter as the diagram file gives it.

    kind: "number" (a number, list, matrix or expression, passed as a float ndarray),
    "text" (a string), "choice" (one of `choices`), "robot" (a name in `robots:`, passed as
    the model), "flag" (true or false), "any" (a number or a string, e.g. a list of points).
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
    """Base of every block; subclasses set `params` and build their ports in `__init__`."""

    type_name: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()
    equation: ClassVar[str] = ""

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

    def initial_state(self) -> np.ndarray:
        return np.zeros(0)

    def shapes(self, inputs: dict[str, tuple[int, ...]]) -> dict[str, tuple[int, ...]]:
        raise NotImplementedError

    def output(self, t, x, u) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def derivative(self, t, x, u) -> np.ndarray:
        return np.zeros_like(x)

    def fused(self, e, x, u) -> dict[str, list[str]] | None:
        """This block's outputs as scalar expressions (rule 9), or None."""
        return None

    def fused_derivative(self, e, x, u) -> list[str] | None:
        """dx/dt as scalar expressions (rule 9) of a block with state, or None."""
        return None

    def label(self) -> str:
        """What the block computes, in a few characters of matplotlib mathtext, for pictures
        (e.g. '$J^{-1}(q)$')."""
        return self.type_name

    def batched(self, variants: list["Block"], batch: tuple[int, ...]) -> "Block | None":
        """One block computing every variant of this one at once (rule 8), or None."""
        return None


def numbered_ports(prefix: str, count: int, **kwargs) -> tuple[Port, ...]:
    """`in1 ... inN` (or `out1 ...`): the ports of blocks with a variable number of them."""
    if count > MAX_PORTS:  # a diagram file is untrusted: 10**7 ports would take minutes
        raise ParameterError(None, f"{count} ports '{prefix}1 ...' are too many "
                                   f"(at most {MAX_PORTS})")
    return tuple(Port(f"{prefix}{i}", **kwargs) for i in range(1, count + 1))
