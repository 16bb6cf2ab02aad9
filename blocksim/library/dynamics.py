"""Blocks of robot dynamics: RobotDynamics (the robot as a plant), InverseDynamics, Gravity,
Inertia and Coriolis, around a model's dynamics (blocksim.robotics.dynamics); and JacobianDot,
the J' qdot of task-space acceleration laws."""

from __future__ import annotations

import copy


import numpy as np

from ..errors import ParameterError, SimulationError
from ..framework.block import Block, Event, Param, Port
from ..robotics.scalars import cholesky_solve
from .robot import ROBOT, TASK, check_q, check_task, on_batched_robot


def _vector(robot, name: str, value) -> np.ndarray:
    value = np.zeros(robot.n) if value is None else np.asarray(value, dtype=float)
    if value.shape != (robot.n,):
        raise ParameterError(name, f"{name} has {value.size} values; the robot has {robot.n} "
                                   f"joints", hint=f"give {name} as a list of {robot.n} numbers")
    return value


class RobotDynamics(Block):
    """The robot as a plant: M(q) q'' + C(q, q') q' + g(q) + friction(q') = tau.

    Ports: tau -> q, qdot (no direct feedthrough: loops close through here).

    Its state is [q, qdot]; q'' is the model's forward dynamics (M from one Newton-Euler pass).
    With `limits: true` each joint stays within the robot's qlim (Stops), and its state ends
    with where each joint rests on a limit.
    """

    roles = frozenset({"robot_dynamics"})
    symbols = {"q": "q", "qdot": "\\dot{q}"}

    params = (Param("robot", "name of a model in robots: with dynamic parameters", kind="robot"),
              Param("q0", "initial joint positions (default zeros)", None),
              Param("qdot0", "initial joint velocities (default zeros)", None),
              Param("limits", "keep each joint within the robot's qlim: it bounces off a "
                              "limit, and rests on it once its rebound is slower than "
                              "rest_speed", False, kind="flag"),
              Param("restitution", "with limits: the share of its speed a joint keeps in a "
                                   "bounce, 0 to 1", 0.0),
              Param("rest_speed", "with limits: a rebound slower than this (rad/s or m/s) "
                                  "leaves the joint at rest on its limit", 1e-6))
    equation = "M(q) q'' + C(q, q') q' + g(q) + friction(q') = tau"

    def __init__(self, robot, q0=None, qdot0=None, limits=False, restitution=0.0,
                 rest_speed=1e-6):
        robot.require_dynamics()
        self.robot = robot
        self.q0, self.qdot0 = _vector(robot, "q0", q0), _vector(robot, "qdot0", qdot0)
        self.stops = Stops(robot, self.q0, restitution, rest_speed) if limits else None
        M = robot.inertia(self.q0)
        if np.linalg.eigvalsh(M)[0] <= 1e-12 * np.abs(M).max():
            raise ParameterError("robot", f"robot '{robot.name}' has a singular inertia M(q) at q0: "
                                          "it cannot move under torques",
                                 hint="give every link an inertia I (or its motor an inertia Jm)")
        self.inputs = (Port("tau"),)
        self.outputs = (Port("q", feedthrough=False), Port("qdot", feedthrough=False))

    def initial_state(self):
        state = np.concatenate((self.q0, self.qdot0), axis=-1)
        return np.concatenate((state, 0.0 * self.q0), axis=-1) if self.stops else state

    def shapes(self, inputs):
        if "tau" in inputs:
            check_q(self.robot, inputs, "tau")
        return {"q": (self.robot.n,), "qdot": (self.robot.n,)}

    def output(self, t, x, u):
        n = self.robot.n
        return {"q": x[..., :n], "qdot": x[..., n:2 * n]}

    def derivative(self, t, x, u):
        n = self.robot.n
        q, qdot = x[..., :n], x[..., n:2 * n]
        try:
            if self.stops:
                qddot = self.stops.accelerations(q, qdot, x[..., 2 * n:], u["tau"])[0]
                return np.concatenate(np.broadcast_arrays(qdot, qddot, 0.0 * qdot), axis=-1)
            qddot = self.robot.forward_dynamics(q, qdot, u["tau"])
        except np.linalg.LinAlgError:
            raise SimulationError("M(q) is singular", port="qdot",
                                  hint="give every link an inertia I (or its motor an inertia Jm)") from None
        return np.concatenate(np.broadcast_arrays(qdot, qddot), axis=-1)

    def events(self):
        return self.stops.events() if self.stops else ()

    def guards(self, t, x, u):
        return self.stops.guards(x, u["tau"])

    def on_event(self, t, x, u, fired):
        return self.stops.on_event(x, u["tau"], fired)

    def start(self, t, x, u):
        return self.stops.start(x, u["tau"])

    def fused(self, e, x, u):
        n = self.robot.n
        return {"q": x[:n], "qdot": x[n:2 * n]}

    def fused_derivative(self, e, x, u):
        n = self.robot.n
        if self.stops:
            qddot = self.stops.fused_accelerations(e, x, u["tau"])[0]
            return None if qddot is None else x[n:2 * n] + qddot + ["0.0"] * n
        qddot = self.robot.fused_forward_dynamics(e, x[:n], x[n:], u["tau"])
        return None if qddot is None else x[n:] + qddot

    def fused_guards(self, e, x, u):
        return self.stops.fused_guards(e, x, u["tau"])

    def fused_on_event(self, e, x, u, fired):
        return self.stops.fused_on_event(e, x, fired)

    def fused_start(self, e, x, u):
        return self.stops.fused_start(e, x, u["tau"])

    def batched(self, variants, batch):
        """The initial states stacked over the batch axes, on the one model of the variants'
        robots."""
        block = on_batched_robot(self, variants, batch)
        if block is None:
            return None
        block.q0 = np.stack([v.q0 for v in variants]).reshape(batch + self.q0.shape)
        block.qdot0 = np.stack([v.qdot0 for v in variants]).reshape(batch + self.qdot0.shape)
        if self.stops:
            block.stops = self.stops.batched([v.stops for v in variants], batch)
        return block

    def label(self):
        return "Robot\ndynamics"


