"""An example blocksim plugin: two block types, made known by their entry points (pyproject.toml):
Lag, with continuous state, and Ball, with events."""

import numpy as np

from blocksim import Block, Event, Param, Port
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


class Ball(Block):
    """h'' = -g, and h' := -e h' where h falls through 0: a bouncing ball, its bounces events.

    Ports: (none) -> h, v (no direct feedthrough). Block rule 15: `events` declares the
    bounce, `guards` is its function h, `on_event` the state after it.
    """

    params = (Param("h0", "the height it is dropped from, > 0", 1.0),
              Param("e", "the restitution: the share of its speed a bounce keeps", 0.9),
              Param("g", "gravity", 9.81))
    equation = "h'' = -g; at h = 0 falling, h' := -e h'"

    def __init__(self, h0=1.0, e=0.9, g=9.81):
        self.h0, self.e, self.g = float(h0), float(e), float(g)
        if not self.h0 > 0:
            raise ParameterError("h0", f"h0 must be > 0, not {self.h0:g}")
        self.inputs = ()
        self.outputs = (Port("h", feedthrough=False), Port("v", feedthrough=False))

    def initial_state(self):
        return np.array([self.h0, 0.0])

    def shapes(self, inputs):
        return {"h": (), "v": ()}

    def output(self, t, x, u):
        return {"h": x[..., 0], "v": x[..., 1]}

    def derivative(self, t, x, u):
        return np.stack(np.broadcast_arrays(x[..., 1], -self.g + 0 * x[..., 1]), axis=-1)

    def events(self):
        return (Event("bounce", "falling"),)

    def guards(self, t, x, u):
        return x[..., :1]

    def on_event(self, t, x, u, fired):
        return np.where(fired, x * [1.0, -self.e], x)
