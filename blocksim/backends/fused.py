"""The fused engine: a diagram's whole fixed-step loop as generated, JIT-compiled scalar code.

The numpy loop calls block math on arrays; its cost per step is mostly the calls. The fused
engine instead asks every block on the way (rule 12) for its math as straight-line code on
scalars (blocksim.backends.emit) and writes one Python module, compiled to machine code
(blocksim.backends.modules: by llvmlite alone, else numba): stage(), f at one stage of a
step (and, at a sample, the kept signals into the log); hit(), the blocks with a sample
time at a hit (blocksim.simulation.hits); run(), the solver's steps over a chunk of the
grid for the variants it is given, taken from the method's tableau
(blocksim.solvers.tableau), the same arithmetic as the numpy loop's. A sweep's variants are
shared among threads (blocksim.backends.threads), each calling run() on its part, and a stage
with sin or cos takes four variants a call where the processor can
(blocksim.backends.lanes). Signals of time alone still come from numpy, vectorised over the
stage times of a chunk of steps; parameters are arrays the compiled code reads, so one
module serves every value of them, and the machine code kept on disk serves later
processes. With events (block rule 15) run() is blocksim.backends.search's: each variant's
steps in turn, cut where its event functions cross (blocksim.backends.crossings).

Compile time, about linear in the number of blocks on the way: numba's (the fallback) grows
faster than the length of one function, so a long stage is cut into parts
(blocksim.backends.stage); the code branches only where a held output may change at a hit;
no call passes a constant (numba compiles a function anew for every constant argument) or
more than 30 arguments (CPython passes those as a tuple, which numba cannot compile).

The generated source holds only names we make up, slot numbers, shapes and the tableau's
numbers: nothing of the diagram file. A variant whose step fails in any way (a block's check,
a value that is not finite) marks itself failed, and the run is done again by the numpy
engine, which names the block, the signal and the time exactly as always.
"""

from __future__ import annotations

import math
import mmap

import numpy as np

from ..errors import DiagramError, Interrupted, SimulationError
from ..framework.block import bound
from ..simulation.divergence import SignalWatch
from ..solvers import TABLEAUX
from . import lanes, threads
from .crossings import Events
from .emit import Emitter
from .modules import load, native, status, used
from .stage import Parts, elements, too_long

WORK = 1 << 20   # variant-steps per compiled call: progress, interrupts and tables go by these
                 # (each call waits for its slowest thread: on a busy machine, milliseconds)
INLINE = 150     # lines of a stage numba inlines into the loop: faster steps, but each copy
                 # costs compile time
WIDE = {"native": 1000,  # lines of a stage at most written for four variants a call (lanes),
        "numba": 150}   # by compiler: numba's compile time grows faster than the lines (1054
                        # lines: 14 s, widened 98 s); the native compiler's, about linearly
MAPPED = 1 << 24  # bytes of an array from which it is mapped in small pages (_mapped)
STAGE = "j, r, i, q, log, t, x, W, Z, P, Q, T, U, L, S, s"  # what stage() reads,
PARTS = "j, r, i, q, t, x, W, Z, P, Q, T, U, L, S, s"       # its parts
HIT = "j, r, t, x, W, Z, G, P, Q, T, U, S"                   # and hit() and its parts


