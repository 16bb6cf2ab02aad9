"""Blocks with state: Integrator and RobotKinematics (the robot at kinematic level)."""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError, ShapeError
from ..framework.block import DIRECTIONS, Block, Event, Param, Port
from .robot import on_batched_robot


class Integrator(Block):
    """out(t) = x0 + integral of in from 0 to t, optionally reset and kept within bounds.

    Ports: in (and reset, reset_value) -> out (no direct feedthrough: loops may close here).

    With `reset`, out jumps to reset_value where the input `reset` crosses 0; with `lower`
    and `upper`, it stays within them. At a bound the derivative is cut to zero while in
    points outward, and the state leaves the bound when in turns back; reaching and leaving
    a bound are events (block rule 15).
    """

    roles = frozenset({"integrator", "keeps_space"})

    params = (Param("x0", "initial value; its shape is the signal's shape", 0.0),
              Param("reset", "reset where the input `reset` crosses 0: rising, falling or "
                             "either", None, kind="choice",
                    choices=DIRECTIONS),
              Param("reset_value", "the state after a reset: a number (x0 by default), or "
                                   "external, the input `reset_value` just before it", None,
                    choices=("external",)),
              Param("lower", "the state's lower bound", None),
              Param("upper", "the state's upper bound", None))
    equation = "d out/dt = in, out(0) = x0; out = reset_value where reset crosses 0"

    def __init__(self, x0=0.0, reset=None, reset_value=None, lower=None, upper=None):
        self.x0 = np.asarray(x0, dtype=float)
        self.shape = self.x0.shape  # of the signal; x0 has batch axes in front when batched
        self.reset, self.external = reset, isinstance(reset_value, str)
        if self.external and reset is None:
            raise ParameterError("reset_value", "reset_value: external needs reset",
                                 hint="give reset: rising, falling or either: the direction "
                                      "in which the input `reset` crosses 0")
        self.reset_value = (None if self.external else self.x0 if reset_value is None
                            else np.broadcast_to(np.asarray(reset_value, dtype=float), self.shape))
        self.bounds = (Bounds(lower, upper, self.x0, "x0") if lower is not None or
                       upper is not None else None)
        self.inputs = (Port("in"), *((Port("reset"),) if reset else ()),
                       *((Port("reset_value"),) if self.external else ()))
        self.event_inputs = frozenset(("reset", "reset_value"))
        self.outputs = (Port("out", feedthrough=False),)

    def initial_state(self):
        start = self.x0.reshape(self.x0.shape[:self.x0.ndim - len(self.shape)] + (-1,))
        return self.bounds.initial(start) if self.bounds else start

    def shapes(self, inputs):
        for port in ("in", "reset_value"):
            if port in inputs and inputs[port] != self.shape:
                raise ShapeError(port, f"Integrator with x0 of shape {self.shape} takes {port} "
                                       f"of that shape, got {inputs[port]}",
                                 hint="give x0 the shape of the signal, e.g. x0: [0, 0]")
        if "reset" in inputs and inputs["reset"] != ():
            raise ShapeError("reset", f"the input reset is a scalar (it resets the whole "
                                      f"state), got shape {inputs['reset']}")
        return {"out": self.shape}

    def output(self, t, x, u):
        if self.bounds:
            x = self.bounds.split(x)[0]
        if len(self.shape) == 1:
            return {"out": x}
        return {"out": x.reshape(x.shape[:-1] + self.shape)}

    def _flat(self, value):
        value = np.asarray(value)
        return value.reshape(value.shape[:value.ndim - len(self.shape)] + (-1,))

    def derivative(self, t, x, u):
        rate = u["in"] if len(self.shape) == 1 else self._flat(u["in"])
        return self.bounds.derivative(x, rate) if self.bounds else rate

    def events(self):
        return ((Event("reset", self.reset),) if self.reset else ()) + (
            self.bounds.events() if self.bounds else ())

    def guards(self, t, x, u):
        parts = [np.asarray(u["reset"])[..., None]] if self.reset else []
        if self.bounds:
            parts.append(self.bounds.guards(x, self._flat(u["in"])))
        if len(parts) == 1:
            return parts[0]
        batch = np.broadcast_shapes(*(np.shape(part)[:-1] for part in parts))  # not the last
        return np.concatenate([np.broadcast_to(p, batch + np.shape(p)[-1:]) for p in parts],
                              axis=-1)

    def on_event(self, t, x, u, fired):
        if self.reset:
            value = self._flat(u["reset_value"] if self.external else self.reset_value)
            if self.bounds:  # the reset state rests on no bound
                value = self.bounds.initial(np.clip(value, self.bounds.lower, self.bounds.upper))
            x = np.where(fired[..., :1], value, x)
            fired = fired[..., 1:]
        return self.bounds.on_event(x, fired) if self.bounds else x

    def start(self, t, x, u):
        return self.bounds.start(x, self._flat(u["in"])) if self.bounds else x

    def fused(self, e, x, u):
        return {"out": x[:self.bounds.size] if self.bounds else x}

    def fused_derivative(self, e, x, u):
        return self.bounds.fused_derivative(x, u["in"], e) if self.bounds else u["in"]

    def fused_guards(self, e, x, u):
        return ([u["reset"][0]] if self.reset else []) + (
            self.bounds.fused_guards(x, u["in"], e) if self.bounds else [])

    def fused_on_event(self, e, x, u, fired):
        if self.reset:
            value = u["reset_value"] if self.external else e.param(self.reset_value, self.shape)
            if self.bounds:  # the reset state rests on no bound
                lower, upper = self.bounds.fused_limits(e)
                value = [e.let(f"min(max({v}, {lo}), {hi})")
                         for v, lo, hi in zip(value, lower, upper)] + ["0.0"] * len(value)
            x = [e.let(f"({v} if {fired[0]} != 0.0 else {old})") for v, old in zip(value, x)]
            fired = fired[1:]
        return self.bounds.fused_on_event(x, fired, e) if self.bounds else x

    def fused_start(self, e, x, u):
        return self.bounds.fused_start(x, u["in"], e) if self.bounds else x

    def batched(self, variants, batch):
        """The initial values (and bounds, and reset values) stacked over the batch axes."""
        block = copy.copy(self)
        for name in ("x0", *(() if self.reset_value is None else ("reset_value",))):
            setattr(block, name, np.stack([np.broadcast_to(getattr(v, name), self.shape)
                                           for v in variants]).reshape(batch + self.shape))
        if self.bounds:
            block.bounds = self.bounds.batched([v.bounds for v in variants], batch)
        return block

    def label(self):
        return "$\\int$"

    def port_texts(self):
        """The reset port marked by the crossing that resets (an arrow), x0 by reset_value."""
        arrow = {"rising": "$\\uparrow$", "falling": "$\\downarrow$", "either": "$\\updownarrow$"}
        return ({"reset": arrow[self.reset], **({"reset_value": "$x_0$"} if self.external else {})}
                if self.reset else {})

    def glyph(self):
        """A limited integrator's bounds: a bar above and below the integral sign."""
        return [[(-0.7, 0.8), (0.7, 0.8)], [(-0.7, -0.8), (0.7, -0.8)]] if self.bounds else None


