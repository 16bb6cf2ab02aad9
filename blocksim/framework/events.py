"""A diagram's events as the solvers see them (blocksim.solvers.events.Crossings), and the
record of every event that fired.

The blocks that declare events (block rule 15) give their functions of (t, x, u); here they
are one vector (*batch, m), evaluated with the signals they read (the steps on their way,
the held outputs of the blocks with a sample time as the run holds them). Firing an event
asks its block for the state after it, from the state and inputs just before, and records
`{"t", "block", "kind"}` (and `"variant"`, the variant's index, in a sweep).
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..solvers.events import (EITHER, FALLING, MAX_PER_STEP, RISING, Stopped, crossed,
                              sides, zeno)
from .block import bound
from .plan import call_lines, joined

DIRECTION = {"rising": RISING, "falling": FALLING, "either": EITHER}


class Crossings:
    """The event functions of a plan's blocks for one run; `records`, what fired. `fixed`:
    for a fixed-step solver, which leaves out the events only adaptive ones locate."""

    def __init__(self, plan, held: list, tol: float, max_events: int, fixed: bool = True):
        self.plan, self.held, self.tol, self.max_events = plan, held, tol, max_events
        self.steps, self.chosen, self.columns, events, width = [], [], [], [], 0
        for step in plan.event_steps:
            declared = plan.events_of[step.name]
            chosen = [i for i, e in enumerate(declared) if e.fixed_step or not fixed]
            if chosen:
                self.steps.append(step)
                self.chosen.append((np.array(chosen), len(declared)))
                self.columns.append(slice(width, width + len(chosen)))
                events += [(step, declared[i]) for i in chosen]
                width += len(chosen)
        self.guards = [bound(s.block.guards, s.sig) for s in self.steps]
        self._guards = self._line() if self.steps else None
        self.actions = [bound(s.block.on_event, s.sig) for s in self.steps]
        self.starts = [bound(s.block.start, s.sig) for s in self.steps]
        self.directions = np.array([DIRECTION[e.direction] for _, e in events], dtype=np.int8)
        self.terminal = np.array([e.terminal for _, e in events], dtype=bool)
        self.names = [(s.name, e.kind) for s, e in events]
        self.every = [len(chosen) == count for chosen, count in self.chosen]  # none left out
        self.shape = plan.batch + (len(events),)
        self.records: list[dict] = []
        self.count = 0
        self.last = np.full(plan.batch + (len(events),), -np.inf)  # each one's last firing
        # a batch's variants that a terminal event ended: their state and functions held
        self.halted = np.full(plan.batch, np.inf)  # when, for each variant (inf: running)
        self._held_x = self._held_g = None

    def __bool__(self) -> bool:
        return bool(self.steps)

    def _values(self, t, x) -> list:
        values = list(self.held)
        self.plan.evaluate(t, x, values, steps=self.plan.guard_path)
        return values

    def _call(self, method, step, t, x, values, *more):
        u = {port: values[k] for port, k in step.inputs}
        try:
            return method(t, None if step.state is None else x[..., step.state], u, *more)
        except SimulationError:
            raise
        except Exception as exc:
            raise self.plan.failure(exc, step, t) from None

    def _line(self):
        """The blocks' event functions at (t, x) as one generated straight line of calls,
        every block on their way first (blocksim.backends.numpy.loop_function's way: slot
        numbers and port names only): a step of the solver asks for them once."""
        plan, steps = self.plan, [*self.plan.guard_path, *self.steps]
        names = {"held": self.held, "steps": steps, "failure": plan.failure,
                 "SimulationError": SimulationError}
        produced = {k for step in plan.guard_path for _, k in step.outputs}
        read = sorted({k for step in steps for _, k in step.inputs} - produced)
        code = ["def line(t, x):", *(f"    s{k} = held[{k}]" for k in read),  # at their hits
                "    n = 0", "    try:"]
        for n, step in enumerate(steps):
            guard = n >= len(plan.guard_path)
            names[f"call{n}"] = self.guards[n - len(plan.guard_path)] if guard else step.output
            names[f"state{n}"] = step.state
            given = step.inputs if guard else tuple(  # rules 5 and 15, as the loop's
                (p, k) for p, k in step.inputs if p not in step.block.event_inputs
            ) if step.block.feedthrough else ()
            code += call_lines(n, step, given, f"g{n}" if guard else None)
        code += ["    except SimulationError as exc:",  # a block's own: named by failure
                 f"        if n >= {len(plan.guard_path)}:",
                 "            raise",
                 "        raise failure(exc, steps[n], t) from None",
                 "    except Exception as exc:",
                 "        raise failure(exc, steps[n], t) from None",
                 "    return [" + ", ".join(f"g{n}" for n in range(len(plan.guard_path),
                                                                  len(steps))) + "]"]
        exec(compile("\n".join(code), f"<events of {plan.file}>", "exec"), names)
        return names["line"]

    def g(self, t, x) -> np.ndarray:
        """The event functions at (t, x), (*batch, m)."""
        parts = self._guards(t, x)
        parts = [part if every else part[..., chosen]
                 for part, (chosen, count), every in zip(parts, self.chosen, self.every)]
        g = parts[0] if len(parts) == 1 else joined(parts)
        g = g if np.shape(g) == self.shape else np.broadcast_to(g, self.shape)
        return g if self._held_g is None else np.where(self._stopped[..., None], self._held_g, g)

    @property
    def _stopped(self):
        return self.halted < np.inf

    def hold(self, x):
        """x with the halted variants' states as they were when they stopped."""
        return x if self._held_x is None else np.where(self._stopped[..., None], self._held_x, x)

    def start(self, t: float, x):
        """The state at the start (rule 15's `start`) and the side of each event function."""
        values = self._values(t, x)
        x = np.array(x)
        for begin, step in zip(self.starts, self.steps):
            if step.state is not None:
                x[..., step.state] = self._call(begin, step, t, x, values)
        g = self.g(t, x)
        return x, np.where(g > 0, 1.0, -1.0)

    def fire(self, t, x, fired, side):
        """The state after the events `fired` (*batch, m) at t (a float, or one per variant),
        their functions now on `side`; Stopped when a terminal one fired (in a batch, once
        every variant has: one that stops before the rest is held, `halted` says when)."""
        crossing = np.where(fired, side, 0).astype(np.int8)  # +1 rising, -1 falling, 0
        close = fired & (np.asarray(t)[..., None] - self.last <= self.tol)
        if close.any():  # it fires again before the solver can tell the two apart
            raise zeno(f"its events come closer than event_tol = {self.tol:g} s",
                       t, self.culprit(close))
        self.last = np.where(fired, np.asarray(t, dtype=float)[..., None], self.last)
        values = self._values(t, x)
        x = np.array(x)
        for action, step, columns, (chosen, count) in zip(self.actions, self.steps,
                                                          self.columns, self.chosen):
            mask = fired[..., columns]
            if not mask.any():
                continue
            self._record(t, step, mask, chosen)
            if step.state is not None:
                whole = np.zeros(np.shape(mask)[:-1] + (count,), dtype=np.int8)
                whole[..., chosen] = crossing[..., columns]
                x[..., step.state] = self._call(action, step, t, x, values, whole)
        ending = (fired & self.terminal).any(axis=-1)
        if not ending.any():
            return x
        if not self.plan.batch:
            raise Stopped(float(t), x)
        # a variant that stops keeps its state, and its functions their sides: no more events
        self.halted = np.where(ending & ~self._stopped, t, self.halted)
        stopped = self._stopped[..., None]
        self._held_x = np.where(stopped, x, 0.0) if self._held_x is None else np.where(
            ending[..., None], x, self._held_x)
        self._held_g = np.where(stopped, side, 0.0) if self._held_g is None else np.where(
            ending[..., None], side, self._held_g)
        if self._stopped.all():
            raise Stopped(float(np.max(self.halted)), x)
        return x

    def at(self, t, x, ref, just=None, rate=None):
        """The events whose functions crossed at t itself (f jumped there, or an event's
        action made them cross), fired until none does: the state and the sides. `just`: the
        events located and fired at t, whose functions are about zero there: their sides are
        where they head, a step of `tol` on (`rate`, f(t, x), says where to), so that a
        function that turns back within the next step (a ball's next bounce) is seen to
        cross again; one that rests on zero (a clamped state) keeps the side it crossed to."""
        for _ in range(MAX_PER_STEP):
            g = self.g(t, x)
            fired, side = crossed(ref, g, self.directions)
            if just is not None:
                heading = 0.0 if rate is None else self.g(t + self.tol, x + self.tol * rate) - g
                side = np.where(just, sides(heading, ref), side)
                fired, just = fired & ~just, None
            if not fired.any():
                return x, side
            x, ref = self.fire(t, x, fired, side), side
        raise zeno(f"{MAX_PER_STEP} events without time moving on", t, self.culprit(fired))

    def culprit(self, fired) -> str | None:
        """The block of the first event in `fired`."""
        columns = np.flatnonzero(np.reshape(fired, (-1, len(self.names))).any(axis=0))
        return self.names[columns[0]][0] if len(columns) else None

    def _record(self, t, step, mask, chosen) -> None:
        declared = self.plan.events_of[step.name]
        kinds = [declared[i].kind for i in chosen]
        times = np.broadcast_to(t, np.shape(mask)[:-1])
        for index in zip(*np.nonzero(mask)):
            *variant, event = index
            record = {"t": float(times[tuple(variant)]), "block": step.name, "kind": kinds[event]}
            if self.plan.batch:
                record["variant"] = int(np.ravel_multi_index(tuple(variant), self.plan.batch))
            self.records.append(record)
        self.count += int(np.count_nonzero(mask))
        if self.count > self.max_events:
            raise SimulationError(f"block '{step.name}': Zeno behaviour: more than "
                                  f"{self.max_events} events by t = {float(np.max(t)):.10g} s",
                                  block=step.name, time=float(np.max(t)),
                                  hint="raise max_events under simulation: if they are real, or "
                                       "end the run with a Stop")
