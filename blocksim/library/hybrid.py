"""Blocks of hybrid time (SPEC 7.2): crossings that are events, located by the solver.

HitCrossing counts crossings and Stop ends the run at one. Relay, Switch and Sign jump: each
holds its mode (on or off, in1 or in2, the sign) as its state, changed only by its events
and so fixed through a step, which ends where the mode changes (block rule 15). DeadZone
only kinks: its crossings end a step, its output is computed as it is. Each gives its fused
forms too (rule 12), the same math on one variant's scalars.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError, ShapeError
from ..framework.block import DIRECTIONS, Block, Event, Param, Port
from .linear import signal_shape


def _scalar(value, name: str) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.ndim:
        raise ParameterError(name, f"'{name}' must be a number, got shape {value.shape}")
    return value


def _scalar_input(inputs, port: str, block: str) -> None:
    if port in inputs and inputs[port] != ():
        raise ShapeError(port, f"{block} takes a scalar '{port}', got shape {inputs[port]}",
                         hint="pick one component with a Demux or a Function (expr: \"q[0]\")")


def _if(condition: str, then: str, otherwise: str) -> str:
    return f"({then} if {condition} else {otherwise})"


def _stacked(block, variants, batch, names):
    """A copy of `block` with the scalar parameters `names` stacked over the batch axes."""
    combined = copy.copy(block)
    for name in names:
        setattr(combined, name, np.array([getattr(v, name) for v in variants]).reshape(batch))
    return combined


class _Crossing(Block):
    """A scalar input's crossings of `level` in `direction`."""

    params = (Param("level", "the level crossed", 0.0),
              Param("direction", "the crossings that count: rising, falling or either",
                    "either", kind="choice", choices=DIRECTIONS))
    event_inputs = frozenset({"in"})  # rule 15: only the crossing reads it

    def __init__(self, level=0.0, direction="either"):
        self.level, self.direction = _scalar(level, "level"), direction
        self.inputs = (Port("in"),)

    def guards(self, t, x, u):
        return (u["in"] - self.level)[..., None]

    def fused_guards(self, e, x, u):
        return [e.let(f"{u['in'][0]} - {e.param(self.level, ())[0]}")]

    def fused_derivative(self, e, x, u):
        return ["0.0"] * len(x)

    def batched(self, variants, batch):
        """The levels stacked over the batch axes."""
        return _stacked(self, variants, batch, ("level",))


class HitCrossing(_Crossing):
    """count = the number of crossings of `level` by in so far, each one an event.

    Ports: in -> count (no direct feedthrough: the count changes only at the events).
    """

    symbols = {"count": "n"}
    equation = "count += 1 at each crossing of level by in"

    def __init__(self, level=0.0, direction="either"):
        super().__init__(level, direction)
        self.outputs = (Port("count", feedthrough=False),)

    def events(self):
        return (Event("crossing", self.direction),)

    def initial_state(self):
        return np.zeros(1)

    def shapes(self, inputs):
        _scalar_input(inputs, "in", "HitCrossing")
        return {"count": ()}

    def output(self, t, x, u):
        return {"count": x[..., 0]}

    def on_event(self, t, x, u, fired):
        return x + (fired != 0)

    def fused(self, e, x, u):
        return {"count": x}

    def fused_on_event(self, e, x, u, fired):
        return [e.let(f"{x[0]} + {_if(f'{fired[0]} != 0.0', '1.0', '0.0')}")]

    def label(self):
        return "hit\ncrossing"


class Stop(_Crossing):
    """The run ends at the first crossing of `level` by in: its last sample there, status
    "stopped", exit 0.

    Ports: in -> (none).
    """

    equation = "stop at the first crossing of level by in"

    def __init__(self, level=0.0, direction="either"):
        super().__init__(level, direction)
        self.outputs = ()

    def events(self):
        return (Event("stop", self.direction, terminal=True),)

    def shapes(self, inputs):
        _scalar_input(inputs, "in", "Stop")
        return {}

    def output(self, t, x, u):
        return {}

    def fused(self, e, x, u):
        return {}

    def label(self):
        return "STOP"


