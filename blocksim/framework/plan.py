"""The execution plan of a built diagram: what every engine reads (blocksim.backends).

Made once per diagram (and per batch of variants): the steps in evaluation order, each with
its input and output slots and its state slice; the blocks of time alone (sources, and
stateless blocks fed by them only, none with a sample time), which the engines evaluate ahead
of the solver's loop, vectorised over its stage times; the path, the blocks the loop calls on
the way to a derivative; the sample hits (blocksim.simulation.hits); the initial state. And
the reference semantics of one evaluation on numpy arrays, `evaluate` and `derivative`, with
failures that name the block, the signal and the time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import BlockFailure, SimulationError
from ..simulation.hits import Hits, check_rates, nonfinite_hint
from .block import Signature, bound


@dataclass(frozen=True)
class Signal:
    """An output port's signal: its name `block.port`, its shape, and its slot in a run."""

    name: str
    block: str
    port: str
    shape: tuple[int, ...]
    slot: int


@dataclass(frozen=True)
class Step:
    """One block's place in the evaluation: its input and output slots, its state slice."""

    name: str
    block: Any
    u: dict
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]
    state: slice | None
    sig: Signature
    output: Any       # block.output, .derivative and .update, with the Signature where
    derivative: Any   # they ask
    update: Any


class Plan:
    """The steps of a diagram's blocks in order and what the engines need of them."""

    def __init__(self, blocks, order, signals, signatures, wires, sizes, batch=(), file=None,
                 lines=None):
        check_rates(blocks, file, lines)
        self.signals, self.batch, self.file = signals, tuple(batch), file
        slot = {(s.block, s.port): s.slot for s in signals}
        feeds = {(w.target, w.target_port): (w.source, slot[(w.source, w.source_port)])
                 for w in wires}
        offset, states, steps, timed = 0, [], [], set()
        for name in order:
            block, size = blocks[name], sizes[name]
            state = slice(offset, offset + size) if size else None
            offset += size
            if size:
                initial = np.asarray(block.initial_state(), dtype=float)
                states.append(np.broadcast_to(initial, self.batch + (size,)))
            elif block.sample_time is None and all(feeds[(name, p.name)][0] in timed
                                                   for p in block.inputs):
                timed.add(name)
            sig = signatures[name]
            steps.append(Step(name, block, {},
                              tuple((p.name, feeds[(name, p.name)][1]) for p in block.inputs),
                              tuple((p.name, slot[(name, p.name)]) for p in block.outputs),
                              state, sig, bound(block.output, sig), bound(block.derivative, sig),
                              bound(block.update, sig)))
        self.steps = tuple(steps)
        self.by_name = {s.name: s for s in steps}
        self.stateful = tuple(s for s in steps if s.state is not None)
        self.timed = tuple(s for s in steps if s.name in timed)
        self.computed = tuple(s for s in steps if s.block.sample_time is None)  # the rest hold
        self.hits = Hits(self.steps, self.batch, len(signals), self.failure, file, lines)
        need = {k for s in self.stateful for port, k in s.inputs
                if port not in s.block.event_inputs}  # rule 15: those the events read alone
        path = []
        for step in reversed(self.computed):
            if step.name not in timed and any(k in need for _, k in step.outputs):
                path.append(step)
                need.update(k for _, k in step.inputs)
        self.path = tuple(reversed(path))
        self.events_of = {s.name: tuple(bound(s.block.events, s.sig)()) for s in self.computed}
        self.event_steps = tuple(s for s in self.computed if self.events_of[s.name])  # rule 15
        read = {k for s in self.event_steps for _, k in s.inputs}
        guard_path = []
        for step in reversed(self.computed):
            if any(k in read for _, k in step.outputs):
                guard_path.append(step)
                read.update(k for _, k in step.inputs)
        self.guard_path = tuple(reversed(guard_path))  # what the event functions read
        self.held_read = tuple(k for k in self.hits.columns if k in need)
        self.looked_up = tuple(k for s in self.timed for _, k in s.outputs if k in need)
        self.timed_slots = {k for s in self.timed for _, k in s.outputs}
        self.path_slots = {k for s in self.path for _, k in s.outputs}
        self.x0 = (np.ascontiguousarray(np.concatenate(states, axis=-1)) if states else
                   np.zeros(self.batch + (0,)))  # C order: numpy mixes orders slowly

    def breakpoints(self, grid) -> np.ndarray:
        """The blocks' breakpoints inside the run (rule 14), sorted, each once. One an ulp off
        a sample time is kept where it is (a step of an ulp costs nothing), so the step ends
        exactly where the block switches."""
        t_final = float(grid[-1])
        times = [float(b) for s in self.computed for b in np.ravel(s.block.breakpoints(t_final))]
        return np.array(sorted({b for b in times if 0.0 < b < t_final}), dtype=float)  # (np.unique
        # imports numpy.ma: 18 ms of a start)

    def evaluate(self, t, x, values, checked=False, steps=None) -> None:
        """The outputs at (t, x) into `values`, in order, of `steps` (by default every block
        without a sample time: `values` holds the others' held outputs); failures name block,
        signal and time."""
        for step in self.computed if steps is None else steps:
            u = step.u
            for port, k in step.inputs:
                if port not in step.block.event_inputs:  # rule 15: the rest not computed
                    u[port] = values[k]
            try:
                out = step.output(t, None if step.state is None else x[..., step.state], u)
            except Exception as exc:
                raise self.failure(exc, step, t) from None
            for port, k in step.outputs:
                values[k] = out[port]
                if checked and not np.isfinite(out[port]).all():
                    raise SimulationError(f"block '{step.name}' ({step.block.type_name}): "
                                          f"signal '{step.name}.{port}' is not finite",
                                          block=step.name, port=port, time=float(np.max(t)),
                                          hint=nonfinite_hint(u))

    def derivative(self, t, x, values, checked=False):
        """dx/dt at (t, x), the blocks' inputs read from `values` (evaluated before)."""
        parts = []
        for step in self.stateful:
            u = step.u
            for port, k in step.inputs:
                if port not in step.block.event_inputs:  # rule 15: the rest not computed
                    u[port] = values[k]
            try:
                parts.append(step.derivative(t, x[..., step.state], u))
            except Exception as exc:
                raise self.failure(exc, step, t) from None
        if checked:
            for step, part in zip(self.stateful, parts):
                if not np.isfinite(part).all():
                    raise SimulationError(f"block '{step.name}' ({step.block.type_name}): "
                                          "its derivative is not finite",
                                          block=step.name, time=float(np.max(t)),
                                          hint=nonfinite_hint(step.u))
        return parts[0] if len(parts) == 1 else joined(parts)

    def failure(self, exc, step, t) -> SimulationError:
        """The error of `step` at t, naming its block."""
        where = f"block '{step.name}' ({step.block.type_name})"
        if isinstance(exc, SimulationError):
            exc.message = f"{where}: {exc.message}"
            exc.block, exc.time = step.name, float(np.max(t))
            return exc
        return BlockFailure(f"{where} failed: {type(exc).__name__}: {exc}", block=step.name,
                            time=float(np.max(t)))

    def blame_state(self, error: SimulationError) -> SimulationError:
        """Name the block whose state a solver step made non-finite (no block output was)."""
        state = getattr(error, "state", None)
        if state is None or error.block is not None:
            return error
        bad = int(np.argmax(~np.isfinite(np.reshape(state, (-1, state.shape[-1]))).any(axis=0)))
        step = next(s for s in self.stateful if s.state.start <= bad < s.state.stop)
        error.message = f"block '{step.name}' ({step.block.type_name}): its state became non-finite"
        error.block = step.name
        error.hint = ("every block output of the step before was finite: the solution grows "
                      "without bound, or dt is too long for the loop")
        return error


