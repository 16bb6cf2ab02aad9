"""Sinks: blocks that take signals and produce none."""

from __future__ import annotations

from ..errors import ParameterError
from ..framework.block import Block, Param, numbered_ports


class Scope(Block):
    """Draws in1 ... inN together in one plot (e.g. desired against actual).

    Ports: in1 ... inN -> (none).
    """

    roles = frozenset({"scope"})

    params = (Param("n", "number of signals drawn together", 2),)
    equation = "(plots in1 ... inN in one figure)"

    def __init__(self, n=2):
        count = int(n)
        if count != n or count < 1:
            raise ParameterError("n", f"n must be a whole number >= 1, not {float(n):g}")
        self.inputs = numbered_ports("in", count)
        self.outputs = ()

    def shapes(self, inputs):
        return {}

    def output(self, t, x, u):
        return {}

    def label(self):
        return "Scope"
