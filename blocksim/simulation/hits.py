"""Sample hits: when the blocks with a sample time compute, and what they hold in between.

A block with sample time T and offset t0 hits at t0 + k T. At a hit the blocks that hit
compute their outputs in the order of the signal flow, the blocks without a sample time on
their way computed too and the other blocks' held outputs read, so a chain of blocks at one
rate sees this hit's values; then those with discrete state update. Between hits their
outputs hold: the solver's loop reads them as constants, and a run records them at every
sample (`Memory.held`, one flat vector) for the traces. Before its first hit a block holds
zeros or, without feedthrough, its output at its initial discrete state.

The steps are a compiled diagram's (blocksim.framework.diagram), read duck-typed.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import DiagramError, SimulationError
from ..solvers import steps_in


@dataclass
class Memory:
    """One run's discrete part: `values`, the held output of each slot (None for the rest:
    the loop reads this list); `states`, each block's discrete state; `held`, the held
    outputs as one flat vector (*batch, width), written in place at each hit: the run
    copies it at every sample."""

    values: list
    states: dict
    held: np.ndarray


class Hits:
    """The sample hits of a diagram's steps: their schedule, and what a hit computes."""

    def __init__(self, steps, batch, count: int, failure, file=None, lines=None):
        self.steps, self.batch, self.count, self.failure = steps, batch, count, failure
        self.file, self.lines = file, lines or {}
        self.sampled = tuple(s for s in steps if s.block.sample_time is not None)
        self.rates = sorted({(s.block.sample_time, s.block.offset) for s in self.sampled})
        self.group = {s.name: self.rates.index((s.block.sample_time, s.block.offset))
                      for s in self.sampled}
        self.discrete = tuple(s for s in self.sampled if s.block.discrete_size)
        self.sizes = {s.name: np.shape(s.block.initial_discrete())[-1] for s in self.discrete}
        self.columns: dict[int, tuple[slice, tuple]] = {}  # slot -> its part of `held`, shape
        width = 0
        for step in self.sampled:
            for port, k in step.outputs:
                shape = step.sig.outputs[port]
                self.columns[k] = (slice(width, width + math.prod(shape)), shape)
                width += math.prod(shape)
        self.width = width
        self._plans: dict = {}

    def check_steps(self, dt: float) -> None:
        """DiagramError naming the first block whose sample time or offset is not a whole
        multiple of `dt`: a fixed-step solver must step onto every hit."""
        for step in self.sampled:
            block = step.block
            for key, value in (("sample_time", block.sample_time), ("offset", block.offset)):
                if steps_in(value, dt) is None:
                    valid = valid_dt([t for rate in self.rates for t in rate], dt)
                    raise DiagramError(
                        f"block '{step.name}' ({block.type_name}): {key} = {value:g} is not a "
                        f"whole multiple of dt = {dt:g}", file=self.file,
                        line=self.lines.get(step.name), block=step.name,
                        hint=f"a fixed-step solver steps onto every sample hit: use dt = "
                             f"{valid:.12g}, which divides every sample time and offset, or an "
                             "adaptive solver (rk45), which stops at each hit")

    def schedule(self, dt: float, grid):
        """The hits up to t_final, `(t, rates)` in order, `rates` the indices of the rates that
        hit at t (made as they are asked for: a long run has many)."""
        return _merged([_tagged(_times(T, t0, grid, dt), g)
                        for g, (T, t0) in enumerate(self.rates)])

    def lattice(self, dt: float, grid) -> tuple[np.ndarray, np.ndarray, int]:
        """Each rate as grid steps: its first hit's index, its stride; and the last index a
        hit may have (fixed-step solvers, check_steps passed)."""
        starts = np.array([steps_in(t0, dt) for _, t0 in self.rates], dtype=np.int64)
        strides = np.array([steps_in(T, dt) for T, _ in self.rates], dtype=np.int64)
        return starts, strides, _last_on_lattice(grid, dt)

    def start(self) -> Memory:
        """The memory before the first hit."""
        values: list = [None] * self.count
        states = {s.name: np.broadcast_to(np.asarray(s.block.initial_discrete(), dtype=float),
                                          self.batch + (self.sizes[s.name],))
                  for s in self.discrete}
        for step in self.sampled:
            out = {}
            if not step.block.feedthrough:
                try:
                    out = step.output(0.0, states.get(step.name), {})
                except Exception as exc:
                    raise self.failure(exc, step, 0.0) from None
            for port, k in step.outputs:
                values[k] = out.get(port, np.zeros(step.sig.outputs[port]))
        return Memory(values, states, self._pack(values))

    def jump(self, memory: Memory, event, t: float, x) -> None:
        """The hit of the rates `event` at t, continuous state x: memory updated in place."""
        calls, hitting, updates = self.plan(event)
        values = list(memory.values)
        for step, given in calls:
            state = x[..., step.state] if step.state is not None else memory.states.get(step.name)
            try:
                out = step.output(t, state, {port: values[k] for port, k in given})
            except Exception as exc:
                raise self.failure(exc, step, t) from None
            for port, k in step.outputs:
                values[k] = out[port]
        for step in updates:
            u = {port: values[k] for port, k in step.inputs}
            try:
                memory.states[step.name] = step.update(t, memory.states[step.name], u)
            except Exception as exc:
                raise self.failure(exc, step, t) from None
        for step in hitting:
            for port, k in step.outputs:
                value = values[k]
                if not np.isfinite(value).all():
                    u = {port: values[j] for port, j in step.inputs}
                    raise SimulationError(f"block '{step.name}' ({step.block.type_name}): "
                                          f"signal '{step.name}.{port}' is not finite",
                                          block=step.name, port=port, time=t,
                                          hint=nonfinite_hint(u))
                memory.values[k] = value
                columns, shape = self.columns[k]
                memory.held[..., columns] = np.reshape(value, np.shape(value)[
                    :np.ndim(value) - len(shape)] + (-1,))

    def plan(self, event):
        """What a hit of the rates `event` computes: the steps in order (the blocks that hit,
        and those without a sample time on their way), each with the inputs it is given (none
        without feedthrough); the blocks that hit; those of them with discrete state. Made
        once per combination of rates."""
        if event not in self._plans:
            hitting = [s for s in self.sampled if self.group[s.name] in event]
            names = {s.name for s in hitting}
            need = {k for s in hitting for _, k in s.inputs}
            chosen = []
            for step in reversed(self.steps):
                if step.name in names or (step.block.sample_time is None
                                          and any(k in need for _, k in step.outputs)):
                    given = step.inputs if step.block.feedthrough else ()
                    chosen.append((step, given))
                    need.update(k for _, k in given)
            self._plans[event] = (tuple(reversed(chosen)), tuple(hitting),
                                  tuple(s for s in hitting if s.block.discrete_size))
        return self._plans[event]

    def _pack(self, values) -> np.ndarray:
        """The held outputs as one flat vector (*batch, width), a new array."""
        parts = [np.broadcast_to(values[k], self.batch + shape).reshape(self.batch + (-1,))
                 for k, (_, shape) in self.columns.items()]
        return np.concatenate([np.zeros(self.batch + (0,)), *parts], axis=-1)


