"""A subsystem's ports: the Inport and Outport blocks of a diagram used as a Subsystem.

When a diagram includes another as a Subsystem (blocksim.files.build), the inner file's
Inports become the subsystem's inputs and its Outports its outputs, by their block names, and
both are resolved away into direct wires. Run on its own, the inner file is an ordinary
diagram: an Inport is a source of zeros and an Outport a sink.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..framework.block import Block, Param, Port


class Inport(Block):
    """out = the subsystem's input NAME, NAME this block's name (zeros on its own).

    Ports: (none) -> out, of `shape`.
    """

    params = (Param("shape", "the input's shape, e.g. [2] (a vector of 2); a scalar if not "
                             "given", default=()),)
    equation = "out = the subsystem's input NAME"
    outputs = (Port("out"),)

    def __init__(self, shape=()):
        sizes = np.asarray(shape, dtype=float).reshape(-1)
        if not (sizes.size <= 8 and np.isfinite(sizes).all() and np.all(sizes == np.round(sizes))
                and np.all(sizes >= 1) and np.prod(sizes) <= 1e6):
            given = ", ".join([f"{v:g}" for v in sizes[:8]] + ["..."] * (sizes.size > 8))
            raise ParameterError("shape", "shape must be at most 8 whole numbers >= 1, of at most "
                                          f"10^6 values in all, not [{given}]",
                                 hint="e.g. shape: [2] for a vector of 2, [3, 3] for a matrix")
        self.shape = tuple(int(n) for n in sizes)

    def shapes(self, inputs):
        return {"out": self.shape}

    def output(self, t, x, u):
        return {"out": np.zeros(np.shape(t) + self.shape)}

    def label(self):
        return "In"


class Outport(Block):
    """the subsystem's output NAME = in, NAME this block's name (a sink on its own).

    Ports: in -> (none).
    """

    equation = "the subsystem's output NAME = in"
    inputs = (Port("in"),)

    def shapes(self, inputs):
        return {}

    def output(self, t, x, u):
        return {}

    def label(self):
        return "Out"
