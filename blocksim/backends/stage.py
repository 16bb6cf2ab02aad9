"""The fused engine's generated functions, stage() and hit(): the blocks' fused forms (block
rule 12) as straight-line code on scalars, cut into parts when long.

numba's compile time grows faster than the length of one function, so a stage longer than
PART lines is cut into parts, each a function of its own (LLVM's alone grows about linearly,
so the native compiler's parts are long); a signal computed in one part and read in a later
one crosses in the scratch array of slots S. A stage may be written for four
variants a call (blocksim.backends.lanes).
"""

from __future__ import annotations

import math

from ..framework.block import bound
from . import lanes
from .emit import Emitter
from .modules import used

PART = {"native": 4000, "numba": 250}  # lines of one generated function, by compiler


class Parts:
    """One generated function's straight-line code, from the blocks' fused forms; cut (when
    `cut`) into parts of about PART lines, each a function `<name>_part<n>` of the same
    arguments, the values a later part reads kept in the scratch array S. `program`: the
    blocksim.backends.fused.Program it is written for (its slots, tables and hits)."""

    def __init__(self, e: Emitter, program, name: str, arguments: str, parts: str,
                 header=()):
        self.e, self.program, self.name, self.arguments = e, program, name, arguments
        self.part_arguments = parts         # the parts' arguments (the function's, but `log`)
        self.header = list(header)          # the first lines of the function and its parts
        self.parts: list[list[str]] = []    # the parts' lines
        self.here: dict[int, list[str]] = {}  # slot -> its element names in this function
        self.stored: set[int] = set()       # slots kept in S
        self.count = 0                      # names made up here (h0, h1, ...)
        self.wide = False                   # written for four variants a call (lanes)

    def write(self, sections, cut: bool) -> list[list[str]]:
        """The body of each of `sections` (lists of (kind, step or signal)): "out" a step's
        outputs, "rate" its derivative into s[j, q], "log" a signal into the log, "hit" a step
        at a hit, "update" its discrete state; for events (blocksim.backends.crossings),
        "guard" a step's event functions into g[j], "act" its state after the events F[j]
        into xn[j], "begin" its state at the start into xn[j]. Each body is the code itself, or (`cut`) the
        calls of its parts, a new part at least for every section."""
        items = [(n, kind, item) for n, section in enumerate(sections) for kind, item in section]
        reads = [self._reads(kind, item) for _, kind, item in items]
        bodies: list[list[str]] = [[] for _ in sections]
        finite, done = False, 0
        for index, (n, kind, item) in enumerate(items):
            getattr(self, f"_{kind}")(item)
            finite |= kind == "log"
            end = index + 1 == len(items) or items[index + 1][0] != n
            if end or (cut and len(self.e.lines) >= PART[used()]):
                if finite:
                    self.e.lines.append("ok = ok & math.isfinite(f)")
                    finite = False
                if cut:
                    bodies[n].append(self._cut(set().union(*reads[index + 1:])))
                elif end:
                    bodies[n], done = self.e.lines[done:], len(self.e.lines)
        if not cut:
            self.e.function()
        return [[f"    {line}" for line in body] for body in bodies]

    def functions(self) -> list[str]:
        """The parts as njit functions."""
        return [line for n, lines in enumerate(self.parts) for line in self.function(
            [f"    {line}" for line in lines], name=f"{self.name}_part{n}")]

    def function(self, body, tail=(), inline="never", name=None) -> list[str]:
        """The njit function `name` (a part; stage() or hit() by default) of `body`, `tail`;
        for the lanes j .. j+3 when `wide` (blocksim.backends.lanes)."""
        arguments = self.part_arguments if name else self.arguments
        code = [*(f"    {line}" for line in self.header), *body, *(f"    {line}" for line in tail)]
        if self.wide:
            code = lanes.widen(code, "x.shape[0] - 1")
        return [f"@njit(cache=True, error_model=\"numpy\", inline={inline!r})",
                f"def {name or self.name}({arguments}):",
                "    ok = True", "    f = 0.0", *code, "    return ok", ""]

    def _cut(self, later: set) -> str:
        """End this part, the slots computed here that `later` reads kept in S; its call."""
        e, slots = self.e, self.program.slots
        for k, names in self.here.items():
            if k in later and k not in self.stored and k not in self.program.hits.columns \
                    and k not in self.program.tables:
                e.lines += [f"S[j, {slots[k] + m}] = {name}" for m, name in enumerate(names)]
                self.stored.add(k)
        self.parts.append(e.function())
        self.here = {}
        return f"ok &= {self.name}_part{len(self.parts) - 1}({self.part_arguments})"

    def read(self, k) -> list[str]:
        """The element names of slot k here: computed in this function, or read from the held
        outputs (W), the tables of time alone (T, U) or the scratch (S)."""
        if k not in self.here:
            program, let = self.program, self.e.let
            size = elements(program.plan.signals[k].shape)
            if k in program.hits.columns:
                columns = program.hits.columns[k][0]
                self.here[k] = [let(f"W[j, {m}]") for m in range(columns.start, columns.stop)]
            elif k in program.tables:
                array, start = program.tables[k]
                self.here[k] = [let(f"{array}{start + m}]") for m in range(size)]
            elif k in self.stored:
                self.here[k] = [let(f"S[j, {program.slots[k] + m}]") for m in range(size)]
            else:
                raise KeyError(f"slot {k} is read before it is computed")
        return self.here[k]

    def _reads(self, kind, item) -> set:
        if kind == "log":
            return {item.slot}
        if kind in ("out", "hit") and not item.block.feedthrough:
            return set()
        return {k for _, k in item.inputs}

    def _state(self, step) -> list[str] | None:
        """The names of the step's state: its continuous state (x), or its discrete one (Z)."""
        if step.name in self.program.discrete:
            start = self.program.discrete[step.name]
            return [self.e.let(f"Z[j, {start + m}]")
                    for m in range(self.program.hits.sizes[step.name])]
        if step.state is None:
            return None
        return [self.e.let(f"x[j, {m}]") for m in range(step.state.start, step.state.stop)]

    def _out(self, step) -> None:
        u = {port: self.read(k) for port, k in step.inputs} if step.block.feedthrough else {}
        out = bound(step.block.fused, step.sig)(self.e, self._state(step), u)
        if out is None:
            raise self.program.unfused(step)
        for port, k in step.outputs:
            self.here[k] = list(out[port])

    def _rate(self, step) -> None:
        u = {port: self.read(k) for port, k in step.inputs
             if port not in step.block.event_inputs}  # rule 15: the events read those
        rate = bound(step.block.fused_derivative, step.sig)(self.e, self._state(step), u)
        if rate is None:
            raise self.program.unfused(step)
        self.e.lines += [f"s[j, q, {step.state.start + m}] = {value}"
                         for m, value in enumerate(rate)]

    def _log(self, signal) -> None:
        start = self.program.logs[signal.slot]
        for m, name in enumerate(self.read(signal.slot)):
            self.e.lines += [f"L[j, i, {start + m}] = {name}", f"f = f + 0.0 * {name}"]

    def _hit(self, step) -> None:
        """A step at a hit: one without a sample time as always; one with, its new outputs
        kept in W where its rate hits (flag g<rate>), and read back (new or held) after; a
        source with a sample time (Program.sourced) takes its new outputs from the tables."""
        if step.name in self.program.timed:
            return
        if any(step.name == s.name for s in self.program.sourced):
            for _, k in step.outputs:
                array, start = self.program.tables[k]
                size = elements(self.program.plan.signals[k].shape)
                self.here[k] = [self.e.let(f"{array}{start + m}]") for m in range(size)]
        else:
            self._out(step)
        if step.block.sample_time is None:
            return
        flag = f"g{self.program.hits.group[step.name]}"
        for _, k in step.outputs:
            columns = range(*self.program.hits.columns[k][0].indices(self.program.hits.width))
            self.e.lines.append(f"if {flag}:")
            self.e.lines += [f"    W[j, {m}] = {name}" for m, name in zip(columns, self.here[k])]
            self.here[k] = [self._fresh(f"W[j, {m}]") for m in columns]

    def _update(self, step) -> None:
        """A discrete state's next value, kept in Z where the block's rate hits."""
        u = {port: self.read(k) for port, k in step.inputs}
        new = bound(step.block.fused_update, step.sig)(self.e, self._state(step), u)
        if new is None:
            raise self.program.unfused(step)
        start = self.program.discrete[step.name]
        self.e.lines.append(f"if g{self.program.hits.group[step.name]}:")
        self.e.lines += [f"    Z[j, {start + m}] = {value}" for m, value in enumerate(new)]

    def _guard(self, step) -> None:
        u = {port: self.read(k) for port, k in step.inputs}
        g = bound(step.block.fused_guards, step.sig)(self.e, self._state(step), u)
        if g is None:
            raise self.program.unfused(step)
        self.e.lines += [f"g[j, {column}] = {g[i]}"
                         for i, column in self.program.event_columns[step.name] if column >= 0]

    def _act(self, step) -> None:
        fired = [f"F[j, {column}]" if column >= 0 else "0.0"
                 for _, column in self.program.event_columns[step.name]]
        self._new_state(step, step.block.fused_on_event, fired)

    def _begin(self, step) -> None:
        self._new_state(step, step.block.fused_start)

    def _new_state(self, step, method, *more) -> None:
        """A state after an event or at the start, into xn[j] (the rest of xn is x)."""
        if step.state is None:
            return
        u = {port: self.read(k) for port, k in step.inputs}
        new = bound(method, step.sig)(self.e, self._state(step), u, *more)
        if new is None:
            raise self.program.unfused(step)
        self.e.lines += [f"xn[j, {step.state.start + m}] = {value}"
                         for m, value in enumerate(new)]

    def _fresh(self, expression: str) -> str:
        """A new name for `expression`, never shared (it is read after a write)."""
        name = f"h{self.count}"
        self.count += 1
        self.e.lines.append(f"{name} = {expression}")
        return name


def too_long(lines: int) -> bool:
    """Whether a stage of `lines` lines is cut into parts."""
    return lines > PART[used()]


def elements(shape) -> int:
    """The scalars of a signal of `shape` (a scalar signal has one)."""
    return max(1, math.prod(shape))
