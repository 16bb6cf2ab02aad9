"""A diagram file with some scalar values written in, everything else kept as it is.

`tune` writes tuned.yaml this way: each value is found at the line its key has in the file
(blocksim.files.spec keeps line marks) and only that scalar's text is replaced, so comments,
layout and quoting elsewhere stay byte for byte. The result is read again and must differ
from the file in those values alone, else DiagramError (nothing half-written).
"""

from __future__ import annotations

import re
from typing import Mapping

import yaml

from ..errors import DiagramError
from .spec import SUBSYSTEM, DiagramSpec

_SCALAR = r"""("(?:[^"\\]|\\.)*"|'(?:[^']|'')*'|[^,{}\[\]#\s'"](?:[^,}\]#]*[^,}\]#\s])?)"""


def _place(spec: DiagramSpec, name: str) -> tuple[list[str], str, int | None]:
    """The path of keys to the value `name` sets in the file's data, its key and line."""
    head, dot, key = name.partition(".")
    if not dot:
        return ["parameters", head], head, spec.parameters.line_of(head)
    if head in spec.blocks and spec.blocks[head].type != SUBSYSTEM:
        params = spec.blocks[head].params
        if key in params:
            return ["blocks", head, key], key, params.line_of(key)
    elif head in spec.robots and isinstance(spec.robots[head], dict) and key in spec.robots[head]:
        return ["robots", head, key], key, spec.robots[head].line_of(key)
    raise DiagramError(f"tuned.yaml: '{name}' has no value in the file to write the tuned one "
                       "over", file=spec.file, hint="give it a value in the file, or tune a "
                                                    "parameter of the diagram")


def rewritten(spec: DiagramSpec, values: Mapping[str, float]) -> str:
    """The file's text with each value of `values` (NAME: number) written over its own."""
    lines = spec.text.splitlines(keepends=True)
    expected = yaml.safe_load(spec.text)
    for name, value in values.items():
        path, key, line = _place(spec, name)
        pattern = re.compile(rf"(?<![\w.-])({re.escape(key)}[ \t]*:[ \t]+){_SCALAR}")
        found = list(pattern.finditer(lines[line - 1])) if line else []
        if len(found) != 1:
            raise DiagramError(f"tuned.yaml: the value of '{name}' is not one scalar on line "
                               f"{line}; it cannot be written over", file=spec.file, line=line)
        text = lines[line - 1]
        match = found[0]
        lines[line - 1] = text[:match.start(2)] + repr(float(value)) + text[match.end(2):]
        place = expected
        for step in path[:-1]:
            place = place[step]
        place[path[-1]] = float(value)
    result = "".join(lines)
    try:
        written = yaml.safe_load(result)
    except yaml.YAMLError:
        written = None
    if written != expected:
        raise DiagramError("tuned.yaml: writing the tuned values changed more than them",
                           file=spec.file, hint="write them in by hand: " + ", ".join(
                               f"{k} = {v!r}" for k, v in values.items()))
    return result
