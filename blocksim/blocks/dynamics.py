"""Blocks with state: Integrator and RobotKinematics (the robot at kinematic level)."""

from __future__ import annotations

import numpy as np

from ..block import Block, Param, Port
from ..errors import ParameterError, ShapeError


class Integrator(Block):
    """out(t) = x0 + integral of in from 0 to t.

    Ports: in -> out (no direct feedthrough: loops may close through here).
    """

    params = (Param("x0", "initial value; its shape is the signal's shape", 0.0),)
    equation = "d out/dt = in, out(0) = x0"

    def __init__(self, x0=0.0):
        self.x0 = np.asarray(x0, dtype=float)
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=False),)

    def initial_state(self):
        return self.x0.reshape(-1)

    def shapes(self, inputs):
        if "in" in inputs and inputs["in"] != self.x0.shape:
            raise ShapeError("in", f"Integrator with x0 of shape {self.x0.shape} takes an input "
                                   f"of that shape, got {inputs['in']}",
                             hint="give x0 the shape of the signal, e.g. x0: [0, 0]")
        return {"out": self.x0.shape}

    def output(self, t, x, u):
        if self.x0.ndim == 1:
            return {"out": x}
        return {"out": x.reshape(x.shape[:-1] + self.x0.shape)}

    def derivative(self, t, x, u):
        if self.x0.ndim == 1:
            return u["in"]
        return u["in"].reshape(u["in"].shape[:u["in"].ndim - self.x0.ndim] + (-1,))

    def label(self):
        return "∫"


class RobotKinematics(Block):
    """The robot at kinematic level: q(t) = q0 + integral of qdot.

    Ports: qdot -> q (no direct feedthrough: loops close through here).
    """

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

    def label(self):
        return "robot"