class Relay(Block):
    """out = on_value from when in rises to `on`, off_value from when it falls to `off`.

    Ports: in -> out (the mode is its state: no direct feedthrough, loops close through it).

    It starts off unless in >= on at t = 0.
    """

    params = (Param("on", "the switch-on point: in rising to it turns the relay on", 0.0),
              Param("off", "the switch-off point: in falling to it turns it off; off <= on", 0.0),
              Param("on_value", "the output while on", 1.0),
              Param("off_value", "the output while off", 0.0))
    equation = "out = on_value after in rises to on, off_value after it falls to off"
    event_inputs = frozenset({"in"})  # rule 15: the mode is its output

    def __init__(self, on=0.0, off=0.0, on_value=1.0, off_value=0.0):
        self.on, self.off = _scalar(on, "on"), _scalar(off, "off")
        if self.off > self.on:
            raise ParameterError("off", f"the switch-off point is above the switch-on point "
                                        f"(off = {float(self.off):g} > on = {float(self.on):g})",
                                 hint="a relay switches on at `on` as in rises and off at "
                                      "`off` as it falls: give on >= off")
        self.on_value, self.off_value = _scalar(on_value, "on_value"), _scalar(off_value,
                                                                                 "off_value")
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=False),)

    def events(self):
        return (Event("on", "rising"), Event("off", "falling"))

    def initial_state(self):
        return np.zeros(1)

    def shapes(self, inputs):
        _scalar_input(inputs, "in", "Relay")
        return {"out": ()}

    def output(self, t, x, u):
        return {"out": np.where(x[..., 0] > 0.5, self.on_value, self.off_value)}

    def guards(self, t, x, u):
        return np.stack(np.broadcast_arrays(u["in"] - self.on, u["in"] - self.off), axis=-1)

    def on_event(self, t, x, u, fired):
        return np.where(fired[..., :1], 1.0, np.where(fired[..., 1:], 0.0, x))

    def start(self, t, x, u):
        return np.broadcast_to(np.where(u["in"] >= self.on, 1.0, 0.0)[..., None], np.shape(x))

    def fused(self, e, x, u):
        on, off = e.param(self.on_value, ()), e.param(self.off_value, ())
        return {"out": [e.let(_if(f"{x[0]} > 0.5", on[0], off[0]))]}

    def fused_derivative(self, e, x, u):
        return ["0.0"]

    def fused_guards(self, e, x, u):
        value = u["in"][0]
        return [e.let(f"{value} - {e.param(level, ())[0]}") for level in (self.on, self.off)]

    def fused_on_event(self, e, x, u, fired):
        return [e.let(_if(f"{fired[0]} != 0.0", "1.0",
                          _if(f"{fired[1]} != 0.0", "0.0", x[0])))]

    def fused_start(self, e, x, u):
        return [e.let(_if(f"{u['in'][0]} >= {e.param(self.on, ())[0]}", "1.0", "0.0"))]

    def batched(self, variants, batch):
        """The switch points and values stacked over the batch axes."""
        return _stacked(self, variants, batch, ("on", "off", "on_value", "off_value"))

    def label(self):
        return ""

    def glyph(self):
        """The hysteresis loop: off below, on above, switching at on rising, off falling."""
        return [[(-1.0, -0.6), (0.35, -0.6), (0.35, 0.6), (1.0, 0.6)],
                [(0.35, 0.6), (-0.35, 0.6), (-0.35, -0.6)]]


