"""Which signals compare desired with actual, and the error law a diagram's wiring implies.

A comparison is a Sum "+-" (in1 desired, in2 actual) or a Scope (in1 desired, in2 actual).
The law of the lecture's kinematic control is known from the wiring alone, when

    error   = Sum "+-" of planner.pos (in1) and x (in2),
    command = Sum "++" of the same planner's vel and Gain K (error), in either order, and
    either  command -> RobotKinematics.qdot, x = that robot's q            (joint space)
    or      command -> JacobianInverse.v (method inverse or pinv), its q the robot's q, its
            qdot the robot's qdot, x = ForwardKinematics of that q, one robot and one task
                                                                           (task space).

Then x_dot = x_d_dot + K (x_d - x) (task space since J J^-1 = J J+ = I), so the error obeys
e_dot = -K e:  e(t) = expm(-K t) e(0), for a scalar, diagonal (vector) or matrix K. With
planner.vel driving the robot (or J^-1) directly, the open loop, the law is that of K = 0.

The second-order schemes on a robot's dynamics (RobotDynamics, q and qdot):
- computed torque: error = planner.pos - q, rate = planner.vel - qdot, a Sum "+++" of
  planner.acc, Kp error and Kd rate into the qddot of an InverseDynamics of that arm (its q
  and qdot the robot's), whose tau drives the robot: the model cancels the arm's dynamics,
  so e'' + Kd e' + Kp e = 0, e(t) the first half of expm([[0, I], [-Kp, -Kd]] t) [e(0); e'(0)];
- PD + gravity: error = planner.pos - q of a setpoint, tau = Kp error - Kd qdot + g(q) (a Sum
  "+-+" in that order): no closed form (M(q) couples the joints), but the arm comes to rest
  at the setpoint, e -> 0 (Takegaki and Arimoto, 1981).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INVERSE_DYNAMICS = {"inertia", "bias", "gravity", "friction"}  # the terms of the whole model


@dataclass(frozen=True)
class Law:
    """The law of the error signal `error` (e.g. 'error.out'): order 1, e(t) = expm(-K t) e(0)
    with K = `gain`; order 2, e'' + Kd e' + Kp e = 0 with Kp = `gain`, Kd = `damping` and e' the
    signal `rate`; order 0, e -> 0 at rest (no closed form)."""

    error: str
    gain: np.ndarray
    gain_block: str | None     # None: feed-forward alone, K = 0
    space: str
    order: int = 1
    damping: np.ndarray | None = None
    damping_block: str | None = None
    rate: str | None = None

    @property
    def formula(self) -> str:
        """The law as text."""
        if self.order == 2:
            return "e'' + Kd e' + Kp e = 0"
        if self.order == 0:
            return "e -> 0 at rest (PD + gravity)"
        return "e(t) = expm(-K t) e(0)"

    def expected(self, t, e0, de0=None) -> np.ndarray:
        """The error the law predicts at times t (samples, *shape of e0), from e(0) (and
        e'(0) for order 2)."""
        t = np.asarray(t, dtype=float)
        e0 = np.asarray(e0, dtype=float)
        if self.order == 2:
            return self._second_order(t, e0, np.asarray(de0, dtype=float))
        if self.gain.ndim < 2:
            return np.exp(-np.multiply.outer(t, self.gain)).reshape(len(t), -1) * e0
        from scipy.linalg import expm
        return np.stack([expm(-self.gain * instant) @ e0 for instant in t])

    def predicted(self, result, t=None) -> np.ndarray | None:
        """The error the law predicts at the result's samples (or times `t`), from the run's
        own e(0) and e'(0); None for a law of no closed form."""
        if self.order == 0:
            return None
        t = result.t if t is None else t
        e0 = result[self.error][0]
        return self.expected(t, e0, result[self.rate][0] if self.order == 2 else None)

    def _second_order(self, t, e0, de0) -> np.ndarray:
        from scipy.linalg import expm
        n = e0.size
        Kp, Kd = (_matrix(k, n) for k in (self.gain, self.damping))
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Kp, -Kd]])
        z0 = np.concatenate([e0.ravel(), de0.ravel()])
        return (expm(A[None] * t[:, None, None]) @ z0)[:, :n].reshape((len(t),) + e0.shape)


