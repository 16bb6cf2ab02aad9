"""From a DiagramSpec to blocks and wires: its parts made (blocksim.files.parts), every wire
resolved to ports. Every error of a file that can be found is collected and reported
together, each with its file, line, block and port.

A Subsystem block is built from its own diagram, with its own parameters and robots (its
`set:` values, over this file's parameters, and `--set sub.NAME=...` override them), then
flattened as Simulink flattens a virtual subsystem: its blocks take their place under the
names `sub.block`, and its Inport and Outport blocks are resolved away into direct wires, so
the port graph (order, shapes, algebraic loops) runs through subsystems unchanged. Every line
of the flat diagram is a line of this file: the blocks and wires of a subsystem file stand at
its block's line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import AlgebraicLoopError, DiagramError, DiagramErrors, suggest
from ..framework.block import MAX_PORTS, Port
from ..library.subsystem import Inport, Outport
from .parts import (
    RATE_KEYS,
    Collector,
    evaluate_parameters,
    make_block,
    make_robots,
    number,
)
from .spec import SUBSYSTEM, BlockSpec, DiagramSpec, Marked, inside

SUBSYSTEM_KEYS = ("file", "diagram", "set", "layout", "label")


@dataclass(frozen=True)
class Wire:
    """A resolved wire from an output port to an input port."""

    source: str
    source_port: str
    target: str
    target_port: str
    line: int | None = None

    @property
    def source_signal(self) -> str:
        return f"{self.source}.{self.source_port}"

    @property
    def target_signal(self) -> str:
        return f"{self.target}.{self.target_port}"

    def __str__(self) -> str:
        return f"{self.source_signal} -> {self.target_signal}"


@dataclass
class Built:
    """The diagram's parts, checked one by one (the graph checks come after)."""

    spec: DiagramSpec
    parameters: dict[str, Any]
    robots: dict[str, Any]
    blocks: dict[str, Any]
    wires: list[Wire]
    used: dict[str, Any]
    subsystems: dict[str, Subsystem] = field(default_factory=dict)  # this file's, by name
    outline: list[Wire] = field(default_factory=list)  # this file's wires, to `sub.port` too
    overrides: dict[str, Any] = field(default_factory=dict)  # what it was built with


@dataclass(frozen=True)
class Subsystem:
    """A Subsystem block, built: its own diagram (itself flattened) and its ports.

    `inputs` and `outputs` are its Inports and Outports; `feeds[input]` lists the inner
    (block, port)s an input feeds, `sources[output]` is the inner (block, port) an output is
    (an input's Inport, for one wired straight through)."""

    name: str
    spec: BlockSpec
    built: Built
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    feeds: dict[str, list[tuple[str, str]]]
    sources: dict[str, tuple[str, str]]

    @property
    def inline(self) -> bool:
        """Its diagram is written in the including file (`diagram:`), lines and all."""
        return "diagram" in self.spec.params


def split_overrides(spec: DiagramSpec, overrides: Mapping[str, Any], label: str = "--set "):
    """`--set` items as (parameters, {block: {param: value}}, {robot: {key: value}}); a
    subsystem's items are `{name: {inner name: value}}` among the blocks'."""
    parameters, blocks, robots = {}, {}, {}
    errors = Collector(spec.file)
    for name, value in overrides.items():
        head, dot, key = str(name).partition(".")
        if not dot:
            if head in spec.parameters:
                parameters[head] = value
            else:
                errors.add(f"{label}{name}: the diagram has no parameter '{head}'",
                           hint=suggest(head, spec.parameters) or
                           f"parameters: {', '.join(spec.parameters) or '(none)'}")
        elif head in spec.blocks:
            blocks.setdefault(head, {})[key] = value
        elif head in spec.robots:
            robots.setdefault(head, {})[key] = value
        else:
            errors.add(f"{label}{name}: the diagram has no block or robot '{head}'",
                       hint=suggest(head, list(spec.blocks) + list(spec.robots)))
    errors.raise_if_any()
    return parameters, blocks, robots


def _port(errors, wire, block_name, port, blocks, side):
    """The port a wire end names (or the block's only port), or None after an error."""
    ports = blocks[block_name].outputs if side == "output" else blocks[block_name].inputs
    names = [p.name for p in ports]
    if port is None:
        if len(names) == 1:
            return names[0]
        listed = ", ".join(names) or "none"
        errors.add(f"wire '{wire.text}': block '{block_name}' has {len(names)} {side}s "
                   f"({listed}); name one", line=wire.line, block=block_name,
                   hint=f"e.g. {block_name}.{names[0]}" if names else None)
        return None
    if port in names:
        return port
    other = blocks[block_name].inputs if side == "output" else blocks[block_name].outputs
    if port in {p.name for p in other}:
        hint = (f"'{port}' is an {'input' if side == 'output' else 'output'} of '{block_name}'; "
                "a wire goes from an output to an input")
    else:
        hint = (side == "input" and _more_inputs(blocks[block_name], port, names)
                or suggest(port, names) or f"its {side}s: {', '.join(names) or '(none)'}")
    errors.add(f"wire '{wire.text}': block '{block_name}' has no {side} '{port}'",
               line=wire.line, block=block_name, port=port, hint=hint)
    return None


