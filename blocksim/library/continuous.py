"""Blocks with state: Integrator and RobotKinematics (the robot at kinematic level)."""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError, ShapeError
from ..framework.block import Block, Param, Port
from .robot import on_batched_robot


class Integrator(Block):
    """out(t) = x0 + integral of in from 0 to t.

    Ports: in -> out (no direct feedthrough: loops may close through here).
    """

    roles = frozenset({"integrator", "keeps_space"})

    params = (Param("x0", "initial value; its shape is the signal's shape", 0.0),)
    equation = "d out/dt = in, out(0) = x0"

    def __init__(self, x0=0.0):
        self.x0 = np.asarray(x0, dtype=float)
        self.shape = self.x0.shape  # of the signal; x0 has batch axes in front when batched
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=False),)

    def initial_state(self):
        return self.x0.reshape(self.x0.shape[:self.x0.ndim - len(self.shape)] + (-1,))

    def shapes(self, inputs):
        if "in" in inputs and inputs["in"] != self.shape:
            raise ShapeError("in", f"Integrator with x0 of shape {self.shape} takes an input "
                                   f"of that shape, got {inputs['in']}",
                             hint="give x0 the shape of the signal, e.g. x0: [0, 0]")
        return {"out": self.shape}

    def output(self, t, x, u):
        if len(self.shape) == 1:
            return {"out": x}
        return {"out": x.reshape(x.shape[:-1] + self.shape)}

    def derivative(self, t, x, u):
        if len(self.shape) == 1:
            return u["in"]
        return u["in"].reshape(u["in"].shape[:u["in"].ndim - len(self.shape)] + (-1,))

    def fused(self, e, x, u):
        return {"out": x}

    def fused_derivative(self, e, x, u):
        return u["in"]

    def batched(self, variants, batch):
        """The initial values stacked over the batch axes."""
        block = copy.copy(self)
        block.x0 = np.stack([v.x0 for v in variants]).reshape(batch + self.shape)
        return block

    def label(self):
        return "$\\int$"


class RobotKinematics(Block):
    """The robot at kinematic level: q(t) = q0 + integral of qdot.

    Ports: qdot -> q (no direct feedthrough: loops close through here).
    """

    roles = frozenset({"robot"})
    symbols = {"q": "q"}

    params = (Param("robot", "name of a model in robots:", kind="robot"),
              Param("q0", "initial joint positions (default zeros)", None))
    equation = "dq/dt = qdot, q(0) = q0"

    def __init__(self, robot, q0=None):
        self.robot = robot
        self.q0 = np.zeros(robot.n) if q0 is None else np.asarray(q0, dtype=float)
        if self.q0.shape != (robot.n,):
            raise ParameterError("q0", f"q0 has {self.q0.size} values; the robot has "
                                       f"{robot.n} joints", hint=f"give q0 as a list of {robot.n} numbers")
        self.inputs = (Port("qdot"),)
        self.outputs = (Port("q", feedthrough=False),)

    def initial_state(self):
        return self.q0

    def shapes(self, inputs):
        if "qdot" in inputs and inputs["qdot"] != (self.robot.n,):
            raise ShapeError("qdot", f"the robot has {self.robot.n} joints: qdot must have "
                                     f"shape ({self.robot.n},), got {inputs['qdot']}")
        return {"q": (self.robot.n,)}

    def output(self, t, x, u):
        return {"q": x}

    def derivative(self, t, x, u):
        return u["qdot"]

    def fused(self, e, x, u):
        return {"q": x}

    def fused_derivative(self, e, x, u):
        return u["qdot"]

    def batched(self, variants, batch):
        """The initial joint positions stacked over the batch axes, on the one model of the
        variants' robots."""
        block = on_batched_robot(self, variants, batch)
        if block is None:
            return None
        block.q0 = np.stack([v.q0 for v in variants]).reshape(batch + self.q0.shape)
        return block

    def label(self):
        return "Robot"
