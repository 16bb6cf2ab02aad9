"""Linear systems: StateSpace and TransferFunction, continuous and discrete.

Every one of them is x' = A x + B u (or x_(k+1) = A x_k + B u_k), y = C x + D u. A transfer
function is realised once, when it is built, by scipy.signal.tf2ss (the controllable
canonical form), one copy per component of its signal: A = kron(I, A1) and so on. The
matrices are parameters like any other: a sweep stacks them over its batch axes, and the
fused mode reads them as arrays, writing out only the coefficients that are nonzero in some
variant (canonical forms are mostly zeros).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..backends.emit import reshaped
from ..errors import ParameterError, ShapeError
from ..framework.block import Block, Param, Port, checked_rate
from .discrete import RATE

MAX_ELEMENTS = 10 ** 6  # of a signal a `shape` parameter sets (a diagram file is untrusted)
MAX_STATES = 1000       # of a transfer function's realisation: its matrices are dense
SHAPE = Param("shape", "the signal's shape: [] a scalar, [n] a vector of n (each component "
                       "filtered alike)", ())


def signal_shape(value, name: str = "shape") -> tuple[int, ...]:
    """A `shape` parameter as a tuple: [] a scalar, n or [n] a vector, [n, m] a matrix."""
    value = np.atleast_1d(np.asarray(value, dtype=float))
    if (value.ndim != 1 or not np.isfinite(value).all() or np.any(value < 1)
            or np.any(value != np.round(value))):
        raise ParameterError(name, f"{name} must be a list of whole numbers >= 1, not "
                                   f"{value.tolist()}", hint="e.g. shape: [2], or [] for a scalar")
    shape = tuple(int(n) for n in value)
    if math.prod(shape) > MAX_ELEMENTS:
        raise ParameterError(name, f"{name} {list(shape)} has more than {MAX_ELEMENTS} elements")
    return shape


def times(M, v):
    """M v over leading axes: M (n, m), or (*batch, n, m) in a sweep; v (..., m)."""
    if M.ndim == 2:
        return v @ M.T
    return (M @ v[..., None])[..., 0]


def fused_sum(e, terms) -> list[str]:
    """The rows of M1 v1 + M2 v2 + ... as scalar expressions, each (M, names of v) a term;
    a coefficient zero in every variant is left out."""
    rows = None
    for M, v in terms:
        shape = M.shape[-2:]
        names = reshaped(e.param(M, shape), shape)
        used = np.any(M != 0, axis=tuple(range(M.ndim - 2)))
        parts = [[f"{names[i][j]} * {v[j]}" for j in range(shape[1]) if used[i, j]]
                 for i in range(shape[0])]
        rows = parts if rows is None else [a + b for a, b in zip(rows, parts)]
    return [e.let(" + ".join(row) or "0.0") for row in rows]


def _matrix(name: str, value) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.ndim > 2 or not np.isfinite(value).all():
        shown = f"shape {value.shape}" if value.ndim > 2 else value.tolist()
        raise ParameterError(name, f"{name} must be a matrix of finite numbers, got {shown}")
    return value


def _polynomial(coefficients, var: str) -> str:
    """The polynomial with these coefficients (highest power first) in mathtext, '2s^2 + 1'."""
    degree, terms = len(coefficients) - 1, []
    for power, c in zip(range(degree, -1, -1), coefficients):
        if c == 0:
            continue
        number = f"{abs(c):g}" if abs(c) != 1 or power == 0 else ""
        term = number + (var if power == 1 else f"{var}^{{{power}}}" if power else "")
        terms.append(("-" if c < 0 else "+", term))
    if not terms:
        return "0"
    (sign, first), *rest = terms
    return ("-" if sign == "-" else "") + first + "".join(f" {s} {t}" for s, t in rest)


class _Linear(Block):
    """x' (or x_(k+1)) = A x + B in, out = C x + D in: the math the linear blocks share.

    A subclass sets A, B, C, D, x0 and the signal shapes (`_in` the input's, or None for a
    vector of m or, when m = 1, a scalar; `_out` the output's) through `_set`.
    """

    def _set(self, A, B, C, D, x0, shape_in, shape_out):
        self.A, self.B, self.C, self.D, self.x0 = A, B, C, D, x0
        self._in, self._out = shape_in, shape_out
        self.inputs = (Port("in"),)
        self.outputs = (Port("out", feedthrough=bool(np.any(D != 0))),)

    def shapes(self, inputs):
        if "in" in inputs:
            m, shape = self.B.shape[-1], inputs["in"]
            wanted = [self._in] if self._in is not None else [(m,), ()] if m == 1 else [(m,)]
            if shape not in wanted:
                raise ShapeError("in", f"{self.type_name} takes an input of shape "
                                       f"{' or '.join(map(str, wanted))}, got {shape}",
                                 hint=self._shape_hint(shape))
        return {"out": self._out}

    def _shape_hint(self, shape) -> str:
        return f"B has {self.B.shape[-1]} columns, one per input component"

    def output(self, t, x, u, sig):
        y = times(self.C, x)
        if self.feedthrough:
            y = y + times(self.D, _flat(u["in"], sig))
        return {"out": y.reshape(y.shape[:-1] + self._out)}

    def _next(self, x, u, sig):
        """A x + B u: dx/dt, or the next discrete state."""
        return times(self.A, x) + times(self.B, _flat(u["in"], sig))

    def fused(self, e, x, u):
        terms = [(self.C, x)] + ([(self.D, u["in"])] if self.feedthrough else [])
        return {"out": fused_sum(e, terms)}

    def _fused_next(self, e, x, u):
        return fused_sum(e, [(self.A, x), (self.B, u["in"])])

    def batched(self, variants, batch):
        """The matrices and initial states stacked over the batch axes; None when the
        variants' sample times differ (their hits do too)."""
        if any((v.sample_time, v.offset) != (self.sample_time, self.offset) for v in variants):
            return None
        for v in variants:
            if v.A.shape != self.A.shape or v.B.shape != self.B.shape or v.C.shape != self.C.shape:
                raise ParameterError(None, f"a sweep of {self.type_name} must keep its number "
                                           f"of states, inputs and outputs")
            if v.feedthrough and not self.feedthrough:
                raise ParameterError(None, f"a sweep of {self.type_name} makes its direct "
                                           "feedthrough nonzero where the diagram has none, which "
                                           "changes the diagram's loops",
                                     hint="give the swept value a nonzero value in the file too")
        block = copy.copy(self)
        for name in ("A", "B", "C", "D", "x0"):
            value = getattr(self, name)
            setattr(block, name, np.stack([getattr(v, name) for v in variants])
                    .reshape(batch + value.shape))
        return block


def _flat(value, sig):
    """An input signal (..., *shape) as (..., size)."""
    return value.reshape(value.shape[:value.ndim - len(sig.inputs["in"])] + (-1,))


class _Continuous:
    """Continuous state: x' = A x + B u from x0."""

    def initial_state(self):
        return self.x0

    def derivative(self, t, x, u, sig):
        return self._next(x, u, sig)

    def fused_derivative(self, e, x, u):
        return self._fused_next(e, x, u)


class _Sampled:
    """Discrete state: x_(k+1) = A x_k + B u_k at the hits, from x0."""

    def initial_discrete(self):
        return self.x0

    def update(self, t, x, u, sig):
        return self._next(x, u, sig)

    def fused_update(self, e, x, u):
        return self._fused_next(e, x, u)


def _state_space(A, B, C, D, x0):
    """The matrices checked against each other; D zeros and x0 zeros when not given."""
    A = _matrix("A", A)
    if A.ndim == 0:
        A = A.reshape(1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not A.size:
        raise ParameterError("A", f"A must be a square matrix, got shape {A.shape}",
                             hint="one row and one column per state, e.g. A: [[0, 1], [-2, -3]]")
    n = A.shape[0]
    B, C = _matrix("B", B), _matrix("C", C)
    B = B.reshape(-1, 1) if B.ndim < 2 else B
    C = C.reshape(1, -1) if C.ndim < 2 else C
    if B.shape[0] != n:
        raise ParameterError("B", f"B has {B.shape[0]} rows but A has {n}: one row per state",
                             hint=f"give B {n} rows, one column per input")
    if C.shape[1] != n:
        raise ParameterError("C", f"C has {C.shape[1]} columns but A has {n}: one column per "
                                  "state", hint=f"give C {n} columns, one row per output")
    p, m = C.shape[0], B.shape[1]
    D = np.zeros((p, m)) if D is None else _matrix("D", D)
    if D.shape != (p, m) and not (D.ndim == 0 and (p, m) == (1, 1)):
        raise ParameterError("D", f"D must be {p} x {m} (a row per output of C, a column per "
                                  f"input of B), got shape {D.shape}")
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape not in ((n,), ()) or x0.shape == () and n != 1:
        raise ParameterError("x0", f"x0 has {x0.size} values but A has {n} states",
                             hint=f"give x0 as a list of {n} numbers")
    return A, B, C, D.reshape(p, m), x0.reshape(n)


class StateSpace(_Continuous, _Linear):
    """x' = A x + B in, out = C x + D in, x(0) = x0.

    Ports: in -> out (a vector of m, B's columns, a scalar when m = 1; a vector of p, C's
    rows, a scalar when p = 1). Without D (or D = 0) the output has no direct feedthrough,
    so loops may close through here.
    """

    params = (Param("A", "state matrix, n x n"), Param("B", "input matrix, n x m"),
              Param("C", "output matrix, p x n"),
              Param("D", "direct feedthrough, p x m (default zeros)", None),
              Param("x0", "initial state, n values (default zeros)", None))
    equation = "x' = A x + B in, out = C x + D in, x(0) = x0"

    def __init__(self, A, B, C, D=None, x0=None):
        A, B, C, D, x0 = _state_space(A, B, C, D, x0)
        self._set(A, B, C, D, x0, None, (C.shape[0],) if C.shape[0] > 1 else ())

    def label(self):
        return "$\\dot{x} = Ax + Bu$\n$y = Cx + Du$"


class DiscreteStateSpace(_Sampled, _Linear):
    """x_(k+1) = A x_k + B in_k, out_k = C x_k + D in_k, x_0 = x0, at the hits t0 + k T.

    Ports: in -> out (as for StateSpace); held between hits. Without D (or D = 0) the output
    has no direct feedthrough, so loops may close through here.
    """

    params = (Param("A", "state matrix, n x n"), Param("B", "input matrix, n x m"),
              Param("C", "output matrix, p x n"),
              Param("D", "direct feedthrough, p x m (default zeros)", None),
              Param("x0", "initial state, n values (default zeros)", None), *RATE)
    equation = "x_(k+1) = A x_k + B in_k, out_k = C x_k + D in_k, x_0 = x0"

    def __init__(self, A, B, C, sample_time, D=None, x0=None, offset=0.0):
        self.sample_time, self.offset = checked_rate(sample_time, offset)
        A, B, C, D, x0 = _state_space(A, B, C, D, x0)
        self._set(A, B, C, D, x0, None, (C.shape[0],) if C.shape[0] > 1 else ())

    def label(self):
        return "$x_{k+1} = Ax_k + Bu_k$\n$y_k = Cx_k + Du_k$"


def _fraction(num, den, shape, var):
    """num/den (powers of `var`, highest first) realised by tf2ss, one copy per component of
    a signal of `shape`: (A, B, C, D, x0, num, den), num and den trimmed."""
    num, den = (_matrix(name, value) for name, value in (("num", num), ("den", den)))
    for name, value in (("num", num), ("den", den)):
        if value.ndim > 1:
            raise ParameterError(name, f"{name} must be a list of coefficients, highest power "
                                       f"of {var} first, got shape {value.shape}")
    num, den = np.atleast_1d(num), np.atleast_1d(den)
    if den.size == 0 or den[0] == 0:
        raise ParameterError("den", f"den must not start with 0 (its highest power of {var}), "
                                    f"got {den.tolist()}",
                             hint="leave the leading zeros out" if np.any(den) else
                             f"give den's coefficients, e.g. den: [1, 1] for {var} + 1")
    if den.size == 1:
        raise ParameterError("den", "den has degree 0: num/den is a constant",
                             hint="use a Gain block, gain: num/den")
    nonzero = np.flatnonzero(num)
    num = num[nonzero[0]:] if nonzero.size else np.zeros(1)
    if num.size > den.size:
        raise ParameterError("num", f"the transfer function is improper: num has degree "
                                    f"{num.size - 1}, den degree {den.size - 1}",
                             hint="num's degree must not exceed den's (a derivative cannot be "
                                  "realised; filter it, e.g. s/(0.01 s + 1))")
    n, components = den.size - 1, math.prod(shape)
    if n * components > MAX_STATES:
        raise ParameterError("den", f"the transfer function would have {n * components} states "
                                    f"(order {n} for each of {components} components); at most "
                                    f"{MAX_STATES}")
    from scipy.signal import tf2ss  # here: scipy.signal takes a second to import
    with np.errstate(all="ignore"):
        A, B, C, D = tf2ss(num, den)
    if not all(np.isfinite(M).all() for M in (A, B, C, D)):
        raise ParameterError("den", f"num and den divided by den's first coefficient "
                                    f"({den[0]:g}) overflow", hint="scale num and den alike")
    eye = np.eye(components)
    return (np.kron(eye, A), np.kron(eye, B), np.kron(eye, C), np.kron(eye, D),
            np.zeros(n * components), num, den)


class _Fraction(_Linear):
    """A transfer function num/den applied to each component of a signal of `shape`."""

    var = "s"

    def _fraction(self, num, den, shape):
        shape = signal_shape(shape)
        A, B, C, D, x0, self.num, self.den = _fraction(num, den, shape, self.var)
        self._set(A, B, C, D, x0, shape, shape)

    def _shape_hint(self, shape) -> str:
        return f"give shape: {list(shape)} to filter each component of the input"

    def label(self):
        return (f"$\\dfrac{{{_polynomial(self.num, self.var)}}}"
                f"{{{_polynomial(self.den, self.var)}}}$")


class TransferFunction(_Continuous, _Fraction):
    """out = num(s)/den(s) in, per component, from a zero initial state.

    Ports: in -> out, both of `shape` (a scalar by default). A strictly proper one (num's
    degree below den's) has no direct feedthrough, so loops may close through here.
    """

    roles = frozenset({"keeps_space"})
    params = (Param("num", "numerator coefficients, highest power of s first"),
              Param("den", "denominator coefficients, highest power of s first; proper: no "
                           "fewer than num's"), SHAPE)
    equation = "out = num(s)/den(s) in, per component; zero initial state"

    def __init__(self, num, den, shape=()):
        self._fraction(num, den, shape)


class DiscreteTransferFunction(_Sampled, _Fraction):
    """out = num(z)/den(z) in, per component, from a zero initial state, at the hits t0 + k T.

    Ports: in -> out, both of `shape` (a scalar by default); held between hits. A strictly
    proper one (num's degree below den's) has no direct feedthrough, so loops may close
    through here.
    """

    roles = frozenset({"keeps_space"})
    var = "z"
    params = (Param("num", "numerator coefficients, highest power of z first"),
              Param("den", "denominator coefficients, highest power of z first; proper: no "
                           "fewer than num's"), SHAPE, *RATE)
    equation = "out = num(z)/den(z) in, per component; zero initial state"

    def __init__(self, num, den, sample_time, shape=(), offset=0.0):
        self.sample_time, self.offset = checked_rate(sample_time, offset)
        self._fraction(num, den, shape)