class Bounds:
    """A state kept within [lower, upper], component by component: at a bound its rate is
    cut to zero while it points outward, and it leaves when the rate turns back. Reaching a
    bound (the state is clamped there) and leaving one are events (block rule 15), and where
    each component rests, -1 (lower), 0 or 1 (upper), is its mode: n more state components,
    after the n of the state itself, changed only by those events."""

    def __init__(self, lower, upper, start, name: str):
        shape = np.shape(start)
        self.lower = np.broadcast_to(np.asarray(-np.inf if lower is None else lower,
                                                dtype=float), shape).reshape(-1)
        self.upper = np.broadcast_to(np.asarray(np.inf if upper is None else upper,
                                                dtype=float), shape).reshape(-1)
        if np.any(self.lower > self.upper):
            raise ParameterError("lower", f"lower > upper ({_shown(self.lower)} > "
                                          f"{_shown(self.upper)})",
                                 hint="the state stays within [lower, upper]: give lower <= upper")
        start = np.reshape(start, -1)
        if np.any(start < self.lower) or np.any(start > self.upper):
            raise ParameterError(name, f"{name} = {_shown(start)} is outside [lower, upper] = "
                                       f"[{_shown(self.lower)}, {_shown(self.upper)}]")
        self.size = start.size

    def initial(self, start):
        """The state with its modes (none resting) after it."""
        return np.concatenate([start, np.zeros_like(start)], axis=-1)

    def split(self, state):
        return state[..., :self.size], state[..., self.size:]

    def derivative(self, state, rate):
        x, mode = self.split(state)
        held = ((mode > 0) & (rate > 0)) | ((mode < 0) & (rate < 0))
        return np.concatenate(np.broadcast_arrays(np.where(held, 0.0, rate), 0.0 * mode),
                              axis=-1)

    def events(self):
        return tuple(Event(kind, direction) for kind, direction in (
            ("upper", "rising"), ("lower", "falling"), ("leaves upper", "falling"),
            ("leaves lower", "falling")) for _ in range(self.size))

    def guards(self, state, rate):
        x, mode = self.split(state)
        return np.concatenate(np.broadcast_arrays(
            x - self.upper, x - self.lower, np.where(mode > 0, rate, 1.0),
            np.where(mode < 0, -rate, 1.0)), axis=-1)

    def on_event(self, state, fired):
        x, mode = self.split(state)
        n = self.size
        upper, lower, leaves = fired[..., :n], fired[..., n:2 * n], fired[..., 2 * n:].reshape(
            fired.shape[:-1] + (2, n)).any(axis=-2)
        x = np.clip(np.where(upper, self.upper, np.where(lower, self.lower, x)), self.lower,
                    self.upper)
        mode = np.where(upper, 1.0, np.where(lower, -1.0, np.where(leaves, 0.0, mode)))
        return np.concatenate(np.broadcast_arrays(x, mode), axis=-1)

    def start(self, state, rate):
        """The modes at t = 0: resting where the state starts on a bound, pressed into it."""
        x, _ = self.split(state)
        mode = np.where((x >= self.upper) & (rate > 0), 1.0,
                        np.where((x <= self.lower) & (rate < 0), -1.0, 0.0))
        return np.concatenate(np.broadcast_arrays(x, mode), axis=-1)

    def fused_limits(self, e) -> tuple[list[str], list[str]]:
        return e.param(self.lower, (self.size,)), e.param(self.upper, (self.size,))

    def fused_derivative(self, state, rate, e) -> list[str]:
        """`derivative` on one variant's scalars (rule 12)."""
        mode = state[self.size:]
        return [e.let(f"(0.0 if (({m} > 0.0 and {r} > 0.0) or ({m} < 0.0 and {r} < 0.0)) "
                      f"else {r})") for m, r in zip(mode, rate)] + ["0.0"] * self.size

    def fused_guards(self, state, rate, e) -> list[str]:
        x, mode = state[:self.size], state[self.size:]
        lower, upper = self.fused_limits(e)
        return ([e.let(f"{v} - {hi}") for v, hi in zip(x, upper)]
                + [e.let(f"{v} - {lo}") for v, lo in zip(x, lower)]
                + [e.let(f"({r} if {m} > 0.0 else 1.0)") for m, r in zip(mode, rate)]
                + [e.let(f"(-{r} if {m} < 0.0 else 1.0)") for m, r in zip(mode, rate)])

    def fused_on_event(self, state, fired, e) -> list[str]:
        n, (lower, upper) = self.size, self.fused_limits(e)
        x, mode, new, modes = state[:n], state[n:], [], []
        for i in range(n):
            up, low = f"{fired[i]} != 0.0", f"{fired[n + i]} != 0.0"
            leaves = f"({fired[2 * n + i]} != 0.0 or {fired[3 * n + i]} != 0.0)"
            moved = f"({upper[i]} if {up} else ({lower[i]} if {low} else {x[i]}))"
            new.append(e.let(f"min(max({moved}, {lower[i]}), {upper[i]})"))
            modes.append(e.let(f"(1.0 if {up} else (-1.0 if {low} else (0.0 if {leaves} "
                               f"else {mode[i]})))"))
        return new + modes

    def fused_start(self, state, rate, e) -> list[str]:
        x, (lower, upper) = state[:self.size], self.fused_limits(e)
        return list(x) + [e.let(f"(1.0 if ({v} >= {hi} and {r} > 0.0) else (-1.0 if ({v} <= "
                                f"{lo} and {r} < 0.0) else 0.0))")
                          for v, lo, hi, r in zip(x, lower, upper, rate)]

    def batched(self, variants: list["Bounds"], batch) -> "Bounds":
        block = copy.copy(self)
        for name in ("lower", "upper"):
            setattr(block, name, np.stack([getattr(v, name) for v in variants]).reshape(
                batch + (-1,)))
        return block


