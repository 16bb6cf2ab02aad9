"""The fused mode: one diagram's whole fixed-step loop as generated, JIT-compiled scalar code.

The numpy loop calls block math on arrays; its cost per step is mostly the calls. The fused
mode instead asks every block on the way (rule 9) for its math as straight-line code on
scalars, one local variable per element of each signal, and writes the diagram's stage
function and its RK4 (or Euler) loop over steps and variants as one Python module, which
numba compiles to machine code. Signals of time alone still come from numpy, vectorised
over the stage times of a chunk of steps; the parameters are arrays the compiled code reads,
so a module serves every value of them and numba's disk cache serves later processes.

The generated source holds only names we make up, slot numbers, shapes and constants of
this module: nothing of the diagram file. A variant whose step fails in any way (a block's
check, a value that is not finite) marks itself failed, and the run is done again by the
numpy loop, which names the block, the signal and the time exactly as always.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import DiagramError, Interrupted, SimulationError
from ..framework.block import bound

WORK = 1 << 18  # variant-steps per compiled call: progress, interrupts and tables go by these
STAGES = {"euler": 1, "rk4": 3}  # distinct stage times per step: t (and t + h/2, t + h)
ROUNDING = 4 * np.finfo(float).eps  # a 2 x 2 determinant this small against its terms is 0
INLINE = 150  # lines of a stage numba inlines into the loop: faster steps, but each copy costs
              # compile time (a 6-joint arm's stage, ~600 lines, would take ~40 s to compile)


class Emitter:
    """Collects a block's straight-line code: `let` names a value, `param` reads an array."""

    def __init__(self, batch: tuple[int, ...]):
        self.batch = batch
        self.lines: list[str] = []
        self.params: list[np.ndarray] = []   # (1 or variants, size) each, read as P{n}[j, e]
        self._given: dict[int, tuple] = {}   # id of a parameter -> (it, its P number)
        self._seen: dict[str, str] = {}      # expression -> its name: a common subexpression once

    def let(self, expression: str) -> str:
        """A local name holding `expression` (the same one when it was given before)."""
        if expression not in self._seen:
            name = f"v{len(self._seen)}"
            self.lines.append(f"{name} = {expression}")
            self._seen[expression] = name
        return self._seen[expression]

    def param(self, value, shape: tuple[int, ...]) -> list[str]:
        """The elements (C order) of a parameter of `shape`, per variant when it has the batch
        axes in front; the compiled code reads them from an array, so one module serves all
        values."""
        given = self._given.get(id(value))
        if given is not None and given[0] is value:  # one robot's links, read by two blocks
            return [self.let(f"P{given[1]}[{given[2]}, {e}]") for e in range(given[3])]
        original, value = value, np.asarray(value, dtype=float)
        if value.shape == tuple(shape):
            rows, index = 1, "0"
        elif self.batch and value.shape == self.batch + tuple(shape):
            rows, index = math.prod(self.batch), "j"
        else:
            raise ValueError(f"parameter of shape {value.shape} is not {shape} or batched")
        self.params.append(np.array(value.reshape(rows, -1)))  # writeable: one numba type
        n, size = len(self.params) - 1, max(1, math.prod(shape))
        self._given[id(original)] = (original, n, index, size)
        return [self.let(f"P{n}[{index}, {e}]") for e in range(size)]

    def check(self, condition: str) -> None:
        """The variant fails (and the numpy loop runs it to say why) when `condition` holds."""
        self.lines.append(f"if {condition}:")
        self.lines.append("    ok = False")


def dot(a, b) -> str:
    """The expression sum a_i b_i."""
    return " + ".join(f"{x} * {y}" for x, y in zip(a, b)) or "0.0"


def matvec(e: Emitter, rows, v) -> list[str]:
    return [e.let(dot(row, v)) for row in rows]


def transpose(rows):
    return [list(column) for column in zip(*rows)]


def matmul(e: Emitter, A, B) -> list[list[str]]:
    columns = transpose(B)
    return [[e.let(dot(row, column)) for column in columns] for row in A]


