"""Errors on SO(3) for pose tasks: OrientationError and PoseError (Siciliano et al. 3.7.3).

A difference of rotation vectors is not an orientation error: these blocks form the relative
rotation R_e = R_d R^T, as the unit quaternion Q_e = Q_d * Q^-1 (taken with eta_e >= 0, the
shorter way round), and return one of its error vectors, in the base frame:

- angle_axis: e_O = theta r, the rotation vector of R_e (the default). With
  omega = omega_d + K e_O the angle obeys theta_dot = -K theta exactly, for any omega_d.
- sine: e_O = r sin(theta) = 1/2 (n x n_d + s x s_d + a x a_d) (eq. 3.84) = 2 eta_e eps_e.
- quaternion: e_O = eps_e = eta eps_d - eta_d eps - S(eps_d) eps (eq. 3.91) = r sin(theta/2).

All three vanish only at R = R_d and point along r; theta r is the one that is linear in theta.
"""

from __future__ import annotations

import numpy as np

from ..backends.emit import dot
from ..errors import ShapeError
from ..framework.block import Block, Param, Port
from ..robotics.rotations import (
    _PRODUCT,
    _TINY,
    fused_quaternion_from_rotation,
    fused_vector_from_quaternion,
    quaternion_from_rotation,
    quaternion_from_vector,
    quaternion_multiply,
    vector_from_quaternion,
)

FORMS = ("angle_axis", "sine", "quaternion")
_FORM = Param("form", "the error vector: angle_axis (theta r), sine (r sin theta, eq. 3.84) or "
                      "quaternion (eps of Q_d Q^-1, eq. 3.91)", "angle_axis", kind="choice",
              choices=FORMS)
_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])
_TO_QUATERNION = {(3,): quaternion_from_vector, (4,): lambda Q: Q,
                  (3, 3): quaternion_from_rotation}


def orientation_error(Q_desired, Q, form: str) -> np.ndarray:
    """e_O of the unit quaternions Q_d, Q (..., 4) in `form` (see the module docstring)."""
    Q_e = quaternion_multiply(Q_desired, Q * _CONJUGATE)
    Q_e = np.where(Q_e[..., :1] < 0, -Q_e, Q_e)
    if form == "quaternion":
        return Q_e[..., 1:]
    if form == "sine":
        return 2.0 * Q_e[..., :1] * Q_e[..., 1:]
    return vector_from_quaternion(Q_e)


def _fused_from_vector(e, v) -> list[str]:
    """quaternion_from_vector on scalars: (cos(theta/2), sin(theta/2)/theta v), theta >= _TINY."""
    theta = e.let(f"max(math.sqrt({dot(v, v)}), {_TINY!r})")
    half = e.let(f"0.5 * {theta}")
    scale = e.let(f"math.sin({half}) / {theta}")
    return [e.let(f"math.cos({half})")] + [e.let(f"{scale} * {a}") for a in v]


_FUSED_TO_QUATERNION = {(3,): _fused_from_vector, (4,): lambda e, Q: list(Q),
                        (3, 3): fused_quaternion_from_rotation}


def fused_orientation_error(e, Q_desired, Q, form: str) -> list[str]:
    """orientation_error on scalars: Q_e = Q_d * Q^-1 by L(Q_d), flipped to eta_e >= 0, then
    e_O in `form`; theta = 0 takes the _TINY floor, as the numpy form does."""
    L = [[next(p if c > 0 else f"-{p}" for p, c in zip(Q_desired, _PRODUCT[:, 4 * r + k]) if c)
          for k in range(4)] for r in range(4)]                        # one +-entry of Q_d each
    inverse = [Q[0]] + [e.let(f"-{a}") for a in Q[1:]]
    # eta_e as numpy's matrix product sums it, from +0.0: never -0.0, whose copysign in
    # vector_from_quaternion would turn theta r at theta = pi round
    Q_e = [e.let(f"{dot(row, inverse)} + 0.0" if r == 0 else dot(row, inverse))
           for r, row in enumerate(L)]
    Q_e = [e.let(f"-{a} if {Q_e[0]} < 0.0 else {a}") for a in Q_e]
    eta, eps = Q_e[0], Q_e[1:]
    if form == "quaternion":
        return eps
    if form == "sine":
        return [e.let(f"2.0 * {eta} * {a}") for a in eps]
    return fused_vector_from_quaternion(e, Q_e)


class _Difference(Block):
    """desired, actual -> out: the ports and the `form` parameter of the orientation errors."""

    params = (_FORM,)

    def __init__(self, form="angle_axis"):
        self.form = form
        self.inputs = (Port("desired"), Port("actual"))
        self.outputs = (Port("out"),)


class OrientationError(_Difference):
    """out = e_O(R_d, R), the orientation error of R = actual against R_d = desired (3.7.3).

    Ports: desired, actual -> out (3,). Each input is a rotation vector theta r (3,), a unit
    quaternion (w, x, y, z) (4,) or a rotation matrix (3, 3); the two may differ.
    """

    equation = "out = theta r | r sin(theta) | eps of R_d R^T"

    def shapes(self, inputs):
        for port in ("desired", "actual"):
            if inputs[port] not in _TO_QUATERNION:
                raise ShapeError(port, f"an orientation is a rotation vector (3,), a unit "
                                       f"quaternion (4,) or a rotation matrix (3, 3), got "
                                       f"{inputs[port]}")
        return {"out": (3,)}

    def output(self, t, x, u, sig):
        desired = _TO_QUATERNION[sig.inputs["desired"]](u["desired"])
        actual = _TO_QUATERNION[sig.inputs["actual"]](u["actual"])
        return {"out": orientation_error(desired, actual, self.form)}

    def fused(self, e, x, u, sig):
        desired = _FUSED_TO_QUATERNION[sig.inputs["desired"]](e, u["desired"])
        actual = _FUSED_TO_QUATERNION[sig.inputs["actual"]](e, u["actual"])
        return {"out": fused_orientation_error(e, desired, actual, self.form)}

    def label(self):
        return "$e_O$"


class PoseError(_Difference):
    """out = [p_d - p, e_O(R_d, R)]: the error of a spatial pose [x, y, z, theta r] (task pose).

    Ports: desired, actual -> out (each (6,), a pose as ForwardKinematics gives it: position,
    then rotation vector); out feeds a gain and JacobianInverse, whose rows are [v; omega].
    """

    equation = "out = [p_d - p; e_O(R_d, R)]"

    def shapes(self, inputs):
        for port in ("desired", "actual"):
            if inputs[port] != (6,):
                hint = ("a planar pose [x, y, phi] is a plain vector: use a Sum with signs \"+-\""
                        if inputs[port] == (3,) else None)
                raise ShapeError(port, f"a spatial pose is [x, y, z, rx, ry, rz] (6,), got "
                                       f"{inputs[port]}", hint=hint)
        return {"out": (6,)}

    def output(self, t, x, u):
        desired, actual = u["desired"], u["actual"]
        e_O = orientation_error(quaternion_from_vector(desired[..., 3:]),
                                quaternion_from_vector(actual[..., 3:]), self.form)
        return {"out": np.concatenate((desired[..., :3] - actual[..., :3], e_O), axis=-1)}

    def fused(self, e, x, u):
        desired, actual = u["desired"], u["actual"]
        e_O = fused_orientation_error(e, _fused_from_vector(e, desired[3:]),
                                      _fused_from_vector(e, actual[3:]), self.form)
        return {"out": [e.let(f"{d} - {a}") for d, a in zip(desired[:3], actual[:3])] + e_O}

    def label(self):
        return "pose\n$[e_P; e_O]$"
