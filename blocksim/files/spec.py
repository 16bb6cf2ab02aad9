"""Diagram files: safe YAML -> plain data with the line of every key, block and wire.

Nothing here evaluates a value; `build` does that. A diagram file is untrusted input, so
reading one is bounded: a file of more than MAX_BYTES is refused unread, and its YAML is read
safely, within MAX_NODES values (blocksim.files.yamltext). At most MAX_ERRORS errors are
collected; the rest are not looked for.

A `Subsystem` block holds a diagram: `file:` (relative to the including file, inside its
folder) or `diagram:` inline. Its file is read with the file that includes it, so the bounds
hold for a diagram with all its subsystem files: MAX_BYTES in all, MAX_BLOCKS blocks once
every subsystem is expanded, MAX_DEPTH subsystems inside each other, and no file that
includes itself.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import DiagramError, DiagramErrors, suggest
from .yamltext import Marked, MarkedList, marked, parse_yaml, shown

MAX_BYTES = 1_000_000
MAX_ERRORS = 50
MAX_BLOCKS = 5_000        # blocks of a diagram with its subsystems expanded
MAX_DEPTH = 16            # subsystems inside subsystems
SUBSYSTEM = "Subsystem"   # the block type of a diagram inside a diagram
SECTIONS = ("version", "title", "description", "parameters", "robots", "simulation", "blocks",
            "wires")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
WIRE = re.compile(r"\s*([^\s.\->]+)(?:\.([^\s.\->]+))?\s*->\s*([^\s.\->]+)(?:\.([^\s.\->]+))?\s*\Z")


@dataclass
class BlockSpec:
    name: str
    type: str
    params: Marked
    line: int | None
    inner: DiagramSpec | None = None   # the diagram of a Subsystem block


class Blocks(dict):
    """A file's blocks by name; `sub.name` also finds a block inside the subsystem `sub`, by
    the name the built (flattened) diagram gives it."""

    def __missing__(self, name):
        head, dot, rest = str(name).partition(".")
        outer = dict.get(self, head)
        if not dot or outer is None or outer.inner is None:
            raise KeyError(name)
        return outer.inner.blocks[rest]

    def get(self, name, default=None):
        try:
            return self[name]
        except KeyError:
            return default


@dataclass
class WireSpec:
    text: str
    line: int | None
    source: str
    source_port: str | None
    target: str
    target_port: str | None


@dataclass
class DiagramSpec:
    """A diagram file as data: each section as written, with line marks."""

    file: str
    text: str | None = None
    title: str = ""
    description: str = ""
    parameters: Marked = field(default_factory=Marked)
    robots: Marked = field(default_factory=Marked)
    simulation: Marked = field(default_factory=Marked)
    blocks: Blocks = field(default_factory=Blocks)
    wires: list[WireSpec] = field(default_factory=list)
    top: Marked = field(default_factory=Marked)
    size: int = 0        # blocks with every subsystem expanded (a subsystem counts as one too)


class Errors(list):
    """The errors of one file, up to MAX_ERRORS: adding the last one raises them all."""

    def __init__(self, file: str | None = None):
        super().__init__()
        self.file = file

    def append(self, error: DiagramError) -> None:
        super().append(error)
        if len(self) >= MAX_ERRORS:
            super().append(DiagramError(f"{MAX_ERRORS} errors: stopped looking for more",
                                        file=self.file, hint="fix these first"))
            raise DiagramErrors(list(self))


def _section(top: Marked, key: str, kind: type, errors: list, file: str):
    value = top.get(key)
    if value is None:
        return Marked(line=top.line_of(key)) if kind is Marked else MarkedList()
    if not isinstance(value, kind):
        wanted = "a mapping (name: value lines)" if kind is Marked else "a list (- item lines)"
        errors.append(DiagramError(f"'{key}' must be {wanted}", file=file, line=top.line_of(key)))
        return Marked() if kind is Marked else MarkedList()
    return value


def from_data(top: Any, file: str = "<diagram>", text: str | None = None, *,
              chain: tuple[Path, ...] = (), reading: _Reading | None = None) -> DiagramSpec:
    """Check the layout of a diagram mapping and split it into sections; collects every error.

    Subsystem files are read too: `chain` holds the files that include this one, outermost
    first, and `reading` what the whole diagram has read."""
    reading = reading or _Reading()
    if not isinstance(top, dict):
        raise DiagramError("a diagram file must be a mapping with 'blocks:' and 'wires:'",
                           file=file, line=1)
    try:
        top = marked(top)
    except RecursionError:
        raise DiagramError("the diagram is nested too deeply to read", file=file) from None
    errors = Errors(file)
    for key in top:
        if key not in SECTIONS:
            errors.append(DiagramError(f"unknown section '{key}'", file=file,
                                       line=top.line_of(key),
                                       hint=suggest(key, SECTIONS) or f"sections: {', '.join(SECTIONS)}"))
    spec = DiagramSpec(file=file, text=text, top=top)
    for key in ("title", "description"):
        value = top.get(key, "")
        if not isinstance(value, (str, int, float)):
            errors.append(DiagramError(f"'{key}' must be text", file=file, line=top.line_of(key)))
        else:
            setattr(spec, key, str(value))
    spec.parameters = _section(top, "parameters", Marked, errors, file)
    spec.robots = _section(top, "robots", Marked, errors, file)
    spec.simulation = _section(top, "simulation", Marked, errors, file)
    for key in spec.parameters:
        if not isinstance(key, str) or not NAME.match(key):
            errors.append(DiagramError(f"parameter name {shown(key)} is not a name", file=file,
                                       line=spec.parameters.line_of(key),
                                       hint="names are letters, digits and _, not starting with a digit"))
    blocks = _section(top, "blocks", Marked, errors, file)
    if "blocks" not in top:
        errors.append(DiagramError("the diagram has no 'blocks:' section", file=file, line=1))
    for name, body in blocks.items():
        line = blocks.line_of(name)
        if not isinstance(name, str) or not NAME.match(name):
            errors.append(DiagramError(f"block name {shown(name)} is not a name", file=file, line=line,
                                       hint="names are letters, digits and _, not starting with a digit"))
            continue
        if not isinstance(body, dict) or "type" not in body:
            errors.append(DiagramError(f"block '{name}' needs a mapping with a 'type'", file=file,
                                       line=line, block=name,
                                       hint=f"e.g. {name}: {{type: Gain, gain: 2}}"))
            continue
        params = body if isinstance(body, Marked) else Marked(body, line=line)
        kind = params["type"]
        if not isinstance(kind, str):
            errors.append(DiagramError(f"block '{name}': type must be a block type name",
                                       file=file, line=params.line_of("type"), block=name))
            continue
        rest = Marked({k: v for k, v in params.items() if k != "type"}, line=line)
        rest.lines = {k: params.line_of(k) for k in rest}
        spec.blocks[name] = BlockSpec(name, kind, rest, line)
        if kind == SUBSYSTEM:
            spec.blocks[name].inner = _included(spec.blocks[name], file, chain, reading, errors)
    spec.size = sum(1 + (b.inner.size if b.inner else 0) for b in spec.blocks.values())
    if spec.size > MAX_BLOCKS:
        errors.append(DiagramError(f"with its subsystems expanded, the diagram has more than "
                                   f"{MAX_BLOCKS} blocks", file=file, line=blocks.line,
                                   hint="a subsystem included many times counts each time"))
    wires = _section(top, "wires", MarkedList, errors, file)
    for index, text in enumerate(wires):
        line = wires.lines[index] if index < len(wires.lines) else None
        match = WIRE.match(text) if isinstance(text, str) else None
        if not match:
            errors.append(DiagramError(f"wire {shown(text)} is not of the form 'source.port -> "
                                       "destination.port'", file=file, line=line,
                                       hint="e.g. - planner.pos -> error.in1"))
            continue
        spec.wires.append(WireSpec(text.strip(), line, *match.groups()))
    if errors:
        raise DiagramErrors(errors)
    return spec


@dataclass
class _Reading:
    """What one diagram has read: each subsystem file by its real path, and bytes in all."""

    files: dict[Path, DiagramSpec] = field(default_factory=dict)
    bytes: int = 0
    depth: int = 0       # subsystems inside each other, where it reads now


def inside(error: DiagramError, block: BlockSpec, file: str) -> DiagramError:
    """`error`, found inside the Subsystem `block`, as the including `file` reports it.

    The error of a `file:` subsystem moves to the block's line and says where it is inside,
    `in plant (arm.yaml:8): ...`; one of an inline `diagram:` keeps its line in this file."""
    written = block.params.get("file")
    if isinstance(written, str):
        where = f"{written}:{error.line}" if error.line else written
        error.message = f"in {block.name} ({where}): {error.message}"
        error.line = block.line
    else:
        error.message = f"in {block.name}: {error.message}"
        error.line = error.line or block.line
    error.file = file
    error.block = f"{block.name}.{error.block}" if error.block else block.name
    return error


def _included(block: BlockSpec, file: str, chain, reading: _Reading, errors) -> DiagramSpec | None:
    """The diagram of a Subsystem block, `file:` or `diagram:`; None after an error."""
    params, name = block.params, block.name
    given = [key for key in ("file", "diagram") if key in params]
    if len(given) != 1:
        errors.append(DiagramError(
            f"block '{name}' (Subsystem) takes 'file' or 'diagram', not both" if given else
            f"block '{name}' (Subsystem) needs 'file' or 'diagram'", file=file, line=block.line,
            block=name, hint="file: a diagram file beside this one, or diagram: {blocks: ..., "
                             "wires: ...} written inline"))
        return None
    inline = params.get("diagram")
    if given == ["diagram"] and not (isinstance(inline, dict) and "blocks" in inline):
        errors.append(DiagramError(f"block '{name}': diagram must be a mapping with 'blocks:' "
                                   "and 'wires:'", file=file, line=params.line_of("diagram"),
                                   block=name, hint="diagram: {blocks: {...}, wires: [...]}"))
        return None
    if reading.depth >= MAX_DEPTH:
        errors.append(DiagramError(f"block '{name}': subsystems nested more than {MAX_DEPTH} "
                                   "deep", file=file, line=block.line, block=name,
                                   hint="write some of them out in the diagram that includes them"))
        return None
    path = None if given == ["diagram"] else _subsystem_file(block, file, chain, errors)
    if given == ["file"] and path is None:
        return None
    reading.depth += 1
    try:
        if path is None:
            return from_data(inline, file, chain=chain, reading=reading)
        if path not in reading.files:
            reading.files[path] = read(path, chain=chain + (path,), reading=reading)
        return reading.files[path]
    except DiagramErrors as exc:
        for error in exc.errors:
            errors.append(inside(error, block, file))
    except DiagramError as exc:
        errors.append(inside(exc, block, file))
    finally:
        reading.depth -= 1
    return None


def _subsystem_file(block: BlockSpec, file: str, chain, errors) -> Path | None:
    """The real path of a Subsystem's `file:`; None after an error: not a name, outside the
    including file's folder, missing, or one of the files that include it."""
    written, name = block.params["file"], block.name
    where = dict(file=file, line=block.params.line_of("file"), block=name)
    folder = Path(file).resolve().parent
    try:
        named = isinstance(written, str) and written.strip()
        path = (folder / written).resolve() if named else None
        found = path is not None and path.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte
        path = found = None
    if path is None:
        error = DiagramError(f"block '{name}': file must be a file name, not {shown(written)}",
                             **where, hint="e.g. file: arm.yaml")
    elif not path.is_relative_to(folder):
        error = DiagramError(f"block '{name}': subsystem file '{written}' is outside the folder "
                             f"of {Path(file).name}", **where,
                             hint="a subsystem's file lies in the including file's folder or "
                                  "below it")
    elif not found:
        error = DiagramError(f"block '{name}': subsystem file '{written}' does not exist",
                             **where, hint=f"the path is relative to the folder of "
                                           f"{Path(file).name}")
    elif path in chain:
        names = [os.path.relpath(p, chain[0].parent) for p in (*chain, path)]
        error = DiagramError(f"block '{name}': subsystem file '{written}' includes itself: "
                             f"{' -> '.join(names)}", **where,
                             hint="a diagram cannot contain, directly or not, a file that "
                                  "contains it")
    else:
        return path
    errors.append(error)
    return None


