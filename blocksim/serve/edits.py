"""The editor's gestures as edits of the diagram's text: add, delete, rename and move a block,
add and delete a wire, set a block's parameter.

The text stays the document. ruamel.yaml composes it (a round-trip parser: every node with
its exact span in the text, comments left where they are), and a gesture rewrites only the
spans it touches: a block's line, a wire's line, one value in a flow mapping. So a file
changed by one gesture differs from the original only in the lines that gesture changed,
its comments, key order, flow style and alignment kept; a whole-document dump would
re-indent the wires and undo the alignment of the block names.
"""

from __future__ import annotations

import functools
import inspect
import re

from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError
from ruamel.yaml.nodes import MappingNode, ScalarNode, SequenceNode

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
WIRE = re.compile(r"\s*([A-Za-z_]\w*)(\.\w+)?\s*->\s*([A-Za-z_]\w*)(\.\w+)?\s*")
INDENT = "  "


class Refused(ValueError):
    """A gesture that cannot be made on this text (an unknown block, a name taken)."""


@functools.lru_cache(maxsize=8)
def _compose(text: str):
    """The text's node tree (read only, each node with its span), composed once a text (the
    next gesture edits the text the last one made, see `prepare`) by ruamel.yaml's C parser
    (ruamel.yaml.clib: 20 ms for a 200-block file, its Python one 180 ms); the spans are all
    a gesture needs, the text is never dumped."""
    try:
        return YAML(typ="safe", pure=False).compose(text)
    except YAMLError as error:
        raise Refused(f"the text is not YAML yet ({str(error).splitlines()[0]}); fix it in "
                      "the editor first") from None


def _end(node) -> int:
    """Where `node`'s own text ends: after its last value (a block collection's end mark
    runs on over the blank lines and comments that follow it)."""
    if isinstance(node, (MappingNode, SequenceNode)) and not node.flow_style and node.value:
        last = node.value[-1]
        return _end(last[1] if isinstance(node, MappingNode) else last)
    return node.end_mark.index


def _line_start(text: str, index: int) -> int:
    return text.rfind("\n", 0, index) + 1


def _line_end(text: str, index: int) -> int:
    """After the newline of the line holding `index` (its comment included)."""
    found = text.find("\n", index)
    return len(text) if found < 0 else found + 1


def _splice(text: str, changes) -> str:
    """`text` with each (start, end, new) applied; the spans do not overlap."""
    for start, end, new in sorted(changes, key=lambda c: c[0], reverse=True):
        text = text[:start] + new + text[end:]
    return text


def _value(text: str) -> str:
    """A parameter's value as typed, checked to be one YAML value on one line."""
    value = text.strip()
    if not value or "\n" in value or value.startswith("#"):
        raise Refused(f"{text!r} is not one value on one line, e.g. 2.5, [0.3, 1.2] or Gamma")
    node = _compose(value)
    if node is None or isinstance(node, MappingNode) and not node.flow_style or \
            isinstance(node, SequenceNode) and not node.flow_style:
        raise Refused(f"{text!r} is not one value on one line, e.g. 2.5, [0.3, 1.2] or Gamma")
    return value


class Document:
    """A diagram's text and its composed nodes, for one gesture."""

    def __init__(self, text: str):
        self.text = text
        self.root = _compose(text)
        if self.root is not None and not isinstance(self.root, MappingNode):
            raise Refused("the text is not a mapping of sections (title, blocks, wires, ...)")

    def section(self, key: str):
        """(key node, value node) of a top-level section, or None."""
        for name, value in self.root.value if self.root is not None else ():
            if name.value == key:
                return name, value
        return None

    def blocks(self) -> dict:
        """Each block's (key node, value node) by name."""
        found = self.section("blocks")
        if found is None or not isinstance(found[1], MappingNode):
            return {}
        return {key.value: (key, value) for key, value in found[1].value}

    def block(self, name: str):
        found = self.blocks().get(name)
        if found is None:
            raise Refused(f"there is no block '{name}'")
        return found

    def wires(self) -> list:
        """The wire nodes, each a scalar `source.port -> target.port`."""
        found = self.section("wires")
        if found is None or not isinstance(found[1], SequenceNode):
            return []
        return [item for item in found[1].value if isinstance(item, ScalarNode)]

    def lines(self, node, key=None) -> tuple[int, int]:
        """The whole lines of a block-style entry: from its key's (or its own) line to the end
        of its last line, comment and newline included."""
        start = key.start_mark.index if key is not None else node.start_mark.index
        return _line_start(self.text, start), _line_end(self.text, _end(node) - 1)

    def append(self, section: str, entry: str) -> str:
        """The text with `entry` (one line: `name: {...}` or `- wire`) added at the end of a
        block-style section, which is made when there is none."""
        found = self.section(section)
        if found is None:
            head = self.text if self.text.endswith("\n") or not self.text else self.text + "\n"
            return f"{head}{section}:\n{INDENT}{entry}\n"
        key, value = found
        if isinstance(value, ScalarNode) and value.value in ("", "~", "null") or \
                isinstance(value, (MappingNode, SequenceNode)) and not value.value:
            start = key.end_mark.index + 1  # after the colon
            end = value.end_mark.index if value.value not in ("",) else start
            return _splice(self.text, [(start, end, f"\n{INDENT}{entry}")])
        if getattr(value, "flow_style", False):
            raise Refused(f"{section}: is written in flow style [...] or {{...}}; the editor "
                          "adds to a section written one item a line")
        first = value.value[0][0] if isinstance(value, MappingNode) else value.value[0]
        column = first.start_mark.column
        indent = " " * (column - 2 if section == "wires" else column)
        at = _line_end(self.text, _end(value) - 1)
        head = self.text[:at] if self.text[:at].endswith("\n") else self.text[:at] + "\n"
        return head + f"{indent}{entry}\n" + self.text[at:]


