"""Events in the fused engine: the diagram's event functions and actions as generated code,
and the numpy engine's search for a crossing (blocksim.solvers.events) on one variant.

A program with events (block rule 15) gets three more generated functions from the blocks'
fused forms (blocksim.backends.stage): guard(), the event functions at (t, x) into g[j];
act(), the state after the events F[j] (+1 rising, -1 falling, 0) into xn[j]; begin(), the
state at the start. blocksim.backends.search adds the numpy engine's search to them, on one
variant: each variant runs its own steps (variants, not stages, are what the threads share),
so a sweep locates every variant's events in one compiled pass. Every block of time alone on
the way is computed in the stage from its time, since a step cut at an event has stage times
no table holds.

What fires is written, variant by variant, into a record (t, column, +1 or -1) that the
caller drains after each compiled call. What the numpy engine would report (Zeno behaviour,
a record too long, a non-finite state) makes the variant fail, and the numpy engine runs the
diagram again to say so exactly. A variant that a terminal event stopped keeps its state;
its samples after the stop are NaN (as the numpy engine's batched pass leaves them).
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..framework.events import DIRECTION
from .numpy import chunk
from .search import search
from .stage import elements

RECORD_BYTES = 1 << 25  # at most this for the records of one compiled call, all variants
CALL = "j, r, t, x, W, Z, P, Q, T, U, S"  # what guard(), act() and begin() read


class Events:
    """The events of a fused program (blocksim.backends.fused.Program) that a fixed-step
    solver locates: `columns`, (step, declared event) for each event function, in order;
    `program.event_columns` gives each step's (declared index, column or -1)."""

    def __init__(self, program):
        plan = program.plan
        self.steps, self.columns, program.event_columns = [], [], {}
        for step in plan.event_steps:
            declared = plan.events_of[step.name]
            if not any(e.fixed_step for e in declared):
                continue
            self.steps.append(step)
            program.event_columns[step.name] = [
                (i, len(self.columns) + sum(d.fixed_step for d in declared[:i])
                 if e.fixed_step else -1) for i, e in enumerate(declared)]
            self.columns += [(step, e) for e in declared if e.fixed_step]
        self.width = len(self.columns)

    def __bool__(self) -> bool:
        return bool(self.columns)

    def functions(self, program, parts) -> list[str]:
        """guard(), act(), begin() from the blocks' fused forms (`parts(name, arguments)`
        makes a blocksim.backends.stage.Parts), then the search."""
        plan, code = program.plan, []
        path = [("out", s) for s in plan.guard_path]
        for name, more, kind in (("guard", "g", "guard"), ("act", "F, xn", "act"),
                                 ("begin", "xn", "begin")):
            writer = parts(name, f"{CALL}, {more}")
            body, = writer.write([path + [(kind, s) for s in self.steps]], cut=False)
            code += writer.function(body)
        directions = [DIRECTION[e.direction] for _, e in self.columns]
        terminal = [int(e.terminal) for _, e in self.columns]
        return code + [f"DIR = np.array({directions!r})", f"TERM = np.array({terminal!r})",
                       "", *search(program, self.width)]

    def staged(self, program) -> list:
        """With events, every block of time alone on the way computed in the stage from its
        time t (rule 12), since a step cut at an event has stage times no table holds; a
        DiagramError for one without a fused form."""
        plan, staged = program.plan, set()
        reads = {k for s in plan.path for _, k in s.inputs} | {
            k for s in plan.stateful for port, k in s.inputs if port not in s.block.event_inputs}
        for step in reversed(plan.timed):
            if any(k in reads for _, k in step.outputs):
                staged.add(step.name)
                reads.update(k for _, k in step.inputs)
        for step in plan.timed:
            if step.name in staged and not program.has_fused_form(step):
                raise program.unfused(step)
        return [s for s in plan.timed if s.name in staged]

    def stopped(self, program, traces, log, memory, stopped: float) -> int:
        """The samples of a run that a terminal event ended at `stopped`: a sweep's, those up
        to it (each variant's NaN after its own); a single run's, those before it and its last
        one there, computed by numpy from the state and held outputs it stopped with."""
        times = traces.times
        if program.plan.batch:
            return int(np.searchsorted(times, stopped, side="right"))
        count = int(np.searchsorted(times, stopped, side="left"))
        traces.times = np.append(times[:count], stopped)
        x, held = memory[0], memory[1]
        values = chunk(program.plan, traces.times[count:], x, program.logged, held=held)
        for s, value in zip(program.logged, values):
            start = program.logs[s.slot]
            log[count, 0, start:start + elements(s.shape)] = np.reshape(value, -1)
        return count + 1

    def memory(self, variants: int, max_events: int) -> list[np.ndarray]:
        """What run() keeps per variant from one call to the next: the side each function was
        last seen on, its last firing, the record and its length, the time of a stop."""
        rows = max(1, min(max_events + 1, RECORD_BYTES // (24 * variants)))
        return [np.ones((variants, self.width)), np.full((variants, self.width), -np.inf),
                np.zeros((variants, rows, 3)), np.zeros(variants, dtype=np.int64),
                np.full(variants, np.inf)]

    def drained(self, memory, records: list, batched: bool, max_events: int) -> None:
        """The events recorded by the last call appended to `records` ({"t", "block",
        "kind"}, "variant" in a sweep), in time order; their record emptied. More events than
        `max_events` in all is a SimulationError (the numpy engine then says it is Zeno)."""
        record, count = memory[2], memory[3]
        new = []
        for j in np.flatnonzero(count):
            for t, column, _ in record[j, :count[j]]:
                step, event = self.columns[int(column)]
                new.append({"t": float(t), "block": step.name, "kind": event.kind,
                            **({"variant": int(j)} if batched else {})})
        count[:] = 0
        records += sorted(new, key=lambda e: e["t"])
        if len(records) > max_events:
            raise SimulationError("more events than max_events")


__all__ = ["Events"]