class Switch(Block):
    """out = in1 where control meets the criterion against threshold, else in2.

    Ports: in1, control, in2 -> out (in1 and in2 of one shape, control a scalar).

    Whether control meets it is the switch's mode, its state: held through each step,
    changed where control crosses threshold (an event), so no step straddles the switch.
    """

    params = (Param("threshold", "what control is compared with", 0.0),
              Param("criterion", "in1 passes where control >= threshold, > threshold or "
                                 "!= threshold", ">=", kind="choice", choices=(">=", ">", "!=")))
    equation = "out = in1 if control (criterion) threshold else in2"
    TESTS = {">=": np.greater_equal, ">": np.greater, "!=": np.not_equal}

    def __init__(self, threshold=0.0, criterion=">="):
        self.threshold, self.criterion = _scalar(threshold, "threshold"), criterion
        self.inputs = (Port("in1"), Port("control"), Port("in2"))
        self.outputs = (Port("out"),)

    def events(self):
        return (Event("switch", "either"),)

    def initial_state(self):
        return np.zeros(1)

    def shapes(self, inputs):
        _scalar_input(inputs, "control", "Switch")
        if "in1" in inputs and inputs["in1"] != inputs.get("in2", inputs["in1"]):
            raise ShapeError("in2", f"Switch passes in1 or in2, which must have one shape: in1 "
                                    f"has {inputs['in1']}, in2 {inputs['in2']}")
        return {"out": inputs["in1"]}

    def output(self, t, x, u, sig):
        passes = np.reshape(x[..., 0] > 0.5, np.shape(x)[:-1] + (1,) * len(sig.inputs["in1"]))
        return {"out": np.where(passes, u["in1"], u["in2"])}

    def guards(self, t, x, u):
        return (u["control"] - self.threshold)[..., None]

    def on_event(self, t, x, u, fired):
        """The mode past the crossing: met above threshold (off it, for !=)."""
        return np.where(fired, 1.0 if self.criterion == "!=" else (fired > 0) * 1.0, x)

    def start(self, t, x, u):
        met = self.TESTS[self.criterion](u["control"], self.threshold)
        return np.broadcast_to(np.asarray(met, dtype=float)[..., None], np.shape(x))

    def fused(self, e, x, u):
        return {"out": [e.let(_if(f"{x[0]} > 0.5", a, b)) for a, b in zip(u["in1"], u["in2"])]}

    def fused_derivative(self, e, x, u):
        return ["0.0"]

    def fused_guards(self, e, x, u):
        return [e.let(f"{u['control'][0]} - {e.param(self.threshold, ())[0]}")]

    def fused_on_event(self, e, x, u, fired):
        met = "1.0" if self.criterion == "!=" else _if(f"{fired[0]} > 0.0", "1.0", "0.0")
        return [e.let(_if(f"{fired[0]} != 0.0", met, x[0]))]

    def fused_start(self, e, x, u):
        test = f"{u['control'][0]} {self.criterion} {e.param(self.threshold, ())[0]}"
        return [e.let(_if(test, "1.0", "0.0"))]

    def batched(self, variants, batch):
        """The thresholds stacked over the batch axes."""
        return _stacked(self, variants, batch, ("threshold",))

    def label(self):
        return "switch"


