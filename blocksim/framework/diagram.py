"""Diagram: a checked, compiled block diagram that runs many times.

Building does all the work that can be done once: the evaluation order, every signal's
shape, the state layout, the bindings from ports to signal slots, and the run plan:
- the blocks of time alone (sources, and stateless blocks fed by them only) are evaluated
  ahead of the solver's loop, vectorised over the solver's stage times (block rule 6), and
  looked up in the loop;
- the loop calls only the blocks on the way to a derivative;
- every wire's trace comes after the loop, from the states at the sample instants, in one
  vectorised evaluation per chunk of samples (a batched run keeps the loop's own values).
A diagram may carry batch axes (`batch`, from a parameter sweep): its states and signals then
have them in front, `(*batch, *shape)`, and one pass runs every variant.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from .. import solvers
from ..errors import BlockFailure, DiagramError, Interrupted, SimulationError, suggest
from ..simulation.result import Result
from ..simulation.traces import Traces, check_memory
from ..solvers import Settings
from .block import Signature, bound
from .graph import block_order, check_loops, port_graph, signal_shapes

ELEMENTS = 1 << 16  # floats per signal in one vectorised evaluation: bounds the temporaries,
                    # and keeps them in cache (a larger one is slower)


@dataclass(frozen=True)
class Signal:
    """An output port's signal: its name `block.port`, its shape, and its slot in a run."""

    name: str
    block: str
    port: str
    shape: tuple[int, ...]
    slot: int


@dataclass(frozen=True)
class _Step:
    """One block's place in the evaluation: its input and output slots, its state slice."""

    name: str
    block: Any
    u: dict
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]
    state: slice | None
    sig: Signature
    output: Any       # block.output, and block.derivative, with the Signature where they ask
    derivative: Any


