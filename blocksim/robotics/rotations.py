"""Rotations on (..., 3, 3), rotation vectors (..., 3) and unit quaternions (w, x, y, z) (..., 4).

Every function broadcasts over leading batch axes. A rotation vector is theta r (angle times
unit axis), theta in [0, pi]; quaternions are returned with w >= 0. The orientation errors
are those of Siciliano et al., "Robotics: Modelling, Planning and Control", section 3.7.3.
The `fused_` functions write the same math, branches included, as scalar code for the fused
engine (blocksim.backends.emit): one copy each, for the robots' pose task and the orientation
errors.
"""

from __future__ import annotations

import numpy as np

from ..backends.emit import dot

__all__ = ["transform", "cross", "rotation_matrix", "rotation_vector", "quaternion_from_rotation",
           "quaternion_from_vector", "vector_from_quaternion", "quaternion_multiply",
           "rotation_error", "sine_error", "quaternion_error", "fused_quaternion_from_rotation",
           "fused_vector_from_quaternion", "fused_rotation_vector"]

_TINY = 1e-300      # sin(x)/x in floating point is exact down to here; 0 is the one case to avoid


def transform(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """T = transl(xyz) Rz(yaw) Ry(pitch) Rx(roll), rpy = [roll, pitch, yaw] in radians."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    T = np.eye(4)
    T[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    T[:3, 3] = xyz
    return T


def cross(a, b) -> np.ndarray:
    """a x b over the last axis: np.cross costs about 15 us a call, this about 3 (hot loop)."""
    return a[..., _NEXT] * b[..., _AFTER] - a[..., _AFTER] * b[..., _NEXT]


def _skew(v) -> np.ndarray:
    """S(v), the (..., 3, 3) matrix with S(v) u = v x u."""
    return (np.asarray(v, dtype=float) @ _SKEW).reshape(np.shape(v)[:-1] + (3, 3))


def rotation_matrix(v) -> np.ndarray:
    """R = exp(S(v)) = I + sin(theta)/theta S(v) + 2 sin²(theta/2)/theta² S(v)² (Rodrigues)."""
    v = np.asarray(v, dtype=float)
    theta = np.maximum(np.sqrt((v * v).sum(axis=-1)), _TINY)[..., None, None]
    half = np.sin(0.5 * theta) / theta
    S = _skew(v)
    return np.eye(3) + (np.sin(theta) / theta) * S + (2.0 * half * half) * (S @ S)


def _shepperd(R) -> np.ndarray:
    """K(R) of Shepperd's method, row k = 4 q_k (w, x, y, z) q; affine in R."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    return np.array([
        [1 + r00 + r11 + r22, r21 - r12, r02 - r20, r10 - r01],
        [r21 - r12, 1 + r00 - r11 - r22, r01 + r10, r02 + r20],
        [r02 - r20, r01 + r10, 1 - r00 + r11 - r22, r12 + r21],
        [r10 - r01, r02 + r20, r12 + r21, 1 - r00 - r11 + r22]])


