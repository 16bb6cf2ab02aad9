"""Straight-line scalar code for the robots' fused forms (block rule 12): vector algebra on
names that folds its zeros and ones away (`Scalars`), parameters read with those folds
(`constant`), a Cholesky solve, and expressions built by the arithmetic written for arrays
(`Expression`, for the planner's profiles).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Scalars", "constant", "cholesky_solve", "Expression", "names_of"]


class Scalars:
    """Per-link vectors as lists of n lists of three names in the fused mode's code (made
    with `e.let`), per-link numbers as lists of n names; the vector methods act on one.

    "0.0" and "1.0" fold away (x * 0, x + 0, 1 * x), so the zeros of a pass (qd = 0 in the
    columns of M, a planar arm's axes along z) write no code.
    """

    zero = ["0.0"] * 3

    def __init__(self, e):
        self.e = e

    def plus(self, x, y):
        return y if x == "0.0" else x if y == "0.0" else self.e.let(f"{x} + {y}")

    def minus(self, x, y):
        return x if y == "0.0" else self.e.let(f"-{y}") if x == "0.0" else self.e.let(f"{x} - {y}")

    def times(self, x, y):
        if "0.0" in (x, y):
            return "0.0"
        return y if x == "1.0" else x if y == "1.0" else self.e.let(f"{x} * {y}")

    def vector_add(self, a, b):
        return [self.plus(x, y) for x, y in zip(a, b)]

    def sum(self, terms):
        total = "0.0"
        for term in terms:
            total = self.plus(total, term)
        return total

    def vector_dot(self, a, b):
        return self.sum(self.times(x, y) for x, y in zip(a, b))

    def vector_cross(self, a, b):
        return [self.minus(self.times(a[(k + 1) % 3], b[(k + 2) % 3]),
                           self.times(a[(k + 2) % 3], b[(k + 1) % 3])) for k in range(3)]

    def vector_apply(self, I, a):
        return [self.vector_dot(row, a) for row in I]

    def add(self, a, b):
        return [self.vector_add(x, y) for x, y in zip(a, b)]

    def sub(self, a, b):
        return [[self.minus(x, y) for x, y in zip(u, w)] for u, w in zip(a, b)]

    def scale(self, a, s):
        s = [repr(s)] * len(a) if isinstance(s, float) else s
        return [[self.times(x, k) for x in u] for u, k in zip(a, s)]

    def dot(self, a, b):
        return [self.vector_dot(x, y) for x, y in zip(a, b)]

    def cross(self, a, b):
        return [self.vector_cross(x, y) for x, y in zip(a, b)]

    def apply(self, I, a):
        return [self.vector_apply(M, x) for M, x in zip(I, a)]

    def cumsum(self, a):
        total, sums = self.zero, []
        for x in a:
            total = self.vector_add(total, x)
            sums.append(total)
        return sums

    def rcumsum(self, a):
        return self.cumsum(a[::-1])[::-1]

    def shift(self, a, start=None):
        return [self.zero if start is None else start[0], *a[:-1]]

    def keep(self, mask, a):
        return [x if kept else self.zero for kept, x in zip(mask, a)]

    def select(self, mask, x, y):
        return [a if chosen else b for chosen, a, b in zip(mask, x, y)]

    def every(self, vector, links):
        return [vector] * len(links)


def constant(e, value, shape) -> list[str]:
    """e.param's names of a parameter, with "0.0" and "1.0" for its entries that are 0 or 1
    when it is one value for every variant (they fold away in `Scalars`)."""
    names = e.param(value, shape)
    value = np.asarray(value, dtype=float)
    if value.shape != tuple(shape):
        return names
    return [{0.0: "0.0", 1.0: "1.0"}.get(float(x), name) for x, name in zip(value.ravel(), names)]


def cholesky_solve(e, A, b) -> list[str]:
    """A^-1 b for a symmetric positive definite A (rows of names): A = L Lᵀ, then two
    triangular solves; the variant fails where a pivot is not positive."""
    n, v = len(A), Scalars(e)
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        pivot = A[j][j]
        for k in range(j):
            pivot = v.minus(pivot, v.times(L[j][k], L[j][k]))
        e.check(f"not {pivot} > 0.0")
        L[j][j] = e.let(f"math.sqrt({pivot})")
        for i in range(j + 1, n):
            entry = A[i][j]
            for k in range(j):
                entry = v.minus(entry, v.times(L[i][k], L[j][k]))
            L[i][j] = "0.0" if entry == "0.0" else e.let(f"{entry} / {L[j][j]}")
    y = []
    for i in range(n):
        entry = b[i]
        for k in range(i):
            entry = v.minus(entry, v.times(L[i][k], y[k]))
        y.append(e.let(f"{entry} / {L[i][i]}"))
    x = [None] * n
    for i in reversed(range(n)):
        entry = y[i]
        for k in range(i + 1, n):
            entry = v.minus(entry, v.times(L[k][i], x[k]))
        x[i] = e.let(f"{entry} / {L[i][i]}")
    return x


def names_of(e, swept: bool, value) -> list[str]:
    """A profile's value on scalars (blocksim.backends.emit): per variant where the profile
    is `swept` (a batched one's values all have the sweep's axes in front)."""
    shape = np.shape(value)
    return e.param(value, shape[len(e.batch):] if swept else shape)


class Expression:
    """An expression on names, made by the arithmetic that works on arrays: a shape function
    given an Expression writes its own formula as code for the fused engine."""

    def __init__(self, code: str):
        self.code = code

    def __str__(self) -> str:
        return self.code

    def _apply(self, operator: str, other, mirrored: bool = False) -> "Expression":
        a, b = (other, self) if mirrored else (self, other)
        return Expression(f"({a} {operator} {b})")

    def __add__(self, other): return self._apply("+", other)
    def __radd__(self, other): return self._apply("+", other, True)
    def __sub__(self, other): return self._apply("-", other)
    def __rsub__(self, other): return self._apply("-", other, True)
    def __mul__(self, other): return self._apply("*", other)
    def __rmul__(self, other): return self._apply("*", other, True)
    def __pow__(self, other): return self._apply("**", other)
