"""Secondary objectives for a redundant robot: Manipulability and JointLimits, each with its gradient.

Fed through a gain into JacobianInverse's qdot0 (nullspace: true), qdot0 = k0 grad w climbs
w(q) inside the null space of J, without disturbing the task (Siciliano et al. 3.5.1).
"""

from __future__ import annotations

import numpy as np

from ..backends.emit import dot, matmul, solve, transpose
from ..errors import ParameterError, SimulationError
from ..framework.block import Block, Param, Port
from .robot import ROBOT, TASK, check_q, check_task, on_batched_robot, too_few_joints


class _Objective(Block):
    """q -> w, grad: the ports of a secondary objective w(q) and its gradient, for null spaces."""

    inputs = (Port("q"),)
    outputs = (Port("w"), Port("grad"))

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        return {"w": (), "grad": (self.robot.n,)}


class Manipulability(_Objective):
    """w = sqrt(det(J Jᵀ)) (Yoshikawa), and grad = dw/dq = w tr((J Jᵀ)^-1 J (dJ/dq_i)ᵀ).

    Ports: q -> w, grad (w a scalar, grad (n,)). dJ/dq comes in closed form from the robot model
    (`Robot.jacobian_hessian`), so a step costs one Jacobian, n² cross products and an m x m
    solve. At a singularity w = 0 and its gradient does not exist: the run stops there.
    """

    params = (ROBOT, TASK)
    equation = "w = sqrt(det J Jᵀ); grad_i = w tr((J Jᵀ)^-1 J ∂Jᵀ/∂q_i)"

    def __init__(self, robot, task=None):
        self.robot = robot
        self.task, self.m = check_task(robot, task)
        if self.m > robot.n:
            raise too_few_joints(robot, self.task, self.m, "task", "for manipulability "
                                 f"(J Jᵀ of a {self.m}x{robot.n} J is singular everywhere)")

    def output(self, t, x, u):
        J, H = self.robot.jacobian_hessian(u["q"], self.task)
        JJT = J @ np.swapaxes(J, -1, -2)
        w = np.sqrt(np.maximum(np.linalg.det(JJT), 0.0))
        rows = np.prod(np.sqrt(np.einsum("...ij,...ij->...i", J, J)), axis=-1)  # w <= this (Hadamard)
        if np.any(w <= 1e-12 * rows):
            raise SimulationError("the gradient of the manipulability does not exist where J(q) "
                                  "is singular (w = 0)", port="grad",
                                  hint="start the robot away from the singular configuration")
        P = np.linalg.solve(JJT, J)                                        # (J Jᵀ)^-1 J
        return {"w": w, "grad": w[..., None] * np.einsum("...rc,...irc->...i", P, H)}

    def fused(self, e, x, u):
        """The same math on scalars (`Robot.fused_jacobian_hessian`), det J Jᵀ and the solves
        by the adjugate for m <= 3 rows; None (no fused form) where the robot has no fused
        geometry or m > 3. The singularity fails the variant, as the numpy form stops."""
        made = None if self.m > 3 else self.robot.fused_jacobian_hessian(e, u["q"], self.task)
        if made is None:
            return None
        J, H = made
        JJT = matmul(e, J, transpose(J))
        if self.m == 1:
            det = JJT[0][0]
        elif self.m == 2:
            det = e.let(f"{JJT[0][0]} * {JJT[1][1]} - {JJT[0][1]} * {JJT[1][0]}")
        else:
            det = e.let(" + ".join(
                f"{JJT[0][k]} * ({JJT[1][(k + 1) % 3]} * {JJT[2][(k + 2) % 3]} - "
                f"{JJT[1][(k + 2) % 3]} * {JJT[2][(k + 1) % 3]})" for k in range(3)))
        w = e.let(f"math.sqrt(max({det}, 0.0))")
        norms = [e.let(f"math.sqrt({dot(row, row)})") for row in J]
        e.check(f"{w} <= 1e-12 * {' * '.join(norms)}")
        P = transpose([solve(e, JJT, column) for column in transpose(J)])  # (J Jᵀ)^-1 J
        terms = [[(P[r][c], H[i][r][c]) for r in range(self.m) for c in range(self.robot.n)
                  if H[i][r][c] != "0.0"] for i in range(self.robot.n)]
        return {"w": [w], "grad": [e.let(f"{w} * ({dot(*zip(*pairs))})") if pairs else "0.0"
                                   for pairs in terms]}

    def batched(self, variants, batch):
        """On the one model of the variants' robots (a sweep of its links)."""
        return on_batched_robot(self, variants, batch)

    def label(self):
        return "$w(q)$\nmanip."


class JointLimits(_Objective):
    """w = -1/(2n) sum_i ((q_i - qbar_i) / (qmax_i - qmin_i))², qbar the mid-range (Siciliano eq. 3.57).

    Ports: q -> w, grad (w a scalar, 0 at mid-range and negative elsewhere; grad (n,) =
    -(q - qbar) / (n (qmax - qmin)²)). The limits are the robot's `qlim`, or this block's.
    """

    params = (ROBOT, Param("qlim", "n rows of [lower, upper]; default: the robot's qlim", None))
    equation = "w = -1/(2n) Σ ((q_i - q̄_i)/(q_iM - q_im))²"

    def __init__(self, robot, qlim=None):
        self.robot = robot
        n = robot.n
        if qlim is None and robot.qlim is None:
            raise ParameterError("qlim", f"robot '{robot.name}' has no joint limits",
                                 hint="give qlim: [[lower, upper], ...] here or in its robots: entry")
        qlim = np.asarray(robot.qlim if qlim is None else qlim, dtype=float)
        if qlim.shape != (n, 2):
            raise ParameterError("qlim", f"qlim must be {n} rows of [lower, upper], got shape "
                                         f"{qlim.shape}")
        span = qlim[:, 1] - qlim[:, 0]
        if np.any(span <= 0):
            i = int(np.argmax(span <= 0))
            raise ParameterError("qlim", f"qlim[{i}] = {qlim[i].tolist()}: lower must be below upper")
        self.qlim = qlim
        self._middle = qlim.mean(axis=1)
        self._scale = 1.0 / span

    def output(self, t, x, u):
        s = (u["q"] - self._middle) * self._scale
        n = self.robot.n
        return {"w": -0.5 / n * np.einsum("...i,...i->...", s, s), "grad": -s * self._scale / n}

    def fused(self, e, x, u):
        """The same math on scalars, the mid-range and 1/span read per variant (a qlim sweep)."""
        n = self.robot.n
        middle, scale = e.param(self._middle, (n,)), e.param(self._scale, (n,))
        s = [e.let(f"({q} - {m}) * {c}") for q, m, c in zip(u["q"], middle, scale)]
        return {"w": [e.let(f"-0.5 / {n} * ({dot(s, s)})")],
                "grad": [e.let(f"-{a} * {c} / {n}") for a, c in zip(s, scale)]}

    def batched(self, variants, batch):
        """The limits stacked over the batch axes, on the one model of the variants' robots."""
        block = on_batched_robot(self, variants, batch)
        if block is None:
            return None
        for key in ("qlim", "_middle", "_scale"):
            setattr(block, key, np.stack([getattr(v, key) for v in variants])
                    .reshape(batch + getattr(self, key).shape))
        return block

    def label(self):
        return "$w(q)$\nlimits"