def _matrix(gain, n: int) -> np.ndarray:
    """A scalar, diagonal (vector) or matrix gain as an n x n matrix."""
    gain = np.asarray(gain, dtype=float)
    return gain if gain.ndim == 2 else np.eye(n) * gain


def comparisons(diagram) -> list[tuple[str, str, str]]:
    """(block, desired signal, actual signal) for each Sum "+-" and each Scope of two or more."""
    feeds = {(w.target, w.target_port): w.source_signal for w in diagram.wires}
    found = []
    for name, block in diagram.blocks.items():
        if ("sum" in block.roles and block.signs == "+-") or (
                "scope" in block.roles and len(block.inputs) >= 2):
            found.append((name, feeds[(name, "in1")], feeds[(name, "in2")]))
    return found


def recognise(diagram) -> list[Law]:
    """The laws of every error Sum wired as the lecture's feed-forward + feedback scheme
    (or as feed-forward alone, the open loop of inverse differential kinematics: K = 0)."""
    blocks, wires = diagram.blocks, diagram.wires
    feeds = {(w.target, w.target_port): w for w in wires}

    def consumers(name, port="out"):
        return [w for w in wires if w.source == name and w.source_port == port]

    def has(name, role):
        return role in blocks[name].roles

    laws = []
    for name, block in blocks.items():
        if not has(name, "sum") or block.signs != "+-":
            continue
        desired, actual = feeds[(name, "in1")], feeds[(name, "in2")]
        if not has(desired.source, "planner") or desired.source_port != "pos":
            continue
        space = _closes(blocks, feeds, consumers(desired.source, "vel"), actual)
        if space:   # feed-forward alone: e_dot = 0
            laws.append(Law(f"{name}.out", np.zeros(()), None, space))
        for to_gain in consumers(name):
            gain = to_gain.target
            if not has(gain, "gain"):
                continue
            for to_command in consumers(gain):
                command = to_command.target
                if not has(command, "sum") or blocks[command].signs != "++":
                    continue
                other = feeds[(command, "in1" if to_command.target_port == "in2" else "in2")]
                if (other.source, other.source_port) != (desired.source, "vel"):
                    continue
                space = _closes(blocks, feeds, consumers(command), actual)
                if space:
                    laws.append(Law(f"{name}.out", blocks[gain].gain, gain, space))
        laws += _dynamic(blocks, feeds, consumers, name, desired, actual)
    return laws


def _dynamic(blocks, feeds, consumers, name, desired, actual) -> list[Law]:
    """The laws of computed torque and PD + gravity of the error Sum `name`, if it is one."""
    robot = actual.source
    if "robot_dynamics" not in blocks[robot].roles or actual.source_port != "q":
        return []
    planner, arm = desired.source, blocks[robot].robot
    gains = {w.target: blocks[w.target] for w in consumers(name) if "gain" in blocks[w.target].roles}
    drives = [w.source for w in feeds.values() if w.target == robot and w.target_port == "tau"]
    laws = []
    for kp, gain in gains.items():
        for wire in consumers(kp):
            command = wire.target
            if "sum" not in blocks[command].roles:
                continue
            inputs = {_source(feeds, command, f"in{i + 1}"): sign
                      for i, sign in enumerate(blocks[command].signs)}
            rate = _rate(blocks, feeds, consumers, planner, robot, inputs)
            if rate and set(inputs.values()) == {"+"} and len(inputs) == 3 and (
                    planner, "acc") in inputs and _inverts(blocks, feeds, consumers, command,
                                                           robot, arm, drives):
                kd, rate_sum = rate
                laws.append(Law(f"{name}.out", gain.gain, kp, "joint", 2, blocks[kd].gain, kd,
                                f"{rate_sum}.out"))
            damper = next((source for (source, port), sign in inputs.items() if sign == "-"
                           and "gain" in blocks[source].roles
                           and _source(feeds, source, "in") == (robot, "qdot")), None)
            gravity = next((source for (source, port), sign in inputs.items() if sign == "+"
                            and _terms(blocks[source]) == {"gravity"}
                            and _source(feeds, source, "q") == (robot, "q")
                            and _same_arm(blocks[source].robot, arm)), None)
            if (damper and gravity and len(inputs) == 3 and inputs.get((kp, "out")) == "+"
                    and command in drives and getattr(blocks[planner], "profile", None)
                    == "setpoint"):
                laws.append(Law(f"{name}.out", gain.gain, kp, "joint", 0, blocks[damper].gain,
                                damper))
    return laws