def prepare(text: str) -> None:
    """Compose the text now, so that the next gesture on it need not (a diagram message does
    it, reading each block's parameters; benchmarks/serve_latency.py, before it times one)."""
    try:
        _compose(text)
    except Refused:
        pass


def param_texts(text: str) -> dict:
    """Each block's parameters as the text writes them: {block: {key: YAML text}}."""
    try:
        blocks = Document(text).blocks()
    except Refused:
        return {}
    return {name: {k.value: text[v.start_mark.index:_end(v)] for k, v in value.value}
            for name, (_, value) in blocks.items() if isinstance(value, MappingNode)}


def _ends(wire: str):
    """(source, source port, target, target port) of a wire's text, ports '' when left out."""
    match = WIRE.fullmatch(wire)
    if match is None:
        return None
    source, sport, target, tport = match.groups()
    return source, (sport or "")[1:], target, (tport or "")[1:]


def _check_name(document: Document, name: str) -> None:
    if not NAME.fullmatch(name):
        raise Refused(f"'{name}' is not a block name: a letter or _, then letters, digits or _")
    if name in document.blocks():
        raise Refused(f"there is a block '{name}' already; give another name")


def free_name(text: str, type_name: str) -> str:
    """A name for a new block of `type_name`: the last word of it in lower case (planner for
    TrajectoryPlanner), numbered if taken."""
    taken = set(Document(text).blocks())
    words = re.findall(r"[A-Z]+[a-z0-9]*|[a-z0-9]+", type_name)
    base = words[-1].lower() if words else "block"
    if base not in taken:
        return base
    return next(f"{base}{k}" for k in range(2, len(taken) + 3) if f"{base}{k}" not in taken)


def _aligned(document: Document, name: str) -> str:
    """`name:` padded like the other block names, where they are aligned in one column."""
    entries = document.blocks().values()
    columns = {value.start_mark.column for key, value in entries
               if value.start_mark.line == key.start_mark.line}
    keys = {key.start_mark.column for key, _ in entries}
    if len(columns) == 1 and len(keys) == 1:
        width = columns.pop() - keys.pop()
        if width > len(name) + 1:
            return f"{name}:".ljust(width)
    return f"{name}: "


def add_block(text: str, name: str, type_name: str, params: dict | None = None,
              cell: tuple[int, int] | None = None) -> str:
    """`name: {type: TYPE, ...params, layout: {column: C, row: R}}` added to blocks:."""
    document = Document(text)
    _check_name(document, name)
    if not NAME.fullmatch(type_name):
        raise Refused(f"'{type_name}' is not a block type")
    items = [f"type: {type_name}"] + [f"{key}: {_value(value)}" for key, value in (params or {}).items()]
    if cell is not None:
        items.append(f"layout: {{column: {int(cell[0])}, row: {int(cell[1])}}}")
    return document.append("blocks", f"{_aligned(document, name)}{{{', '.join(items)}}}")


def delete_block(text: str, name: str) -> str:
    """The block and every wire into or out of it taken out, line by line."""
    document = Document(text)
    key, value = document.block(name)
    if getattr(document.section("blocks")[1], "flow_style", False):
        raise Refused("blocks: is written in flow style {...}; the editor deletes from a "
                      "section written one block a line")
    changes = [(*document.lines(value, key), "")]
    for wire in document.wires():
        ends = _ends(wire.value)
        if ends and name in (ends[0], ends[2]):
            changes.append((*document.lines(wire), ""))
    return _splice(text, changes)