def read(path, *, chain: tuple[Path, ...] | None = None,
         reading: _Reading | None = None) -> DiagramSpec:
    """The diagram file at `path`, parsed and laid out; DiagramError when it can't be.
    `chain` and `reading`: as for `from_data`, when it is a subsystem's file."""
    file = str(path)
    reading = reading or _Reading()
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_BYTES + 1 - reading.bytes)
        if len(data) > MAX_BYTES:
            raise DiagramError(f"the file is larger than {MAX_BYTES} bytes", file=file,
                               hint="a diagram holds parameters, blocks and wires, not data sets")
        reading.bytes += len(data)
        if reading.bytes > MAX_BYTES:
            raise DiagramError(f"with the subsystem files it includes, the diagram is larger "
                               f"than {MAX_BYTES} bytes", file=file,
                               hint="a diagram holds parameters, blocks and wires, not data sets")
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise DiagramError("no such file", file=file,
                           hint="check the path; shipped diagrams are under diagrams/") from None
    except IsADirectoryError:
        raise DiagramError("is a folder, not a diagram file", file=file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DiagramError(f"cannot read the file: {exc}", file=file) from None
    if chain is None:
        chain = (Path(path).resolve(),)
    return from_data(parse_yaml(text, file), file, text, chain=chain, reading=reading)