class Stops:
    """A robot's joints within their limits at dynamic level (SPEC 7.3): a joint that
    reaches a limit bounces (q' := -e q'), or rests on it once the rebound is slower than
    `rest_speed`, locked while the stop holds it: the other joints move under the locked
    arm's dynamics, and it leaves when the torque the stop supplies turns to pull it away.
    Where each joint rests, -1 (lower), 0 or 1 (upper), is the block's mode: n more state
    components after [q, qdot], changed only by its events (block rule 15)."""

    def __init__(self, robot, q0, restitution, rest_speed):
        if robot.qlim is None:
            raise ParameterError("limits", f"robot '{robot.name}' has no joint limits",
                                 hint="give qlim: [[lower, upper], ...] in its robots: entry")
        self.lower, self.upper = np.asarray(robot.qlim, dtype=float).T
        if np.any(q0 < self.lower) or np.any(q0 > self.upper):
            raise ParameterError("q0", f"q0 = {np.asarray(q0).tolist()} is outside the robot's "
                                       f"qlim")
        self.restitution = np.asarray(restitution, dtype=float)
        if self.restitution.ndim or not 0 <= float(self.restitution) <= 1:
            raise ParameterError("restitution", f"restitution must be a number from 0 to 1, "
                                                f"not {np.asarray(restitution).tolist()}")
        self.rest_speed = float(rest_speed)
        if not self.rest_speed > 0:
            raise ParameterError("rest_speed", f"rest_speed must be > 0, not {rest_speed}")
        self._speed = np.asarray(self.rest_speed)  # as the fused form reads it (e.param)
        self.robot, self.n = robot, robot.n

    def accelerations(self, q, qdot, mode, tau):
        """q'' with the resting joints' held at 0, and the torque each stop supplies."""
        robot, locked = self.robot, mode != 0
        if not locked.any():  # every joint free: the plain forward dynamics, one pass
            return robot.forward_dynamics(q, qdot, tau), 0.0 * q
        M = robot.inertia(q)
        rhs = tau - robot.inverse_dynamics(q, qdot, 0.0 * q)
        eye = np.eye(self.n)
        keep = ~locked[..., :, None] & ~locked[..., None, :]
        held = np.where(keep, M, np.where(locked[..., :, None] & locked[..., None, :], eye, 0.0))
        qddot = np.linalg.solve(held, np.where(locked, 0.0, rhs)[..., None])[..., 0]
        pressing = rhs - np.einsum("...ij,...j->...i", M, qddot)  # outward: + at upper
        return qddot, pressing

    def events(self):
        return tuple(Event(kind, direction) for kind, direction in (
            ("upper", "rising"), ("lower", "falling"), ("leaves upper", "falling"),
            ("leaves lower", "falling")) for _ in range(self.n))

    def guards(self, x, tau):
        n = self.n
        q, qdot, mode = x[..., :n], x[..., n:2 * n], x[..., 2 * n:]
        pressing = self.accelerations(q, qdot, mode, tau)[1]
        return np.concatenate(np.broadcast_arrays(
            np.where(mode == 0, q - self.upper, -1.0), np.where(mode == 0, q - self.lower, 1.0),
            np.where(mode > 0, pressing, 1.0), np.where(mode < 0, -pressing, 1.0)), axis=-1)

    def on_event(self, x, tau, fired):
        n = self.n
        q, qdot, mode = x[..., :n], x[..., n:2 * n], x[..., 2 * n:]
        upper, lower = fired[..., :n] != 0, fired[..., n:2 * n] != 0
        leaves = (fired[..., 2 * n:3 * n] != 0) | (fired[..., 3 * n:] != 0)
        hit = upper | lower
        rebound = -self.restitution[..., None] * qdot if np.ndim(self.restitution) else (
            -self.restitution * qdot)
        rests = hit & (np.abs(rebound) < self.rest_speed)
        q = np.where(upper, self.upper, np.where(lower, self.lower, q))
        qdot = np.where(rests, 0.0, np.where(hit, rebound, qdot))
        mode = np.where(rests, np.where(upper, 1.0, -1.0), np.where(leaves, 0.0, mode))
        return np.concatenate(np.broadcast_arrays(q, qdot, mode), axis=-1)

    def start(self, x, tau):
        """At rest on a limit at t = 0 and pressed into it: resting there."""
        n = self.n
        q, qdot = x[..., :n], x[..., n:2 * n]
        free = self.accelerations(q, qdot, 0.0 * q, tau)[0]
        still = qdot == 0
        mode = np.where(still & (q >= self.upper) & (free > 0), 1.0,
                        np.where(still & (q <= self.lower) & (free < 0), -1.0, 0.0))
        return np.concatenate(np.broadcast_arrays(q, qdot, mode), axis=-1)

    def fused_accelerations(self, e, x, tau):
        """`accelerations` on one variant's scalars (rule 12): both ways, the free one and the
        locked one (M by Cholesky, as the free one solves it), chosen by the modes; None
        where the robot has no fused dynamics."""
        robot, n = self.robot, self.n
        q, qdot, mode = x[:n], x[n:2 * n], x[2 * n:]
        free = robot.fused_forward_dynamics(e, q, qdot, tau)
        M = robot.fused_inertia(e, q)
        if free is None or M is None:
            return None, None
        bias = robot.fused_inverse_dynamics(e, q, qdot, None, ("bias", "gravity", "friction"))
        rhs = [e.let(f"{t} - {b}") for t, b in zip(tau, bias)]
        locked = [f"{m} != 0.0" for m in mode]
        held = [[e.let(f"({M[i][j]} if ({mode[i]} == 0.0 and {mode[j]} == 0.0) else "
                       f"({1.0 if i == j else 0.0} if ({locked[i]} and {locked[j]}) else 0.0))")
                 for j in range(n)] for i in range(n)]
        solved = cholesky_solve(e, held, [e.let(f"(0.0 if {lock} else {r})")
                                          for lock, r in zip(locked, rhs)])
        any_locked = " or ".join(locked)
        qddot = [e.let(f"({a} if ({any_locked}) else {b})") for a, b in zip(solved, free)]
        pressing = [e.let(f"{r} - ({' + '.join(f'{m} * {a}' for m, a in zip(row, solved))})")
                    for r, row in zip(rhs, M)]
        return qddot, pressing

    def fused_guards(self, e, x, tau):
        n, (lower, upper) = self.n, self._fused_limits(e)
        q, mode = x[:n], x[2 * n:]
        pressing = self.fused_accelerations(e, x, tau)[1]
        if pressing is None:
            return None
        return ([e.let(f"({v} - {hi} if {m} == 0.0 else -1.0)")
                 for v, hi, m in zip(q, upper, mode)]
                + [e.let(f"({v} - {lo} if {m} == 0.0 else 1.0)")
                   for v, lo, m in zip(q, lower, mode)]
                + [e.let(f"({p} if {m} > 0.0 else 1.0)") for p, m in zip(pressing, mode)]
                + [e.let(f"(-{p} if {m} < 0.0 else 1.0)") for p, m in zip(pressing, mode)])

    def fused_on_event(self, e, x, fired):
        n, (lower, upper) = self.n, self._fused_limits(e)
        (restitution,), (rest_speed,) = e.param(self.restitution, ()), e.param(self._speed, ())
        q, qdot, mode = x[:n], x[n:2 * n], x[2 * n:]
        new_q, new_qdot, new_mode = [], [], []
        for i in range(n):
            up, low = f"{fired[i]} != 0.0", f"{fired[n + i]} != 0.0"
            leaves = f"({fired[2 * n + i]} != 0.0 or {fired[3 * n + i]} != 0.0)"
            hit = f"({up} or {low})"
            rebound = e.let(f"-{restitution} * {qdot[i]}")
            rests = f"({hit} and abs({rebound}) < {rest_speed})"
            new_q.append(e.let(f"({upper[i]} if {up} else ({lower[i]} if {low} else {q[i]}))"))
            new_qdot.append(e.let(f"(0.0 if {rests} else ({rebound} if {hit} else {qdot[i]}))"))
            new_mode.append(e.let(f"((1.0 if {up} else -1.0) if {rests} else (0.0 if {leaves} "
                                  f"else {mode[i]}))"))
        return new_q + new_qdot + new_mode

    def fused_start(self, e, x, tau):
        n, (lower, upper) = self.n, self._fused_limits(e)
        q, qdot = x[:n], x[n:2 * n]
        free = self.robot.fused_forward_dynamics(e, q, qdot, tau)
        if free is None:
            return None
        return list(q) + list(qdot) + [
            e.let(f"(1.0 if ({v} == 0.0 and {p} >= {hi} and {a} > 0.0) else (-1.0 if ({v} == "
                  f"0.0 and {p} <= {lo} and {a} < 0.0) else 0.0))")
            for p, v, a, lo, hi in zip(q, qdot, free, lower, upper)]

    def _fused_limits(self, e):
        return e.param(self.lower, (self.n,)), e.param(self.upper, (self.n,))

    def batched(self, variants: list["Stops"], batch) -> "Stops":
        combined = copy.copy(self)
        combined.restitution = np.array([v.restitution for v in variants]).reshape(batch)
        return combined


