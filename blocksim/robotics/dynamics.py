"""Rigid-body dynamics of serial chains: tau = M(q) qdd + C(q, qd) qd + g(q) + friction(qd).

Every term comes from the recursive Newton-Euler equations (Luh, Walker and Paul, 1980)
written in the base frame, where each recursion is a sum along the chain: a link's angular
velocity w and its rate dw sum the turns of the joints before it, the acceleration of its
centre of mass sums the jumps out from the base (which accelerates at -gravity: gravity on
every link), and the force and moment a joint transmits sum the links after it; tau_i is
that moment about (R), or the force along (P), joint i's axis. A model gives the pass its
geometry at q (the joint axes, the links' frames); its `Inertials`, each link's mass, centre
of mass and inertia.

- M(q): the pass at qd = 0 without gravity, for qdd = each unit vector (the n columns as
  one batch axis), plus the motors' G² Jm on the diagonal.
- C(q, qd): Christoffel's, the matrix roboticstoolbox-python's `coriolis` gives (so that
  Mdot - 2C is skew symmetric). The pass at qdd = 0 without gravity is the quadratic form
  h(qd) = C(q, qd) qd; its symmetric coefficients come from h at qd = e_i + e_j.
- inverse dynamics: one pass, plus G² Jm qdd and friction, as roboticstoolbox-python's `rne`.
- forward dynamics: qdd = M^-1 (tau - h - g - friction), M and h + g from one pass of n + 1
  batch rows.
- friction(qd) = G² B qd + |G| Tc, Tc = Tc+ for qd > 0, Tc- for qd < 0: against the motion.

The pass is written once over a vector algebra: `LINKS` (numpy, batch axes first) and
`Scalars` (the fused mode's straight-line code, block rule 12; blocksim.robotics.scalars) run
the same lines.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..errors import ParameterError
from .rotations import cross
from .scalars import Scalars, cholesky_solve, constant

__all__ = ["Inertials", "batched_inertials", "Dynamics", "newton_euler", "motion", "LINKS",
           "merged"]


@dataclass(frozen=True)
class Inertials:
    """The dynamic parameters of n links, as roboticstoolbox-python names them.

    m (n,) masses; r (n, 3) centres of mass and I (n, 3, 3) inertias about them, in each
    link's own frame; Jm (n,) motor inertias, G (n,) gear ratios, B (n,) viscous and Tc (n, 2)
    Coulomb ([Tc+, Tc-]) friction, all referred to the motor; gravity (3,) in the base frame.
    """

    m: np.ndarray
    r: np.ndarray
    I: np.ndarray
    Jm: np.ndarray
    G: np.ndarray
    B: np.ndarray
    Tc: np.ndarray
    gravity: np.ndarray

    @classmethod
    def of(cls, m, r=None, I=None, Jm=None, G=None, B=None, Tc=None, gravity=(0.0, 0.0, -9.81)):
        """Inertials with roboticstoolbox-python's defaults: r = I = Jm = B = Tc = 0, G = 1."""
        m = np.asarray(m, dtype=float)
        n = m.size

        def given(value, shape, default=0.0):
            return np.full(shape, default) if value is None else np.asarray(value, float).reshape(shape)
        return cls(m, given(r, (n, 3)), given(I, (n, 3, 3)), given(Jm, n), given(G, n, 1.0),
                   given(B, n), given(Tc, (n, 2)), np.asarray(gravity, dtype=float))

    @property
    def motor(self) -> np.ndarray:
        """G² Jm, each motor's inertia seen at its joint."""
        return self.G ** 2 * self.Jm


def batched_inertials(inertials: list[Inertials | None],
                      batch: tuple[int, ...]) -> Inertials | None:
    """The inertials of a sweep's variants of one model: each parameter that differs between
    them stacked over the batch axes, each that does not kept as it is (None: they have none)."""
    first = inertials[0]
    if first is None:
        return None

    def batched(name):
        values = [getattr(each, name) for each in inertials]
        if all(np.array_equal(value, values[0]) for value in values):
            return values[0]
        return np.stack(values).reshape(batch + values[0].shape)
    return Inertials(**{field.name: batched(field.name) for field in fields(Inertials)})