class Diagram:
    """A built diagram. Immutable: `run` never changes it, so one Diagram serves many runs."""

    batch: tuple[int, ...] = ()

    def __init__(self, built, overrides: Mapping[str, Any] | None = None, remake=None):
        """`built`: the checked parts (blocksim.files.build.Built); `remake(overrides)`: the same
        diagram made anew with other overrides, for `run(set=...)` (the file layer gives it)."""
        spec = built.spec
        self.spec = spec
        self._remake = remake
        self.file = spec.file
        self.title = spec.title
        self.description = spec.description
        self.overrides = dict(overrides or {})
        self.parameters = built.parameters
        self.parameters_used = built.used
        self.robots = built.robots
        self.blocks = built.blocks
        self.wires = tuple(built.wires)
        self.settings = Settings.from_mapping(dict(spec.simulation), spec.file,
                                              getattr(spec.simulation, "lines", {}))
        self.graph = port_graph(self.blocks, self.wires)
        check_loops(self.graph, spec.file)
        self.order = block_order(self.blocks, self.wires)
        lines = {name: b.line for name, b in spec.blocks.items()}
        shapes = signal_shapes(self.blocks, self.wires, self.order, spec.file, lines)
        self.signals = tuple(Signal(f"{name}.{port.name}", name, port.name,
                                    shapes[(name, port.name)], 0)
                             for name in self.order for port in self.blocks[name].outputs)
        self.signals = tuple(replace(s, slot=i) for i, s in enumerate(self.signals))
        feeds = {(w.target, w.target_port): shapes[(w.source, w.source_port)] for w in self.wires}
        self.signatures = {name: Signature({p.name: feeds[(name, p.name)] for p in block.inputs},
                                           {p.name: shapes[(name, p.name)] for p in block.outputs})
                           for name, block in self.blocks.items()}
        self._sizes = {name: self.blocks[name].state_size for name in self.order}
        self._compile()

    def batched(self, blocks: Mapping[str, Any], batch: tuple[int, ...], variants=()) -> "Diagram":
        """This diagram with `blocks` put in, each computing every variant of a batch at once.

        The blocks keep the ports, shapes and state sizes of the ones they replace; `batch` is
        the shape of the batch axes their parameters carry in front (see blocksim.sweep).
        `variants` holds each variant's own blocks, in C order over `batch`: adaptive solvers
        run those one by one (a shared step size would tie every variant's error to the rest).
        """
        other = copy.copy(self)
        other.blocks = {**self.blocks, **blocks}
        other.batch = tuple(batch)
        other._variants = tuple(variants)
        other._compile()
        return other

    def _compile(self) -> None:
        slot = {(s.block, s.port): s.slot for s in self.signals}
        feeds = {(w.target, w.target_port): (w.source, slot[(w.source, w.source_port)])
                 for w in self.wires}
        offset, states, steps, timed = 0, [], [], set()
        for name in self.order:
            block = self.blocks[name]
            size = self._sizes[name]
            state = slice(offset, offset + size) if size else None
            offset += size
            if size:
                initial = np.asarray(block.initial_state(), dtype=float)
                states.append(np.broadcast_to(initial, self.batch + (size,)))
            elif all(feeds[(name, p.name)][0] in timed for p in block.inputs):
                timed.add(name)
            sig = self.signatures[name]
            steps.append(_Step(name, block, {},
                               tuple((p.name, feeds[(name, p.name)][1]) for p in block.inputs),
                               tuple((p.name, slot[(name, p.name)]) for p in block.outputs),
                               state, sig, bound(block.output, sig), bound(block.derivative, sig)))
        self._steps = tuple(steps)
        self._plans: dict = {}  # the fused mode's, by solver and kept signals: of these blocks
        self._stateful = tuple(s for s in steps if s.state is not None)
        self._timed = tuple(s for s in steps if s.name in timed)
        need = {k for s in self._stateful for _, k in s.inputs}
        path = []
        for step in reversed(steps):
            if step.name not in timed and any(k in need for _, k in step.outputs):
                path.append(step)
                need.update(k for _, k in step.inputs)
        self._path = tuple(reversed(path))
        self._looked_up = tuple(k for s in self._timed for _, k in s.outputs if k in need)
        self._timed_slots = {k for s in self._timed for _, k in s.outputs}
        self._path_slots = {k for s in self._path for _, k in s.outputs}
        self.x0 = (np.ascontiguousarray(np.concatenate(states, axis=-1)) if states else
                   np.zeros(self.batch + (0,)))  # C order: numpy mixes orders slowly
        self.scopes = {name: [f"{w.source_signal}" for p in block.inputs for w in self.wires
                              if w.target == name and w.target_port == p.name]
                       for name, block in self.blocks.items() if "scope" in block.roles}

    def _evaluate(self, t, x, values, checked=False, steps=None):
        """All outputs at (t, x) into `values`, in order; failures name block, signal and time."""
        for step in self._steps if steps is None else steps:
            u = step.u
            for port, k in step.inputs:
                u[port] = values[k]
            try:
                out = step.output(t, None if step.state is None else x[..., step.state], u)
            except Exception as exc:
                raise self._failure(exc, step, t) from None
            for port, k in step.outputs:
                values[k] = out[port]
                if checked and not np.isfinite(out[port]).all():
                    raise SimulationError(f"block '{step.name}' ({step.block.type_name}): "
                                          f"signal '{step.name}.{port}' is not finite",
                                          block=step.name, port=port, time=float(np.max(t)),
                                          hint=_nonfinite_hint(step, u))

    def _derivative(self, t, x, values, checked=False):
        parts = []
        for step in self._stateful:
            u = step.u
            for port, k in step.inputs:
                u[port] = values[k]
            try:
                parts.append(step.derivative(t, x[..., step.state], u))
            except Exception as exc:
                raise self._failure(exc, step, t) from None
        if checked:
            for step, part in zip(self._stateful, parts):
                if not np.isfinite(part).all():
                    raise SimulationError(f"block '{step.name}' ({step.block.type_name}): "
                                          "its derivative is not finite",
                                          block=step.name, time=float(np.max(t)),
                                          hint=_nonfinite_hint(step, step.u))
        if len(parts) == 1:
            return parts[0]
        return _joined(parts)

    def _loop_function(self, solver: str, grid, values: list, keep=()):
        """f(t, x) for the solver's loop: the signals of time alone looked up, the rest computed.

        Those signals are evaluated for a window of the solver's stage times at once (all of
        them when they fit in ELEMENTS floats each); a time off those (adaptive solvers)
        evaluates them where it is. The rest is one straight line of block calls, generated
        from the plan (slot numbers and port names; nothing of the diagram file is in it),
        so a step costs the block math and little else. The signals whose slots are in `keep`
        are left in `values` after each call.
        """
        timed, looked_up, evaluate = self._timed, self._looked_up, self._evaluate
        times = (solvers.stage_times(solver, grid) if solver in solvers.FIXED_STEP and looked_up
                 else np.zeros(0))
        widest = max((math.prod(self.signals[k].shape) for k in looked_up), default=1)
        window = max(1, ELEMENTS // (widest * max(1, math.prod(self.batch))))
        ones = (1,) * len(self.batch)
        tables: list = []
        rows: dict = {}  # stage time -> its row in `tables`, for the current window only

        def refill(t):
            """Tables for the window of stage times from t on; None when t is not one."""
            row = int(np.searchsorted(times, t))
            if row == len(times) or times[row] != t:
                return None
            scratch: list = [None] * len(self.signals)
            part = times[row:row + window]
            evaluate(part.reshape((-1,) + ones), None, scratch, steps=timed)
            tables[:] = [scratch[k] for k in looked_up]
            rows.clear()
            rows.update(zip(part.tolist(), range(len(part))))
            return 0

        whole = slice(0, self.x0.shape[-1])
        steps = self._path + self._stateful
        names = {"rows": rows, "values": values, "evaluate": evaluate, "timed": timed,
                 "refill": refill, "tables": tables, "steps": steps,
                 "failure": self._failure, "joined": _joined}
        lookup = ["    i = rows.get(t)",
                  "    if i is None:",
                  "        i = refill(t)",
                  "    if i is None:",
                  "        evaluate(t, x, values, steps=timed)",
                  *(f"        s{k} = values[{k}]" for k in looked_up),
                  "    else:",
                  *(f"        s{k} = tables[{n}][i]" for n, k in enumerate(looked_up))]
        code = ["def f(t, x):",
                *(lookup if looked_up else []),
                "    n = 0",
                "    try:"]
        for n, step in enumerate(steps):
            rate = n >= len(self._path)
            call = f"{'rate' if rate else 'output'}{n}"
            names[call] = step.derivative if rate else step.output
            names[f"state{n}"] = step.state
            state = ("None" if step.state is None else "x" if step.state == whole
                     else f"x[..., state{n}]")
            given = step.inputs if rate or step.block.feedthrough else ()  # rule 4
            u = "{" + ", ".join(f"{port!r}: s{k}" for port, k in given) + "}"
            code.append(f"        n = {n}")
            if rate:
                code.append(f"        d{n} = {call}(t, {state}, {u})")
            else:
                code.append(f"        out = {call}(t, {state}, {u})")
                code += [f"        s{k} = out[{port!r}]" for port, k in step.outputs]
                code += [f"        values[{k}] = s{k}" for _, k in step.outputs if k in keep]
        rates = [f"d{n}" for n in range(len(self._path), len(steps))]
        code += ["    except Exception as exc:",
                 "        raise failure(exc, steps[n], t) from None",
                 f"    return {rates[0]}" if len(rates) == 1 else
                 f"    return joined(({', '.join(rates)},))"]
        exec(compile("\n".join(code), f"<loop of {self.file}>", "exec"), names)
        return names["f"]

    def _chunk(self, t, x, signals, taken=None) -> list[np.ndarray]:
        """The `signals` at sample times `t` from the states `x` there, one vectorised pass;
        `taken`: {slot: the loop's own values at these samples}, for the signals it has."""
        shape = (len(t),) + self.batch
        taken = taken or {}
        values: list = [None] * len(self.signals)
        rest = {s.slot for s in signals if s.slot not in taken}
        if rest:
            steps = self._timed if rest <= self._timed_slots else None
            self._evaluate(t.reshape(shape[:1] + (1,) * len(self.batch)), x, values, steps=steps)
        columns = []
        for s in signals:
            value = np.stack(taken[s.slot]) if s.slot in taken else values[s.slot]
            try:
                columns.append(np.broadcast_to(value, shape + s.shape))
            except ValueError:
                raise SimulationError(
                    f"block '{s.block}' ({self.blocks[s.block].type_name}): output '{s.port}' "
                    f"has shape {np.shape(value)} for {len(t)} samples of shape "
                    f"{self.batch + s.shape}", block=s.block, port=s.port, time=float(t[-1]),
                    hint="block math must broadcast over leading axes (block rule 6)") from None
        return columns

    def _record(self, states, count: int, traces: Traces, check: bool, taken=None) -> None:
        """The kept signals at the first `count` samples into `traces`, chunk by chunk;
        `taken`: {slot: list of the loop's values}, one per sample from the first on.

        When a chunk fails, its samples are taken one by one, so the error names the first
        instant at which it fails and the traces end just before it.
        """
        widest = max((math.prod(s.shape) for s in self.signals), default=1)
        rows = max(1, ELEMENTS // (widest * max(1, math.prod(self.batch))))
        times = traces.times
        kept = min((len(v) for v in taken.values()), default=0) if taken else 0
        starts = sorted({*range(traces.count, count, rows),
                         *([kept] if traces.count < kept < count else [])})
        for start, stop in zip(starts, starts[1:] + [count]):
            loop = {k: v[start:stop] for k, v in taken.items()} if stop <= kept else None
            try:
                traces.extend(self._chunk(times[start:stop], states[start:stop], traces.signals,
                                          loop), check)
            except SimulationError:
                if traces.count > start or stop - start == 1:
                    raise
                for j in range(start, stop):
                    traces.extend(self._chunk(times[j:j + 1], states[j:j + 1], traces.signals),
                                  check)

    def _failure(self, exc, step, t) -> SimulationError:
        where = f"block '{step.name}' ({step.block.type_name})"
        if isinstance(exc, SimulationError):
            exc.message = f"{where}: {exc.message}"
            exc.block, exc.time = step.name, float(np.max(t))
            return exc
        return BlockFailure(f"{where} failed: {type(exc).__name__}: {exc}", block=step.name,
                            time=float(np.max(t)))

    def _blame_state(self, error: SimulationError) -> SimulationError:
        """Name the block whose state a solver step made non-finite (no block output was)."""
        state = getattr(error, "state", None)
        if state is None or error.block is not None:
            return error
        bad = int(np.argmax(~np.isfinite(np.reshape(state, (-1, state.shape[-1]))).any(axis=0)))
        step = next(s for s in self._stateful if s.state.start <= bad < s.state.stop)
        error.message = f"block '{step.name}' ({step.block.type_name}): its state became non-finite"
        error.block = step.name
        error.hint = ("every block output of the step before was finite: the solution grows "
                      "without bound, or dt is too long for the loop")
        return error

    def _kept(self, names) -> tuple[Signal, ...]:
        """The signals named (all when None), in diagram order; DiagramError for an unknown one."""
        if names is None:
            return self.signals
        known = {s.name for s in self.signals}
        for name in names:
            if name not in known:
                raise DiagramError(f"no signal '{name}'", file=self.file, hint=suggest(name, known)
                                   or f"signals: {', '.join(sorted(known))}")
        return tuple(s for s in self.signals if s.name in set(names))

    def run(self, t_final=None, dt=None, solver=None, set=None, rtol=None, atol=None,
            log_every=None, progress=None, signals=None, force=False, fused=False) -> Result:
        """Simulate and return the traces of every signal (or only of the names in `signals`).

        `set` overrides parameters as `--set` does; a numpy array with more axes than the
        parameter has is a sweep over its leading axes (blocksim.sweep): one pass runs all.
        `fused`: run the loop as compiled code (blocksim.fused; needs numba), the same results
        to rounding; DiagramError before it starts when a block on the way has no fused form.
        SimulationError (with `.partial`, the traces up to the failure) when the run fails.
        DiagramError before it starts when its traces would not fit in memory, unless `force`.
        """
        if set:
            if self._remake is None:
                raise DiagramError("run(set=...) needs a diagram made by blocksim.load",
                                   file=self.file, hint="load it from a file or a mapping")
            return self._remake({**self.overrides, **set}).run(
                t_final, dt, solver, None, rtol, atol, log_every, progress, signals, force, fused)
        given = {"t_final": t_final, "dt": dt, "solver": solver, "rtol": rtol, "atol": atol,
                 "log_every": log_every}
        settings = Settings.from_mapping(
            {**{k: getattr(self.settings, k) for k in given},
             **{k: v for k, v in given.items() if v is not None}}, self.file)
        check_memory(settings, self._kept(signals), self.x0, self.batch, force, self.file)
        grid = settings.grid()
        traces = Traces(self._kept(signals), grid, settings.log_every)
        if fused and self.x0.size:
            result = self._run_fused(settings, traces, progress)
            if result is not None:
                return result
            traces = Traces(self._kept(signals), grid, settings.log_every)
        if self.batch and settings.solver not in solvers.FIXED_STEP:
            return self._run_variants(settings, traces, progress)
        states = np.empty((len(traces.times),) + self.x0.shape)
        kept, every, last = [0], settings.log_every, len(grid) - 1
        values: list = [None] * len(self.signals)
        # A batched fixed-step run keeps the values its loop computed at the samples: evaluating
        # the diagram again for every variant would cost a quarter of the loop. A single run
        # keeps only the states and evaluates every signal after the loop, vectorised over the
        # samples: that costs a few per cent of the loop, and memory stays bounded on long runs
        # (holding the loop's own small arrays would cost ~100 bytes per signal per sample).
        taken = ({s.slot: [] for s in traces.signals if s.slot in self._path_slots}
                 if self.batch and settings.solver in solvers.FIXED_STEP else {})

        def observe(k, t, x):
            if k % every == 0:
                states[kept[0]] = x
                kept[0] += 1
                if k < last:  # the last sample comes after the last evaluation
                    for slot, column in taken.items():
                        column.append(values[slot])
            if progress is not None:
                progress(k, last)

        def f_checked(t, x):
            scratch = [None] * len(self.signals)
            self._evaluate(t, x, scratch, checked=True)
            return self._derivative(t, x, scratch, checked=True)

        started = time.perf_counter()
        error, looped = None, False
        with np.errstate(all="ignore"):
            try:
                if not self.x0.size:
                    kept[0] = len(traces.times)
                else:
                    f = self._loop_function(settings.solver, grid, values, taken)
                    if settings.solver in solvers.FIXED_STEP:
                        solvers.fixed_step(settings.solver, f, self.x0, grid, observe, f_checked)
                    else:
                        solvers.adaptive(settings.solver, f, self.x0, grid, observe,
                                         settings.rtol, settings.atol, f_checked)
                looped = True
                self._record(states, kept[0], traces, True, taken)
            except SimulationError as exc:
                error = self._blame_state(exc)
            except KeyboardInterrupt:
                error = Interrupted("interrupted", time=float(traces.times[kept[0] - 1])
                                    if kept[0] else None)
            if error is not None and not looped:
                try:
                    self._record(states, kept[0], traces, False, taken)
                except SimulationError:
                    pass  # the traces end where the recording failed; the first error stands
        wall = time.perf_counter() - started
        result = Result(self, settings, traces, wall, error)
        if error is not None:
            error.partial = result
            raise error
        return result

    def _run_fused(self, settings: Settings, traces: Traces, progress) -> Result | None:
        """The run as compiled code (blocksim.fused); None when a step failed there, so the
        numpy loop runs it again and reports the failure as it always does."""
        from ..backends.fused import Plan
        key = (settings.solver, tuple(s.slot for s in traces.signals))
        plans = self._plans
        started = time.perf_counter()
        try:
            if key not in plans:  # DiagramError when a block on the way has no fused form
                plans[key] = Plan(self, settings.solver, traces.signals)
            plans[key].run(settings, traces, progress)
        except Interrupted as error:
            error.partial = Result(self, settings, traces, time.perf_counter() - started, error,
                                   fused=True)
            raise
        except SimulationError:
            return None
        return Result(self, settings, traces, time.perf_counter() - started, fused=True)

    def _run_variants(self, settings: Settings, traces: Traces, progress) -> Result:
        """The variants of a batch one by one, their traces stacked; a failure names the variant."""
        started = time.perf_counter()
        names = [s.name for s in traces.signals]
        runs = []
        for j, blocks in enumerate(self._variants):
            variant = self.batched(blocks, ())
            try:
                runs.append(variant.run(settings.t_final, settings.dt, settings.solver, None,
                                        settings.rtol, settings.atol, settings.log_every,
                                        signals=names))
            except SimulationError as error:
                error.message = f"variant {j}: {error.message}"
                raise
            if progress is not None:
                progress(j + 1, len(self._variants))
        traces.extend([np.stack([r[s.name] for r in runs], axis=1).reshape(
            (len(traces.times),) + self.batch + s.shape) for s in traces.signals], check=False)
        return Result(self, settings, traces, time.perf_counter() - started)


def _joined(parts) -> np.ndarray:
    """The blocks' derivatives side by side on the last axis, their batch axes broadcast."""
    batch = np.broadcast_shapes(*(np.shape(p)[:-1] for p in parts))
    return np.concatenate([np.broadcast_to(p, batch + np.shape(p)[-1:]) for p in parts], axis=-1)


def _nonfinite_hint(step, u) -> str:
    bad = [name for name, value in u.items() if not np.isfinite(value).all()]
    if bad:
        return f"its input {', '.join(repr(b) for b in bad)} was already not finite"
    return "check the block's parameters and the size of its inputs at that time"


__all__ = ["Diagram", "Signal"]
