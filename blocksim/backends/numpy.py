"""The numpy engine, the reference: the solver's loop calls block math on arrays.

The blocks of time alone are evaluated ahead of the loop for a window of the solver's stage
times at once (block rule 9) and looked up in it; the loop calls only the blocks on the way
to a derivative, as one generated straight line of calls, and reads the held outputs of the
blocks with a sample time, which change only at their hits (blocksim.simulation.hits). Every
wire's trace comes after the loop, from the states and held outputs at the sample instants,
in one vectorised evaluation per chunk of samples (a batched run keeps the loop's own values).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import solvers
from ..errors import Interrupted, SimulationError
from ..framework.events import Crossings
from ..framework.plan import call_lines, joined
from ..simulation.divergence import Watch
from ..simulation.result import Result
from ..simulation.traces import Traces

ELEMENTS = 1 << 16  # floats per signal in one vectorised evaluation: bounds the temporaries,
                    # and keeps them in cache (a larger one is slower)


def run(diagram, settings, traces: Traces, progress=None) -> Result:
    """Fill `traces` by the solver's loop on numpy arrays; SimulationError (with `.partial`,
    the traces up to the failure) when the run fails."""
    plan, grid = diagram.plan, settings.grid()
    fixed = settings.solver in solvers.FIXED_STEP
    states = np.empty((len(traces.times),) + plan.x0.shape)
    held = np.empty((len(traces.times),) + plan.batch + (plan.hits.width,))
    memory = None  # the held outputs and discrete states (simulation.hits.Memory)
    kept, every, last = [0], settings.log_every, len(grid) - 1
    values: list = [None] * len(plan.signals)
    # A batched fixed-step run keeps the values its loop computed at the samples: evaluating
    # the diagram again for every variant would cost a quarter of the loop. A single run
    # keeps only the states and evaluates every signal after the loop, vectorised over the
    # samples: that costs a few per cent of the loop, and memory stays bounded on long runs
    # (holding the loop's own small arrays would cost ~100 bytes per signal per sample).
    taken = ({s.slot: [] for s in traces.signals if s.slot in plan.path_slots}
             if plan.batch and fixed else {})
    holding = plan.hits.width > 0
    watch = Watch(plan)

    def observe(k, t, x):
        if k % every == 0:
            states[kept[0]] = x
            if holding:
                held[kept[0]] = memory.held
            kept[0] += 1
            if k < last:  # the last sample comes after the last evaluation
                for slot, column in taken.items():
                    column.append(values[slot])
            if fixed:  # an adaptive solver's growth is the solution's: it says so itself
                watch.check(k, t, x)
        if progress is not None:
            progress(k, last)

    def f_checked(t, x):
        scratch = list(memory.values)
        plan.evaluate(t, x, scratch, checked=True)
        return plan.derivative(t, x, scratch, checked=True)

    def jump(event, t, x):
        plan.hits.jump(memory, event, t, x)

    started = time.perf_counter()
    error, looped, crossings, stopped = None, False, None, None
    with np.errstate(all="ignore"):
        try:
            memory = plan.hits.start()
            if not plan.x0.size and not plan.hits.sampled and not plan.event_steps:
                kept[0] = len(traces.times)
            else:
                breaks = plan.breakpoints(grid)
                f = (loop_function(plan, settings.solver, grid, values, taken, memory.values,
                                   breaks) if plan.stateful else _still)
                hits = plan.hits.schedule(settings.dt, grid)
                crossings = Crossings(plan, memory.values, settings.event_tol,
                                      settings.max_events, fixed) if plan.event_steps else None
                try:
                    if fixed:
                        solvers.fixed_step(settings.solver, f, plan.x0, grid, observe,
                                           f_checked, hits, jump, breaks, crossings or None)
                    else:
                        solvers.adaptive(settings.solver, f, plan.x0, grid, observe,
                                         settings.rtol, settings.atol, f_checked, hits, jump,
                                         breaks, crossings or None)
                except solvers.Stopped as stop:  # a terminal event: the last sample there
                    stopped = stop.t
                    if plan.batch:  # every variant has stopped: the samples stay the grid's
                        if kept[0] < len(traces.times) and traces.times[kept[0]] == stop.t:
                            states[kept[0]] = stop.x
                            if holding:
                                held[kept[0]] = memory.held
                            kept[0] += 1
                    else:  # the last sample at the stop
                        if not kept[0] or traces.times[kept[0] - 1] < stop.t:
                            traces.times = np.append(traces.times[:kept[0]], stop.t)
                            kept[0] += 1
                        states[kept[0] - 1] = stop.x
                        if holding:
                            held[kept[0] - 1] = memory.held
            looped = True
            record(plan, states, held, kept[0], traces, True, taken)
            if crossings is not None and plan.batch:
                blank_after(traces, crossings.halted)
        except SimulationError as exc:
            error = plan.blame_state(exc)
        except KeyboardInterrupt:
            error = Interrupted("interrupted", time=float(traces.times[kept[0] - 1])
                                if kept[0] else None)
        if error is not None and not looped:
            try:
                record(plan, states, held, kept[0], traces, False, taken)
            except SimulationError:
                pass  # the traces end where the recording failed; the first error stands
    result = Result(diagram, settings, traces, time.perf_counter() - started, error,
                    events=crossings.records if crossings is not None else (), stopped=stopped)
    if error is not None:
        error.partial = result
        raise error
    return result


def loop_function(plan, solver: str, grid, values: list, keep=(), held=(), breaks=()):
    """f(t, x) for the solver's loop: the signals of time alone looked up, the rest computed.

    Those signals are evaluated for a window of the solver's stage times at once (all of
    them when they fit in ELEMENTS floats each); a time off those (adaptive solvers)
    evaluates them where it is. The rest is one straight line of block calls, generated
    from the plan (slot numbers and port names; nothing of the diagram file is in it),
    so a step costs the block math and little else. The signals whose slots are in `keep`
    are left in `values` after each call; `held` is the list of held outputs by slot, which
    the hits change (blocksim.simulation.hits.Memory.values).
    """
    timed, looked_up, evaluate = plan.timed, plan.looked_up, plan.evaluate
    times = (solvers.stage_times(solver, grid, breaks) if solver in solvers.FIXED_STEP
             and looked_up else np.zeros(0))
    widest = max((math.prod(plan.signals[k].shape) for k in looked_up), default=1)
    window = max(1, ELEMENTS // (widest * max(1, math.prod(plan.batch))))
    ones = (1,) * len(plan.batch)
    tables: list = []
    rows: dict = {}  # stage time -> its row in `tables`, for the current window only

    def refill(t):
        """Tables for the window of stage times from t on; None when t is not one (or is
        one time per variant: an event's)."""
        if t.__class__ is not float:
            return None
        row = int(np.searchsorted(times, t))
        if row == len(times) or times[row] != t:
            return None
        scratch: list = [None] * len(plan.signals)
        part = times[row:row + window]
        evaluate(part.reshape((-1,) + ones), None, scratch, steps=timed)
        tables[:] = [scratch[k] for k in looked_up]
        rows.clear()
        rows.update(zip(part.tolist(), range(len(part))))
        return 0

    whole = slice(0, plan.x0.shape[-1])
    steps = plan.path + plan.stateful
    names = {"rows": rows, "values": values, "evaluate": evaluate, "timed": timed,
             "refill": refill, "tables": tables, "steps": steps, "held": held,
             "failure": plan.failure, "joined": joined}
    lookup = ["    i = rows.get(t) if t.__class__ is float else None",
              "    if i is None:",
              "        i = refill(t)",
              "    if i is None:",
              "        evaluate(t, x, values, steps=timed)",
              *(f"        s{k} = values[{k}]" for k in looked_up),
              "    else:",
              *(f"        s{k} = tables[{n}][i]" for n, k in enumerate(looked_up))]
    code = ["def f(t, x):",
            *(lookup if looked_up else []),
            *(f"    s{k} = held[{k}]" for k in plan.held_read),
            "    n = 0",
            "    try:"]
    for n, step in enumerate(steps):
        rate = n >= len(plan.path)
        names[f"call{n}"] = step.derivative if rate else step.output
        names[f"state{n}"] = step.state
        given = (tuple((p, k) for p, k in step.inputs if p not in step.block.event_inputs)
                 if rate else step.inputs if step.block.feedthrough else ())  # rules 15, 5
        code += call_lines(n, step, given, f"d{n}" if rate else None,
                           "x" if step.state == whole else None)
        if not rate:
            code += [f"        values[{k}] = s{k}" for _, k in step.outputs if k in keep]
    rates = [f"d{n}" for n in range(len(plan.path), len(steps))]
    code += ["    except Exception as exc:",
             "        raise failure(exc, steps[n], t) from None",
             f"    return {rates[0]}" if len(rates) == 1 else
             f"    return joined(({', '.join(rates)},))"]
    exec(compile("\n".join(code), f"<loop of {plan.file}>", "exec"), names)
    return names["f"]


def chunk(plan, t, x, signals, taken=None, held=None) -> list[np.ndarray]:
    """The `signals` at sample times `t` from the states `x` and the held outputs `held`
    (Memory.held at each) there, one vectorised pass; `taken`: {slot: the loop's own
    values at these samples}, for the signals it has."""
    shape = (len(t),) + plan.batch
    taken = taken or {}
    values: list = [None] * len(plan.signals)
    if held is not None:
        for k, (columns, own) in plan.hits.columns.items():
            values[k] = held[..., columns].reshape(shape + own)
    rest = {s.slot for s in signals if s.slot not in taken and values[s.slot] is None}
    if rest:
        steps = plan.timed if rest <= plan.timed_slots else None
        plan.evaluate(t.reshape(shape[:1] + (1,) * len(plan.batch)), x, values, steps=steps)
    columns = []
    for s in signals:
        value = np.stack(taken[s.slot]) if s.slot in taken else values[s.slot]
        try:
            columns.append(np.broadcast_to(value, shape + s.shape))
        except ValueError:
            raise SimulationError(
                f"block '{s.block}' ({plan.by_name[s.block].block.type_name}): output "
                f"'{s.port}' has shape {np.shape(value)} for {len(t)} samples of shape "
                f"{plan.batch + s.shape}", block=s.block, port=s.port, time=float(t[-1]),
                hint="block math must broadcast over leading axes (block rule 9)") from None
    return columns


def record(plan, states, held, count: int, traces: Traces, check: bool, taken=None) -> None:
    """The kept signals at the first `count` samples into `traces`, chunk by chunk, from
    the `states` and `held` outputs there; `taken`: {slot: list of the loop's values},
    one per sample from the first on.

    When a chunk fails, its samples are taken one by one, so the error names the first
    instant at which it fails and the traces end just before it.
    """
    widest = max((math.prod(s.shape) for s in plan.signals), default=1)
    rows = max(1, ELEMENTS // (widest * max(1, math.prod(plan.batch))))
    times = traces.times
    kept = min((len(v) for v in taken.values()), default=0) if taken else 0
    starts = sorted({*range(traces.count, count, rows),
                     *([kept] if traces.count < kept < count else [])})
    for start, stop in zip(starts, starts[1:] + [count]):
        loop = {k: v[start:stop] for k, v in taken.items()} if stop <= kept else None
        try:
            traces.extend(chunk(plan, times[start:stop], states[start:stop], traces.signals,
                                loop, held[start:stop]), check)
        except SimulationError:
            if traces.count > start or stop - start == 1:
                raise
            for j in range(start, stop):
                traces.extend(chunk(plan, times[j:j + 1], states[j:j + 1], traces.signals,
                                    None, held[j:j + 1]), check)


def blank_after(traces, halted) -> None:
    """NaN in each variant's traces after the time a terminal event ended it (as its own run
    would end there: a sweep's traces stay on the grid)."""
    after = traces.times[:traces.count, None] > np.reshape(halted, (1, -1))
    if after.any():
        for array in traces.arrays:
            shaped = array[:traces.count].reshape(after.shape + (-1,))
            shaped[after] = np.nan


def _still(t, x):
    """dx/dt of an empty state: a diagram whose only memory is discrete steps on the grid."""
    return x
