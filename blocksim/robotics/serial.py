"""Serial chains: a chain of link transforms (`Serial`), from a Denavit-Hartenberg table
(`DH`, standard or modified) or from origins and joint axes as a URDF file gives them
(`Chain`); the end-effector pose and Jacobian from the frames of one pass over the links, on
arrays with batch axes in front and, for the fused mode, on scalars. The tasks are those of
blocksim.robotics.robots: "position" (dp/dq) and "pose" ([p; theta r], the geometric
Jacobian [v; omega]).
"""

from __future__ import annotations

import copy

import numpy as np

from .dynamics import Inertials, batched_inertials, numeric
from .robots import Robot, alike
from .rotations import cross, fused_rotation_vector, rotation_matrix, rotation_vector
from .scalars import Scalars, constant

__all__ = ["Serial", "DH", "Chain"]


class Serial(Robot):
    """A chain of frames T_0 = base, T_i = T_(i-1) A_i(q_i), and a tool after T_n: what DH and
    Chain share. A subclass gives `link_transforms(q)` and `_axes(frames)`, joint i's axis z_i
    and a point p_i on it; link i's own frame (its inertials' frame) is T_i."""

    _sizes = {"position": 3, "pose": 6}
    _rows = {"position": slice(0, 3), "pose": slice(0, 6)}
    base: np.ndarray
    tool: np.ndarray

    def link_transforms(self, q) -> np.ndarray:
        raise NotImplementedError

    def _axes(self, frames) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def frames(self, q) -> np.ndarray:
        """T_0 = base, T_i = T_{i-1} A_i: shape (..., n + 1, 4, 4) (without the tool)."""
        A = self.link_transforms(q)
        T = np.empty(A.shape[:-3] + (self.n + 1, 4, 4), np.result_type(A, self.base))
        T[..., 0, :, :] = self.base
        for i in range(self.n):
            np.matmul(T[..., i, :, :], A[..., i, :, :], out=T[..., i + 1, :, :])
        return T

    def fkine(self, q) -> np.ndarray:
        """T(q) = T_n tool, shape (..., 4, 4)."""
        return self.frames(q)[..., -1, :, :] @ self.tool

    def _jacobian_from(self, frames) -> np.ndarray:
        """J columns: [z_i x (p_e - p_i); z_i] (R) or [z_i; 0] (P), z_i, p_i of joint i's axis."""
        z, p = self._axes(frames)
        p_end = (frames[..., -1, :, :] @ self.tool)[..., None, :3, 3]
        linear = np.where(self.prismatic[:, None], z, cross(z, p_end - p))
        angular = np.where(self.prismatic[:, None], 0.0, z)
        return np.swapaxes(np.concatenate((linear, angular), axis=-1), -1, -2)

    def geometric_jacobian(self, q) -> np.ndarray:
        """J(q), shape (..., 6, n): [v; omega] = J qdot, in the base frame."""
        return self._jacobian_from(self.frames(q))

    def fkine_jacobian(self, q, task: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """T(q) and J(q) of `task` from one evaluation of the frames."""
        frames = self.frames(q)
        return (frames[..., -1, :, :] @ self.tool,
                self._jacobian_from(frames)[..., :self.task_size(task), :])

    def task_value(self, q, task: str | None = None) -> np.ndarray:
        """[x, y, z], or for "pose" [x, y, z, theta r] (rotation vector of R)."""
        T = self.fkine(q)
        if self._check_task(task) == "position":
            return T[..., :3, 3]
        return np.concatenate((T[..., :3, 3], rotation_vector(T[..., :3, :3])), axis=-1)

    def jacobian(self, q, task: str | None = None) -> np.ndarray:
        """Geometric Jacobian rows [v] ("position") or [v; omega] ("pose"), shape (..., m, n)."""
        return self.geometric_jacobian(q)[..., :self.task_size(task), :]

    def _geometry(self, q):
        """Joint axes and link frames for the dynamics (blocksim.robotics.dynamics)."""
        frames = self.frames(q)
        z, p = self._axes(frames)
        return z, p, frames[..., 1:, :3, :3], frames[..., 1:, :3, 3]

    has_fused_kinematics = True

    def fused_kinematics(self, e, q, task: str | None = None):
        """mu and the rows of J as `task_value` and `jacobian` compute them, on scalars, from
        the subclass's `_fused_frames` (T_0 ... T_n, each as its columns x, y, z, p, rows 0-2:
        no task reads row 3) and `_fused_axes`; "pose" adds theta r of R_n R_tool
        (rotations.fused_rotation_vector) and the rows of omega."""
        frames = self._fused_frames(e, q)
        tool = e.param(self.tool, (4, 4))
        end = [e.let(" + ".join(f"{column[k]} * {tool[4 * m + 3]}"
                                for m, column in enumerate(frames[-1]))) for k in range(3)]
        columns = []                                                      # as _jacobian_from
        for i, (z, p) in enumerate(zip(*self._fused_axes(e, frames))):
            if self.prismatic[i]:
                columns.append(z + ["0.0"] * 3)
                continue
            r = [e.let(f"{ek} - {pk}") for ek, pk in zip(end, p)]        # p_e - p_i
            columns.append([e.let(f"{z[(k + 1) % 3]} * {r[(k + 2) % 3]} - {z[(k + 2) % 3]} * "
                                  f"{r[(k + 1) % 3]}") for k in range(3)] + z)  # z_i x r, as cross
        rows = [list(row) for row in zip(*columns)]
        if (task or self.task) == "position":
            return end, rows[:3]
        R = [[e.let(" + ".join(f"{frames[-1][m][k]} * {tool[4 * m + c]}" for m in range(3)))
              for c in range(3)] for k in range(3)]
        return end + fused_rotation_vector(e, R), rows

    def fused_geometry(self, e, q):
        """`_geometry` on scalars, from the frames of `fused_kinematics`."""
        frames = self._fused_frames(e, q)
        R = [[[frame[c][r] for c in range(3)] for r in range(3)] for frame in frames[1:]]
        return (*self._fused_axes(e, frames), R, [frame[3] for frame in frames[1:]])


class DH(Serial):
    """A serial chain, T(q) = base A_1(q_1) ... A_n(q_n) tool, from a DH table.

    standard: A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    modified (Craig): A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
    Row i is [d_i, a, alpha] (for modified: the a and alpha before joint i). Joint i moves
    theta_i = theta0_i + q_i + offset_i (R) or d_i = d0_i + q_i + offset_i (P). Joint i's axis
    is z_(i-1) (standard) or z_i (modified); link i's inertials are in frame i.
    """

    def __init__(self, rows, joints: str | None = None, *, offsets=None, theta=None,
                 convention: str = "standard", base=None, tool=None, qlim=None,
                 name: str = "dh", task: str = "position", configurations=None,
                 inertials: Inertials | None = None):
        rows = np.asarray(rows, dtype=float).reshape(-1, 3)
        self.n = len(rows)
        self.name = name
        self.joint_types = (joints or "R" * self.n).upper()
        self.d, self.a, self.alpha = rows.T.copy()
        self.theta = np.zeros(self.n) if theta is None else np.asarray(theta, dtype=float)
        self.offsets = np.zeros(self.n) if offsets is None else np.asarray(offsets, dtype=float)
        self.prismatic = np.array([kind == "P" for kind in self.joint_types])
        self.modified = convention == "modified"
        self.convention = convention
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        self.qlim = None if qlim is None else np.asarray(qlim, dtype=float)
        self.task = task
        self.configurations = {"qz": np.zeros(self.n), **(configurations or {})}
        self._ca, self._sa = np.cos(self.alpha), np.sin(self.alpha)
        self._C = self._coefficients()
        self.inertials = inertials

    def batched(self, robots, batch):
        """This chain with the numbers of every one of `robots` (rows, theta, offsets, base,
        tool, qlim, inertials) stacked over the batch axes; None when their joints or
        convention differ, or some have qlim or dynamics and some not (a sweep of numbers
        keeps all of these)."""
        if any(not isinstance(r, DH) or r.joint_types != self.joint_types
               or r.modified != self.modified or not alike(r, self) for r in robots):
            return None
        chain = copy.copy(self)
        for key in ("d", "a", "alpha", "theta", "offsets", "base", "tool", "qlim"):
            if getattr(self, key) is not None:
                setattr(chain, key, np.stack([getattr(r, key) for r in robots])
                        .reshape(batch + getattr(self, key).shape))
        chain._ca, chain._sa = np.cos(chain.alpha), np.sin(chain.alpha)
        chain._C = chain._coefficients()
        chain.inertials = batched_inertials([r.inertials for r in robots], batch)
        return chain

    def _coefficients(self) -> np.ndarray:
        """C (4, *batch, n, 16): vec A_i = cos(theta_i) C_0 + sin(theta_i) C_1 + d_i C_2 + C_3."""
        C = np.zeros((4,) + self.a.shape + (4, 4))
        ca, sa, a, one = self._ca, self._sa, self.a, 1.0
        if self.modified:
            entries = {0: {(0, 0): one, (1, 1): ca, (2, 1): sa}, 1: {(0, 1): -one, (1, 0): ca, (2, 0): sa},
                       2: {(1, 3): -sa, (2, 3): ca}, 3: {(0, 3): a, (1, 2): -sa, (2, 2): ca, (3, 3): one}}
        else:
            entries = {0: {(0, 0): one, (1, 1): ca, (1, 2): -sa, (0, 3): a},
                       1: {(0, 1): -ca, (0, 2): sa, (1, 0): one, (1, 3): a},
                       2: {(2, 3): one}, 3: {(2, 1): sa, (2, 2): ca, (3, 3): one}}
        for k, cells in entries.items():
            for (row, column), value in cells.items():
                C[k, ..., row, column] = value
        return C.reshape((4,) + self.a.shape + (16,))

    def link_transforms(self, q) -> np.ndarray:
        """A_i(q_i) for every joint, shape (..., n, 4, 4); affine in cos theta, sin theta and d."""
        move = numeric(q) + self.offsets
        theta = self.theta + np.where(self.prismatic, 0.0, move)
        d = self.d + np.where(self.prismatic, move, 0.0)
        C = self._C
        A = np.cos(theta)[..., None] * C[0] + np.sin(theta)[..., None] * C[1] + d[..., None] * C[2] + C[3]
        return A.reshape(theta.shape + (4, 4))

    def _axes(self, frames) -> tuple[np.ndarray, np.ndarray]:
        """z_i and p_i of joint i: frame i - 1's (standard) or frame i's (modified) z axis and origin."""
        axes = frames[..., 1:, :, :] if self.modified else frames[..., :-1, :, :]
        return axes[..., :3, 2], axes[..., :3, 3]

    def _fused_axes(self, e, frames):
        """z_i and p_i of joint i from the frames of `_fused_frames`, as `_axes`."""
        axes = frames[1:] if self.modified else frames[:-1]
        return [axis[2] for axis in axes], [axis[3] for axis in axes]

    def _fused_frames(self, e, q) -> list[list[list[str]]]:
        """T_0 ... T_n on scalars, each as its columns x, y, z, p (rows 0-2). A_i is applied
        as the turns and shifts it is made of: the zeros of its form cost nothing, and a link
        takes 48 operations instead of the matrix product's 68. cos and sin of alpha are the
        model's own, as numpy's."""
        d, a, theta, offsets, ca, sa = (e.param(v, (self.n,)) for v in (
            self.d, self.a, self.theta, self.offsets, self._ca, self._sa))
        base = e.param(self.base, (4, 4))

        def mix(c, u, s, v, sign="+"):  # c u + s v (or c u - s v) for 3-vectors u, v
            return [e.let(f"{c} * {ui} {sign} {s} * {vi}") for ui, vi in zip(u, v)]

        frames = [[base[k::4][:3] for k in range(4)]]                     # T_0 = base
        for i in range(self.n):
            x, y, z, p = frames[-1]
            move = e.let(f"{q[i]} + {offsets[i]}")                        # as link_transforms
            if self.prismatic[i]:
                angle, length = theta[i], e.let(f"{d[i]} + {move}")
            else:
                angle, length = e.let(f"{theta[i]} + {move}"), d[i]
            c, s = e.let(f"math.cos({angle})"), e.let(f"math.sin({angle})")
            if self.modified:  # Rx(alpha) Tx(a) Rz(theta) Tz(d)
                y, z = mix(ca[i], y, sa[i], z), mix(ca[i], z, sa[i], y, "-")
                x, y = mix(c, x, s, y), mix(c, y, s, x, "-")
                p = [e.let(f"{pk} + {a[i]} * {xk} + {length} * {zk}")
                     for pk, xk, zk in zip(p, frames[-1][0], z)]
            else:              # Rz(theta) Tz(d) Tx(a) Rx(alpha)
                x, y = mix(c, x, s, y), mix(c, y, s, x, "-")
                p = [e.let(f"{pk} + {length} * {zk} + {a[i]} * {xk}")
                     for pk, zk, xk in zip(p, z, x)]
                y, z = mix(ca[i], y, sa[i], z), mix(ca[i], z, sa[i], y, "-")
            frames.append([x, y, z, p])
        return frames


class Chain(Serial):
    """A serial chain of fixed transforms and joint motions about any axis, as a URDF file
    has it: A_i(q_i) = X_i M_i(q_i), X_i joint i's origin in the frame before it, M_i a turn
    about (R) or a shift along (P) the unit axis a_i by q_i. Joint i's axis is T_i's a_i
    through T_i's origin; link i's inertials are in frame T_i.
    """

    def __init__(self, origins, axes, joints: str, *, base=None, tool=None, qlim=None,
                 name: str = "chain", task: str = "position", configurations=None,
                 inertials: Inertials | None = None):
        self.origins = np.asarray(origins, dtype=float).reshape(-1, 4, 4)
        self.axes = np.asarray(axes, dtype=float).reshape(-1, 3)
        self.n = len(self.origins)
        self.name = name
        self.joint_types = joints.upper()
        self.prismatic = np.array([kind == "P" for kind in self.joint_types])
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        self.qlim = None if qlim is None else np.asarray(qlim, dtype=float)
        self.task = task
        self.configurations = {"qz": np.zeros(self.n), **(configurations or {})}
        self.inertials = inertials

    def batched(self, robots, batch):
        """This chain with the numbers of every one of `robots` (origins, axes, base, tool,
        qlim, inertials) stacked over the batch axes where they differ (a sweep of a tool
        keeps the file's origins and axes one, and their zeros fold away in the fused code);
        None when their joints differ, or some have qlim or dynamics and some not (a sweep of
        numbers keeps all of these)."""
        if any(not isinstance(r, Chain) or r.joint_types != self.joint_types
               or not alike(r, self) for r in robots):
            return None
        chain = copy.copy(self)
        for key in ("origins", "axes", "base", "tool", "qlim"):
            if getattr(self, key) is not None and any(
                    not np.array_equal(getattr(r, key), getattr(self, key)) for r in robots):
                setattr(chain, key, np.stack([getattr(r, key) for r in robots])
                        .reshape(batch + getattr(self, key).shape))
        chain.inertials = batched_inertials([r.inertials for r in robots], batch)
        return chain

    def link_transforms(self, q) -> np.ndarray:
        """X_i M_i(q_i) for every joint, shape (..., n, 4, 4)."""
        q = np.asarray(q, dtype=float)
        turn = self.axes * np.where(self.prismatic, 0.0, q)[..., None]
        M = np.zeros(turn.shape[:-1] + (4, 4))
        M[..., :3, :3] = rotation_matrix(turn)
        M[..., :3, 3] = self.axes * np.where(self.prismatic, q, 0.0)[..., None]
        M[..., 3, 3] = 1.0
        return self.origins @ M

    def _axes(self, frames) -> tuple[np.ndarray, np.ndarray]:
        """z_i = R_i a_i through p_i, the origin of T_i."""
        moved = frames[..., 1:, :, :]
        return (moved[..., :3, :3] @ self.axes[..., None])[..., 0], moved[..., :3, 3]

    def _fused_frames(self, e, q) -> list[list[list[str]]]:
        """T_0 ... T_n on scalars, each as its columns x, y, z, p (rows 0-2): T_(i-1) X_i, then
        turned by R(a_i, q_i) = I + sin q S(a) + 2 sin²(q/2) S(a)², the Rodrigues form of
        rotation_matrix, or shifted by q_i a_i. The zeros and ones of X_i and a_i fold away
        where every variant shares them (a joint about a coordinate axis, an origin without a
        turn)."""
        v = Scalars(e)
        origins = constant(e, self.origins, (self.n, 4, 4))
        axes = constant(e, self.axes, (self.n, 3))
        base = constant(e, self.base, (4, 4))
        frames = [[base[k::4][:3] for k in range(4)]]                     # T_0 = base
        for i in range(self.n):
            X, (a0, a1, a2) = origins[16 * i:16 * i + 16], axes[3 * i:3 * i + 3]
            R, p = frames[-1][:3], frames[-1][3]
            p = v.vector_add(p, _times(v, R, [[X[4 * m + 3]] for m in range(3)])[0])
            R = _times(v, R, [X[4 * m:4 * m + 3] for m in range(3)])      # R_(i-1) X_R
            if self.prismatic[i]:
                p = v.vector_add(p, _times(v, R, [[v.times(a, q[i])] for a in (a0, a1, a2)])[0])
            else:
                sin, half = e.let(f"math.sin({q[i]})"), e.let(f"math.sin(0.5 * {q[i]})")
                versine = e.let(f"2.0 * {half} * {half}")
                S = [["0.0", v.minus("0.0", a2), a1], [a2, "0.0", v.minus("0.0", a0)],
                     [v.minus("0.0", a1), a0, "0.0"]]
                S2 = [[v.sum([v.times(S[r][m], S[m][c]) for m in range(3)]) for c in range(3)]
                      for r in range(3)]
                turn = [[v.plus(v.plus("1.0" if r == c else "0.0", v.times(sin, S[r][c])),
                                v.times(versine, S2[r][c])) for c in range(3)] for r in range(3)]
                R = _times(v, R, turn)
            frames.append(R + [p])
        return frames

    def _fused_axes(self, e, frames):
        """z_i = R_i a_i and p_i, as `_axes`."""
        v, axes = Scalars(e), constant(e, self.axes, (self.n, 3))
        return ([[v.sum([v.times(frame[m][k], axes[3 * i + m]) for m in range(3)])
                  for k in range(3)] for i, frame in enumerate(frames[1:])],
                [frame[3] for frame in frames[1:]])


def _times(v, columns, M) -> list[list[str]]:
    """The columns of R M, R given by its columns (3 lists of 3 names), M by its rows."""
    return [[v.sum([v.times(x[k], M[m][c]) for m, x in enumerate(columns)]) for k in range(3)]
            for c in range(len(M[0]))]