class Program:
    """The generated module of one diagram, its solver and its kept signals, and how to run it."""

    def __init__(self, diagram, solver: str, kept):
        if solver not in TABLEAUX:
            raise DiagramError(f"the fused mode runs the fixed-step solvers euler and rk4, not "
                               f"'{solver}'", file=diagram.file,
                               hint="use solver: rk4, or run without fused")
        plan = diagram.plan
        self.diagram, self.plan, self.tableau = diagram, plan, TABLEAUX[solver]
        self.hits = hits = plan.hits
        self.hit_steps = ([step for step, _ in hits.plan(tuple(range(len(hits.rates))))[0]]
                          if hits.rates else [])  # every rate's blocks, in order
        self.sourced = [step for step in self.hit_steps if not step.inputs and
                        step.block.sample_time is not None and step.name not in hits.sizes]
        scratch: list = [None] * len(plan.signals)  # which signals of time alone are swept
        plan.evaluate(np.zeros((1,) + (1,) * len(plan.batch)), None, scratch,
                      steps=[*plan.timed, *self.sourced])
        swept = {k for k, value in enumerate(scratch) if value is not None
                 and any(n > 1 for n in np.shape(value)[1:1 + len(plan.batch)])}
        self.events = Events(self)
        self.staged = self.events.staged(self) if self.events else self._staged(swept)
        self.timed = timed = {s.name for s in plan.timed} - {s.name for s in self.staged}
        fed = {s.name for s in plan.path} | {s.name for s in plan.stateful}
        produced = {k for s in plan.steps if s.name not in timed for _, k in s.outputs}
        self.logged = [s for s in kept if s.slot in produced]
        self.tabled = [s for s in kept if s.slot not in produced]
        need = {s.slot for s in self.logged}
        for step in reversed(plan.computed):  # what the logged signals need beyond the path
            if step.name not in timed and any(k in need for _, k in step.outputs):
                fed.add(step.name)
                need.update(k for _, k in step.inputs)
        path = {s.name for s in [*plan.path, *self.staged]}  # the late steps: fed, off the
        self.late = [s for s in plan.steps if s.name in fed - path and s.block.outputs]  # way
        self.size = plan.x0.shape[-1]
        self.variants = max(1, math.prod(plan.batch))
        self.discrete, width = {}, 0  # block -> the first column of its discrete state in Z
        for step in hits.discrete:
            self.discrete[step.name], width = width, width + hits.sizes[step.name]
        self.slots, width = {}, 0  # slot -> its first element in S, the scratch of signals
        for s in plan.signals:
            self.slots[s.slot], width = width, width + elements(s.shape)
        self.scratch = width
        self.logs, width = {}, 0  # slot -> its first element in L, the log
        for s in self.logged:
            self.logs[s.slot], width = width, width + elements(s.shape)
        self.log_width = width
        steps = [*self.staged, *plan.path, *plan.stateful, *self.late, *self.hit_steps]
        need = {k for s in steps for _, k in s.inputs}
        self.tabled_steps = [*self._tabled(), *self.sourced]
        sourced = {s.name for s in self.sourced}
        self.looked_up = [k for s in self.tabled_steps for _, k in s.outputs
                          if k in need or s.name in sourced]
        self.tables, widths = {}, [0, 0]  # slot -> "T[r, " or "U[j, r, ", its first element
        for k in self.looked_up:
            self.tables[k] = ("U[j, r, " if k in swept else "T[r, ", widths[k in swept])
            widths[k in swept] += elements(plan.signals[k].shape)
        self.table_widths = tuple(widths)
        self.source, self.lines, arrays = self._generate(cut=False)
        if too_long(self.lines):
            self.source, self.lines, arrays = self._generate(cut=True)
        self.P, self.Q = arrays["P"], arrays["Q"]
        self._lefts = (None, None)  # the grid last run on, and its steps' left limits

    def _staged(self, swept: set) -> list:
        """The swept blocks of time alone computed in the stage from its time t (rule 12):
        those with a fused form whose outputs no block of time alone left to numpy reads, nor
        a block at a hit. (numpy would evaluate them for every variant at every stage time.)"""
        plan = self.plan
        staged = [s for s in plan.timed if any(k in swept for _, k in s.outputs)
                  and self.has_fused_form(s)]
        hit_reads = {k for s in self.hit_steps for _, k in s.inputs}
        while True:
            names = {s.name for s in staged}
            reads = hit_reads | {k for s in plan.timed if s.name not in names for _, k in s.inputs}
            kept = [s for s in staged if not any(k in reads for _, k in s.outputs)]
            if len(kept) == len(staged):
                return kept
            staged = kept

    def has_fused_form(self, step) -> bool:
        """Whether a block of time alone has a fused form (tried on names that are not used)."""
        return bound(step.block.fused, step.sig)(Emitter(self.plan.batch), None, {
            port: [f"u{m}" for m in range(elements(self.plan.signals[k].shape))]
            for port, k in step.inputs}) is not None

    def _tabled(self) -> list:
        """The blocks of time alone that numpy evaluates ahead of the loop: those not staged,
        and the staged ones whose outputs a block at a hit or one of those reads."""
        staged, hit_reads = {s.name for s in self.staged}, {k for s in self.hit_steps
                                                            for _, k in s.inputs}
        tabled = [s for s in self.plan.timed if s.name not in staged]
        reads = hit_reads | {k for s in tabled for _, k in s.inputs}
        for step in reversed(self.plan.timed):
            if step.name in staged and any(k in reads for _, k in step.outputs):
                tabled.append(step)
                reads.update(k for _, k in step.inputs)
        names = {s.name for s in tabled}
        return [s for s in self.plan.timed if s.name in names]

    def _generate(self, cut: bool):
        """The module's source, the lines of its stage and hit, and the parameter arrays;
        `cut`: into parts (blocksim.backends.stage)."""
        e = Emitter(self.plan.batch)
        stage = Parts(e, self, "stage", STAGE, PARTS)
        body, log = stage.write([[("out", s) for s in [*self.staged, *self.plan.path]] +
                                 [("rate", s) for s in self.plan.stateful],
                                 [("out", s) for s in self.late] +
                                 [("log", s) for s in self.logged]], cut)
        hit = Parts(e, self, "hit", HIT, HIT, [f"g{n} = G[{n}]"
                                               for n in range(len(self.hits.rates))])
        held, = (hit.write([[("hit", s) for s in self.hit_steps] +
                            [("update", s) for s in self.hits.discrete]], cut)
                 if self.hits.rates else [[]])
        lines = sum(map(len, stage.parts + hit.parts) if cut else map(len, (body, log, held)))
        self.width = lanes.WIDTH if (self.variants >= lanes.WIDTH and lines <= WIDE[used()]
                                     and not self.events and lanes.pays(body + log)) else 1
        stage.wide = self.width > 1
        code = ["import math", "import numpy as np", "from numba import njit",
                *(["from blocksim.backends.lanes import sin4, cos4  # compiled with numba's SLP "
                   "vectorizer on (lanes.vectorizing)"] if stage.wide else []), "",
                *stage.functions(), *hit.functions(),
                *stage.function(body, ["if log:", *(log or ["    pass"])],
                                "always" if lines <= INLINE else "never")]
        if self.hits.rates:
            code += hit.function(held)
        code += self._constants()
        if self.events:
            code += self.events.functions(self, lambda name, arguments: Parts(
                e, self, name, arguments, arguments))
        return "\n".join(code + (self._run() if not self.events else [])), lines, e.arrays()

    def _constants(self) -> list[str]:
        """The tableau's c, a, and each stage's row of stage times, as run() reads them."""
        tableau = self.tableau
        stages = len(tableau.c)
        table = [[a for a in row] + [0.0] * (stages - len(row)) for row in tableau.a]
        return [f"C = np.array({list(tableau.c)!r})", f"D = np.array({table!r})",
                f"R = np.array({[tableau.row(q) for q in range(stages)]!r})", ""]

    def _run(self) -> list[str]:
        """run(): steps k0 .. k1-1 of the variants given, BLOCK at a time, their samples
        logged variant by variant into L (fast to write) and then copied to O, the traces'
        layout (sample, variant, element), from its column v0. X, W and Z hold each variant's
        state, held outputs and discrete states from one call to the next; rate g hits at the
        steps A[g] + m B[g] up to K. It releases the GIL: threads run it at once, each on its
        part of the variants, given as the arrays' rows v0 .. v1-1 (Program._call).

        A step is the tableau's (C, D: its c and a, R: each stage's row of stage times), in
        the numpy loop's order of operations, with one call of stage() for all its stages:
        numba compiles a function once for each distinct set of argument types it is called
        with, and a constant is a type of its own."""
        tableau, n = self.tableau, self.size
        rows, stages = len(tableau.times), len(tableau.c)
        weights = " + ".join(f"s[j, {i}, m]" if b == 1 else f"{b!r} * s[j, {i}, m]"
                             for b, i in tableau.weights())
        scale = "h" if tableau.scale == 1 else f"(h / {tableau.scale!r})"

        def each(*lines, indent=12):
            return [" " * indent + line for line in (
                "for j in range(j0, j1):", f"    for m in range({n}):", *lines)]

        return ["", "@njit(cache=True, nogil=True, error_model=\"numpy\")",
                "def run(X, W, Z, grid, E, k0, k1, every, i0, rows, last, failed, A, B, K, P, "
                "Q, T, U, L, O, v0):",
                f"    y = np.empty((X.shape[0], {n}))",
                f"    s = np.empty((X.shape[0], {stages}, {n}))",
                f"    S = np.empty((X.shape[0], {self.scratch}))",
                f"    for j0 in range(0, X.shape[0], {threads.BLOCK}):",
                f"        j1 = min(X.shape[0], j0 + {threads.BLOCK})",
                f"        G = np.zeros({len(self.hits.rates)}, dtype=np.bool_)",
                "        ok = True",
                "        for k in range(k0, k1 + last):",
                "            i = (k + every - 1) // every - (k0 + every - 1) // every  # L's row",
                "            t = grid[k]",
                "            final = k == k1",
                "            h = 0.0 if final else grid[k + 1] - t",
                *self._hit_call(rows),
                f"            for q in range(1 if final else {stages}):",
                f"                r = {rows} * (k - k0) + R[q]",
                "                log = q == 0 and (final or k % every == 0)",
                "                tq = t if q == 0 else t + C[q] * h",
                "                if C[q] == 1.0 and E[k] == E[k]:  # a breakpoint's left limit",
                "                    tq = E[k]",
                *each("        v = X[j, m]",
                      "        for p in range(q):",
                      "            if D[q, p] != 0.0:",
                      "                v = v + (D[q, p] * h) * s[j, p, m]",
                      "        y[j, m] = v", indent=16),
                f"                for j in range(j0, j1, {self.width}):",
                "                    ok &= stage(j, r, i, q, log, tq, y, W, Z, P, Q, T, U, L, S, "
                "s)",
                "            if final or not ok:",
                "                if not ok:",
                "                    failed[j0] = k",
                "                break",
                *each(f"        y[j, m] = X[j, m] + {scale} * ({weights})",
                      "        ok = ok & math.isfinite(y[j, m])"),
                "            if not ok:",
                "                failed[j0] = k",
                "                break",
                *each("        X[j, m] = y[j, m]"),
                "    for b in range((rows + 15) // 16):  # 16 samples at a time: 16 rows of O",
                "        for j in range(X.shape[0]):      # written in step, L read in order",
                "            for i in range(16 * b, min(rows, 16 * b + 16)):",
                "                for e in range(L.shape[2]):",
                "                    O[i0 + i, v0 + j, e] = L[j, i, e]", ""]

    def _hit_call(self, rows) -> list[str]:
        """The lines of run()'s loop that call hit() at step k where a rate hits there."""
        rates = len(self.hits.rates)
        if not rates:
            return []
        return [f"            for g in range({rates}):",
                "                G[g] = k <= K and k >= A[g] and (k - A[g]) % B[g] == 0",
                "            if G.any():",
                "                for j in range(j0, j1):",
                f"                    ok &= hit(j, {rows} * (k - k0), t, X, W, Z, G, P, Q, T, U, "
                "S)",
                "                if not ok:",
                "                    failed[j0] = k",
                "                    break"]

    def unfused(self, step) -> DiagramError:
        """The error of a block on the way without a fused form."""
        robot = getattr(step.block, "robot", None)
        spec = self.diagram.spec.blocks.get(step.name)
        where = dict(file=self.diagram.file, block=step.name, line=getattr(spec, "line", None))
        if getattr(step.block, "per_variant", False):  # blocksim.files.batch.Variants
            return DiagramError(f"block '{step.name}' ({step.block.type_name}) runs variant by "
                                "variant in this sweep (what is swept cannot be batched), which "
                                "the fused mode cannot do", **where,
                                hint="sweep it without fused")
        model = (f" for robot '{robot.name}'" if robot is not None
                 and not getattr(robot, "has_fused_kinematics", True) else "")
        return DiagramError(f"block '{step.name}' ({step.block.type_name}) has no fused form"
                            f"{model}", **where,
                            hint="run it with --engine numpy (engine=\"numpy\"), which runs "
                                 "every block")

    def status(self) -> str:
        """"loaded", "cached" (machine code on disk) or "new" (blocksim.backends.modules)."""
        return status(self.source)

    def compile(self, settings) -> None:
        """Compile the module (or load its machine code from disk) by a run of no steps;
        whatever the compiler raises comes through (the caller falls back to numpy)."""
        grid = settings.grid()
        run = load(self.source).run
        with lanes.vectorizing(self.width > 1 and not native()):  # numba's setting
            self._call(run, grid, 0, 0, 1, 0, 0, False,
                       np.zeros((self.variants, 0, self.log_width)),
                       self._memory(grid, settings), settings.event_tol)

    def run(self, settings, traces, progress=None) -> tuple[list, float | None]:
        """Fill `traces`: the events that fired, and the time a terminal one ended the run at
        (None); SimulationError (the caller then runs the numpy loop) when a variant fails,
        Interrupted with the traces and the events so far on Ctrl-C (between compiled
        calls)."""
        grid = settings.grid()
        run, every, last = load(self.source).run, settings.log_every, len(grid) - 1
        memory = self._memory(grid, settings)
        records: list = []
        samples = len(traces.times)
        log = _mapped((samples, self.variants, self.log_width))  # the traces keep views of it
        chunk = max(1, WORK // self.variants)
        buffer = _mapped((self.variants, min(chunk, last) // every + 2, self.log_width))
        count, parts, watch = 0, threads.parts(self.variants), SignalWatch(every)
        try:
            with threads.pool(len(parts)) as pool:
                for k0 in range(0, last, chunk):
                    k1 = min(last, k0 + chunk)
                    final = k1 == last and last % every == 0
                    rows = (k1 - 1) // every + 1 + final - count
                    failed = self._call(run, grid, k0, k1, every, count, rows, final, buffer,
                                        memory, settings.event_tol, log, pool, parts)
                    if (failed >= 0).any():
                        raise SimulationError("a fused step failed",
                                              time=float(grid[failed.max()]))
                    if self.events:
                        self.events.drained(memory[6:], records, bool(self.plan.batch),
                                            settings.max_events)
                    if watch.check(log[count:count + rows], count) is not None:
                        raise SimulationError("a fused run diverged")  # numpy names it
                    count += rows
                    if progress is not None:
                        progress(k1, last)
                    if self.events and np.isfinite(memory[-1]).all():  # every variant stopped
                        break
        except KeyboardInterrupt:
            self._fill(traces, log, count)
            end = float(traces.times[count - 1]) if count else None
            interrupted = Interrupted("interrupted", time=end)
            interrupted.events = [e for e in records if end is not None and e["t"] <= end]
            raise interrupted from None
        stopped = None
        if self.events and np.isfinite(memory[-1]).all():
            stopped = float(memory[-1].max())
            count = self.events.stopped(self, traces, log, memory, stopped)
        self._fill(traces, log, count)
        if self.events and self.plan.batch:
            from .numpy import blank_after
            blank_after(traces, memory[-1].reshape(self.plan.batch))  # the signals of time alone
        return records, stopped

    def _memory(self, grid, settings) -> list:
        """Each variant's own copies of the state, held outputs and discrete states, the
        rates' lattice, and its events' (blocksim.backends.crossings): what run() carries
        from one call to the next."""
        plan = self.plan
        memory = self.hits.start()
        discrete = [memory.states[s.name] for s in self.hits.discrete]
        states = np.concatenate([np.zeros(plan.batch + (0,)), *discrete], axis=-1)
        lattice = (self.hits.lattice(settings.dt, grid) if self.hits.rates else
                   (np.zeros(0, dtype=np.int64), np.ones(0, dtype=np.int64), 0))
        return [self._per_variant(plan.x0), self._per_variant(memory.held),
                self._per_variant(states), *lattice,
                *(self.events.memory(self.variants, settings.max_events) if self.events else [])]

    def _call(self, run, grid, k0, k1, every, i0, rows, final, buffer, memory, tol, log=None,
              pool=None, parts=None):
        """One compiled call over steps k0 .. k1-1, on the threads of `pool` for the variants'
        `parts` (or here for all); each variant's failed step, or -1."""
        failed = np.full(self.variants, -1, dtype=np.int64)
        (X, W, Z, A, B, K), events = memory[:6], memory[6:]
        if self._lefts[0] is not grid:
            self._lefts = (grid, self._left(grid))
        left = self._lefts[1]
        T, U = self._tables(grid, k0, k1, ~np.isnan(left[k0:k1]))
        log = np.empty((0, self.variants, self.log_width)) if log is None else log

        def call(v0, v1):
            rows_of = slice(v0, v1)
            run(X[rows_of], W[rows_of], Z[rows_of], grid, left, k0, k1, every, i0, rows, final,
                failed[rows_of], A, B, K, self.P, self.Q[rows_of], T, U[rows_of],
                buffer[rows_of], log, v0, *([a[rows_of] for a in events] + [tol] if events
                                            else []))
        if pool is None:
            call(0, self.variants)
        else:
            for done in [pool.submit(call, v0, v1) for v0, v1 in parts]:
                done.result()
        return failed

    def _left(self, grid) -> np.ndarray:
        """For each step, the left limit of its end where that is a breakpoint (block rule
        14: its last stage reads the time just below), else NaN; one more NaN at the end."""
        ends = np.isin(grid[1:], self.plan.breakpoints(grid))
        return np.append(np.where(ends, np.nextafter(grid[1:], -np.inf), np.nan), np.nan)

    def _tables(self, grid, k0: int, k1: int, left) -> tuple[np.ndarray, np.ndarray]:
        """The looked-up signals of time alone at every stage time of steps k0 .. k1-1 (the
        last stage of a step `left` at its end's left limit) and at grid[k1]: rows
        R (k - k0) + s, as the compiled loop reads them; T those shared by every variant, U
        the swept ones (variant, row, element)."""
        plan = self.plan
        times = np.append(self.tableau.stage_times(grid[k0:k1 + 1], left).ravel(), grid[k1])
        T = np.empty((len(times), self.table_widths[0]))
        U = np.empty((self.variants, len(times), self.table_widths[1]))
        if self.looked_up:
            scratch: list = [None] * len(plan.signals)
            plan.evaluate(times.reshape((-1,) + (1,) * len(plan.batch)), None, scratch,
                          steps=self.tabled_steps)
            for k in self.looked_up:
                shape, (array, start) = plan.signals[k].shape, self.tables[k]
                swept = array.startswith("U")
                axes = plan.batch if swept else (1,) * len(plan.batch)
                value = np.broadcast_to(scratch[k], (len(times),) + axes + shape)
                size = elements(shape)
                if swept:
                    U[..., start:start + size] = value.reshape(
                        len(times), self.variants, size).transpose(1, 0, 2)
                else:
                    T[:, start:start + size] = value.reshape(len(times), size)
        return T, U

    def _per_variant(self, value) -> np.ndarray:
        """A (*batch, n) array as (variants, n), a copy of its own."""
        rows = value.reshape(math.prod(value.shape[:-1]), value.shape[-1])
        return np.array(np.broadcast_to(rows, (self.variants, value.shape[-1])))

    def _fill(self, traces, log, count: int) -> None:
        """The traces: views of the compiled loop's log (it checked them), and the signals of
        time alone at the samples, checked here."""
        from .numpy import chunk
        plan, times = self.plan, traces.times
        shape = (len(times),) + plan.batch
        log = log[:len(times)]
        timed = iter(chunk(plan, times, None, self.tabled) if self.tabled else [])
        arrays = []
        for s in traces.signals:
            if s.slot in self.logs:
                start = self.logs[s.slot]
                arrays.append(log[..., start:start + elements(s.shape)].reshape(shape + s.shape))
                continue
            column = np.array(next(timed))
            if not np.isfinite(column[:count]).all():
                raise SimulationError(f"signal '{s.name}' is not finite", block=s.block)
            arrays.append(column)
        traces.adopt(arrays, count)


def _mapped(shape: tuple) -> np.ndarray:
    """An empty float64 array, mapped in pages of its own if large: numpy asks the kernel
    for huge pages (madvise), whose first touch on a VM whose host backs memory lazily took
    0.8 s for a 1000-variant sweep's 320 MB of traces, against 0.1 s in small pages."""
    size = math.prod(shape) * 8
    if size < MAPPED:
        return np.empty(shape)
    return np.frombuffer(mmap.mmap(-1, size), dtype=np.float64).reshape(shape)


__all__ = ["Program"]