def _more_inputs(block, port: str, names: list[str]) -> str | None:
    """For a wire to `in3` of a block with in1 and in2: the parameter value that gives it
    that many inputs (`signs: "+++"`, `n: 3`), found by making the block with it; or None."""
    match = re.fullmatch(r"in(\d+)", port)
    count = len(names)
    if not match or names != [f"in{i}" for i in range(1, count + 1)] or count == 0:
        return None
    wanted = int(match.group(1))
    if not count < wanted <= MAX_PORTS:
        return None
    for param in type(block).params:
        value = getattr(block, param.name, param.default)
        if isinstance(value, str) and len(value) == count:
            candidate = value + value[0] * (wanted - count)
            shown = f'{param.name}: "{candidate}"'
        elif isinstance(param.default, int) and not isinstance(param.default, bool):
            candidate, shown = wanted, f"{param.name}: {wanted}"
        else:
            continue
        try:
            made = type(block)(**{param.name: candidate})
        except Exception:  # not the parameter that counts the inputs
            continue
        if port in {p.name for p in made.inputs}:
            return f"it has {count} inputs; give it {wanted} with {shown}"
    return None


def resolve_wires(spec: DiagramSpec, blocks, errors: Collector) -> list[Wire]:
    """Each wire to its two ports; every input fed exactly once."""
    wires, fed, unknown = [], {}, set()
    for wire in spec.wires:
        ends = []
        for name, port, side in ((wire.source, wire.source_port, "output"),
                                 (wire.target, wire.target_port, "input")):
            if name not in spec.blocks:
                errors.add(f"wire '{wire.text}': unknown block '{name}'", line=wire.line,
                           hint=suggest(name, spec.blocks) or
                           f"blocks: {', '.join(spec.blocks)}")
                ends.append(None)
            elif name not in blocks:
                ends.append(None)
            else:
                ends.append(_port(errors, wire, name, port, blocks, side))
        if None in ends:
            if ends[1] is not None:
                unknown.add(f"{wire.target}.{ends[1]}")  # reported at its wire: no cascade
            continue
        resolved = Wire(wire.source, ends[0], wire.target, ends[1], wire.line)
        if resolved.target_signal in fed:
            errors.add(f"input '{resolved.target_signal}' has two wires (lines "
                       f"{fed[resolved.target_signal].line} and {wire.line})", line=wire.line,
                       block=wire.target, port=ends[1],
                       hint="an input takes one wire; add the signals with a Sum block")
            continue
        fed[resolved.target_signal] = resolved
        wires.append(resolved)
    for name, block in blocks.items():
        for port in block.inputs:
            signal = f"{name}.{port.name}"
            if signal not in fed and signal not in unknown:
                errors.add(f"input '{signal}' is not connected", line=spec.blocks[name].line,
                           block=name, port=port.name,
                           hint=f"add a wire '- SOURCE.PORT -> {signal}'")
    return wires


def _set_values(block: BlockSpec, parameters, errors: Collector) -> dict[str, Any]:
    """A Subsystem's `set:` values over this file's parameters; text that is no expression
    here (a method's name, a robot's model) passes on as written."""
    raw = block.params.get("set", {})
    if not isinstance(raw, dict):
        errors.add(f"block '{block.name}': set must be a mapping of inner names to values",
                   line=block.params.line_of("set"), block=block.name,
                   hint="e.g. set: {arm.links: [1.0, 0.8], gamma.gain: Gamma}")
        return {}
    values = {}
    for key, value in raw.items():
        try:
            values[str(key)] = number(value, parameters)
        except DiagramError as exc:
            if not isinstance(value, str):
                errors.place(exc, f"block '{block.name}': set: {key}: ",
                             raw.line_of(key) if isinstance(raw, Marked) else block.line,
                             block.name)
            values[str(key)] = value
    return values