def check_rates(blocks, file=None, lines=None) -> None:
    """DiagramError for a block with continuous state and a sample time, or with discrete
    state and none (block rule 6)."""
    for name, block in blocks.items():
        if block.sample_time is not None and block.state_size:
            problem = "continuous state and a sample time"
            hint = "remove its sample_time, or use a discrete block (DiscreteIntegrator)"
        elif block.sample_time is None and block.discrete_size:
            problem, hint = "discrete state and no sample time", "give it a sample_time"
        else:
            continue
        raise DiagramError(f"block '{name}' ({block.type_name}) has {problem}", file=file,
                           line=(lines or {}).get(name), block=name, hint=hint)


def nonfinite_hint(u) -> str:
    """What to look at when a block's output is not finite, given its inputs `u`."""
    bad = [name for name, value in u.items() if not np.isfinite(value).all()]
    if bad:
        return f"its input {', '.join(repr(b) for b in bad)} was already not finite"
    return "check the block's parameters and the size of its inputs at that time"


def valid_dt(values, dt: float) -> float:
    """The step nearest `dt` of which every one of `values` is a whole multiple."""
    from fractions import Fraction  # here: only a diagram with sample times needs it
    unit = Fraction(0)
    for value in values:
        if value:
            part = Fraction(value).limit_denominator(10 ** 9)
            unit = Fraction(math.gcd(unit.numerator * part.denominator,
                                     part.numerator * unit.denominator),
                            unit.denominator * part.denominator)
    if not unit:
        return dt
    n = float(unit) / dt
    candidates = {max(1, math.floor(n)), max(1, math.ceil(n))}
    return min((float(unit / m) for m in candidates), key=lambda step: (abs(step - dt), step))


def _last_on_lattice(grid, dt: float) -> int:
    """The last grid index k with t_k = k dt (the last step is shorter when dt does not
    divide t_final)."""
    last = len(grid) - 1
    return last if steps_in(float(grid[last]), dt) is not None else last - 1


def _times(period: float, offset: float, grid, dt: float):
    """The hit times of one rate up to t_final: grid times where they fall on the grid (by
    index, exact on any run), else offset + m period, snapped to a grid time within
    rounding (so that sample shows the value after the hit)."""
    stride, start = steps_in(period, dt), steps_in(offset, dt)
    if stride and start is not None:
        yield from (float(grid[k]) for k in range(start, _last_on_lattice(grid, dt) + 1, stride))
        return
    last = len(grid) - 1
    for m in itertools.count():
        t = offset + m * period
        k = min(round(t / dt), last)
        if abs(float(grid[k]) - t) <= 1e-9 * dt:
            t = float(grid[k])
        if t > grid[last]:
            return
        yield t


def _tagged(times, tag):
    return ((t, tag) for t in times)


def _merged(streams):
    """(t, rates) for the distinct times of the tagged `streams`, each sorted, in order."""
    for t, group in itertools.groupby(heapq.merge(*streams), key=lambda pair: pair[0]):
        yield t, tuple(tag for _, tag in group)
