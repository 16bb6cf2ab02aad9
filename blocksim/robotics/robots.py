"""Robot models: forward kinematics, Jacobians and dynamics on (..., n) joint arrays.

A model maps joint positions q, shape (*batch, n), to the end-effector pose T(q), shape
(*batch, 4, 4), and to the task vector mu of a task, with its Jacobian J, shape (*batch, m, n).
Batch axes come first; every function broadcasts over them.

- `Planar`: n revolute joints in the x-y plane. "position": mu = [x, y]; "pose": [x, y, phi],
  phi = q_1 + ... + q_n; J = d mu / dq exactly.
- `DH` (blocksim.robotics.serial): a serial chain from a Denavit-Hartenberg table, standard or modified convention.
  "position": mu = [x, y, z], J = dp/dq. "pose": mu = [x, y, z, rx, ry, rz], where
  (rx, ry, rz) = theta r is the rotation vector (angle times axis) of the end-effector rotation,
  and J is the geometric Jacobian [v; omega] = J qdot in the base frame. Its angular rows give
  omega, not d(theta r)/dt, so close an orientation loop on an orientation error
  (`blocksim.rotations`, the PoseError and OrientationError blocks), not on a difference of
  rotation vectors.
- Presets (blocksim.robotics.presets: puma560, stanford, scara, ur5, panda): published DH
  tables with their dynamics, as `DH` models.
- `Chain` (blocksim.robotics.serial): a serial chain of origins and turns (or shifts) about any axis, as a URDF file
  (blocksim.robotics.urdf) gives it; tasks as DH's.

Each model has `task` (the default task, from the `task:` key) and `configurations`, its named
joint configurations (`qz`, `qr`, ...), also readable as attributes: `robot.qr`.
`jacobian_hessian(q)` adds dJ/dq, in closed form (for gradients such as manipulability's).
`batched_robot(robots, batch)` makes one model of a sweep's variants of one entry: planar arms
whose links (masses, inertias) differ, DH chains whose rows, theta, offsets, base, tool, qlim
or dynamics differ, their numbers stacked with the batch axes in front.
A model with `inertials` (masses, dh `dynamics:`, a preset's, a URDF file's) has its dynamics:
M, C, g, inverse and forward dynamics (blocksim.robotics.dynamics). blocksim.robotics.entries
makes a model from a `robots:` entry.
"""

from __future__ import annotations

import copy
import difflib

import numpy as np

from ..errors import ParameterError
from .dynamics import Dynamics, Inertials, batched_inertials
from .rotations import cross
from .scalars import Scalars

__all__ = ["Robot", "Planar", "batched_robot", "alike"]

TASKS = ("position", "pose")


def _choice_hint(value, choices, otherwise: str = "") -> str:
    """'did you mean ...?' for a near miss (difflib ratio >= 0.7), else `otherwise` or the choices."""
    close = difflib.get_close_matches(str(value), list(choices), n=1, cutoff=0.7)
    return f"did you mean '{close[0]}'?" if close else otherwise or f"use one of: {', '.join(choices)}"


