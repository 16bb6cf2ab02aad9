"""From a DiagramSpec to blocks and wires: evaluate parameters, make robots, construct blocks,
resolve every wire to ports. Every error of a file that can be found is collected and
reported together, each with its file, line, block and port."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import DiagramError, DiagramErrors, ParameterError, suggest
from ..library import CATALOGUE
from ..robotics.robots import make_robot
from . import expr
from .spec import DiagramSpec, Errors, Marked, shown

BLOCK_EXTRAS = ("layout", "label")
FAILED = object()          # in place of a robot that could not be made (its error is reported)


class _Reported(Exception):
    """A value names a part whose own error is already reported: say nothing more."""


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


class _Collector:
    """Gathers the errors of one file, each placed at its line (up to spec.MAX_ERRORS)."""

    def __init__(self, file: str):
        self.file = file
        self.errors = Errors(file)

    def add(self, message: str, line=None, block=None, port=None, hint=None):
        self.errors.append(DiagramError(message, file=self.file, line=line, block=block,
                                        port=port, hint=hint))

    def place(self, error: DiagramError, prefix: str, line, block=None):
        error.message = f"{prefix}{error.message}"
        error.file, error.line, error.block = self.file, line, block
        self.errors.append(error)

    def raise_if_any(self):
        if self.errors:
            raise DiagramErrors(self.errors)


def split_overrides(spec: DiagramSpec, overrides: Mapping[str, Any]):
    """`--set` items as (parameters, {block: {param: value}}, {robot: {key: value}})."""
    parameters, blocks, robots = {}, {}, {}
    errors = _Collector(spec.file)
    for name, value in overrides.items():
        head, dot, key = str(name).partition(".")
        if not dot:
            if head in spec.parameters:
                parameters[head] = value
            else:
                errors.add(f"--set {name}: the diagram has no parameter '{head}'",
                           hint=suggest(head, spec.parameters) or
                           f"parameters: {', '.join(spec.parameters) or '(none)'}")
        elif head in spec.blocks:
            blocks.setdefault(head, {})[key] = value
        elif head in spec.robots:
            robots.setdefault(head, {})[key] = value
        else:
            errors.add(f"--set {name}: the diagram has no block or robot '{head}'",
                       hint=suggest(head, list(spec.blocks) + list(spec.robots)))
    errors.raise_if_any()
    return parameters, blocks, robots


def number(raw, names: Mapping[str, Any]):
    """A numeric value: arrays pass through, the rest goes to the restricted evaluator."""
    if isinstance(raw, np.ndarray):
        return raw.astype(float)
    return expr.evaluate_value(raw, names)


def evaluate_parameters(spec: DiagramSpec, overrides: Mapping[str, Any], errors: _Collector):
    """Each parameter in file order, over the ones before it."""
    values: dict[str, Any] = {}
    for name, raw in spec.parameters.items():
        raw = overrides.get(name, raw)
        try:
            values[name] = number(raw, values)
        except DiagramError as exc:
            errors.place(exc, f"parameter '{name}': ", spec.parameters.line_of(name))
    return values


def make_robots(spec: DiagramSpec, parameters, overrides, errors: _Collector):
    robots = {}
    for name, body in spec.robots.items():
        line = spec.robots.line_of(name)
        if not isinstance(body, dict):
            errors.add(f"robot '{name}' needs a mapping, e.g. {{model: planar, links: [1, 1]}}",
                       line=line)
            robots[name] = FAILED
            continue
        entry = dict(body, **overrides.get(name, {}))
        try:
            robots[name] = make_robot(entry, lambda value: number(value, parameters))
        except ParameterError as exc:
            key_line = body.line_of(exc.param) if isinstance(body, Marked) else line
            errors.place(exc, f"robot '{name}': ", key_line)
            robots[name] = FAILED
        except DiagramError as exc:
            errors.place(exc, f"robot '{name}': ", line)
            robots[name] = FAILED
    return robots


def _convert(param, raw, parameters, robots):
    """The constructor argument for one parameter of the kind the block declares."""
    if param.kind == "number":
        return number(raw, parameters)
    if param.kind == "robot":
        if not isinstance(raw, str) or raw not in robots:
            raise ParameterError(param.name, f"unknown robot {shown(raw)}",
                                 hint=suggest(raw, robots) or
                                 f"robots: {', '.join(map(str, robots)) or '(none: add a robots: section)'}")
        if robots[raw] is FAILED:
            raise _Reported()
        return robots[raw]
    if param.kind == "flag":
        flag = {"true": True, "false": False}.get(raw.lower(), raw) if isinstance(raw, str) else raw
        if not isinstance(flag, bool):
            raise ParameterError(param.name,
                                 f"'{param.name}' must be true or false, not {shown(raw)}")
        return flag
    if not isinstance(raw, str):
        raise ParameterError(param.name, f"'{param.name}' must be text, not {shown(raw)}")
    if param.kind == "choice" and raw not in param.choices:
        raise ParameterError(param.name, f"'{param.name}' must be one of "
                                         f"{', '.join(param.choices)}, not '{raw}'",
                             hint=suggest(raw, param.choices))
    return raw


def make_block(name: str, block_spec, parameters, robots, overrides, errors: _Collector):
    """The block `name`, or None after recording why it cannot be made."""
    cls = CATALOGUE.get(block_spec.type)
    if cls is None:
        errors.add(f"block '{name}': unknown block type '{block_spec.type}'",
                   line=block_spec.params.line_of("type") if "type" in block_spec.params.lines
                   else block_spec.line, block=name,
                   hint=suggest(block_spec.type, CATALOGUE) or "see `blocksim blocks`")
        return None
    known = {param.name: param for param in cls.params}
    given = dict(block_spec.params, **overrides.get(name, {}))
    ok = True
    for key in given:
        if key not in known and key not in BLOCK_EXTRAS:
            ok = False
            errors.add(f"block '{name}' ({cls.type_name}) has no parameter '{key}'",
                       line=block_spec.params.line_of(key), block=name,
                       hint=suggest(key, known) or
                       f"its parameters: {', '.join(known) or '(none)'}")
    kwargs = {}
    for param in cls.params:
        line = block_spec.params.line_of(param.name)
        if param.name not in given:
            if param.required:
                ok = False
                errors.add(f"block '{name}' ({cls.type_name}) needs parameter '{param.name}'",
                           line=block_spec.line, block=name, hint=param.doc)
            continue
        try:
            kwargs[param.name] = _convert(param, given[param.name], parameters, robots)
        except _Reported:
            ok = False
        except DiagramError as exc:
            ok = False
            errors.place(exc, f"block '{name}': {param.name}: " if not isinstance(exc, ParameterError)
                         else f"block '{name}': ", line, name)
    if not ok:
        return None
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        errors.place(exc, f"block '{name}' ({cls.type_name}): ",
                     block_spec.params.line_of(exc.param) if exc.param else block_spec.line, name)
    except DiagramError as exc:
        errors.place(exc, f"block '{name}' ({cls.type_name}): ", block_spec.line, name)
    except (ValueError, TypeError, ArithmeticError) as exc:
        errors.add(f"block '{name}' ({cls.type_name}): {exc}", line=block_spec.line, block=name)
    return None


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
        hint = suggest(port, names) or f"its {side}s: {', '.join(names) or '(none)'}"
    errors.add(f"wire '{wire.text}': block '{block_name}' has no {side} '{port}'",
               line=wire.line, block=block_name, port=port, hint=hint)
    return None


def resolve_wires(spec: DiagramSpec, blocks, errors: _Collector) -> list[Wire]:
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


def build(spec: DiagramSpec, overrides: Mapping[str, Any] | None = None) -> Built:
    """Every part of the diagram made and checked; DiagramErrors with all that is wrong."""
    parameter_overrides, block_overrides, robot_overrides = split_overrides(spec, overrides or {})
    errors = _Collector(spec.file)
    parameters = evaluate_parameters(spec, parameter_overrides, errors)
    if len(parameters) < len(spec.parameters):
        errors.raise_if_any()
    with np.errstate(all="ignore"):  # a block set up with an overflow is named when it outputs it
        robots = make_robots(spec, parameters, robot_overrides, errors)
        blocks = {}
        for name, block_spec in spec.blocks.items():
            block = make_block(name, block_spec, parameters, robots, block_overrides, errors)
            if block is not None:
                blocks[name] = block
    wires = resolve_wires(spec, blocks, errors)
    errors.raise_if_any()
    used = dict(parameters)
    for name, values in block_overrides.items():
        kinds = {param.name: param.kind for param in blocks[name].params}
        for key, value in values.items():
            used[f"{name}.{key}"] = (number(value, parameters) if kinds.get(key) == "number"
                                     else value)  # BLOCK_EXTRAS (label, layout) have no kind
    for name, values in robot_overrides.items():
        for key, value in values.items():
            try:
                used[f"{name}.{key}"] = number(value, parameters)
            except DiagramError:
                used[f"{name}.{key}"] = value  # a text field, such as the model's name
    return Built(spec, parameters, robots, blocks, wires, used)


def rebuild(spec: DiagramSpec, built: Built, overrides: Mapping[str, Any], blocks, robots=()):
    """The named `blocks` (and `robots`) made anew with `overrides`, the rest of `built` kept:
    one variant of a sweep. DiagramErrors with all that is wrong."""
    parameter_overrides, block_overrides, robot_overrides = split_overrides(spec, overrides)
    errors = _Collector(spec.file)
    parameters = (evaluate_parameters(spec, parameter_overrides, errors) if parameter_overrides
                  else built.parameters)
    errors.raise_if_any()
    models = dict(built.robots)
    if robots:
        made = make_robots(spec, parameters, robot_overrides, errors)
        models.update((name, made[name]) for name in robots if name in made)
    made = {name: make_block(name, spec.blocks[name], parameters, models, block_overrides, errors)
            for name in blocks}
    errors.raise_if_any()
    return made
