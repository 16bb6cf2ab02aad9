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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Law:
    """e(t) = expm(-K t) e(0) for the error signal `error` (e.g. 'error.out'), K = `gain`."""

    error: str
    gain: np.ndarray
    gain_block: str | None     # None: feed-forward alone, K = 0
    space: str

    def expected(self, t, e0) -> np.ndarray:
        """The error the law predicts at times t (samples, *shape of e0)."""
        t = np.asarray(t, dtype=float)
        e0 = np.asarray(e0, dtype=float)
        if self.gain.ndim < 2:
            return np.exp(-np.multiply.outer(t, self.gain)).reshape(len(t), -1) * e0
        from scipy.linalg import expm
        return np.stack([expm(-self.gain * instant) @ e0 for instant in t])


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
    return laws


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