class Robot(Dynamics):
    """A kinematic model: fkine(q) -> (..., 4, 4); task_value, jacobian for a task; and, with
    `inertials`, its dynamics (blocksim.robotics.dynamics.Dynamics)."""

    name: str
    n: int
    joint_types: str
    qlim: np.ndarray | None = None
    tasks: tuple[str, ...] = TASKS
    task: str = "position"
    configurations: dict[str, np.ndarray] = {}
    _sizes: dict[str, int]
    _rows: dict[str, object]

    has_fused_kinematics = False  # True where `fused_kinematics` gives code (some tasks)

    def fused_kinematics(self, e, q, task: str | None = None):
        """(mu, J rows) as scalar expressions for the fused mode (block rule 9), or None."""
        return None

    def batched(self, robots: list["Robot"], batch: tuple[int, ...]) -> "Robot | None":
        """One model computing every one of `robots` (variants of this one) at once, or None."""
        return None

    def task_size(self, task: str | None = None) -> int:
        """m, the length of mu for `task` (default: `self.task`)."""
        return self._sizes[self._check_task(task)]

    def _check_task(self, task: str | None) -> str:
        task = self.task if task is None else task
        if task not in self._sizes:
            raise ParameterError("task", f"unknown task '{task}' for robot '{self.name}'",
                                 hint=_choice_hint(task, self.tasks))
        return task

    def fkine(self, q) -> np.ndarray:
        """T(q), the end-effector pose in the base frame, shape (..., 4, 4)."""
        raise NotImplementedError

    def geometric_jacobian(self, q) -> np.ndarray:
        """J(q), shape (..., 6, n): [v; omega] = J qdot, in the base frame."""
        raise NotImplementedError

    def task_value(self, q, task: str | None = None) -> np.ndarray:
        """mu(q), shape (..., m)."""
        raise NotImplementedError

    def jacobian(self, q, task: str | None = None) -> np.ndarray:
        """J(q) of `task`, shape (..., m, n)."""
        raise NotImplementedError

    def fkine_jacobian(self, q, task: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """T(q) and J(q) of `task` together (a DH chain makes both from one pass over its links)."""
        return self.fkine(q), self.jacobian(q, task)

    def jacobian_hessian(self, q, task: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """J (..., m, n) and H = dJ/dq (..., n, m, n), H[..., i, :, j] = dJ_j/dq_i, in closed form.

        From the geometric Jacobian's columns [v_j; omega_j]: joint i turns (or shifts)
        everything after it, so with a = min(i, j), b = max(i, j), d omega_j/dq_i =
        omega_i x omega_j for i < j (else 0) and d v_j/dq_i = omega_a x v_b (Haviland and Corke,
        "Manipulator differential kinematics", part I, 2023); a prismatic joint has omega = 0,
        which makes the same formula hold for it. One Jacobian evaluation and n² cross products.
        """
        geometric = self.geometric_jacobian(q)
        rows = self._rows[self._check_task(task)]
        J = np.swapaxes(geometric, -1, -2)                             # (..., n, 6) columns
        v, w = J[..., :3], J[..., 3:]
        index = np.arange(self.n)
        low, high = np.minimum.outer(index, index), np.maximum.outer(index, index)
        linear = cross(w[..., low, :], v[..., high, :])
        angular = cross(w[..., :, None, :], w[..., None, :, :]) * (index[:, None] < index)[..., None]
        H = np.swapaxes(np.concatenate((linear, angular), axis=-1), -1, -2)   # (..., i, 6, j)
        return geometric[..., rows, :], H[..., rows, :]

    def fused_jacobian_hessian(self, e, q, task: str | None = None):
        """`jacobian_hessian` on scalars (block rule 12): J's rows and H[i][r][j] = dJ_rj/dq_i,
        from the columns [z_j x (p_e - p_j); z_j] (R) or [z_j; 0] (P) of `fused_geometry`'s
        axes; None where the model has no fused geometry."""
        geometry = self.fused_geometry(e, q)
        if geometry is None:
            return None
        v, (z, p, _, _) = Scalars(e), geometry
        end = (self.fused_kinematics(e, q, "position")[0] + ["0.0"])[:3]  # planar: z = 0
        linear = [z_i if self.prismatic[i] else
                  v.vector_cross(z_i, [v.minus(a, b) for a, b in zip(end, p[i])])
                  for i, z_i in enumerate(z)]
        angular = [v.zero if self.prismatic[i] else z_i for i, z_i in enumerate(z)]
        rows = self._rows[self._check_task(task)]
        rows = range(6)[rows] if isinstance(rows, slice) else rows

        def task_rows(columns):  # the task's rows of the 6 x n matrix of (linear, angular) columns
            return [[(lin + ang)[r] for lin, ang in columns] for r in rows]

        H = [task_rows([(v.vector_cross(angular[min(i, j)], linear[max(i, j)]),
                         v.vector_cross(angular[i], angular[j]) if i < j else v.zero)
                        for j in range(self.n)]) for i in range(self.n)]
        return task_rows(list(zip(linear, angular))), H

    def __getattr__(self, key):
        configurations = self.__dict__.get("configurations", {})
        if key in configurations:
            return configurations[key]
        raise AttributeError(f"{type(self).__name__} has no attribute or configuration '{key}'")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, joints={self.joint_types!r})"


_COS_SIN = np.array([[0.0], [np.pi / 2]])          # cos(c - _COS_SIN) = [cos c; sin c]
_MINUS_SIN_COS = np.array([[-np.pi / 2], [0.0]])   # cos(c - _MINUS_SIN_COS) = [-sin c; cos c]


class Planar(Robot):
    """n revolute joints in one plane: [x, y] = sum_i l_i [cos c_i, sin c_i], c = cumsum(q).

    Closed form, a few numpy calls per evaluation: it runs in the simulator's inner loop.
    """

    _sizes = {"position": 2, "pose": 3}
    _rows = {"position": [0, 1], "pose": [0, 1, 5]}                  # of the geometric Jacobian

    def __init__(self, links, qlim=None, name: str = "planar", task: str = "position",
                 inertials: Inertials | None = None):
        self.links = np.asarray(links, dtype=float)
        self.n = self.links.size
        self.name = name
        self.joint_types = "R" * self.n
        self.prismatic = np.zeros(self.n, dtype=bool)
        self.inertials = inertials
        self.qlim = None if qlim is None else np.asarray(qlim, dtype=float)
        self.task = task
        self.configurations = {"qz": np.zeros(self.n)}
        self._cumsum = np.triu(np.ones((self.n, self.n)))            # c = q @ _cumsum
        self._tails = np.tril(np.ones((self.n, self.n))) * self.links[:, None]  # l_j for j >= i

    def batched(self, robots, batch):
        """This arm with the links of every one of `robots` (their qlim, their inertials)
        stacked over the batch axes; None when some have limits or dynamics and some not."""
        if any(not alike(r, self) for r in robots):
            return None
        arm = copy.copy(self)
        arm.links = np.stack([r.links for r in robots]).reshape(batch + (self.n,))
        arm._tails = np.tril(np.ones((self.n, self.n))) * arm.links[..., :, None]
        if self.qlim is not None:
            arm.qlim = np.stack([r.qlim for r in robots]).reshape(batch + self.qlim.shape)
        arm.inertials = batched_inertials([r.inertials for r in robots], batch)
        return arm

    def task_value(self, q, task: str | None = None) -> np.ndarray:
        """[x, y] = [cos c; sin c] l, c = cumsum(q); "pose" appends phi = c_n."""
        c = q @ self._cumsum
        if self.links.ndim > 1:  # a batch of arms (a sweep of their links)
            position = np.stack((np.einsum("...i,...i->...", np.cos(c), self.links),
                                 np.einsum("...i,...i->...", np.sin(c), self.links)), axis=-1)
        elif c.ndim == 1:
            position = np.cos(c[..., None, :] - _COS_SIN) @ self.links
        else:  # batch axes (a sweep, a trace's samples): cos and sin apart, each product written
            position = np.empty(c.shape[:-1] + (2,), np.result_type(c, self.links))  # into its
            # place (fewer, longer numpy loops); complex for sensitivities
            np.matmul(np.cos(c), self.links, out=position[..., 0])
            np.matmul(np.sin(c), self.links, out=position[..., 1])
        if (task or self.task) == "position":
            return position
        self._check_task(task)
        return np.concatenate((position, c[..., -1:]), axis=-1)

    def jacobian(self, q, task: str | None = None) -> np.ndarray:
        """dx/dq_i = -sum_{j>=i} l_j sin c_j, dy/dq_i = sum_{j>=i} l_j cos c_j; dphi/dq_i = 1."""
        c = q @ self._cumsum
        if self.links.ndim > 1:  # a batch of arms
            jac = np.stack((np.einsum("...j,...ji->...i", np.sin(c), -self._tails),
                            np.einsum("...j,...ji->...i", np.cos(c), self._tails)), axis=-2)
        elif c.ndim == 1:
            jac = np.cos(c[..., None, :] - _MINUS_SIN_COS) @ self._tails
        else:  # batch axes: as in task_value
            jac = np.empty(c.shape[:-1] + (2, self.n), np.result_type(c, self._tails))
            np.matmul(np.sin(c), -self._tails, out=jac[..., 0, :])
            np.matmul(np.cos(c), self._tails, out=jac[..., 1, :])
        if (task or self.task) == "position":
            return jac
        self._check_task(task)
        return np.concatenate((jac, np.ones_like(jac[..., :1, :])), axis=-2)

    has_fused_kinematics = True

    def fused_kinematics(self, e, q, task: str | None = None):
        """mu and the rows of J as `task_value` and `jacobian` compute them, on scalars; the
        angles' cosines and sines are named once for both."""
        links, c, cos, sin = self._fused_angles(e, q)
        x = e.let(" + ".join(f"{cos_i} * {l}" for cos_i, l in zip(cos, links)))
        y = e.let(" + ".join(f"{sin_i} * {l}" for sin_i, l in zip(sin, links)))
        rows = [[e.let("-(" + " + ".join(f"{sin[j]} * {links[j]}" for j in range(i, self.n)) + ")")
                 for i in range(self.n)],
                [e.let(" + ".join(f"{cos[j]} * {links[j]}" for j in range(i, self.n)))
                 for i in range(self.n)]]
        if (task or self.task) == "position":
            return [x, y], rows
        return [x, y, c[-1]], rows + [["1.0"] * self.n]

    def _fused_angles(self, e, q):
        """The links, the summed angles q1 + ... + qi, their cosines and sines, on scalars."""
        links = e.param(self.links, (self.n,))
        c = [q[0]]
        for angle in q[1:]:
            c.append(e.let(f"{c[-1]} + {angle}"))
        return links, c, [e.let(f"math.cos({a})") for a in c], [e.let(f"math.sin({a})") for a in c]

    def fkine(self, q) -> np.ndarray:
        """T = [[Rz(phi), (x, y, 0)], [0, 1]]."""
        x, y, phi = np.moveaxis(self.task_value(q, "pose"), -1, 0)
        T = np.zeros(phi.shape + (4, 4))
        T[..., 0, 0] = T[..., 1, 1] = np.cos(phi)
        T[..., 1, 0] = np.sin(phi)
        T[..., 0, 1] = -T[..., 1, 0]
        T[..., 0, 3], T[..., 1, 3] = x, y
        T[..., 2, 2] = T[..., 3, 3] = 1.0
        return T

    def geometric_jacobian(self, q) -> np.ndarray:
        """Rows vx, vy of `jacobian`; vz = wx = wy = 0; wz = 1."""
        planar = self.jacobian(q, "position")
        full = np.zeros(planar.shape[:-2] + (6, self.n))
        full[..., :2, :] = planar
        full[..., 5, :] = 1.0
        return full

    def fused_geometry(self, e, q):
        """`_geometry` on scalars: the angles' cosines and sines named once, as in fused_kinematics."""
        links, c, cos, sin = self._fused_angles(e, q)
        v, p = Scalars(e), [["0.0"] * 3]
        for i in range(self.n - 1):
            p.append(v.vector_add(p[-1], [v.times(cos[i], links[i]), v.times(sin[i], links[i]), "0.0"]))
        R = [[[cos_i, e.let(f"-{sin_i}"), "0.0"], [sin_i, cos_i, "0.0"], ["0.0", "0.0", "1.0"]]
             for cos_i, sin_i in zip(cos, sin)]
        return [["0.0", "0.0", "1.0"]] * self.n, p, R, p

    def _geometry(self, q):
        """Joint i turns about z at p_i = sum_(j<i) l_j [cos c_j, sin c_j]; link i's frame is
        Rz(c_i) at p_i, its x axis along the link."""
        c = q @ self._cumsum
        cos, sin = np.cos(c), np.sin(c)
        x, y = cos * self.links, sin * self.links             # (*batch, n) for a batch of arms
        steps = np.stack((x, y, np.zeros_like(x)), axis=-1)
        p = np.cumsum(steps, axis=-2) - steps
        R = np.zeros(c.shape + (3, 3), cos.dtype)
        R[..., 0, 0] = R[..., 1, 1] = cos
        R[..., 1, 0] = sin
        R[..., 0, 1] = -sin
        R[..., 2, 2] = 1.0
        return np.broadcast_to([0.0, 0.0, 1.0], p.shape), p, R, p


def alike(robot: Robot, other: Robot) -> bool:
    """Whether both have joint limits or neither, and dynamics or neither (a sweep of numbers
    keeps these)."""
    return ((robot.qlim is None) == (other.qlim is None)
            and (robot.inertials is None) == (other.inertials is None))


def batched_robot(robots: list[Robot], batch: tuple[int, ...]) -> Robot | None:
    """The one model of a sweep's variants of a robot entry (one model kind, one size): the
    robot itself when they share it, else `Robot.batched` (None: its blocks run variant by
    variant)."""
    first = robots[0]
    return first if all(r is first for r in robots) else first.batched(robots, batch)