def make_subsystem(block: BlockSpec, parameters, overrides, errors: Collector):
    """The Subsystem `block` built from its diagram with its `set:` values and `overrides`
    (`--set NAME.inner=...`, inner names as keys), or None after recording what is wrong."""
    name, ok = block.name, True
    for key in block.params:
        if key not in SUBSYSTEM_KEYS:
            ok = False
            errors.add(f"block '{name}' (Subsystem) has no parameter '{key}'",
                       line=block.params.line_of(key), block=name,
                       hint=suggest(key, SUBSYSTEM_KEYS) or
                       f"its parameters: {', '.join(SUBSYSTEM_KEYS)}")
    given = _set_values(block, parameters, errors)
    for values, label, line in ((given, "set: ", block.params.line_of("set")),
                                (overrides, f"--set {name}.", None)):
        try:
            split_overrides(block.inner, values, label)
        except DiagramErrors as exc:
            ok = False
            for error in exc.errors:
                errors.add(f"block '{name}': {error.message}", line=line, block=name,
                           hint=error.hint)
    if not ok:
        return None
    try:
        inner = build(block.inner, {**given, **overrides})
    except DiagramErrors as exc:
        errors.inside(exc, block)
        return None
    ports = {n: b for n, b in inner.blocks.items() if isinstance(b, (Inport, Outport))}
    feeds = {n: [] for n, b in ports.items() if isinstance(b, Inport)}
    sources = {}
    for wire in inner.wires:
        if wire.target in ports:
            sources[wire.target] = (wire.source, wire.source_port)
        elif wire.source in ports:
            feeds[wire.source].append((wire.target, wire.target_port))
    return Subsystem(name, block, inner, tuple(Port(n) for n in feeds),
                     tuple(Port(n) for n in ports if n not in feeds), feeds, sources)


def flatten(spec: DiagramSpec, blocks, subsystems, outline, errors: Collector):
    """The blocks and wires with each subsystem's own in its place, named `sub.block`, and
    each wire to or from a subsystem's port wired to the inner port it stands for."""
    flat = {}
    for name in spec.blocks:
        if name in subsystems:
            flat.update((f"{name}.{inner}", block)
                        for inner, block in subsystems[name].built.blocks.items()
                        if not isinstance(block, (Inport, Outport)))
        elif name in blocks:
            flat[name] = blocks[name]
    fed = {(w.target, w.target_port): w for w in outline}

    def source(name, port, hops=()):
        """The flat output that `name.port` is; None when an input fed by nothing is."""
        if name not in subsystems:
            return name, port
        inner, out = subsystems[name].sources[port]
        if inner not in subsystems[name].feeds:
            return f"{name}.{inner}", out
        wire = fed.get((name, inner))  # an Inport wired straight to an Outport
        if wire is not None and wire.target_signal in hops:
            loop = " -> ".join((*hops, wire.target_signal))
            errors.add(f"algebraic loop through subsystem '{name}': {loop}", line=wire.line,
                       block=name, hint="its output is its input; break the loop with a "
                                        "block with state (Integrator, RobotKinematics)")
            return None
        if wire is None:
            return None
        return source(wire.source, wire.source_port, (*hops, wire.target_signal))

    wires = []
    for wire in outline:
        start = source(wire.source, wire.source_port)
        sub = subsystems.get(wire.target)
        ends = ([(f"{wire.target}.{b}", p) for b, p in sub.feeds[wire.target_port]] if sub
                else [(wire.target, wire.target_port)])
        if start is not None:
            wires += [Wire(*start, block, port, wire.line) for block, port in ends]
    for name, sub in subsystems.items():
        ports = {p.name for p in sub.inputs + sub.outputs}
        wires += [Wire(f"{name}.{w.source}", w.source_port, f"{name}.{w.target}", w.target_port,
                       w.line if sub.inline else sub.spec.line)
                  for w in sub.built.wires if w.source not in ports and w.target not in ports]
    return flat, wires


def build(spec: DiagramSpec, overrides: Mapping[str, Any] | None = None) -> Built:
    """Every part of the diagram made and checked; DiagramErrors with all that is wrong."""
    parameter_overrides, block_overrides, robot_overrides = split_overrides(spec, overrides or {})
    errors = Collector(spec.file)
    parameters = evaluate_parameters(spec, parameter_overrides, errors)
    if len(parameters) < len(spec.parameters):
        errors.raise_if_any()
    with np.errstate(all="ignore"):  # a block set up with an overflow is named when it outputs it
        robots = make_robots(spec, parameters, robot_overrides, errors)
        blocks, subsystems = {}, {}
        for name, block_spec in spec.blocks.items():
            if block_spec.type == SUBSYSTEM:
                made = make_subsystem(block_spec, parameters, block_overrides.get(name, {}),
                                      errors)
            else:
                made = make_block(name, block_spec, parameters, robots, block_overrides, errors)
            if made is not None:
                (subsystems if block_spec.type == SUBSYSTEM else blocks)[name] = made
    parts = {name: blocks[name] if name in blocks else subsystems[name] for name in spec.blocks
             if name in blocks or name in subsystems}
    outline = resolve_wires(spec, parts, errors)
    errors.raise_if_any()
    flat, wires = flatten(spec, blocks, subsystems, outline, errors)
    errors.raise_if_any()
    used = dict(parameters)
    for name, sub in subsystems.items():
        used.update((f"{name}.{key}", value) for key, value in sub.built.used.items())
    for name, values in block_overrides.items():
        if name in subsystems:
            continue
        kinds = {param.name: param.kind for param in blocks[name].params}
        for key, value in values.items():
            used[f"{name}.{key}"] = (number(value, parameters)
                                     if kinds.get(key) == "number" or key in RATE_KEYS
                                     else value)  # label and layout have no kind
    for name, values in robot_overrides.items():
        for key, value in values.items():
            try:
                used[f"{name}.{key}"] = number(value, parameters)
            except DiagramError:
                used[f"{name}.{key}"] = value  # a text field, such as the model's name
    return Built(spec, parameters, robots, flat, wires, used, subsystems, outline,
                 dict(overrides or {}))


