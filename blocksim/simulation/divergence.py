"""Divergence: a run whose state blows up stops with exit 1 while the state is still finite.

A solver step too long for the loop (RK4 at h lambda < -2.79, Euler at < -2) multiplies the
error by a fixed factor every step: the state grows geometrically until it overflows, or
until the arm's nonlinearity bends it back to huge but finite values (computed torque at
Kp = 1e7, Kd = 1e4 and dt = 1 ms reaches |q| ~ 1e47 and ends "done"). The bound is relative
to each block's state's own scale, never an absolute number:

    a block's state has diverged at sample k when its largest component |x|
    - exceeds BOUND times its scale, the largest of 1 and |x0| (its initial state), and
    - has grown at least GROWTH-fold per step over each of the last RUN samples.

Both must hold, so a state that is large by its nature (an integrator of a ramp over a long
run) or that grows as physics says it does (an unstable plant at an accurate dt, growing
e^(lambda dt) < 2 per step) never trips it. Fixed-step solvers only: an adaptive one
controls its error, so a state growing there is the solution's, and the solver says so when
it overflows. Each engine checks the samples it keeps: the numpy engine its states (`Watch`),
the fused one its logged signals (`SignalWatch`); a trip there hands the run to the numpy
engine, which names the state.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..errors import SimulationError
from .states import state_names

BOUND = 1e6   # times the state's scale (the message says 1e6)
GROWTH = 2.0  # fold per step, at least
RUN = 3       # consecutive samples of such growth

HINT = ("the solver's step is too long for this loop: give a smaller dt (--dt), or a stiff "
        "solver (solver: bdf or radau)")


def tripped(ks, sizes, scale) -> np.ndarray:
    """Which columns diverged at each sample from the RUN-th on: `ks` the samples' steps since
    t = 0 (increasing), `sizes` their |x| (len(ks), *columns), `scale` BOUND times the scale."""
    steps = np.diff(np.asarray(ks, dtype=float)).reshape((-1,) + (1,) * (sizes.ndim - 1))
    grew = sizes[1:] >= sizes[:-1] * GROWTH ** steps
    run = np.lib.stride_tricks.sliding_window_view(grew, RUN, axis=0).all(axis=-1)
    return run & (sizes[RUN:] > scale)


class Watch:
    """The rule on the numpy engine's states, one column per stateful block; `check` raises.
    Most samples cost one reduction: below the lowest bound nothing can have diverged."""

    def __init__(self, plan):
        self.plan = plan
        self.starts = [s.state.start for s in plan.stateful]
        self.scale = BOUND * np.maximum(1.0, self._size(plan.x0)) if self.starts else None
        self.low = float(self.scale.min()) if self.starts else np.inf
        self.recent = deque([(0, plan.x0)], maxlen=RUN + 1)  # (step, state): the solvers
                                                              # never write into a state

    def _size(self, x) -> np.ndarray:
        return np.maximum.reduceat(np.abs(np.asarray(x, dtype=float)), self.starts, axis=-1)

    def check(self, k: int, t: float, x) -> None:
        """SimulationError naming the block, its state component and t when x diverged."""
        if k == 0:
            return
        self.recent.append((k, x))
        if len(self.recent) <= RUN or not np.abs(x).max(initial=0.0) > self.low:
            return
        ks = [step for step, _ in self.recent]
        diverged = tripped(ks, np.stack([self._size(y) for _, y in self.recent]), self.scale)[0]
        if not diverged.any():
            return
        column = int(np.argmax(diverged.reshape(-1, diverged.shape[-1]).any(axis=0)))
        step = self.plan.stateful[column]
        part = np.abs(np.reshape(x, (-1, x.shape[-1]))[:, step.state])
        component = step.state.start + int(np.argmax(part.max(axis=0)))
        name = state_names(self.plan)[component]
        scale = self.scale.reshape(-1, len(self.starts))[:, column].max() / BOUND
        raise SimulationError(
            f"block '{step.name}' ({step.block.type_name}): its state {name} diverges "
            f"(|{name}| = {part.max():.3g}, over 1e6 times its scale {scale:.3g}, "
            f"at least doubling at each of the last {RUN} steps)",
            block=step.name, time=float(t), hint=HINT)


class SignalWatch:
    """The rule on the fused engine's log, (samples, variants, elements), every element a
    column and its own scale; its samples `every` steps apart."""

    def __init__(self, every: int):
        self.every, self.scale, self.recent = every, None, None

    def check(self, rows: np.ndarray, first: int) -> int | None:
        """The first sample among `rows` (samples `first` on) at which an element diverged."""
        sizes = np.abs(rows)
        if not len(sizes):
            return None
        ks = self.every * np.arange(first, first + len(sizes))
        if self.recent is None:
            self.scale = BOUND * np.maximum(1.0, sizes[0])
        else:
            ks = np.concatenate([self.recent[0], ks])
            sizes = np.concatenate([self.recent[1], sizes])
        self.recent = ks[-RUN:], sizes[-RUN:]
        if len(ks) <= RUN:
            return None
        hit = tripped(ks, sizes, self.scale).reshape(len(ks) - RUN, -1).any(axis=1)
        return int(ks[RUN + int(np.argmax(hit))]) // self.every if hit.any() else None
