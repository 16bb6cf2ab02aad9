"""Straight-line scalar code, as blocks write their fused forms (block rule 12).

A block's `fused` methods get an Emitter and the names of their inputs' and state's
elements (C order), and return their results as names made with `let`; `param` reads a
parameter from the arrays the compiled code is given (so one compiled module serves every
value of it, and the generated source holds no number of the diagram's), `check` makes the
variant fail where a condition holds (the numpy engine then runs it again to say why). The
code has no branches: a check and-s into `ok`, so a long diagram stays one straight line,
whose compile time grows with its length only. The helpers below write the small linear
algebra of the robot blocks on such names.
"""

from __future__ import annotations

import math

import numpy as np

ROUNDING = 4 * np.finfo(float).eps  # a 2 x 2 determinant this small against its terms is 0


class Emitter:
    """Collects a block's straight-line code: `let` names a value, `param` reads an array."""

    def __init__(self, batch: tuple[int, ...]):
        self.batch = batch
        self.lines: list[str] = []
        self.shared: list[np.ndarray] = []   # flat parameters of all variants, read as P[e]
        self.swept: list[np.ndarray] = []    # (variants, size) each, read as Q[j, e]
        self._given: dict[int, tuple] = {}   # id of a parameter -> (it, its array, offset, size)
        self._seen: dict[str, str] = {}      # expression -> its name: a common subexpression once
        self._count = 0

    def let(self, expression: str) -> str:
        """A local name holding `expression` (the same one when it was given before)."""
        if expression not in self._seen:
            name = f"v{self._count}"
            self._count += 1
            self.lines.append(f"{name} = {expression}")
            self._seen[expression] = name
        return self._seen[expression]

    def param(self, value, shape: tuple[int, ...]) -> list[str]:
        """The elements (C order) of a parameter of `shape`, per variant when it has the batch
        axes in front; the compiled code reads them from an array, so one module serves all
        values."""
        given = self._given.get(id(value))
        if given is None or given[0] is not value:  # one robot's links, read by two blocks once
            original, value = value, np.asarray(value, dtype=float)
            size = max(1, math.prod(shape))
            if value.shape == tuple(shape):
                given = (original, "P[", sum(map(np.size, self.shared)), size)
                self.shared.append(value.reshape(-1))
            elif self.batch and value.shape == self.batch + tuple(shape):
                given = (original, "Q[j, ", sum(v.shape[1] for v in self.swept), size)
                self.swept.append(value.reshape(math.prod(self.batch), -1))
            else:
                raise ValueError(f"parameter of shape {value.shape} is not {shape} or batched")
            self._given[id(original)] = given
        _, array, offset, size = given
        return [self.let(f"{array}{offset + e}]") for e in range(size)]

    def check(self, condition: str) -> None:
        """The variant fails (and the numpy engine runs it to say why) where `condition` holds."""
        self.lines.append(f"ok = ok & (not ({condition}))")

    def function(self) -> list[str]:
        """The lines so far, and a fresh start for the next function (parameters stay)."""
        lines, self.lines, self._seen = self.lines, [], {}
        return lines

    def arrays(self) -> dict[str, np.ndarray]:
        """The parameters as the compiled code reads them: P (shared) and Q (per variant)."""
        variants = math.prod(self.batch)
        return {"P": np.concatenate([np.zeros(0), *self.shared]),
                "Q": np.ascontiguousarray(np.concatenate(
                    [np.zeros((variants, 0)), *self.swept], axis=1))}


def dot(a, b) -> str:
    """The expression sum a_i b_i."""
    return " + ".join(f"{x} * {y}" for x, y in zip(a, b)) or "0.0"


def matvec(e: Emitter, rows, v) -> list[str]:
    return [e.let(dot(row, v)) for row in rows]


def transpose(rows):
    return [list(column) for column in zip(*rows)]


def matmul(e: Emitter, A, B) -> list[list[str]]:
    columns = transpose(B)
    return [[e.let(dot(row, column)) for column in columns] for row in A]


def solve(e: Emitter, A, b, singular: bool = False) -> list[str]:
    """A^-1 b for a square A of at most 3 rows, by its adjugate (Cramer's rule for 2 x 2, as
    the numpy blocks do); with `singular`, the variant fails where det A is 0, or for 2 x 2
    within rounding of 0 as blocks.robot._solve says."""
    n = len(A)
    if n == 1:
        det = A[0][0]
        x = [e.let(f"{b[0]} / {det}")]
    elif n == 2:
        (a11, a12), (a21, a22) = A
        diagonal, cross = e.let(f"{a11} * {a22}"), e.let(f"{a12} * {a21}")
        det = e.let(f"{diagonal} - {cross}")
        if singular:
            e.check(f"abs({det}) <= {float(ROUNDING)!r} * (abs({diagonal}) + abs({cross}))")
        x = [e.let(f"({a22} * {b[0]} - {a12} * {b[1]}) / {det}"),
             e.let(f"({a11} * {b[1]} - {a21} * {b[0]}) / {det}")]
    else:
        def cofactor(i, k):
            r, s = [m for m in range(3) if m != i], [m for m in range(3) if m != k]
            sign = "" if (i + k) % 2 == 0 else "-"
            return e.let(f"{sign}({A[r[0]][s[0]]} * {A[r[1]][s[1]]} - "
                         f"{A[r[0]][s[1]]} * {A[r[1]][s[0]]})")

        C = [[cofactor(i, k) for k in range(3)] for i in range(3)]
        det = e.let(dot(A[0], C[0]))
        x = [e.let(f"({dot([C[k][i] for k in range(3)], b)}) / {det}") for i in range(3)]
    if singular and n != 2:
        e.check(f"{det} == 0.0")
    return x


def reshaped(flat: list[str], shape: tuple[int, ...]):
    """A flat list of names as nested lists of `shape` (rows of a matrix)."""
    if len(shape) <= 1:
        return list(flat)
    size = math.prod(shape[1:])
    return [reshaped(flat[i * size:(i + 1) * size], shape[1:]) for i in range(shape[0])]
