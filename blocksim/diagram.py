"""Diagram: a checked, compiled block diagram that runs many times.

Building does all the work that can be done once: the evaluation order, every signal's
shape, the state layout and the bindings from ports to signal slots. A run then only calls
block math; every wire is logged by keeping the values the solver's own evaluation at each
sample instant computed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from . import solvers
from .build import Built, build
from .errors import BlocksimError, SimulationError
from .graph import block_order, check_loops, port_graph, signal_shapes
from .result import Result, Traces
from .solvers import Settings
from .spec import DiagramSpec


class Interrupted(SimulationError):
    """The run was stopped by the user (SIGINT/SIGTERM); `partial` holds what was computed."""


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


class Diagram:
    """A built diagram. Immutable: `run` never changes it, so one Diagram serves many runs."""

    def __init__(self, built: Built, overrides: Mapping[str, Any] | None = None):
        spec = built.spec
        self.spec: DiagramSpec = spec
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
        self._compile()

    @classmethod
    def from_spec(cls, spec: DiagramSpec, overrides: Mapping[str, Any] | None = None) -> "Diagram":
        return cls(build(spec, overrides), overrides)

    def _compile(self) -> None:
        slot = {(s.block, s.port): s.slot for s in self.signals}
        feeds = {(w.target, w.target_port): slot[(w.source, w.source_port)] for w in self.wires}
        offset, states, steps = 0, [], []
        for name in self.order:
            block = self.blocks[name]
            size = block.state_size
            state = slice(offset, offset + size) if size else None
            offset += size
            if size:
                states.append(block.initial_state())
            steps.append(_Step(name, block, {},
                               tuple((p.name, feeds[(name, p.name)]) for p in block.inputs),
                               tuple((p.name, slot[(name, p.name)]) for p in block.outputs),
                               state))
        self._steps = tuple(steps)
        self._stateful = tuple(s for s in steps if s.state is not None)
        self.x0 = np.concatenate(states) if states else np.zeros(0)
        self.scopes = {name: [f"{w.source_signal}" for p in block.inputs for w in self.wires
                              if w.target == name and w.target_port == p.name]
                       for name, block in self.blocks.items() if block.type_name == "Scope"}

    def _evaluate(self, t, x, values, checked=False):
        """All outputs at (t, x) into `values`, in order; failures name block, signal and time."""
        for step in self._steps:
            u = step.u
            for port, k in step.inputs:
                u[port] = values[k]
            try:
                out = step.block.output(t, None if step.state is None else x[..., step.state], u)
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
                parts.append(step.block.derivative(t, x[..., step.state], u))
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
        return np.concatenate(np.broadcast_arrays(*parts), axis=-1)

    def _failure(self, exc, step, t) -> SimulationError:
        where = f"block '{step.name}' ({step.block.type_name})"
        if isinstance(exc, SimulationError):
            exc.message = f"{where}: {exc.message}"
            exc.block, exc.time = step.name, float(np.max(t))
            return exc
        return SimulationError(f"{where} failed: {type(exc).__name__}: {exc}", block=step.name,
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

    def run(self, t_final=None, dt=None, solver=None, set=None, rtol=None, atol=None,
            log_every=None, progress=None) -> Result:
        """Simulate and return every signal's trace; SimulationError (with `.partial`) on failure."""
        if set:
            return Diagram.from_spec(self.spec, {**self.overrides, **set}).run(
                t_final, dt, solver, None, rtol, atol, log_every, progress)
        given = {"t_final": t_final, "dt": dt, "solver": solver, "rtol": rtol, "atol": atol,
                 "log_every": log_every}
        settings = Settings.from_mapping(
            {**{k: getattr(self.settings, k) for k in given},
             **{k: v for k, v in given.items() if v is not None}}, self.file)
        grid = settings.grid()
        traces = Traces(self.signals, grid, settings.log_every)
        values: list = [None] * len(self.signals)
        last = {"x": None}

        def f(t, x):
            self._evaluate(t, x, values)
            last["x"] = x
            return self._derivative(t, x, values)

        def f_checked(t, x):
            scratch = [None] * len(self.signals)
            self._evaluate(t, x, scratch, checked=True)
            return self._derivative(t, x, scratch, checked=True)

        def observe(k, t, x):
            if x is not last["x"]:
                self._evaluate(t, x, values)
                last["x"] = x
            traces.add(k, values)
            if progress is not None:
                progress(k, len(grid) - 1)

        started = time.perf_counter()
        error = None
        try:
            with np.errstate(all="ignore"):
                if not self.x0.size:
                    for k, t in enumerate(grid):
                        self._evaluate(t, self.x0, values)
                        traces.add(k, values)
                elif settings.solver in solvers.FIXED_STEP:
                    solvers.fixed_step(settings.solver, f, self.x0, grid, observe, f_checked)
                else:
                    solvers.adaptive(settings.solver, f, self.x0, grid, observe, settings.rtol,
                                     settings.atol, f_checked)
                traces.finish()
        except SimulationError as exc:
            error = self._blame_state(exc)
        except KeyboardInterrupt:
            error = Interrupted("interrupted", time=traces.last_time())
        wall = time.perf_counter() - started
        if error is not None:
            traces.finish(check=False)
        result = Result(self, settings, traces, wall, error)
        if error is not None:
            error.partial = result
            raise error
        return result


def _nonfinite_hint(step, u) -> str:
    bad = [name for name, value in u.items() if not np.isfinite(value).all()]
    if bad:
        return f"its input {', '.join(repr(b) for b in bad)} was already not finite"
    return "check the block's parameters and the size of its inputs at that time"


def load(source, overrides: Mapping[str, Any] | None = None) -> Diagram:
    """A Diagram from a YAML file path or from a mapping laid out like one."""
    from . import spec as spec_module
    if isinstance(source, Mapping):
        spec = spec_module.from_data(source)
    else:
        spec = spec_module.read(source)
    return Diagram.from_spec(spec, overrides)


__all__ = ["Diagram", "Interrupted", "Signal", "load", "BlocksimError"]
