"""Discrete blocks: ZeroOrderHold, UnitDelay and DiscreteIntegrator, computed at their hits.

Each takes `sample_time` T and `offset` t0: it hits at t_k = t0 + k T and holds its output
between hits (block rule 8). UnitDelay and DiscreteIntegrator have discrete state and no
direct feedthrough, so loops may close through them.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ShapeError
from ..framework.block import Block, Param, Port, checked_rate

RATE = (Param("sample_time", "T, the time between two hits, s (> 0)"),
        Param("offset", "t0, the time of the first hit, s (0 <= t0 < T)", 0.0))


def _same_rate(block, variants) -> bool:
    return all((v.sample_time, v.offset) == (block.sample_time, block.offset) for v in variants)


class ZeroOrderHold(Block):
    """out(t) = in(t_k) on [t_k, t_k+1): the input at each hit t_k = t0 + k T, held.

    Ports: in -> out, of one shape.
    """

    roles = frozenset({"hold", "keeps_space"})
    params = RATE
    equation = "out(t) = in(t_k) on [t_k, t_k+1), t_k = offset + k sample_time"

    def __init__(self, sample_time, offset=0.0):
        self.sample_time, self.offset = checked_rate(sample_time, offset)
        self.inputs = (Port("in"),)
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        return {"out": inputs["in"]}

    def output(self, t, x, u):
        return {"out": u["in"]}

    def fused(self, e, x, u):
        return {"out": u["in"]}

    def batched(self, variants, batch):
        """Itself, when every variant has its sample time and offset (nothing else to stack)."""
        return self if _same_rate(self, variants) else None

    def label(self):
        return f"ZOH\nT = {self.sample_time:g}"


class _Discrete(Block):
    """A block whose output is its discrete state x_k, of the signal's shape (x0's)."""

    params = (*RATE, Param("x0", "the first output; its shape is the signal's shape", 0.0))

    def __init__(self, sample_time, offset=0.0, x0=0.0):
        self.sample_time, self.offset = checked_rate(sample_time, offset)
        self.x0 = np.asarray(x0, dtype=float)
        self.shape = self.x0.shape  # of the signal; x0 has batch axes in front when batched
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=False),)

    def initial_discrete(self):
        return self.x0.reshape(self.x0.shape[:self.x0.ndim - len(self.shape)] + (-1,))

    def shapes(self, inputs):
        if "in" in inputs and inputs["in"] != self.shape:
            raise ShapeError("in", f"{self.type_name} with x0 of shape {self.shape} takes an "
                                   f"input of that shape, got {inputs['in']}",
                             hint="give x0 the shape of the signal, e.g. x0: [0, 0]")
        return {"out": self.shape}

    def output(self, t, x, u):
        return {"out": x.reshape(x.shape[:-1] + self.shape)}

    def _flat(self, value):
        """A signal (*batch, *shape) as a state (*batch, size)."""
        return value.reshape(value.shape[:value.ndim - len(self.shape)] + (-1,))

    def fused(self, e, x, u):
        return {"out": x}

    def batched(self, variants, batch):
        """The initial values stacked over the batch axes, when the variants share their
        sample time and offset (else their hits differ: they run one by one)."""
        if not _same_rate(self, variants):
            return None
        block = copy.copy(self)
        block.x0 = np.stack([v.x0 for v in variants]).reshape(batch + self.shape)
        return block


class UnitDelay(_Discrete):
    """out_k = in_(k-1), out_0 = x0: the input at the hit before, held.

    Ports: in -> out (no direct feedthrough: loops may close through here).
    """

    roles = frozenset({"keeps_space"})
    equation = "out_k = in_(k-1), out_0 = x0"

    def update(self, t, x, u):
        return self._flat(u["in"])

    def fused_update(self, e, x, u):
        return u["in"]

    def label(self):
        return "$z^{-1}$"


class DiscreteIntegrator(_Discrete):
    """x_(k+1) = x_k + T in_k, out_k = x_k, x_0 = x0: forward Euler at the sample time.

    Ports: in -> out (no direct feedthrough: loops may close through here).
    """

    roles = frozenset({"integrator", "keeps_space"})
    equation = "x_(k+1) = x_k + T in_k, out_k = x_k, x_0 = x0"

    def update(self, t, x, u):
        return x + self.sample_time * self._flat(u["in"])

    def fused_update(self, e, x, u):
        (period,) = e.param(np.asarray(self.sample_time), ())
        return [e.let(f"{state} + {period} * {value}") for state, value in zip(x, u["in"])]

    def label(self):
        return "$\\frac{T}{z - 1}$"
