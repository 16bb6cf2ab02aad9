"""An example blocksim plugin: one block type, made known by its entry point (pyproject.toml)."""

import numpy as np

from blocksim import Block, Param, Port
from blocksim.errors import ParameterError, ShapeError


class Lag(Block):
    """y' = (u - y) / tau, y(0) = y0: a first-order lag, per component.

    Ports: u -> y (no direct feedthrough: loops may close through here).
    """

    params = (Param("tau", "time constant in seconds, > 0"),
              Param("y0", "initial output; its shape is the signal's", 0.0))
    equation = "dy/dt = (u - y) / tau, y(0) = y0"

    def __init__(self, tau, y0=0.0):
        self.tau, self.y0 = float(tau), np.atleast_1d(np.asarray(y0, dtype=float))
        if not self.tau > 0:
            raise ParameterError("tau", f"tau must be > 0, not {self.tau:g}")
        if self.y0.ndim != 1:
            raise ParameterError("y0", "y0 must be a number or a vector")
        self.inputs = (Port("u"),)
        self.outputs = (Port("y", feedthrough=False),)

    def initial_state(self):
        return self.y0

    def shapes(self, inputs):
        if "u" in inputs and inputs["u"] != self.y0.shape:
            raise ShapeError("u", f"Lag with y0 of shape {self.y0.shape} takes an input of that "
                                  f"shape, got {inputs['u']}")
        return {"y": self.y0.shape}

    def output(self, t, x, u):
        return {"y": x}

    def derivative(self, t, x, u):
        return (u["u"] - x) / self.tau