def inport_errors(built: Built, fed) -> list[DiagramError]:
    """An error for each subsystem input fed another shape than its Inport's `shape:` says;
    `fed(block, port)`: the shape wired into an input of the flat diagram."""
    errors = []
    for name, sub in built.subsystems.items():
        for port, feeds in sub.feeds.items():
            inport = sub.spec.inner.blocks[port]
            if "shape" not in inport.params or not feeds:
                continue
            given = fed(f"{name}.{feeds[0][0]}", feeds[0][1])
            declared = sub.built.blocks[port].shape
            if given != declared:
                wire = next(w for w in built.outline if (w.target, w.target_port) == (name, port))
                errors.append(DiagramError(
                    f"input '{name}.{port}' has shape {given} (from {wire.source_signal}), but its "
                    f"Inport declares shape {declared}", file=built.spec.file, line=wire.line,
                    block=name, port=port, hint=f"wire a signal of shape {declared}, or change "
                                                f"the Inport's shape: (line {inport.line} of "
                                                f"{sub.spec.params.get('file', 'its diagram')})"))
        nested = inport_errors(sub.built, lambda block, port, at=name: fed(f"{at}.{block}", port))
        errors += [inside(error, sub.spec, built.spec.file) for error in nested]
    return errors


def locate(error: DiagramError, built: Built) -> DiagramError:
    """The diagram's checks' `error` (shapes), told as build tells an error inside a
    subsystem file: at the subsystem's line, `in plant (arm.yaml:8): ...`."""
    for each in error.errors if isinstance(error, DiagramErrors) else [error]:
        if not isinstance(each, AlgebraicLoopError):   # a loop may run through several
            _moved(each, built.subsystems, built.spec.file)
    return error


def _moved(error: DiagramError, subsystems, file: str) -> bool:
    """Whether `error.block` is inside one of `subsystems` from a file; then moved there."""
    head, dot, rest = (error.block or "").partition(".")
    sub = subsystems.get(head) if dot else None
    if sub is None or sub.inline:
        return False
    error.block = rest
    if not _moved(error, sub.built.subsystems, sub.built.spec.file):
        error.line = sub.spec.inner.blocks[rest].line
    inside(error, sub.spec, file)
    return True


def rebuild(spec: DiagramSpec, built: Built, overrides: Mapping[str, Any], blocks, robots=()):
    """The named `blocks` (and `robots`) made anew with `overrides`, the rest of `built` kept:
    one variant of a sweep. A name `sub.x` is one inside the subsystem `sub`, made anew from
    its `set:` values of this variant. DiagramErrors with all that is wrong."""
    parameter_overrides, block_overrides, robot_overrides = split_overrides(spec, overrides)
    errors = Collector(spec.file)
    parameters = (evaluate_parameters(spec, parameter_overrides, errors) if parameter_overrides
                  else built.parameters)
    errors.raise_if_any()
    models = dict(built.robots)
    own = [name for name in robots if "." not in name]
    if own:
        made = make_robots(spec, parameters, robot_overrides, errors)
        models.update((name, made[name]) for name in own if name in made)
    made = {name: make_block(name, spec.blocks[name], parameters, models, block_overrides, errors)
            for name in blocks if "." not in name}
    for head, sub in built.subsystems.items():
        inner = [name[len(head) + 1:] for name in blocks if name.startswith(f"{head}.")]
        if not inner:
            continue
        given = {**_set_values(sub.spec, parameters, errors), **block_overrides.get(head, {})}
        try:
            made.update((f"{head}.{name}", block) for name, block in rebuild(
                sub.spec.inner, sub.built, given, inner,
                [r[len(head) + 1:] for r in robots if r.startswith(f"{head}.")]).items())
        except DiagramErrors as exc:
            errors.inside(exc, sub.spec)
    errors.raise_if_any()
    return made
