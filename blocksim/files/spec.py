"""Diagram files: safe YAML -> plain data with the line of every key, block and wire.

Nothing here evaluates a value; `build` does that. The YAML is read with a SafeLoader
(no tags that construct Python objects), duplicate keys are an error, and a diagram file is
untrusted input, so reading one is bounded: a file of more than MAX_BYTES is refused unread,
one of more than MAX_NODES values as soon as the parser has seen that many, and one whose
aliases would expand to more than MAX_NODES values before it is constructed. (The pure-Python
parser takes about 20 us a value, so no file keeps it busy for more than about a second.)
At most MAX_ERRORS errors are collected; the rest are not looked for.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from ..errors import DiagramError, DiagramErrors, suggest

MAX_BYTES = 1_000_000
MAX_NODES = 20_000
MAX_ERRORS = 50
SECTIONS = ("version", "title", "description", "parameters", "robots", "simulation", "blocks",
            "wires")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
WIRE = re.compile(r"\s*([^\s.\->]+)(?:\.([^\s.\->]+))?\s*->\s*([^\s.\->]+)(?:\.([^\s.\->]+))?\s*\Z")


class Marked(dict):
    """A YAML mapping that remembers its line and the line of each key."""

    line: int | None = None

    def __init__(self, *args, line=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.line = line
        self.lines: dict[Any, int] = {}

    def line_of(self, key) -> int | None:
        return self.lines.get(key, self.line)


class MarkedList(list):
    """A YAML sequence that remembers the line of each item."""

    def __init__(self, *args, line=None):
        super().__init__(*args)
        self.line = line
        self.lines: list[int] = []


def shown(value) -> str:
    """`repr(value)` cut to 80 characters: messages quote what a file holds, however long."""
    text = repr(value)
    return text if len(text) <= 80 else text[:76] + "...'"


@dataclass
class BlockSpec:
    name: str
    type: str
    params: Marked
    line: int | None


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
    blocks: dict[str, BlockSpec] = field(default_factory=dict)
    wires: list[WireSpec] = field(default_factory=list)
    top: Marked = field(default_factory=Marked)


class _Loader(yaml.SafeLoader):
    """SafeLoader that builds Marked mappings and MarkedLists, refuses duplicate keys, and stops
    composing after MAX_NODES values."""

    nodes = 0

    def compose_node(self, parent, index):
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise DiagramError(f"the file has more than {MAX_NODES} values",
                               line=self.peek_event().start_mark.line + 1,
                               hint="a diagram holds parameters, blocks and wires, not data sets")
        return super().compose_node(parent, index)

    def construct_object(self, node, deep=False):
        """As SafeLoader's; a value no constructor can make (an int of 5000 digits, the date
        2001-13-45) is a DiagramError at its line."""
        try:
            return super().construct_object(node, deep)
        except DiagramError:
            raise
        except (ArithmeticError, ValueError, TypeError) as exc:
            what = shown(node.value) if isinstance(node.value, str) else node.tag
            raise DiagramError(f"cannot read the value {what}: {str(exc).split(';')[0]}",
                               line=node.start_mark.line + 1) from None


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


def _construct_mapping(loader, node):
    loader.flatten_mapping(node)
    data = Marked(line=node.start_mark.line + 1)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        line = key_node.start_mark.line + 1
        if not isinstance(key, (str, int, float, bool)) or key is None:
            raise DiagramError("a key must be a name, not a list or mapping", line=line)
        if key in data:
            raise DiagramError(f"duplicate key '{key}' (first on line {data.lines[key]})",
                               line=line, hint="each key may appear once in a mapping")
        data[key] = loader.construct_object(value_node, deep=True)
        data.lines[key] = line
    return data


def _construct_sequence(loader, node):
    data = MarkedList(line=node.start_mark.line + 1)
    for item in node.value:
        data.append(loader.construct_object(item, deep=True))
        data.lines.append(item.start_mark.line + 1)
    return data


_Loader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)
_Loader.add_constructor("tag:yaml.org,2002:seq", _construct_sequence)


def _expanded_size(node, sizes: dict[int, int]) -> int:
    """How many values `node` stands for once every alias is expanded (memoised per node)."""
    key = id(node)
    if key not in sizes:
        sizes[key] = 1
        children = node.value if isinstance(node.value, list) else []
        total = 1
        for child in children:
            for part in (child if isinstance(child, tuple) else (child,)):
                total += _expanded_size(part, sizes)
                if total > MAX_NODES:
                    break
        sizes[key] = total
    return sizes[key]


def parse_yaml(text: str, file: str) -> Any:
    """The YAML document in `text`, with line marks; DiagramError on any problem."""
    try:
        loader = _Loader(text)
    except yaml.reader.ReaderError as exc:
        raise DiagramError(f"the file holds the control character #x{exc.character:04x}",
                           file=file, line=text.count("\n", 0, exc.position) + 1,
                           hint="a diagram file is plain text: remove it") from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise DiagramError("the file is empty", file=file,
                               hint="a diagram needs at least 'blocks:' and 'wires:'")
        if _expanded_size(node, {}) > MAX_NODES:  # only aliases can make it more than composed
            raise DiagramError(f"the file expands to more than {MAX_NODES} values",
                               file=file, line=1, hint="YAML aliases nested inside each other "
                               "multiply; write the values out")
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        problem = exc.problem or "invalid YAML"
        if isinstance(exc, yaml.constructor.ConstructorError) and "tag" in problem:
            tag = problem.split("'")[1] if problem.count("'") >= 2 else problem
            tag = tag.replace("tag:yaml.org,2002:", "!!")
            raise DiagramError(f"unsafe YAML tag '{tag}'", file=file, line=line,
                               hint="diagram files hold plain values only: remove the tag")
        raise DiagramError(f"YAML syntax error: {problem}", file=file, line=line,
                           hint=exc.context if exc.context else None) from None
    except DiagramError as exc:
        exc.file = exc.file or file
        raise
    except (RecursionError, MemoryError):
        raise DiagramError("the file is nested too deeply to read", file=file) from None
    finally:
        loader.dispose()


def _section(top: Marked, key: str, kind: type, errors: list, file: str):
    value = top.get(key)
    if value is None:
        return Marked(line=top.line_of(key)) if kind is Marked else MarkedList()
    if not isinstance(value, kind):
        wanted = "a mapping (name: value lines)" if kind is Marked else "a list (- item lines)"
        errors.append(DiagramError(f"'{key}' must be {wanted}", file=file, line=top.line_of(key)))
        return Marked() if kind is Marked else MarkedList()
    return value


def marked(data: Any) -> Any:
    """Plain nested data (a mapping given to `load`) as Marked mappings and MarkedLists."""
    if isinstance(data, (Marked, MarkedList)):
        return data
    if isinstance(data, dict):
        return Marked({key: marked(value) for key, value in data.items()})
    if isinstance(data, (list, tuple)):
        items = MarkedList(marked(value) for value in data)
        items.lines = [None] * len(items)
        return items
    return data


def from_data(top: Any, file: str = "<diagram>", text: str | None = None) -> DiagramSpec:
    """Check the layout of a diagram mapping and split it into sections; collects every error."""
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


def read(path) -> DiagramSpec:
    """The diagram file at `path`, parsed and laid out; DiagramError when it can't be."""
    file = str(path)
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_BYTES + 1)
        if len(data) > MAX_BYTES:
            raise DiagramError(f"the file is larger than {MAX_BYTES} bytes", file=file,
                               hint="a diagram holds parameters, blocks and wires, not data sets")
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise DiagramError("no such file", file=file,
                           hint="check the path; shipped diagrams are under diagrams/") from None
    except IsADirectoryError:
        raise DiagramError("is a folder, not a diagram file", file=file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DiagramError(f"cannot read the file: {exc}", file=file) from None
    return from_data(parse_yaml(text, file), file, text)