class _Memoryless(Block):
    """A block of one robot's dynamics: inputs q (and qdot, qddot), one output."""

    params = (ROBOT,)
    parts: tuple[str, ...] = ()       # of the robot's fused_inverse_dynamics
    output_name = "tau"

    def __init__(self, robot):
        robot.require_dynamics()
        self.robot = robot
        self.inputs = tuple(Port(name) for name in self.input_names)
        self.outputs = (Port(self.output_name),)

    def shapes(self, inputs):
        for name in self.input_names:
            check_q(self.robot, inputs, name)
        return {self.output_name: (self.robot.n,)}

    def fused(self, e, x, u):
        tau = self.robot.fused_inverse_dynamics(e, u["q"], u.get("qdot"), u.get("qddot"), self.parts)
        return None if tau is None else {self.output_name: tau}

    def batched(self, variants, batch):
        """On the one model of the variants' robots (a sweep of its links, masses, ...)."""
        return on_batched_robot(self, variants, batch)


class InverseDynamics(_Memoryless):
    """tau = M(q) qddot + C(q, qdot) qdot + g(q) + friction(qdot): the torques that give qddot.

    Ports: q, qdot, qddot -> tau.

    It includes the model's friction, so that it inverts RobotDynamics exactly.
    """

    symbols = {"tau": "\\tau"}
    input_names = ("q", "qdot", "qddot")
    parts = ("inertia", "bias", "gravity", "friction")
    equation = "tau = M(q) qddot + C(q, qdot) qdot + g(q) + friction(qdot)"

    def output(self, t, x, u):
        return {"tau": self.robot.inverse_dynamics(u["q"], u["qdot"], u["qddot"])}

    def label(self):
        return "ID\n$M\\ddot{q} + C\\dot{q} + g$"