def call_lines(n: int, step, given, result: str | None = None, state: str | None = None):
    """The generated lines (in a `try:`) of step n's call in a straight line of block calls,
    as the engines write them (slot numbers and port names only): `call{n}` on the state
    `x[..., state{n}]` (or `state`) and the inputs `given` (port, slot), its outputs into
    s<slot>, or its value into `result`."""
    if state is None:
        state = "None" if step.state is None else f"x[..., state{n}]"
    u = "{" + ", ".join(f"{port!r}: s{k}" for port, k in given) + "}"
    if result is not None:
        return [f"        n = {n}", f"        {result} = call{n}(t, {state}, {u})"]
    return [f"        n = {n}", f"        out = call{n}(t, {state}, {u})",
            *(f"        s{k} = out[{port!r}]" for port, k in step.outputs)]


def joined(parts) -> np.ndarray:
    """The blocks' derivatives side by side on the last axis, their batch axes broadcast."""
    leading = [np.shape(p)[:-1] for p in parts]
    if all(shape == leading[0] for shape in leading):  # most steps: nothing to broadcast
        return np.concatenate(parts, axis=-1)
    batch = np.broadcast_shapes(*leading)
    return np.concatenate([np.broadcast_to(p, batch + np.shape(p)[-1:]) for p in parts], axis=-1)
