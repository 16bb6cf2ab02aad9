"""InverseKinematics: q with k(q) = mu, in closed form for the planar 2R, by Levenberg-Marquardt otherwise."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, ShapeError, SimulationError
from ..framework.block import Block, Param, Port
from ..robotics.robots import Planar
from ..robotics.rotations import rotation_error, rotation_matrix
from .robot import ROBOT, TASK, check_task, on_batched_robot, too_few_joints

BRANCHES = ("down", "up")


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


class InverseKinematics(Block):
    """q = k^-1(mu): joint positions that put the end effector at mu (position or pose).

    Ports: mu -> q.

    - Planar 2R, task position: closed form, cos q2 = (x² + y² - l1² - l2²) / (2 l1 l2),
      q2 = ±acos, q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2) in [-pi, pi); down: q2 >= 0,
      up: q2 <= 0 (the elbow on the left of the line from the base to mu, looking along it).
    - Otherwise: Levenberg-Marquardt, (Jᵀ J + lambda I) dq = Jᵀ e, with e = mu - k(q) (for a
      spatial pose e = [p_d - p; theta r of R_d Rᵀ] and J the geometric Jacobian); lambda / 10
      after a step that lowers |e|, x 10 (the step refused) otherwise; done at |e| < tol.

    The block is a pure function of mu: every call starts from the same guess q0 (default:
    zeros), since a block keeps no state between calls, and its answer is the solution that
    the iteration finds from q0. Its cost is per call, and a solver calls it at every stage
    (4 per rk4 step): one iteration is one pass over the chain (pose and Jacobian together),
    one n x n solve and, for a pose, one rotation error, about 60-80 us for a 6-joint arm;
    from a guess within about 0.5 rad it takes 4-8 iterations, about 0.3-0.7 ms per call
    (tests/test_robot_blocks.py measures the iterations). The closed form costs about 10 us.
    """

    roles = frozenset({"task_space"})
    symbols = {"q": "q"}

    params = (ROBOT, TASK,
              Param("branch", "planar 2R: down (q2 >= 0, default) or up (q2 <= 0)", None,
                    kind="choice", choices=BRANCHES),
              Param("q0", "initial guess of the numerical solution (default zeros)", None),
              Param("tol", "numerical: stop at |mu - k(q)| < tol", 1e-12),
              Param("iterations", "numerical: at most this many steps", 100))
    equation = "q = k^-1(mu)"

    def __init__(self, robot, task=None, branch=None, q0=None, tol=1e-12, iterations=100):
        self.robot = robot
        self.task, self.m = check_task(robot, task)
        n = robot.n
        if self.m > n:
            raise too_few_joints(robot, self.task, self.m, "task", "by inverse kinematics")
        self.closed_form = isinstance(robot, Planar) and n == 2 and self.task == "position"
        if branch is not None and not self.closed_form:
            raise ParameterError("branch", f"branch is for the planar 2R arm's closed form; robot "
                                           f"'{robot.name}' ({n} joints, task '{self.task}') is "
                                           f"solved numerically",
                                 hint="give an initial guess q0 near the solution you want")
        self.sign = -1.0 if branch == "up" else 1.0
        self.q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
        if self.q0.shape != (n,):
            raise ParameterError("q0", f"q0 has {self.q0.size} values; the robot has {n} joints",
                                 hint=f"give q0 as a list of {n} numbers")
        self.tol = float(tol)
        self.iterations = int(iterations)
        if self.tol <= 0 or self.iterations < 1 or self.iterations != iterations:
            raise ParameterError("tol" if self.tol <= 0 else "iterations",
                                 "tol must be > 0 and iterations a whole number >= 1")
        self.spatial_pose = self.m == 6
        self.inputs = (Port("mu"),)
        self.outputs = (Port("q"),)

    def shapes(self, inputs):
        if inputs["mu"] != (self.m,):
            raise ShapeError("mu", f"mu must have shape ({self.m},) for task '{self.task}', got "
                                   f"{inputs['mu']}")
        return {"q": (self.robot.n,)}

    def output(self, t, x, u):
        if self.closed_form:
            return {"q": self._planar_2r(u["mu"])}
        return {"q": self._levenberg_marquardt(u["mu"])}

    def fused(self, e, x, u):
        """`_planar_2r` on scalars, the links read per variant (a sweep of them); an mu out of
        reach fails the variant, for the numpy engine to say so. Levenberg-Marquardt loops:
        it has no fused form."""
        if not self.closed_form:
            return None
        l1, l2 = e.param(self.robot.links, (2,))
        x, y = u["mu"]
        c2 = e.let(f"({x} * {x} + {y} * {y} - {l1} * {l1} - {l2} * {l2}) / (2 * {l1} * {l2})")
        e.check(f"abs({c2}) > 1 + 1e-12")
        c2 = e.let(f"min(max({c2}, -1.0), 1.0)")
        s2 = e.let(f"{'-' if self.sign < 0 else ''}math.sqrt(1.0 - {c2} * {c2})")
        q1 = e.let(f"math.atan2({y}, {x}) - math.atan2({l2} * {s2}, {l1} + {l2} * {c2})")
        return {"q": [e.let(f"({q1} + math.pi) % (2 * math.pi) - math.pi"),
                      e.let(f"math.atan2({s2}, {c2})")]}

    def _planar_2r(self, mu):
        links = self.robot.links  # (2,), or (*batch, 2) for a batch of arms
        l1, l2 = links[..., 0], links[..., 1]
        x, y = mu[..., 0], mu[..., 1]
        c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        far = np.abs(c2) > 1 + 1e-12
        if np.any(far):
            distance = np.where(far, np.hypot(x, y), -np.inf)
            worst = np.unravel_index(np.argmax(distance), distance.shape)
            a, b = (float(np.broadcast_to(length, distance.shape)[worst]) for length in (l1, l2))
            raise SimulationError(f"mu is out of reach: |mu| = {distance[worst]:.6g} is outside "
                                  f"[{abs(a - b):g}, {a + b:g}]", port="q",
                                  hint="keep the desired path inside the workspace")
        c2 = np.clip(c2, -1.0, 1.0)
        s2 = self.sign * np.sqrt(1.0 - c2 * c2)
        q2 = np.arctan2(s2, c2)
        q1 = np.arctan2(y, x) - np.arctan2(l2 * s2, l1 + l2 * c2)
        return np.stack((np.remainder(q1 + np.pi, 2 * np.pi) - np.pi, q2), axis=-1)

    def _errors(self, mu, R_desired, q):
        """e = mu - k(q) (for a spatial pose [p_d - p; theta r of R_d Rᵀ]) and J(q)."""
        if isinstance(self.robot, Planar):
            return mu - self.robot.task_value(q, self.task), self.robot.jacobian(q, self.task)
        T, J = self.robot.fkine_jacobian(q, self.task)
        if not self.spatial_pose:
            return mu - T[..., :3, 3], J
        return np.concatenate((mu[..., :3] - T[..., :3, 3],
                               rotation_error(R_desired, T[..., :3, :3])), axis=-1), J

    def _levenberg_marquardt(self, mu):
        """Each element of a batch iterates until its own |e| < tol (or its iterations are
        spent) and then keeps its q, so its answer does not depend on the rest of the batch."""
        R_desired = rotation_matrix(mu[..., 3:]) if self.spatial_pose else None
        n = self.robot.n
        q = np.broadcast_to(self.q0, np.broadcast_shapes(mu.shape[:-1], self.q0.shape[:-1]) + (n,))
        e, J = self._errors(mu, R_desired, q)
        E = _dot(e, e)
        tol2 = self.tol * self.tol
        lam = np.full(E.shape, 1e-3)
        identity = np.eye(n)
        for count in range(int(np.max(self.iterations))):
            active = (E >= tol2) & (count < self.iterations)
            if not active.any():
                break
            JT = np.swapaxes(J, -1, -2)
            step = np.linalg.solve(JT @ J + lam[..., None, None] * identity, JT @ e[..., None])
            trial = q + step[..., 0]
            e_trial, J_trial = self._errors(mu, R_desired, trial)
            E_trial = _dot(e_trial, e_trial)
            better = active & (E_trial < E)
            q = np.where(better[..., None], trial, q)
            e = np.where(better[..., None], e_trial, e)
            J = np.where(better[..., None, None], J_trial, J)
            E = np.where(better, E_trial, E)
            lam = np.where(better, np.maximum(lam * 0.1, 1e-12), np.where(active, lam * 10.0, lam))
        failed = ~(E < tol2)
        if not failed.any():
            return q
        worst = np.unravel_index(np.argmax(np.where(failed, E, -1.0)), E.shape)
        raise SimulationError(f"inverse kinematics did not converge: |mu - k(q)| = "
                              f"{np.sqrt(E[worst]):.3g} after "
                              f"{np.broadcast_to(self.iterations, E.shape)[worst]} iterations "
                              f"from q0", port="q",
                              hint="mu may be out of reach; give a q0 nearer a solution, "
                                   "or a larger tol")

    def batched(self, variants, batch):
        """q0, tol and iterations stacked over the batch axes, on the one model of the
        variants' robots."""
        block = on_batched_robot(self, variants, batch)
        if block is None:
            return None
        block.q0 = np.stack([v.q0 for v in variants]).reshape(batch + self.q0.shape)
        block.tol, block.iterations = (np.array([getattr(v, key) for v in variants]).reshape(batch)
                                       for key in ("tol", "iterations"))
        return block

    def label(self):
        return "IK\n$k^{-1}(\\mu)$"
