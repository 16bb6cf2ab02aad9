"""A file's parts made one by one: parameters in file order, robots, blocks (with the
generic `sample_time:` and `offset:` every block takes). Each error is collected and placed at
its line, so that build can report every error of a file together."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import DiagramError, DiagramErrors, ParameterError, suggest
from ..library import CATALOGUE
from ..robotics.entries import make_robot
from . import expr
from .formula import formula
from .spec import SUBSYSTEM, BlockSpec, DiagramSpec, Errors, Marked, inside, shown

RATE_KEYS = ("sample_time", "offset")     # every block's, unless its type has its own
BLOCK_EXTRAS = ("layout", "label", *RATE_KEYS)
FAILED = object()          # in place of a robot that could not be made (its error is reported)


class _Reported(Exception):
    """A value names a part whose own error is already reported: say nothing more."""


class Collector:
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

    def inside(self, errors: DiagramErrors, block: BlockSpec):
        """The errors of the subsystem `block`, each at its place in this file."""
        for error in errors.errors:
            self.errors.append(inside(error, block, self.file))


def number(raw, names: Mapping[str, Any]):
    """A numeric value: arrays pass through, the rest goes to the restricted evaluator."""
    if isinstance(raw, np.ndarray):
        return raw.astype(float)
    return expr.evaluate_value(raw, names)


def evaluate_parameters(spec: DiagramSpec, overrides: Mapping[str, Any], errors: Collector):
    """Each parameter in file order, over the ones before it."""
    values: dict[str, Any] = {}
    for name, raw in spec.parameters.items():
        raw = overrides.get(name, raw)
        try:
            values[name] = number(raw, values)
        except DiagramError as exc:
            errors.place(exc, f"parameter '{name}': ", spec.parameters.line_of(name))
    return values


def make_robots(spec: DiagramSpec, parameters, overrides, errors: Collector):
    robots = {}
    folder = Path(spec.file).resolve().parent  # a urdf robot's file is read from here
    for name, body in spec.robots.items():
        line = spec.robots.line_of(name)
        if not isinstance(body, dict):
            errors.add(f"robot '{name}' needs a mapping, e.g. {{model: planar, links: [1, 1]}}",
                       line=line)
            robots[name] = FAILED
            continue
        entry = dict(body, **overrides.get(name, {}))
        try:
            robots[name] = make_robot(entry, lambda value: number(value, parameters), folder)
            robots[name].name = name  # messages name the robot as the file does: 'arm'
        except ParameterError as exc:
            key_line = body.line_of(exc.param) if isinstance(body, Marked) else line
            errors.place(exc, f"robot '{name}': ", key_line)
            robots[name] = FAILED
        except DiagramError as exc:
            errors.place(exc, f"robot '{name}': ", line)
            robots[name] = FAILED
    return robots


def data_file(param, raw, file) -> Path:
    """A data file a block reads (Param kind "file"): its path relative to the folder of the
    diagram file `file` (the working folder for a mapping), which it must stay inside."""
    folder = Path(file).resolve().parent
    try:
        path = (folder / raw).resolve() if isinstance(raw, str) and raw.strip() else None
    except (OSError, ValueError):  # a name too long, a NUL byte
        path = None
    if path is None:
        raise ParameterError(param.name, f"'{param.name}' must be a file name, not {shown(raw)}",
                             hint="e.g. file: data.csv")
    if not path.is_relative_to(folder):
        raise ParameterError(param.name, f"file '{raw}' is outside the folder of "
                                         f"{Path(file).name}",
                             hint="a data file lies in the diagram's folder or below it")
    return path


def _convert(param, raw, parameters, robots, file):
    """The constructor argument for one parameter of the kind the block declares."""
    if param.kind == "file":
        return data_file(param, raw, file)
    if param.kind == "number":
        return raw if isinstance(raw, str) and raw in param.choices else number(raw, parameters)
    if param.kind == "expression":
        return formula(raw, parameters)
    if param.kind == "any":
        return raw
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


def make_block(name: str, block_spec, parameters, robots, overrides, errors: Collector):
    """The block `name`, or None after recording why it cannot be made."""
    cls = CATALOGUE.get(block_spec.type)
    if cls is None:
        errors.add(f"block '{name}': unknown block type '{block_spec.type}'",
                   line=block_spec.params.line_of("type") if "type" in block_spec.params.lines
                   else block_spec.line, block=name,
                   hint=suggest(block_spec.type, [*CATALOGUE, SUBSYSTEM])
                   or "see `blocksim blocks`")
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
            kwargs[param.name] = _convert(param, given[param.name], parameters, robots,
                                          errors.file)
        except _Reported:
            ok = False
        except DiagramError as exc:
            ok = False
            errors.place(exc, f"block '{name}': {param.name}: " if not isinstance(exc, ParameterError)
                         else f"block '{name}': ", line, name)
    if not ok:
        return None
    try:
        return _rated(cls(**kwargs), given, known, parameters)
    except ParameterError as exc:
        errors.place(exc, f"block '{name}' ({cls.type_name}): ",
                     block_spec.params.line_of(exc.param) if exc.param else block_spec.line, name)
    except DiagramError as exc:
        errors.place(exc, f"block '{name}' ({cls.type_name}): ", block_spec.line, name)
    except (ValueError, TypeError, ArithmeticError) as exc:
        errors.add(f"block '{name}' ({cls.type_name}): {exc}", line=block_spec.line, block=name)
    return None


def _rated(block, given, known, parameters):
    """`block` at the `sample_time:` and `offset:` given, where its type has no Param of its own
    of that name; ParameterError naming the key."""
    rate = {}
    for key in RATE_KEYS:
        if key in given and key not in known:
            try:
                rate[key] = number(given[key], parameters)
            except DiagramError as exc:
                raise ParameterError(key, f"{key}: {exc.message}", hint=exc.hint) from None
    if not rate:
        return block
    period = rate.get("sample_time", block.sample_time)
    if period is None:
        raise ParameterError("offset", "offset needs a sample_time",
                             hint="e.g. sample_time: 0.01, offset: 0.005")
    return block.with_rate(period, rate.get("offset", block.offset))
