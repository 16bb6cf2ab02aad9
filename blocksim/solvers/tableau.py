"""Explicit Runge-Kutta methods as data: their Butcher tableaux, read by every engine.

The numpy loop (blocksim.solvers.fixed) and the fused engine's code generator
(blocksim.backends.fused) both take a step from the same numbers, in the same order of
operations, so their states agree to the last bit wherever their f does; the stage times
come from here too, for the signals of time alone evaluated ahead of the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    """Stage i evaluates k_i = f(t + c_i h, x + sum_j (a_ij h) k_j) (zero a_ij left out); the
    step is x + (h / scale) sum_i b_i k_i, b as whole weights over a common scale (RK4's
    1, 2, 2, 1 over 6) and left to right, as the method is usually written."""

    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    scale: float = 1.0

    @property
    def times(self) -> tuple[float, ...]:
        """The distinct stage offsets c, sorted: the rows of a step's stage-time table."""
        return tuple(sorted(set(self.c)))

    def row(self, stage: int) -> int:
        """The row of stage `stage` (from 0) in `times`."""
        return self.times.index(self.c[stage])

    def stage_times(self, grid, left=None) -> np.ndarray:
        """(steps, len(times)): t_k + c h_k for each step of `grid` and each distinct c; where
        `left` (a bool per step) the stage at c = 1 sees the left limit of the step's end."""
        t, h = grid[:-1], np.diff(grid)
        times = [t if c == 0 else t + c * h for c in self.times]
        if left is not None and 1.0 in self.times:
            end = self.times.index(1.0)
            times[end] = np.where(left, np.nextafter(grid[1:], -np.inf), times[end])
        return np.stack(times, axis=-1)

    def stages(self):
        """For each stage after the first: its c and its terms [(a_ij, j)], zeros left out."""
        return [(c, [(a, j) for j, a in enumerate(row) if a])
                for c, row in zip(self.c[1:], self.a[1:])]

    def weights(self):
        """The step's terms [(b_i, i)], zeros left out."""
        return [(b, i) for i, b in enumerate(self.b) if b]

    def step(self, f, t, x, h, k1, end=None):
        """x after one step of h from (t, x), k1 = f(t, x) given; `end`, the time its stage at
        c = 1 sees (the left limit of a breakpoint), t + h if None. t and h may be arrays of
        the batch's shape (each variant its own step: events)."""
        ks = [k1]
        hx = h if np.ndim(h) == 0 else np.asarray(h)[..., None]
        for c, terms in self.stages():
            y = x
            for a, j in terms:
                y = y + (a * hx) * ks[j]
            ks.append(f(end if c == 1 and end is not None else t + c * h, y))
        (first, i), *rest = self.weights()
        total = ks[i] if first == 1 else first * ks[i]
        for b, i in rest:
            total = total + (ks[i] if b == 1 else b * ks[i])
        return x + (hx if self.scale == 1 else hx / self.scale) * total

    def dense(self, x0, k0, x1, f1, h):
        """The step's dense output, x at theta (a share of h, one per variant or one): the
        line for a one-stage method (Euler's step is one), else the cubic Hermite
        interpolant through both ends and their slopes (f1() gives the end's)."""
        hx = h if np.ndim(h) == 0 else np.asarray(h)[..., None]
        if len(self.c) == 1:
            return lambda theta: x0 + (np.asarray(theta)[..., None] * hx) * k0
        k1 = f1()

        def at(theta):
            s = np.asarray(theta)[..., None]
            return ((1 + 2 * s) * (1 - s) ** 2 * x0 + s * s * (3 - 2 * s) * x1
                    + s * (1 - s) * hx * ((1 - s) * k0 - s * k1))
        return at


TABLEAUX = {
    "euler": Tableau(c=(0.0,), a=((),), b=(1.0,)),
    "rk4": Tableau(c=(0.0, 0.5, 0.5, 1.0), a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                   b=(1.0, 2.0, 2.0, 1.0), scale=6.0),
}