def _terms(block) -> set:
    """The terms of tau = M(q) qddot + C(q, qdot) qdot + g(q) + friction a block computes
    (its `parts`: InverseDynamics all, Gravity g alone; blocksim.library.dynamics)."""
    return set(getattr(block, "parts", ()))


def _rate(blocks, feeds, consumers, planner, robot, inputs):
    """(the Kd Gain, the rate Sum) among a command's inputs: Kd (planner.vel - robot.qdot)."""
    for (source, port), sign in inputs.items():
        if sign != "+" or "gain" not in blocks[source].roles:
            continue
        rate = _source(feeds, source, "in")
        if rate is None or "sum" not in blocks[rate[0]].roles or blocks[rate[0]].signs != "+-":
            continue
        if (_source(feeds, rate[0], "in1") == (planner, "vel")
                and _source(feeds, rate[0], "in2") == (robot, "qdot")):
            return source, rate[0]
    return None


def _inverts(blocks, feeds, consumers, command, robot, arm, drives) -> bool:
    """The command is the qddot of an InverseDynamics of the arm, at the robot's q and qdot,
    whose tau drives the robot."""
    for wire in consumers(command):
        model = blocks[wire.target]
        if (_terms(model) == INVERSE_DYNAMICS and wire.target_port == "qddot"
                and wire.target in drives and _same_arm(model.robot, arm)
                and _source(feeds, wire.target, "q") == (robot, "q")
                and _source(feeds, wire.target, "qdot") == (robot, "qdot")):
            return True
    return False


def _closes(blocks, feeds, commands, actual) -> str | None:
    """'joint' or 'task' when the command drives the robot whose q (or FK of q) is `actual`."""
    for wire in commands:
        target = blocks[wire.target]
        if "robot" in target.roles and (actual.source, actual.source_port) == (
                wire.target, "q"):
            return "joint"
        if ("inverse_jacobian" not in target.roles or wire.target_port != "v"
                or getattr(target, "method", None) not in ("inverse", "pinv")):
            continue
        robot = next((w.target for w in _from(feeds, wire.target, "qdot")
                      if "robot" in blocks[w.target].roles), None)
        fk = blocks[actual.source]
        if (robot is None or "forward_kinematics" not in fk.roles
                or _source(feeds, wire.target, "q") != (robot, "q")
                or _source(feeds, actual.source, "q") != (robot, "q")):
            continue
        arm = blocks[robot].robot
        if _same_arm(fk.robot, arm) and _same_arm(target.robot, arm) and fk.task == target.task:
            return "task"
    return None


def _same_arm(a, b) -> bool:
    """One arm: one model, or two of one kind whose poses agree (a subsystem makes its own)."""
    if a is b:
        return True
    if type(a) is not type(b) or a.n != b.n:
        return False
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (8, a.n))
    return bool(np.array_equal(a.fkine(q), b.fkine(q)))


def _from(feeds, name, port):
    return [w for w in feeds.values() if w.source == name and w.source_port == port]


def _source(feeds, name, port):
    wire = feeds.get((name, port))
    return (wire.source, wire.source_port) if wire else None