class Sign(Block):
    """out = sign(in): -1, 0 or 1, of each component.

    Ports: in -> out, of `shape` (no direct feedthrough: loops may close through it).

    The signs are the block's modes, its state: held through each step, each changed where
    its component of in crosses 0 (an event), so no step straddles a jump.
    """

    params = (Param("shape", "the signal's shape: [] a scalar, [n] a vector of n (each "
                             "component its own sign)", ()),)
    equation = "out = sign(in)"
    event_inputs = frozenset({"in"})  # rule 15: the modes are its output

    def __init__(self, shape=()):
        self.shape = signal_shape(shape)
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=False),)

    def shapes(self, inputs):
        if "in" in inputs and inputs["in"] != self.shape:
            raise ShapeError("in", f"Sign of shape {list(self.shape)} takes in of that shape, "
                                   f"got {list(inputs['in'])}",
                             hint=f"give shape: {list(inputs['in'])}")
        return {"out": self.shape}

    def events(self):
        return tuple(Event("sign", "either") for _ in range(self.size))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def initial_state(self):
        return np.zeros(self.size)

    def output(self, t, x, u):
        return {"out": np.reshape(x, np.shape(x)[:-1] + self.shape)}

    def guards(self, t, x, u):
        return _flat(u["in"], self.shape)

    def on_event(self, t, x, u, fired):
        return np.where(fired, fired * 1.0, x)  # the side in crossed to

    def start(self, t, x, u):
        return np.broadcast_to(_flat(np.sign(u["in"]), self.shape), np.shape(x))

    def fused(self, e, x, u):
        return {"out": x}

    def fused_derivative(self, e, x, u):
        return ["0.0"] * len(x)

    def fused_guards(self, e, x, u):
        return list(u["in"])

    def fused_on_event(self, e, x, u, fired):
        return [e.let(_if(f"{f} != 0.0", f, old)) for f, old in zip(fired, x)]

    def fused_start(self, e, x, u):
        return [e.let(_if(f"{v} > 0.0", "1.0", _if(f"{v} < 0.0", "-1.0", "0.0")))
                for v in u["in"]]

    def label(self):
        return ""

    def glyph(self):
        return [[(-1.0, -0.6), (0.0, -0.6)], [(0.0, 0.6), (1.0, 0.6)],
                [(-1.0, 0.0), (1.0, 0.0)], [(0.0, -0.9), (0.0, 0.9)]]


def _flat(value, shape):
    """A signal (*batch, *shape) as (*batch, size)."""
    return np.reshape(value, np.shape(value)[:np.ndim(value) - len(shape)] + (-1,))


class DeadZone(Block):
    """out = 0 for in within [lower, upper], else in minus the nearer bound, elementwise.

    Ports: in -> out, in's shape.

    Entering and leaving the zone are events (a kink: no step straddles one).
    """

    params = (Param("lower", "the zone's lower end", -0.5), Param("upper", "its upper end", 0.5))
    equation = "out = in - upper above upper, in - lower below lower, else 0"

    def __init__(self, lower=-0.5, upper=0.5):
        self.lower, self.upper = _scalar(lower, "lower"), _scalar(upper, "upper")
        if self.lower > self.upper:
            raise ParameterError("lower", f"lower > upper ({float(self.lower):g} > "
                                          f"{float(self.upper):g})",
                                 hint="the dead zone is [lower, upper]: give lower <= upper")
        self.inputs = (Port("in"),)
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        return {"out": inputs["in"]}

    def events(self, sig):
        size = int(np.prod(sig.inputs["in"]))
        return tuple(Event(kind, "either") for kind in ("lower", "upper") for _ in range(size))

    def guards(self, t, x, u, sig):
        flat = _flat(u["in"], sig.inputs["in"])
        return np.concatenate(np.broadcast_arrays(*(flat - np.reshape(c, np.shape(c) + (1,))
                                                    for c in (self.lower, self.upper))), axis=-1)

    def output(self, t, x, u, sig):
        lower, upper = (np.reshape(c, np.shape(c) + (1,) * len(sig.inputs["in"]))
                        for c in (self.lower, self.upper))
        value = u["in"]
        return {"out": np.where(value > upper, value - upper,
                                np.where(value < lower, value - lower, 0.0))}

    def fused(self, e, x, u):
        (lower,), (upper,) = e.param(self.lower, ()), e.param(self.upper, ())
        return {"out": [e.let(_if(f"{v} > {upper}", f"{v} - {upper}",
                                  _if(f"{v} < {lower}", f"{v} - {lower}", "0.0")))
                        for v in u["in"]]}

    def fused_guards(self, e, x, u):
        return [e.let(f"{v} - {e.param(c, ())[0]}") for c in (self.lower, self.upper)
                for v in u["in"]]

    def batched(self, variants, batch):
        """The zone's ends stacked over the batch axes."""
        return _stacked(self, variants, batch, ("lower", "upper"))

    def label(self):
        return ""

    def glyph(self):
        return [[(-1.0, -0.7), (-0.35, 0.0), (0.35, 0.0), (1.0, 0.7)],
                [(0.0, -0.9), (0.0, 0.9)]]