def quaternion_from_rotation(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of R (..., 3, 3) (Shepperd's method).

    Row k of K(R) is 4 q_k (w, x, y, z); the row with the largest diagonal entry is the best
    conditioned. K is affine in R, so it is one matrix product: K = vec(R) A + K(0).
    """
    R = np.asarray(R, dtype=float)
    batch = R.shape[:-2]
    K = (R.reshape(batch + (9,)) @ _SHEPPERD_LINEAR + _SHEPPERD_CONSTANT).reshape(batch + (4, 4))
    best = np.argmax(K.reshape(batch + (16,))[..., ::5], axis=-1)
    Q = (_EYE4[best][..., None, :] @ K)[..., 0, :]                     # row `best` of K
    return Q * (np.copysign(1.0, Q[..., :1]) / np.sqrt((Q * Q).sum(axis=-1, keepdims=True)))


def quaternion_from_vector(v) -> np.ndarray:
    """Q = (cos(theta/2), sin(theta/2) r) of the rotation vector v = theta r."""
    v = np.asarray(v, dtype=float)
    theta = np.maximum(np.sqrt((v * v).sum(axis=-1, keepdims=True)), _TINY)
    return np.concatenate((np.cos(0.5 * theta), (np.sin(0.5 * theta) / theta) * v), axis=-1)


def vector_from_quaternion(Q) -> np.ndarray:
    """theta r of the unit quaternion Q, theta = 2 atan2(|eps|, |w|) in [0, pi]."""
    Q = np.asarray(Q, dtype=float)
    signed = Q * np.copysign(1.0, Q[..., :1])                       # the same rotation, w >= 0
    eps = signed[..., 1:]
    s = np.maximum(np.sqrt((eps * eps).sum(axis=-1, keepdims=True)), _TINY)
    return eps * (2.0 * np.arctan2(s, signed[..., :1]) / s)


def quaternion_multiply(P, Q) -> np.ndarray:
    """P * Q = (p_w q_w - p.q, p_w q + q_w p + p x q), the rotation Q followed by P: L(P) Q."""
    P, Q = np.asarray(P, dtype=float), np.asarray(Q, dtype=float)
    L = (P @ _PRODUCT).reshape(P.shape[:-1] + (4, 4))
    return (L @ Q[..., None])[..., 0]


def rotation_vector(R) -> np.ndarray:
    """theta r, the angle-axis vector of R (..., 3, 3), theta in [0, pi]."""
    return vector_from_quaternion(quaternion_from_rotation(R))


def fused_quaternion_from_rotation(e, R) -> list[str]:
    """quaternion_from_rotation on scalars (blocksim.backends.emit; R's 9 elements, C order):
    the row of K(R) with the largest diagonal entry, the first of equal ones as argmax takes
    it (the branch that keeps theta near pi well conditioned), made unit with w >= 0. Each
    entry of K is summed as vec(R) _SHEPPERD_LINEAR + _SHEPPERD_CONSTANT sums it: w's never
    ends in -0.0, whose copysign would turn theta r round at theta = pi."""
    K = []
    for k in range(16):
        terms = [r if c > 0 else f"-{r}" for r, c in zip(R, _SHEPPERD_LINEAR[:, k]) if c]
        K.append(e.let(f"({' + '.join(terms)}) + {float(_SHEPPERD_CONSTANT[k])!r}"))
    best, largest = "0", K[0]
    for k in range(1, 4):
        best = e.let(f"{k} if {K[5 * k]} > {largest} else {best}")
        largest = e.let(f"max({largest}, {K[5 * k]})")
    Q = [e.let(f"{K[c]} if {best} == 0 else {K[4 + c]} if {best} == 1 else "
               f"{K[8 + c]} if {best} == 2 else {K[12 + c]}") for c in range(4)]
    unit = e.let(f"math.copysign(1.0, {Q[0]}) / math.sqrt({dot(Q, Q)})")
    return [e.let(f"{a} * {unit}") for a in Q]


def fused_vector_from_quaternion(e, Q) -> list[str]:
    """vector_from_quaternion on scalars, for w >= 0: theta r = eps 2 atan2(s, w) / s, with
    s = |eps| at least _TINY (the branch at theta = 0)."""
    w, eps = Q[0], Q[1:]
    s = e.let(f"max(math.sqrt({dot(eps, eps)}), {_TINY!r})")
    factor = e.let(f"2.0 * math.atan2({s}, {w}) / {s}")
    return [e.let(f"{a} * {factor}") for a in eps]


def fused_rotation_vector(e, R) -> list[str]:
    """rotation_vector of R (rows of names) on scalars."""
    return fused_vector_from_quaternion(e, fused_quaternion_from_rotation(
        e, [x for row in R for x in row]))


def rotation_error(R_desired, R) -> np.ndarray:
    """e_O = theta r, where R(theta, r) = R_d R^T (Siciliano 3.7.3), in the base frame, (..., 3).

    The exact angle-axis vector on all of SO(3); Siciliano's e_O = r sin(theta) (eq. 3.84,
    `sine_error`) has the same direction and agrees to first order. With omega = omega_d + K e_O
    the angle obeys theta_dot = -K theta exactly: r^T (omega_d - R_e omega_d) = 0 since R_e^T r = r.
    """
    return rotation_vector(np.asarray(R_desired) @ np.swapaxes(np.asarray(R), -1, -2))


def sine_error(R_desired, R) -> np.ndarray:
    """e_O = r sin(theta) = 1/2 (n x n_d + s x s_d + a x a_d) (Siciliano eq. 3.84), (..., 3)."""
    return 0.5 * cross(np.swapaxes(np.asarray(R, dtype=float), -1, -2),
                       np.swapaxes(np.asarray(R_desired, dtype=float), -1, -2)).sum(axis=-2)


def quaternion_error(Q_desired, Q) -> np.ndarray:
    """e_O = eta eps_d - eta_d eps - S(eps_d) eps (Siciliano eq. 3.91), Q = (eta, eps), (..., 3)."""
    Q_desired, Q = np.asarray(Q_desired, dtype=float), np.asarray(Q, dtype=float)
    eta_d, eps_d, eta, eps = Q_desired[..., :1], Q_desired[..., 1:], Q[..., :1], Q[..., 1:]
    return eta * eps_d - eta_d * eps - cross(eps_d, eps)


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])
_EYE4 = np.eye(4)
_SKEW = np.array([[0, 0, 0, 0, 0, -1, 0, 1, 0], [0, 0, 1, 0, 0, 0, -1, 0, 0],
                  [0, -1, 0, 1, 0, 0, 0, 0, 0]], dtype=float)         # vec S(v) = v @ _SKEW
_SHEPPERD_CONSTANT = _shepperd(np.zeros((3, 3))).reshape(16)
_SHEPPERD_LINEAR = np.array([_shepperd(E.reshape(3, 3)).reshape(16) - _SHEPPERD_CONSTANT
                             for E in np.eye(9)])                    # (9, 16)
_PRODUCT = np.array([[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                     [[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, -1], [0, 0, 1, 0]],
                     [[0, 0, -1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, -1, 0, 0]],
                     [[0, 0, 0, -1], [0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0]]],
                    dtype=float).reshape(4, 16)                      # vec L(P) = P @ _PRODUCT