class Gravity(_Memoryless):
    """tau = g(q): the torques that hold the robot still against gravity.

    Ports: q -> tau.
    """

    symbols = {"tau": "g"}
    input_names = ("q",)
    parts = ("gravity",)
    equation = "tau = g(q)"

    def output(self, t, x, u):
        return {"tau": self.robot.gravity(u["q"])}

    def label(self):
        return "$g(q)$"


class Coriolis(_Memoryless):
    """out = C(q, qdot) qdot: the centripetal and Coriolis torques.

    Ports: q, qdot -> out.
    """

    symbols = {"out": "C\\dot{q}"}
    input_names = ("q", "qdot")
    parts = ("bias",)
    output_name = "out"
    equation = "out = C(q, qdot) qdot"

    def output(self, t, x, u):
        return {"out": self.robot.coriolis_torque(u["q"], u["qdot"])}

    def label(self):
        return "$C(q, \\dot{q})\\,\\dot{q}$"


class Inertia(_Memoryless):
    """M = M(q): the joint-space inertia matrix, symmetric positive definite.

    Ports: q -> M.
    """

    symbols = {"M": "M"}
    input_names = ("q",)
    output_name = "M"
    equation = "M = M(q)"

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        return {"M": (self.robot.n, self.robot.n)}

    def output(self, t, x, u):
        return {"M": self.robot.inertia(u["q"])}

    def fused(self, e, x, u):
        M = self.robot.fused_inertia(e, u["q"])
        return None if M is None else {"M": [m for row in M for m in row]}

    def label(self):
        return "$M(q)$"


class JacobianDot(Block):
    """out = J'(q, qdot) qdot: the task acceleration at qddot = 0, mu'' = J qddot + J' qdot.

    Ports: q, qdot -> out.

    One row per component of mu, as Jacobian's (for "pose" the angular rows give omega').
    """

    symbols = {"out": "\\dot{J}\\dot{q}"}
    params = (ROBOT, TASK)
    equation = "out = dJ/dt (q, qdot) qdot"

    def __init__(self, robot, task=None):
        self.robot = robot
        self.task, self.m = check_task(robot, task)
        self.inputs = (Port("q"), Port("qdot"))
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        check_q(self.robot, inputs, "qdot")
        return {"out": (self.m,)}

    def output(self, t, x, u):
        return {"out": self.robot.jacobian_dot(u["q"], u["qdot"], self.task)}

    def fused(self, e, x, u):
        out = self.robot.fused_jacobian_dot(e, u["q"], u["qdot"], self.task)
        return None if out is None else {"out": out}

    def batched(self, variants, batch):
        """On the one model of the variants' robots (a sweep of its links, rows, ...)."""
        return on_batched_robot(self, variants, batch)

    def label(self):
        return "$\\dot{J}(q, \\dot{q})\\,\\dot{q}$"