def _shown(value) -> str:
    value = np.asarray(value)
    return f"{value.reshape(-1)[0]:g}" if value.size == 1 else str(value.tolist())


class RobotKinematics(Block):
    """The robot at kinematic level: q(t) = q0 + integral of qdot.

    Ports: qdot -> q (no direct feedthrough: loops close through here).
    """

    roles = frozenset({"robot"})
    symbols = {"q": "q"}

    params = (Param("robot", "name of a model in robots:", kind="robot"),
              Param("q0", "initial joint positions (default zeros)", None),
              Param("limits", "keep each joint within the robot's qlim: pressed into a limit "
                              "it stays there, and leaves when its command turns back",
                    False, kind="flag"))
    equation = "dq/dt = qdot, q(0) = q0 (within qlim with limits: true)"

    def __init__(self, robot, q0=None, limits=False):
        self.robot = robot
        self.q0 = np.zeros(robot.n) if q0 is None else np.asarray(q0, dtype=float)
        if self.q0.shape != (robot.n,):
            raise ParameterError("q0", f"q0 has {self.q0.size} values; the robot has "
                                       f"{robot.n} joints", hint=f"give q0 as a list of {robot.n} numbers")
        self.bounds = None
        if limits:
            qlim = getattr(robot, "qlim", None)
            if qlim is None:
                raise ParameterError("limits", f"robot '{robot.name}' has no joint limits",
                                     hint="give qlim: [[lower, upper], ...] in its robots: entry")
            qlim = np.asarray(qlim, dtype=float)
            self.bounds = Bounds(qlim[:, 0], qlim[:, 1], self.q0, "q0")
        self.inputs = (Port("qdot"),)
        self.outputs = (Port("q", feedthrough=False),)

    def initial_state(self):
        return self.bounds.initial(self.q0) if self.bounds else self.q0

    def shapes(self, inputs):
        if "qdot" in inputs and inputs["qdot"] != (self.robot.n,):
            raise ShapeError("qdot", f"the robot has {self.robot.n} joints: qdot must have "
                                     f"shape ({self.robot.n},), got {inputs['qdot']}")
        return {"q": (self.robot.n,)}

    def output(self, t, x, u):
        return {"q": self.bounds.split(x)[0] if self.bounds else x}

    def derivative(self, t, x, u):
        return self.bounds.derivative(x, u["qdot"]) if self.bounds else u["qdot"]

    def start(self, t, x, u):
        return self.bounds.start(x, u["qdot"])

    def events(self):
        return self.bounds.events() if self.bounds else ()

    def guards(self, t, x, u):
        return self.bounds.guards(x, u["qdot"])

    def on_event(self, t, x, u, fired):
        return self.bounds.on_event(x, fired)

    def fused(self, e, x, u):
        return {"q": x[:self.bounds.size] if self.bounds else x}

    def fused_derivative(self, e, x, u):
        return self.bounds.fused_derivative(x, u["qdot"], e) if self.bounds else u["qdot"]

    def fused_guards(self, e, x, u):
        return self.bounds.fused_guards(x, u["qdot"], e)

    def fused_on_event(self, e, x, u, fired):
        return self.bounds.fused_on_event(x, fired, e)

    def fused_start(self, e, x, u):
        return self.bounds.fused_start(x, u["qdot"], e)

    def batched(self, variants, batch):
        """The initial joint positions stacked over the batch axes, on the one model of the
        variants' robots."""
        block = on_batched_robot(self, variants, batch)
        if block is None:
            return None
        block.q0 = np.stack([v.q0 for v in variants]).reshape(batch + self.q0.shape)
        if self.bounds:
            block.bounds = self.bounds.batched([v.bounds for v in variants], batch)
        return block

    def label(self):
        return "Robot"