def rename_block(text: str, old: str, new: str) -> str:
    """The block's key renamed, and each wire into or out of it with it."""
    document = Document(text)
    key, value = document.block(old)
    if new == old:
        return text
    _check_name(document, new)
    changes = [(key.start_mark.index, key.end_mark.index, new)]
    if value.start_mark.line == key.start_mark.line:  # keep the values' column: `fk:      {`
        width = value.start_mark.column - key.start_mark.column
        changes = [(key.start_mark.index, value.start_mark.index,
                    f"{new}:".ljust(width) if width > len(new) + 1 else f"{new}: ")]
    for wire in document.wires():
        ends = _ends(wire.value)
        if ends is None or old not in (ends[0], ends[2]):
            continue
        source, sport, target, tport = ends
        source, target = (new if source == old else source), (new if target == old else target)
        renamed = f"{source}{'.' + sport if sport else ''} -> {target}{'.' + tport if tport else ''}"
        changes.append((wire.start_mark.index, wire.end_mark.index, renamed))
    return _splice(text, changes)


def set_param(text: str, block: str, key: str, value: str | None) -> str:
    """The block's parameter `key` set to `value` (YAML text, one line), or taken out (None
    or ""), in the block's own style: one value of its flow mapping, or one line."""
    document = Document(text)
    _, entry = document.block(block)
    if not NAME.fullmatch(key):
        raise Refused(f"'{key}' is not a parameter name")
    if not isinstance(entry, MappingNode):
        raise Refused(f"block '{block}' is not a mapping {{type: ...}}")
    shown = None if value is None or not str(value).strip() else _value(str(value))
    pairs = entry.value
    where = next((k for k, (name, _) in enumerate(pairs) if name.value == key), None)
    if where is not None:
        name, old = pairs[where]
        if shown is not None:
            return _splice(text, [(old.start_mark.index, _end(old), shown)])
        if not entry.flow_style:
            return _splice(text, [(*document.lines(old, name), "")])
        start = pairs[where - 1][1].end_mark.index if where else name.start_mark.index
        end = old.end_mark.index if where else (pairs[1][0].start_mark.index
                                               if len(pairs) > 1 else old.end_mark.index)
        return _splice(text, [(start, end, "")])
    if shown is None:
        return text
    if entry.flow_style:
        close = text.rfind("}", 0, entry.end_mark.index)
        return _splice(text, [(close, close, f", {key}: {shown}" if pairs else f"{key}: {shown}")])
    column = pairs[0][0].start_mark.column
    at = _line_end(text, _end(entry) - 1)
    return text[:at] + f"{' ' * column}{key}: {shown}\n" + text[at:]


def move_block(text: str, block: str, column: int, row: int) -> str:
    """The block's `layout:` hint set to its new cell of the drawing's grid."""
    return set_param(text, block, "layout", f"{{column: {int(column)}, row: {int(row)}}}")


def add_wire(text: str, source: str, target: str) -> str:
    """`- SOURCE.PORT -> TARGET.PORT` added at the end of wires:."""
    wire = f"{source} -> {target}"
    if _ends(wire) is None:
        raise Refused(f"'{wire}' is not a wire: SOURCE.PORT -> TARGET.PORT")
    return Document(text).append("wires", f"- {wire}")


def delete_wire(text: str, wire: str) -> str:
    """The wire `wire` taken out, its line and all; a port the file leaves out (the block's
    only one) matches the port named."""
    document = Document(text)
    wanted = _ends(wire)
    for node in document.wires():
        ends = _ends(node.value)
        if wanted is not None and ends is not None and all(
                given == want or k % 2 and not given for k, (given, want) in enumerate(zip(ends, wanted))):
            return _splice(text, [(*document.lines(node), "")])
    raise Refused(f"there is no wire '{wire}'")


def clear_layout(text: str) -> str:
    """Every block's `layout:` hint taken out: the drawing arranges the blocks itself."""
    for name, params in param_texts(text).items():
        if "layout" in params:
            text = set_param(text, name, "layout", None)
    return text


GESTURES = {"add_block": add_block, "delete_block": delete_block, "rename_block": rename_block,
            "set_param": set_param, "move_block": move_block, "add_wire": add_wire,
            "delete_wire": delete_wire, "clear_layout": clear_layout}


def arguments(gesture) -> str:
    """The arguments a gesture takes, for the message of a call without them."""
    return ", ".join(list(inspect.signature(gesture).parameters)[1:])
