"""PID: u = Kp e + Ki ∫e + Kd N s/(s + N) e, with output limits and anti-windup; continuous,
or with a sample time the discrete PID, the ZOH equivalent of the continuous one."""

from __future__ import annotations

import copy
import math

import numpy as np

from ..errors import ParameterError, ShapeError
from ..framework.block import Block, Param, Port, checked_rate
from .linear import SHAPE, signal_shape

GAINS = ("Kp", "Ki", "Kd", "N", "lower", "upper")


class PID(Block):
    """out = clip(Kp e + Ki ∫e dt + Kd N s/(s + N) e, lower, upper), per component of e.

    Ports: in -> out, both of `shape` (a scalar by default); in is the error e.
    Two states per component: the integral xi of e, and the derivative filter's f, with
    f' = N (e - f), so that the derivative term is Kd N (e - f). Anti-windup by clamping:
    while the output is held at a limit, xi stops integrating an e that would push it past.
    With `sample_time` T the PID is discrete: its states are the zero-order-hold equivalent of
    the continuous ones (scipy.signal.cont2discrete): xi_(k+1) = xi_k + T e_k and
    f_(k+1) = a f_k + (1 - a) e_k, a = exp(-N T), the output computed at the hits and held.
    """

    roles = frozenset({"keeps_space"})
    params = (Param("Kp", "proportional gain", 1.0), Param("Ki", "integral gain", 0.0),
              Param("Kd", "derivative gain", 0.0),
              Param("N", "derivative filter's bandwidth, rad/s", 100.0),
              Param("lower", "the output's lower limit", -np.inf),
              Param("upper", "the output's upper limit", np.inf), SHAPE,
              Param("sample_time", "T: the discrete PID, computed at the hits t0 + k T, s; "
                                   "none: continuous", None),
              Param("offset", "t0, the time of the first hit, s (0 <= t0 < T)", 0.0))
    equation = "out = clip(Kp e + Ki ∫e dt + Kd N s/(s + N) e, lower, upper); anti-windup"

    def __init__(self, Kp=1.0, Ki=0.0, Kd=0.0, N=100.0, lower=-np.inf, upper=np.inf, shape=(),
                 sample_time=None, offset=0.0):
        for name, value in zip(GAINS, (Kp, Ki, Kd, N, lower, upper)):
            value = np.asarray(value, dtype=float)
            if value.ndim or np.isnan(value) or name not in ("lower", "upper") and np.isinf(value):
                raise ParameterError(name, f"{name} must be a finite number, got "
                                           f"{value.tolist()}", hint="one PID filters every "
                                           "component alike" if value.ndim else None)
            setattr(self, name, value)
        if self.N <= 0:
            raise ParameterError("N", f"N must be > 0, got {float(self.N):g}",
                                 hint="the derivative filter's bandwidth, e.g. N: 100")
        if self.lower >= self.upper:
            raise ParameterError("lower", f"lower must be below upper ({float(self.lower):g} >= "
                                          f"{float(self.upper):g})")
        self.shape = signal_shape(shape)
        self._size = math.prod(self.shape)
        self.inputs = (Port("in"),)
        self.outputs = (Port("out"),)
        self.discrete = sample_time is not None
        if self.discrete:
            self.sample_time, self.offset = checked_rate(sample_time, offset)
            from scipy.signal import cont2discrete  # here: it takes a second to import
            A, B = np.diag([0.0, -float(N)]), np.array([[1.0], [float(N)]])
            Ad, Bd, *_ = cont2discrete((A, B, np.zeros((1, 2)), np.zeros((1, 1))),
                                       self.sample_time, method="zoh")
            self.Ad, self.Bd = np.diag(Ad).copy(), Bd[:, 0]  # (integral, filter)
        elif float(np.asarray(offset)) != 0:
            raise ParameterError("offset", "offset needs a sample_time",
                                 hint="e.g. sample_time: 0.01, offset: 0.005")
        letters = "".join(name for name, gain in zip("PID", (Kp, Ki, Kd)) if gain)
        self._kind = letters if letters in ("P", "PI", "PD", "PID") else "PID"

    def initial_state(self):
        return np.zeros(0 if self.discrete else 2 * self._size)

    def initial_discrete(self):
        return np.zeros(2 * self._size if self.discrete else 0)

    def shapes(self, inputs):
        if inputs["in"] != self.shape:
            raise ShapeError("in", f"PID of shape {self.shape} takes an input of that shape, "
                                   f"got {inputs['in']}",
                             hint=f"give shape: {list(inputs['in'])} to control each component")
        return {"out": self.shape}

    def _gain(self, name):
        return getattr(self, name)[..., None]  # against (..., components)

    def _raw(self, x, u):
        """e and the unlimited output, (..., components) each."""
        e = u["in"].reshape(u["in"].shape[:u["in"].ndim - len(self.shape)] + (self._size,))
        xi, f = x[..., :self._size], x[..., self._size:]
        raw = (self._gain("Kp") * e + self._gain("Ki") * xi
               + self._gain("Kd") * self._gain("N") * (e - f))
        return e, raw

    def _integrand(self, e, raw):
        """e, or 0 while the output is held at a limit that e would push past (clamping)."""
        push = self._gain("Ki") * e
        held = (raw > self._gain("upper")) & (push > 0) | (raw < self._gain("lower")) & (push < 0)
        return np.where(held, 0.0, e)

    def output(self, t, x, u):
        _, raw = self._raw(x, u)
        out = np.clip(raw, self._gain("lower"), self._gain("upper"))
        return {"out": out.reshape(out.shape[:-1] + self.shape)}

    def derivative(self, t, x, u):
        e, raw = self._raw(x, u)
        parts = [self._integrand(e, raw), self._gain("N") * (e - x[..., self._size:])]
        return _joined(parts)

    def update(self, t, x, u):
        e, raw = self._raw(x, u)
        a, b = self.Ad[..., None], self.Bd[..., None]  # (integral, filter), each (..., 1)
        return _joined([a[..., 0, :] * x[..., :self._size] + b[..., 0, :] * self._integrand(e, raw),
                        a[..., 1, :] * x[..., self._size:] + b[..., 1, :] * e])

    def _fused_raw(self, e, x, u):
        kp, ki, kd, n = (e.param(getattr(self, name), ())[0] for name in ("Kp", "Ki", "Kd", "N"))
        size = self._size
        return [e.let(f"{kp} * {err} + {ki} * {xi} + {kd} * {n} * ({err} - {f})")
                for err, xi, f in zip(u["in"], x[:size], x[size:])]

    def _fused_integrand(self, e, x, u):
        ki, lower, upper = (e.param(getattr(self, name), ())[0]
                            for name in ("Ki", "lower", "upper"))
        return [e.let(f"0.0 if ({raw} > {upper} and {ki} * {err} > 0.0) or "
                      f"({raw} < {lower} and {ki} * {err} < 0.0) else {err}")
                for raw, err in zip(self._fused_raw(e, x, u), u["in"])]

    def fused(self, e, x, u):
        lower, upper = (e.param(getattr(self, name), ())[0] for name in ("lower", "upper"))
        return {"out": [e.let(f"min(max({raw}, {lower}), {upper})")
                        for raw in self._fused_raw(e, x, u)]}

    def fused_derivative(self, e, x, u):
        (n,) = e.param(self.N, ())
        return [*self._fused_integrand(e, x, u),
                *(e.let(f"{n} * ({err} - {f})") for err, f in zip(u["in"], x[self._size:]))]

    def fused_update(self, e, x, u):
        (a_i, a_f), (b_i, b_f) = (e.param(value, (2,)) for value in (self.Ad, self.Bd))
        size = self._size
        return [*(e.let(f"{a_i} * {xi} + {b_i} * {v}")
                  for xi, v in zip(x[:size], self._fused_integrand(e, x, u))),
                *(e.let(f"{a_f} * {f} + {b_f} * {err}") for f, err in zip(x[size:], u["in"]))]

    def batched(self, variants, batch):
        """The gains (and discrete coefficients) stacked over the batch axes; None when the
        variants' sample times differ (their hits do too)."""
        if any((v.sample_time, v.offset) != (self.sample_time, self.offset) for v in variants):
            return None
        block = copy.copy(self)
        for name in GAINS + (("Ad", "Bd") if self.discrete else ()):
            value = getattr(self, name)
            setattr(block, name, np.stack([getattr(v, name) for v in variants])
                    .reshape(batch + value.shape))
        return block

    def label(self):
        return f"{self._kind}\nT = {self.sample_time:g}" if self.discrete else self._kind


def _joined(parts):
    """The parts side by side on the last axis, their leading axes broadcast."""
    lead = np.broadcast_shapes(*(p.shape[:-1] for p in parts))
    return np.concatenate([np.broadcast_to(p, lead + p.shape[-1:]) for p in parts], axis=-1)