def merged(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, r, I about r) of rigid parts (m_k, r_k, I_k about r_k, in one frame): one body."""
    parts = list(parts)
    m = sum(mass for mass, _, _ in parts)
    r = sum(mass * np.asarray(c) for mass, c, _ in parts) / m if m > 0 else np.zeros(3)
    I = np.zeros((3, 3))
    for mass, c, inertia in parts:
        d = np.asarray(c) - r
        I = I + inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))   # parallel axes
    return m, r, I


class _Links:
    """Per-link vectors as numpy arrays (..., n, 3), per-link numbers as (..., n)."""

    add = staticmethod(np.add)
    sub = staticmethod(np.subtract)
    cross = staticmethod(cross)

    @staticmethod
    def scale(a, s):
        return a * np.asarray(s)[..., None]

    @staticmethod
    def dot(a, b):
        return (a * b).sum(axis=-1)

    @staticmethod
    def apply(I, a):
        return (I @ a[..., None])[..., 0]

    @staticmethod
    def cumsum(a):
        return np.cumsum(a, axis=-2)

    @staticmethod
    def rcumsum(a):
        return np.cumsum(a[..., ::-1, :], axis=-2)[..., ::-1, :]

    @staticmethod
    def shift(a, start=None):
        """[start's first link (or 0), a_0, ..., a_(n-2)]."""
        shape = a.shape if start is None else np.broadcast_shapes(a.shape, start.shape)
        shifted = np.zeros(shape, np.result_type(a, 0.0 if start is None else start))
        shifted[..., 1:, :] = a[..., :-1, :]
        if start is not None:
            shifted[..., 0, :] = start[..., 0, :]
        return shifted

    @staticmethod
    def keep(mask, a):
        return np.where(mask[:, None], a, 0.0)

    @staticmethod
    def select(mask, x, y):
        return np.where(mask, x, y)

    @staticmethod
    def every(vector, links):
        return vector[..., None, :]


LINKS = _Links()


def newton_euler(v, bodies, masses, prismatic, qd, qdd, gravity):
    """tau_i of the links alone (no motors, no friction) in the base frame; `v` the algebra.

    `bodies` = (z, p, c, I), per link: its joint's axis z and a point p on it, its centre of
    mass c and inertia I about c. The moment about p_i of the links from i on is
    sum_(k>=i) (N_k + c_k x F_k) - p_i x sum_(k>=i) F_k.
    """
    z, p, c, I = bodies
    w, dw, acc = motion(v, z, p, c, prismatic, qd, qdd)
    F = v.scale(v.sub(acc, v.every(gravity, acc)), masses)
    N = v.add(v.apply(I, dw), v.cross(w, v.apply(I, w)))
    f = v.rcumsum(F)
    moment = v.sub(v.rcumsum(v.add(N, v.cross(c, F))), v.cross(p, f))
    return v.select(prismatic, v.dot(f, z), v.dot(moment, z))


def motion(v, z, p, c, prismatic, qd, qdd):
    """Each link's angular velocity w, its rate dw and the acceleration of its point c.

    Sums along the chain: w_i = sum_(k<=i) z_k qd_k (revolute k), dw_i likewise with
    z_k qdd_k + w_(k-1) x z_k qd_k, and the acceleration of c_i sums the jumps from c_(k-1)
    to p_k (on link k - 1; c_(-1) = p_0), across joint k (a prismatic one adds
    z_k qdd_k + 2 w_(k-1) x z_k qd_k) and on to c_k.
    """
    revolute = ~prismatic
    spin, rate = v.scale(z, qd), v.scale(z, qdd)
    w = v.cumsum(v.keep(revolute, spin))
    w0 = v.shift(w)                                                        # w_(i-1)
    turn = v.cross(w0, spin)
    dw = v.cumsum(v.keep(revolute, v.add(rate, turn)))
    slide = v.keep(prismatic, v.add(rate, v.scale(turn, 2.0)))
    jumps = v.add(v.add(_carried(v, w0, v.shift(dw), v.sub(p, v.shift(c, p))), slide),
                  _carried(v, w, dw, v.sub(c, p)))
    return w, dw, v.cumsum(jumps)


def _carried(v, w, dw, d):
    """The acceleration of a body's point d further on, less its own: dw x d + w x (w x d)."""
    return v.add(v.cross(dw, d), v.cross(w, v.cross(w, d)))


class Dynamics:
    """M, C, g, friction, inverse and forward dynamics, and J' qd, of a model (mixed into Robot).

    A model sets `inertials` and `prismatic` and gives `_geometry(q)`: the joint axes z and
    points p on them, and the links' frames (rotations R, origins o), all in the base frame.
    Every method takes arrays with batch axes first: q, qd, qdd, tau (..., n).
    """

    inertials: Inertials | None = None
    prismatic: np.ndarray

    def _geometry(self, q):
        raise NotImplementedError

    def require_dynamics(self) -> Inertials:
        """The inertials; ParameterError (naming `robot`) for a model without them."""
        if self.inertials is None:
            raise ParameterError("robot", f"robot '{self.name}' has no dynamic parameters",
                                 hint="give planar masses, dh dynamics (one entry per link), "
                                      "or a preset or URDF file that has them")
        return self.inertials

    def _bodies(self, q):
        """(z, p, c, I) of every link in the base frame: (..., n, 3) and (..., n, 3, 3)."""
        inertials = self.require_dynamics()
        z, p, R, o = self._geometry(numeric(q))
        centres = o + (R @ inertials.r[..., None])[..., 0]
        return z, p, centres, R @ inertials.I @ np.swapaxes(R, -1, -2)

    def _rigid(self, q, qd, qdd, gravity) -> np.ndarray:
        """tau (..., n) of the links alone; qd, qdd, gravity may carry rows that q has not,
        in front of q's axes (`_passes`), so that a batch of models' parameters meet their q."""
        return newton_euler(LINKS, self._bodies(q), self.require_dynamics().m, self.prismatic,
                            numeric(qd), numeric(qdd),
                            numeric(gravity))

    def inertia(self, q) -> np.ndarray:
        """M(q), (..., n, n), symmetric positive definite."""
        q = numeric(q)
        columns = self._rigid(q, 0.0, _passes(np.eye(self.n), q.ndim), np.zeros(3))   # (j, ..., i)
        return np.moveaxis(columns, 0, -1) + self._motor_matrix()

    def _motor_matrix(self) -> np.ndarray:
        """diag(G² Jm), (..., n, n) for a batch of models."""
        return self.require_dynamics().motor[..., None] * np.eye(self.n)

    def coriolis(self, q, qd) -> np.ndarray:
        """C(q, qd), (..., n, n): Christoffel's, C qd the centripetal and Coriolis torques."""
        q, qd = numeric(q), numeric(qd)
        pairs = np.eye(self.n)[:, None, :] + np.eye(self.n)[None, :, :]          # e_i + e_j
        h = self._rigid(q, _passes(pairs.reshape(-1, self.n), q.ndim), 0.0, np.zeros(3))
        h = np.moveaxis(h.reshape((self.n, self.n) + h.shape[1:]), (0, 1),
                        (-3, -2))  # (..., i, j, k)
        own = np.diagonal(h, axis1=-3, axis2=-2).swapaxes(-1, -2) / 4             # (..., i, k)
        gamma = (h - own[..., :, None, :] - own[..., None, :, :]) / 2
        return np.einsum("...ijk,...i->...kj", gamma, qd)

    def coriolis_torque(self, q, qd) -> np.ndarray:
        """C(q, qd) qd, (..., n), from one pass."""
        return self._rigid(q, qd, 0.0, np.zeros(3))

    def gravity(self, q) -> np.ndarray:
        """g(q), (..., n): the torques that hold the arm still against gravity."""
        return self._rigid(q, 0.0, 0.0, self.require_dynamics().gravity)

    def friction(self, qd) -> np.ndarray:
        """G² B qd + |G| Tc (Tc+ for qd > 0, Tc- for qd < 0, 0 at rest), (..., n)."""
        inertials = self.require_dynamics()
        qd = numeric(qd)
        coulomb = np.where(qd > 0, inertials.Tc[..., 0],
                           np.where(qd < 0, inertials.Tc[..., 1], 0.0))
        return inertials.G ** 2 * inertials.B * qd + np.abs(inertials.G) * coulomb

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M(q) qdd + C(q, qd) qd + g(q) + friction(qd), (..., n), from one pass."""
        inertials = self.require_dynamics()
        return (self._rigid(q, qd, qdd, inertials.gravity) + inertials.motor * qdd
                + self.friction(qd))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M(q)^-1 (tau - C(q, qd) qd - g(q) - friction(qd)), (..., n)."""
        inertials = self.require_dynamics()
        q, qd, tau = np.broadcast_arrays(*(numeric(a) for a in (q, qd, tau)))
        n = self.n
        rows = np.concatenate((qd[None], np.zeros((n,) + qd.shape)))
        accelerations = _passes(np.concatenate((np.zeros((1, n)), np.eye(n))), q.ndim)
        gravity = np.zeros((n + 1,) + inertials.gravity.shape)
        gravity[0] = inertials.gravity
        passes = self._rigid(q, rows, accelerations, _passes(gravity, q.ndim))  # (n + 1, ..., n)
        M = np.moveaxis(passes[1:], 0, -1) + self._motor_matrix()
        rhs = tau - passes[0] - self.friction(qd)
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    def jacobian_dot(self, q, qd, task: str | None = None) -> np.ndarray:
        """J'(q, qd) qd, (..., m): the task acceleration at qdd = 0 (mu'' = J qdd + J' qd), the
        end effector's from `motion` (its linear rows) and the last link's dw (angular ones)."""
        q, qd = numeric(q), numeric(qd)
        z, p, _, _ = self._geometry(q)
        end = np.broadcast_to(self.fkine(q)[..., None, :3, 3], p.shape[:-2] + (1, 3))
        _, dw, acc = motion(LINKS, z, p, np.concatenate((p[..., 1:, :], end), axis=-2),
                            self.prismatic, qd, 0.0)
        full = np.concatenate((acc[..., -1, :], dw[..., -1, :]), axis=-1)
        return full[..., self._rows[self._check_task(task)]]

    def kinetic_energy(self, q, qd) -> np.ndarray:
        """1/2 qdᵀ M(q) qd (the motors' too), (...)."""
        qd = numeric(qd)
        return 0.5 * np.einsum("...i,...ij,...j->...", qd, self.inertia(q), qd)

    def potential_energy(self, q) -> np.ndarray:
        """-sum_i m_i gravityᵀ c_i(q), (...): zero with every centre of mass at the base's height."""
        inertials = self.require_dynamics()
        _, _, c, _ = self._bodies(q)
        return -np.einsum("...ik,...k,...i->...", c, inertials.gravity, inertials.m)

    def fused_geometry(self, e, q):
        """`_geometry` as the fused mode's names: per link z, p (3 names each), R (3 rows of
        3), o; None where the model has no fused form."""
        return None

    def _fused_bodies(self, e, q):
        """(z, p, c, I) per link as names, or None; zero entries of parameters fold away."""
        geometry = self.fused_geometry(e, q)
        if geometry is None:
            return None
        inertials, v = self.require_dynamics(), Scalars(e)
        z, p, R, o = geometry
        r, I = constant(e, inertials.r, (self.n, 3)), constant(e, inertials.I, (self.n, 3, 3))
        c, inertia = [], []
        for i in range(self.n):
            c.append(v.vector_add(o[i], v.vector_apply(R[i], r[3 * i:3 * i + 3])))
            rows = [I[9 * i + 3 * k:9 * i + 3 * k + 3] for k in range(3)]
            turned = [v.vector_apply(rows, row) for row in R[i]]            # (R I)ᵀ = I Rᵀ
            inertia.append([v.vector_apply(turned, row) for row in R[i]])   # R I Rᵀ
        return z, p, c, inertia

    def _fused_rigid(self, e, bodies, qd, qdd, gravity) -> list[str]:
        return newton_euler(Scalars(e), bodies, constant(e, self.require_dynamics().m, (self.n,)),
                            self.prismatic, qd, qdd, gravity)

    def fused_inverse_dynamics(self, e, q, qd, qdd, parts=("inertia", "bias", "gravity", "friction")):
        """tau of `parts` of inverse_dynamics as names (block rule 12), or None: "inertia" M qdd,
        "bias" C qd, "gravity" g, "friction"; qd, qdd may be None where no part asked reads them."""
        bodies = self._fused_bodies(e, q)
        if bodies is None:
            return None
        inertials, v, zero = self.require_dynamics(), Scalars(e), ["0.0"] * self.n
        gravity = constant(e, inertials.gravity, (3,)) if "gravity" in parts else v.zero
        tau = self._fused_rigid(e, bodies, qd if "bias" in parts else zero,
                                qdd if "inertia" in parts else zero, gravity)
        if "inertia" in parts:
            motor = constant(e, inertials.motor, (self.n,))
            tau = [v.plus(t, v.times(m, a)) for t, m, a in zip(tau, motor, qdd)]
        if "friction" in parts:
            tau = [v.plus(t, f) for t, f in zip(tau, self._fused_friction(e, qd))]
        return tau

    def fused_jacobian_dot(self, e, q, qd, task: str | None = None) -> list[str] | None:
        """`jacobian_dot` as names (block rule 12), or None."""
        geometry, kinematics = self.fused_geometry(e, q), self.fused_kinematics(e, q, "position")
        if geometry is None or kinematics is None:
            return None
        z, p, _, _ = geometry
        end = (kinematics[0] + ["0.0"])[:3]               # a planar arm's [x, y] lies at z = 0
        _, dw, acc = motion(Scalars(e), z, p, p[1:] + [end], self.prismatic, qd, ["0.0"] * self.n)
        full = acc[-1] + dw[-1]
        rows = self._rows[self._check_task(task)]
        return full[rows] if isinstance(rows, slice) else [full[k] for k in rows]

    def _fused_friction(self, e, qd) -> list[str]:
        inertials, v = self.require_dynamics(), Scalars(e)
        viscous = constant(e, inertials.G ** 2 * inertials.B, (self.n,))
        G = constant(e, np.abs(inertials.G), (self.n,))
        Tc = constant(e, inertials.Tc, (self.n, 2))
        friction = []
        for i, speed in enumerate(qd):
            plus, minus = Tc[2 * i], Tc[2 * i + 1]
            coulomb = ("0.0" if plus == minus == "0.0" else
                       e.let(f"({plus} if {speed} > 0.0 else ({minus} if {speed} < 0.0 else 0.0))"))
            friction.append(v.plus(v.times(viscous[i], speed), v.times(G[i], coulomb)))
        return friction

    def fused_inertia(self, e, q) -> list[list[str]] | None:
        """M(q) as rows of names, or None: the pass for each unit qdd, as `inertia`."""
        bodies = self._fused_bodies(e, q)
        if bodies is None:
            return None
        v, zero = Scalars(e), ["0.0"] * self.n
        motor = constant(e, self.require_dynamics().motor, (self.n,))
        columns = [self._fused_rigid(e, bodies, zero, ["1.0" if k == j else "0.0" for k in range(self.n)],
                                     v.zero) for j in range(self.n)]
        return [[v.plus(columns[j][i], motor[i]) if i == j else columns[j][i] for j in range(self.n)]
                for i in range(self.n)]

    def fused_forward_dynamics(self, e, q, qd, tau) -> list[str] | None:
        """qdd = M^-1 (tau - C qd - g - friction) as names, or None; M by Cholesky, and the
        variant fails (the numpy loop then says why) where M is not positive definite."""
        M = self.fused_inertia(e, q)
        if M is None:
            return None
        v = Scalars(e)
        bias = self.fused_inverse_dynamics(e, q, qd, None, ("bias", "gravity", "friction"))
        return cholesky_solve(e, M, [v.minus(t, b) for t, b in zip(tau, bias)])


def numeric(value) -> np.ndarray:
    """`value` as a float array, or as the complex array it is (a run with sensitivities)."""
    value = np.asarray(value)
    return value if value.dtype.kind in "fc" else value.astype(float)


def _passes(rows, ndim: int) -> np.ndarray:
    """`rows` (passes, *own) as (passes, 1, ..., 1, *own), ndim + 1 axes: the passes in front
    of q's ndim axes, so that the batch axes of a batch of models' parameters meet q's."""
    rows = np.asarray(rows, dtype=float)
    return rows.reshape(rows.shape[:1] + (1,) * (ndim - rows.ndim + 1) + rows.shape[1:])
