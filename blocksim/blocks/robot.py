"""Blocks around a robot model: ForwardKinematics, Jacobian, JacobianInverse."""

from __future__ import annotations

import numpy as np

from ..block import Block, Param, Port
from ..errors import ParameterError, ShapeError, SimulationError

_ROBOT = Param("robot", "name of a model in robots:", kind="robot")
_TASK = Param("task", "position, or pose (adds orientation)", "position", kind="choice",
              choices=("position", "pose"))


def _check_task(robot, task: str) -> int:
    if task not in robot.tasks:
        raise ParameterError("task", f"robot model '{robot.name}' cannot do task '{task}'",
                             hint=f"tasks it can do: {', '.join(robot.tasks)}")
    return robot.task_size(task)


def _check_q(robot, inputs) -> None:
    if inputs["q"] != (robot.n,):
        raise ShapeError("q", f"the robot has {robot.n} joints: q must have shape ({robot.n},), "
                              f"got {inputs['q']}")


class ForwardKinematics(Block):
    """mu = k(q): the end-effector position (or pose) of the robot at joint positions q.

    Ports: q -> mu.
    """

    params = (_ROBOT, _TASK)
    equation = "mu = k(q)"

    def __init__(self, robot, task="position"):
        self.robot, self.task = robot, task
        self.m = _check_task(robot, task)
        self.inputs = (Port("q"),)
        self.outputs = (Port("mu"),)

    def shapes(self, inputs):
        _check_q(self.robot, inputs)
        return {"mu": (self.m,)}

    def output(self, t, x, u):
        return {"mu": self.robot.task_value(u["q"], self.task)}

    def label(self):
        return "FK\nk(q)"


class Jacobian(Block):
    """J = dk/dq (q): the robot's Jacobian, one row per component of mu.

    Ports: q -> J.
    """

    params = (_ROBOT, _TASK)
    equation = "J = ∂k/∂q (q)"

    def __init__(self, robot, task="position"):
        self.robot, self.task = robot, task
        self.m = _check_task(robot, task)
        self.inputs = (Port("q"),)
        self.outputs = (Port("J"),)

    def shapes(self, inputs):
        _check_q(self.robot, inputs)
        return {"J": (self.m, self.robot.n)}

    def output(self, t, x, u):
        return {"J": self.robot.jacobian(u["q"], self.task)}

    def label(self):
        return "J(q)"


def _solve(J, v):
    """J^-1 v for a square J, batch axes first; raises when J is singular."""
    try:
        qdot = np.linalg.solve(J, v[..., None])[..., 0]
    except np.linalg.LinAlgError:
        qdot = None
    if qdot is None or not np.all(np.isfinite(qdot)):
        raise SimulationError("J(q) is singular", port="qdot",
                              hint="near singular configurations use method: dls (damped) or pinv")
    return qdot


class JacobianInverse(Block):
    """qdot = J(q)^-1 v (or J+ v, Jᵀ(JJᵀ + k²I)^-1 v, Jᵀ v): joint velocities for a task velocity v.

    Ports: q, v -> qdot.
    """

    METHODS = ("inverse", "pinv", "dls", "transpose")
    params = (_ROBOT,
              Param("method", "inverse (J square), pinv, dls or transpose", "inverse",
                    kind="choice", choices=METHODS),
              Param("damping", "k of the damped least squares (method dls)", 0.01),
              _TASK)
    equation = "qdot = J(q)^-1 v | J+ v | Jᵀ(JJᵀ + k²I)^-1 v | Jᵀ v"

    def __init__(self, robot, method="inverse", damping=0.01, task="position"):
        self.robot, self.method, self.task = robot, method, task
        self.m = _check_task(robot, task)
        self.damping = float(damping)
        if method == "inverse" and self.m != robot.n:
            raise ParameterError("method", f"method 'inverse' needs a square Jacobian; this one is "
                                           f"{self.m}x{robot.n}",
                                 hint="use method: pinv (or dls) for a redundant robot")
        if method == "dls" and self.damping <= 0:
            raise ParameterError("damping", f"damping must be > 0, not {self.damping:g}")
        self._apply = getattr(self, f"_{method}")
        self.inputs = (Port("q"), Port("v"))
        self.outputs = (Port("qdot"),)

    def shapes(self, inputs):
        _check_q(self.robot, inputs)
        if inputs["v"] != (self.m,):
            raise ShapeError("v", f"v must have shape ({self.m},) for task '{self.task}', "
                                  f"got {inputs['v']}")
        return {"qdot": (self.robot.n,)}

    def output(self, t, x, u):
        return {"qdot": self._apply(self.robot.jacobian(u["q"], self.task), u["v"])}

    def _inverse(self, J, v):
        return _solve(J, v)

    def _pinv(self, J, v):
        return (np.linalg.pinv(J) @ v[..., None])[..., 0]

    def _dls(self, J, v):
        JT = np.swapaxes(J, -1, -2)
        damped = J @ JT + self.damping ** 2 * np.eye(self.m)
        return (JT @ np.linalg.solve(damped, v[..., None]))[..., 0]

    def _transpose(self, J, v):
        return (np.swapaxes(J, -1, -2) @ v[..., None])[..., 0]

    def label(self):
        return {"inverse": "J⁻¹(q)", "pinv": "J⁺(q)", "dls": "J*(q)\nDLS",
                "transpose": "Jᵀ(q)"}[self.method]