def solve(e: Emitter, A, b, singular: bool = False) -> list[str]:
    """A^-1 b for a square A of at most 3 rows, by its adjugate (Cramer's rule for 2 x 2, as
    the numpy blocks do); with `singular`, the variant fails where det A is 0, or for 2 x 2
    within rounding of 0 as blocks.robot._solve says."""
    n = len(A)
    if n == 1:
        det = A[0][0]
        x = [e.let(f"{b[0]} / {det}")]
    elif n == 2:
        (a11, a12), (a21, a22) = A
        diagonal, cross = e.let(f"{a11} * {a22}"), e.let(f"{a12} * {a21}")
        det = e.let(f"{diagonal} - {cross}")
        if singular:
            e.check(f"abs({det}) <= {float(ROUNDING)!r} * (abs({diagonal}) + abs({cross}))")
        x = [e.let(f"({a22} * {b[0]} - {a12} * {b[1]}) / {det}"),
             e.let(f"({a11} * {b[1]} - {a21} * {b[0]}) / {det}")]
    else:
        def cofactor(i, k):
            r, s = [m for m in range(3) if m != i], [m for m in range(3) if m != k]
            sign = "" if (i + k) % 2 == 0 else "-"
            return e.let(f"{sign}({A[r[0]][s[0]]} * {A[r[1]][s[1]]} - "
                         f"{A[r[0]][s[1]]} * {A[r[1]][s[0]]})")

        C = [[cofactor(i, k) for k in range(3)] for i in range(3)]
        det = e.let(dot(A[0], C[0]))
        x = [e.let(f"({dot([C[k][i] for k in range(3)], b)}) / {det}") for i in range(3)]
    if singular and n != 2:
        e.check(f"{det} == 0.0")
    return x


def reshaped(flat: list[str], shape: tuple[int, ...]):
    """A flat list of names as nested lists of `shape` (rows of a matrix)."""
    if len(shape) <= 1:
        return list(flat)
    size = math.prod(shape[1:])
    return [reshaped(flat[i * size:(i + 1) * size], shape[1:]) for i in range(shape[0])]


