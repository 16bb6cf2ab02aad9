"""A diagram file's YAML text read as plain data: mappings and lists that remember the line
of every key and item, safely and bounded.

The YAML is read with a SafeLoader (no tags that construct Python objects), duplicate keys
are an error, and a diagram file is untrusted input: reading stops as soon as the parser has
seen MAX_NODES values, and a file whose aliases would expand to more is refused before it is
constructed. (The pure-Python parser takes about 20 us a value, so no file keeps it busy for
more than about a second.) libyaml's parser, where PyYAML has it, reads a file ten times as
fast; one it does not read whole and within the bounds is read again by PyYAML's own, whose
messages are the ones given.
"""

from __future__ import annotations

from typing import Any

import yaml

from ..errors import DiagramError

MAX_NODES = 20_000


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


class _Values:
    """The constructors of a diagram loader: Marked mappings and MarkedLists (see below)."""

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


class _Loader(_Values, yaml.SafeLoader):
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


# libyaml's parser, where PyYAML has it, composes a file ten times as fast (the editor checks
# the whole file after every gesture); a file it does not read whole and within the bounds is
# read again by _Loader, whose messages are the ones given
_FastLoader = type("_FastLoader", (_Values, yaml.CSafeLoader), {}) if yaml.__with_libyaml__ else None


def _construct_mapping(loader, node):
    loader.flatten_mapping(node)
    data = Marked(line=node.start_mark.line + 1)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        key = key_node.value if isinstance(key, bool) else key  # a plain on: is a name (Relay)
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


for _loader in filter(None, (_Loader, _FastLoader)):
    _loader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)
    _loader.add_constructor("tag:yaml.org,2002:seq", _construct_sequence)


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


def _fast(text: str) -> Any:
    """The document as _FastLoader reads it, or None where it does not read it whole (nothing
    is raised: _Loader says what is wrong)."""
    if _FastLoader is None or yaml.reader.Reader.NON_PRINTABLE.search(text) or sum(
            map(text.count, ",:-[{\n")) > MAX_NODES // 2:  # near the bound on values: _Loader's
        return None
    loader = _FastLoader(text)
    try:
        node = loader.get_single_node()
        if node is None or _expanded_size(node, {}) > MAX_NODES:
            return None
        return loader.construct_document(node)
    except (yaml.YAMLError, DiagramError, ArithmeticError, ValueError, TypeError,
            RecursionError, MemoryError):
        return None
    finally:
        loader.dispose()


def parse_yaml(text: str, file: str) -> Any:
    """The YAML document in `text`, with line marks; DiagramError on any problem."""
    found = _fast(text)
    if found is not None:
        return found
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
        column = f" at column {mark.column + 1}" if mark else ""
        raise DiagramError(f"YAML syntax error{column}: {problem}", file=file, line=line,
                           hint=_colon_hint(text, exc) or exc.context or None) from None
    except DiagramError as exc:
        exc.file = exc.file or file
        raise
    except (RecursionError, MemoryError):
        raise DiagramError("the file is nested too deeply to read", file=file) from None
    finally:
        loader.dispose()


def _colon_hint(text: str, exc) -> str | None:
    """For `title: Control: the arm`, where the second ": " makes a mapping: quote the value."""
    mark = exc.problem_mark
    if exc.problem != "mapping values are not allowed here" or mark is None:
        return None
    written = text.splitlines()[mark.line] if mark.line < len(text.splitlines()) else ""
    key, colon, value = written.partition(": ")
    if not colon or value.lstrip()[:1] in ("'", '"', "{", "[") or "#" in value:
        return None
    quoted = value.strip().replace("\\", "\\\\").replace('"', '\\"')
    return f'a ": " inside a value starts a mapping: quote the value, {key.strip()}: "{quoted}"'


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
