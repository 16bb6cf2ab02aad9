"""Diagram: a checked, compiled block diagram that runs many times.

Building does all the work that can be done once: the evaluation order, every signal's
shape, the state layout, and the execution plan every engine reads (blocksim.framework.plan).
A diagram may carry batch axes (`batch`, from a parameter sweep): its states and signals then
have them in front, `(*batch, *shape)`, and one pass runs every variant. `run` picks the
engine (blocksim.backends.engine: numpy, or the fused compiled loop where it pays).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import replace
from typing import Any, Mapping

from ..errors import DiagramError, suggest
from ..simulation.result import Result
from ..simulation.traces import check_memory
from ..solvers import FIXED_STEP, Settings
from .block import Signature
from .graph import block_order, port_graph, signal_shapes
from .plan import Plan, Signal


class Diagram:
    """A built diagram. Immutable: `run` never changes it, so one Diagram serves many runs.

    Made by blocksim.load, already checked: its blocks, wires, parameters and robots as the
    file gives them (`blocks`, `wires`, `parameters`, `robots`, `settings` from
    `simulation:`), every signal with its shape (`signals`), the evaluation order, and the plan
    every engine reads. `run` simulates it, `linearize` linearises it about its trajectory; in
    Jupyter it shows its drawing. `batch` is the shape of a sweep's variants, () for one run.
    """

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
        self.order = block_order(self.blocks, self.wires, spec.file)  # checks for loops
        self._lines = lines = {name: b.line for name, b in spec.blocks.items()}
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
        self._rates_differ = False
        self._compile()

    @functools.cached_property
    def graph(self):
        """The port graph (blocksim.framework.graph), made at the first use."""
        return port_graph(self.blocks, self.wires)

    def batched(self, blocks: Mapping[str, Any], batch: tuple[int, ...], variants=()) -> "Diagram":
        """This diagram with `blocks` put in, each computing every variant of a batch at once.

        The blocks keep the ports, shapes and state sizes of the ones they replace; `batch` is
        the shape of the batch axes their parameters carry in front (see blocksim.sweep).
        `variants` holds each variant's own blocks, in C order over `batch`: adaptive solvers
        run those one by one (a shared step size would tie every variant's error to the rest),
        and fixed-step solvers group them by their sample times when those differ (so do
        their hits), one batched pass per group.
        """
        other = copy.copy(self)
        other.blocks = {**self.blocks, **blocks}
        other.batch = tuple(batch)
        other._variants = tuple(variants)
        other._rates_differ = any((v[name].sample_time, v[name].offset) !=
                                  (block.sample_time, block.offset)
                                  for v in variants for name, block in blocks.items())
        other._compile()
        return other

    def _compile(self) -> None:
        self.plan = plan = Plan(self.blocks, self.order, self.signals, self.signatures,
                                self.wires, self._sizes, self.batch, self.file, self._lines)
        self.x0 = plan.x0
        self._programs: dict = {}  # the fused engine's, by solver and kept signals
        self.scopes = {name: [f"{w.source_signal}" for p in block.inputs for w in self.wires
                              if w.target == name and w.target_port == p.name]
                       for name, block in self.blocks.items() if "scope" in block.roles}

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
            log_every=None, progress=None, signals=None, force=False, fused=False,
            engine="auto", sensitivities=None) -> Result:
        """Simulate and return the traces of every signal (or only of the names in `signals`).

        `set` overrides parameters as `--set` does; a numpy array with more axes than the
        parameter has is a sweep over its leading axes (blocksim.files.batch): one pass runs
        all. `engine`: "auto" (the fused engine where it is exact and pays, else numpy),
        "numpy" or "fused" (DiagramError before it starts when a block on the way has no
        fused form); `fused=True` is engine="fused". SimulationError (with `.partial`, the
        traces up to the failure) when the run fails. DiagramError before it starts when its
        traces would not fit in memory, unless `force`. `sensitivities`: parameter names
        (`Gamma`, `robot.q0`, `arm.links`) whose derivatives the run computes too, exact for
        the solver's discrete map, read by `result.sensitivity(signal, parameter)`
        (blocksim.analysis.sensitivity; the numpy engine, a fixed-step solver).
        """
        engine = "fused" if fused else engine
        if set:
            return self.remade(set).run(
                t_final, dt, solver, None, rtol, atol, log_every, progress, signals, force,
                engine=engine, sensitivities=sensitivities)
        settings, kept = self.check(t_final, dt, solver, rtol, atol, log_every, signals, force)
        if sensitivities:
            from ..analysis.sensitivity import run as run_sensitivities
            return run_sensitivities(self, list(sensitivities), settings, kept, engine)
        from ..backends.engine import run
        return run(self, settings, kept, engine, progress)

    def check(self, t_final=None, dt=None, solver=None, rtol=None, atol=None, log_every=None,
              signals=None, force=False):
        """The settings of a run and the signals it keeps, after every check a run makes
        before its first step (`blocksim validate` makes them too); DiagramError if one fails."""
        given = {"t_final": t_final, "dt": dt, "solver": solver, "rtol": rtol, "atol": atol,
                 "log_every": log_every}
        settings = Settings.from_mapping(
            {**{k: getattr(self.settings, k) for k in Settings.__dataclass_fields__},
             **{k: v for k, v in given.items() if v is not None}}, self.file)
        kept = self._kept(signals)
        check_memory(settings, kept, self.x0, self.batch, force, self.file)
        if settings.solver in FIXED_STEP and not self._rates_differ:  # else each variant checks
            self.plan.hits.check_steps(settings.dt)
        return settings, kept

    def remade(self, set: Mapping[str, Any]) -> "Diagram":
        """This diagram with the overrides `set` too (arrays with batch axes: a sweep)."""
        if self._remake is None:
            raise DiagramError("run(set=...) needs a diagram made by blocksim.load",
                               file=self.file, hint="load it from a file or a mapping")
        return self._remake({**self.overrides, **set})

    def tune(self, vary, minimize: str, subject_to=(), method: str = "auto",
             max_evals: int | None = None, seed=0, **settings) -> dict:
        """The values of the `vary` parameters ({NAME: (LO, HI)} or "NAME=LO:HI" items)
        that minimise the objective `minimize` under the constraints `subject_to`, with
        the runs and history (blocksim.analysis.tune); `settings`: t_final, dt, solver."""
        from ..analysis.tune import tune
        return tune(self, vary, minimize, subject_to, method, max_evals, settings, seed)

    def linearize(self, t, inputs=(), outputs=()):
        """A, B, C, D and the eigenvalues of A about the trajectory at time t, the signals
        `inputs` perturbed and `outputs` read (blocksim.analysis.linearize)."""
        from ..analysis.linearize import linearize
        return linearize(self, t, inputs, outputs)

    def _repr_svg_(self):
        """Jupyter shows a diagram as its drawing (blocksim.present.notebook)."""
        from ..present.notebook import diagram_svg
        return diagram_svg(self)


__all__ = ["Diagram", "Signal"]