class Plan:
    """The generated module of one diagram, its solver and its kept signals, and how to run it."""

    def __init__(self, diagram, solver: str, kept):
        if solver not in STAGES:
            raise DiagramError(f"the fused mode runs the fixed-step solvers euler and rk4, not "
                               f"'{solver}'", file=diagram.file,
                               hint="use solver: rk4, or run without fused")
        self.diagram, self.solver = diagram, solver
        timed = {s.name for s in diagram._timed}
        fed = {s.name for s in diagram._path} | {s.name for s in diagram._stateful}
        produced = {k for s in diagram._steps if s.name not in timed for _, k in s.outputs}
        self.logged = [s for s in kept if s.slot in produced]
        self.tabled = [s for s in kept if s.slot not in produced]
        need = {s.slot for s in self.logged}
        for step in reversed(diagram._steps):  # what the logged signals need beyond the path
            if step.name not in timed and any(k in need for _, k in step.outputs):
                fed.add(step.name)
                need.update(k for _, k in step.inputs)
        self.steps = [s for s in diagram._steps if s.name in fed]
        self.path = {s.name for s in diagram._path}
        self.size = diagram.x0.shape[-1]
        self.variants = max(1, math.prod(diagram.batch))
        need = {k for s in self.steps for _, k in s.inputs}
        self.looked_up = [k for s in diagram._timed for _, k in s.outputs if k in need]
        scratch: list = [None] * len(diagram.signals)  # which signals of time alone are swept
        diagram._evaluate(np.zeros((1,) + (1,) * len(diagram.batch)), None, scratch,
                          steps=diagram._timed)
        self.tables_batched = [any(n > 1 for n in np.shape(scratch[k])[1:1 + len(diagram.batch)])
                               for k in self.looked_up]
        self.source, self.params = self._generate()

    def _generate(self) -> tuple[str, list[np.ndarray]]:
        diagram, e = self.diagram, Emitter(self.diagram.batch)
        names: dict[int, list[str]] = {}
        for n, k in enumerate(self.looked_up):
            size = max(1, math.prod(diagram.signals[k].shape))
            batched = self.tables_batched[n]
            names[k] = [e.let(f"T{n}[r, {'j' if batched else 0}, {i}]") for i in range(size)]
        state = [f"x{i}" for i in range(self.size)]
        rates: list[str] = []
        for step in self.steps:
            if step.name in self.path:
                self._emit_output(e, step, names, state)
        for step in diagram._stateful:
            x = state[step.state]
            u = {port: names[k] for port, k in step.inputs}
            rate = bound(step.block.fused_derivative, step.sig)(e, x, u)
            if rate is None:
                raise self._unfused(step)
            rates += rate
        body = e.lines
        e.lines = []
        for step in self.steps:
            if step.name not in self.path and step.block.outputs:
                self._emit_output(e, step, names, state)
        for n, s in enumerate(self.logged):
            for i, value in enumerate(names[s.slot]):
                e.lines.append(f"L{n}[j, i, {i}] = {value}")
                e.lines.append(f"ok = ok and math.isfinite({value})")
        late = e.lines
        source = self._module(body, late, rates, len(e.params))
        return source, e.params

    def _emit_output(self, e, step, names, state) -> None:
        x = None if step.state is None else state[step.state]
        u = {port: names[k] for port, k in step.inputs} if step.block.feedthrough else {}
        out = bound(step.block.fused, step.sig)(e, x, u)
        if out is None:
            raise self._unfused(step)
        for port, k in step.outputs:
            names[k] = list(out[port])

    def _unfused(self, step) -> DiagramError:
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
                            hint="fused forms exist for Integrator, RobotKinematics, Sum, Gain, "
                                 "Saturation, Mux, Demux and ForwardKinematics, Jacobian and "
                                 "JacobianInverse on planar robots and, for the position task, "
                                 "DH robots; run it without fused (the numpy loop runs every "
                                 "block)")

    def _module(self, body, late, rates, params) -> str:
        """stage(): f at one stage, logging the kept signals when asked; run(): steps k0 ..
        k1-1 of every variant (in parallel), their samples logged variant by variant into
        L (fast to write) and then copied to O, the traces' layout (sample, variant, element)."""
        logs = len(self.logged)
        args = ", ".join([*(f"P{n}" for n in range(params)),
                          *(f"T{n}" for n in range(len(self.looked_up))),
                          *(f"L{n}" for n in range(logs))])
        tail = f", {args}" if args else ""
        copies = [line for n in range(logs) for line in (
            f"        for e in range(L{n}.shape[2]):",
            f"            O{n}[i0 + i, j, e] = L{n}[j, i, e]")]
        outputs = "".join(f", O{n}" for n in range(logs))
        xs = [f"x{i}" for i in range(self.size)]
        lines = ["import math", "from numba import njit, prange", "", "",
                 f"@njit(cache=True, inline={'always' if len(body) <= INLINE else 'never'!r})",
                 f"def stage(j, r, t, log, i, {', '.join(xs)}{tail}):",
                 "    ok = True",
                 *(f"    {line}" for line in body),
                 "    if log:",
                 *(f"        {line}" for line in late or ["pass"]),
                 f"    return ok, {', '.join(rates)}", "", "",
                 f"@njit(cache=True, parallel={self.variants > 1})",
                 f"def run(X, grid, k0, k1, every, i0, rows, last, failed{tail}{outputs}):",
                 "    for j in prange(X.shape[0]):",
                 *(f"        x{i} = X[j, {i}]" for i in range(self.size)),
                 "        i = 0",
                 "        good = True",
                 "        for k in range(k0, k1):",
                 "            t = grid[k]",
                 "            h = grid[k + 1] - t",
                 "            log = k % every == 0",
                 *self._step(xs, tail),
                 "            if not good:",
                 "                failed[j] = k",
                 "                break",
                 *(f"            x{n} = y{n}" for n in range(self.size)),
                 "            if log:",
                 "                i += 1",
                 "        if good and last:",
                 f"            good, {', '.join(f'y{n}' for n in range(self.size))} = stage("
                 f"j, {STAGES[self.solver]} * (k1 - k0), grid[k1], True, i, {', '.join(xs)}{tail})",
                 "            if not good:",
                 "                failed[j] = k1",
                 *(f"        X[j, {i}] = x{i}" for i in range(self.size)),
                 "    for i in prange(rows):",
                 "        for j in range(X.shape[0]):" if copies else "        pass",
                 *(f"    {line}" for line in copies), ""]
        return "\n".join(lines)

    def _step(self, xs, tail) -> list[str]:
        """One Euler or RK4 step from x to y, as solvers.py takes it (the same arithmetic)."""
        n = range(self.size)

        def call(result, row, t, log, i, state):
            return (f"            ok{result}, {', '.join(f'{result}{m}' for m in n)} = stage("
                    f"j, {row}, {t}, {log}, {i}, {', '.join(state)}{tail})")

        finite = " and ".join(f"math.isfinite(y{m})" for m in n)
        if self.solver == "euler":
            return [call("a", "k - k0", "t", "log", "i", xs),
                    *(f"            y{m} = x{m} + h * a{m}" for m in n),
                    f"            good = oka and {finite}"]
        return ["            half = 0.5 * h",
                "            r = 3 * (k - k0)",
                call("a", "r", "t", "log", "i", xs),
                call("b", "r + 1", "t + half", "False", "0", [f"x{m} + half * a{m}" for m in n]),
                call("c", "r + 1", "t + half", "False", "0", [f"x{m} + half * b{m}" for m in n]),
                call("d", "r + 2", "t + h", "False", "0", [f"x{m} + h * c{m}" for m in n]),
                *(f"            y{m} = x{m} + (h / 6.0) * (a{m} + 2.0 * (b{m} + c{m}) + d{m})"
                  for m in n),
                f"            good = oka and okb and okc and okd and {finite}"]

    def compiled(self):
        """The module's `run`, compiled (or loaded from numba's cache)."""
        return _load(self.source).run

    def tables(self, grid, k0: int, k1: int) -> list[np.ndarray]:
        """The looked-up signals of time alone at every stage time of steps k0 .. k1-1, and
        at grid[k1]: rows S (k - k0) + s, as the compiled loop reads them."""
        if not self.looked_up:
            return []
        t, h = grid[k0:k1], np.diff(grid[k0:k1 + 1])
        stages = [t] if self.solver == "euler" else [t, t + 0.5 * h, t + h]
        times = np.append(np.stack(stages, axis=-1).ravel(), grid[k1])
        diagram = self.diagram
        scratch: list = [None] * len(diagram.signals)
        diagram._evaluate(times.reshape((-1,) + (1,) * len(diagram.batch)), None, scratch,
                          steps=diagram._timed)
        tables = []
        for k, batched in zip(self.looked_up, self.tables_batched):
            shape = diagram.signals[k].shape
            axes = diagram.batch if batched else (1,) * len(diagram.batch)
            value = np.broadcast_to(scratch[k], (len(times),) + axes + shape)
            tables.append(np.array(value.reshape(len(times), math.prod(axes),
                                                 max(1, math.prod(shape)))))
        return tables

    def run(self, settings, traces, progress=None) -> None:
        """Fill `traces`; SimulationError (the caller then runs the numpy loop) when a variant
        fails, Interrupted with the traces so far on Ctrl-C (between compiled calls)."""
        diagram, grid = self.diagram, settings.grid()
        run, every, last = self.compiled(), settings.log_every, len(grid) - 1
        X = np.array(np.broadcast_to(diagram.x0.reshape(-1, self.size),
                                     (self.variants, self.size)))  # a copy the loop writes
        samples = len(traces.times)
        logs = [np.empty((samples, self.variants, max(1, math.prod(s.shape))))
                for s in self.logged]  # the traces' own layout: they keep these arrays
        failed = np.full(self.variants, -1, dtype=np.int64)
        chunk = max(1, WORK // self.variants)
        buffers = [np.empty((self.variants, min(chunk, last) // every + 2, log.shape[-1]))
                   for log in logs]
        count = 0
        try:
            for k0 in range(0, last, chunk):
                k1 = min(last, k0 + chunk)
                final = k1 == last and last % every == 0
                rows = (k1 - 1) // every + 1 + final - count
                run(X, grid, k0, k1, every, count, rows, final, failed, *self.params,
                    *self.tables(grid, k0, k1), *buffers, *logs)
                if (failed >= 0).any():
                    raise SimulationError("a fused step failed", time=float(grid[failed.max()]))
                count += rows
                if progress is not None:
                    progress(k1, last)
        except KeyboardInterrupt:
            self._fill(traces, logs, count)
            raise Interrupted("interrupted", time=float(traces.times[count - 1])
                              if count else None) from None
        self._fill(traces, logs, count)

    def _fill(self, traces, logs, count: int) -> None:
        """The traces: the compiled loop's logs as they are (it checked them), and the
        signals of time alone at the samples, checked here."""
        diagram, times = self.diagram, traces.times
        shape = (len(times),) + diagram.batch
        timed = iter(diagram._chunk(times, None, self.tabled) if self.tabled else [])
        logged = {s.slot: log for s, log in zip(self.logged, logs)}
        arrays = []
        for s in traces.signals:
            if s.slot in logged:
                arrays.append(logged[s.slot].reshape(shape + s.shape))
                continue
            column = np.array(next(timed))
            if not np.isfinite(column[:count]).all():
                raise SimulationError(f"signal '{s.name}' is not finite", block=s.block)
            arrays.append(column)
        traces.adopt(arrays, count)


_MODULES: dict[str, object] = {}


def _load(source: str):
    """The generated module, written once into the cache folder so numba can cache its code."""
    key = hashlib.sha256(source.encode()).hexdigest()[:24]
    if key in _MODULES:
        return _MODULES[key]
    try:
        import numba  # noqa: F401
    except ImportError:
        raise DiagramError("the fused mode needs numba",
                           hint="pip install 'blocksim[fast]'") from None
    folder = _cache_folder()
    path = folder / f"blocksim_fused_{key}.py"
    if not path.exists() or path.read_text() != source:
        with atomic_path(path) as temporary:
            temporary.write_text(source)
    name = f"blocksim_fused_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache finds the module it compiled by its name
    spec.loader.exec_module(module)
    _MODULES[key] = module
    return module


def _cache_folder() -> Path:
    """$BLOCKSIM_CACHE, else ~/.cache/blocksim/fused: ours alone (mode 0700)."""
    folder = Path(os.environ.get("BLOCKSIM_CACHE") or
                  Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
                  / "blocksim" / "fused")
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    if sys.platform != "win32" and folder.stat().st_mode & 0o077:
        os.chmod(folder, 0o700)
    return folder
