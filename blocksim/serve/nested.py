"""Inside a subsystem: the editor's canvas opened on a Subsystem, and for one written inline,
its gestures made as edits of the inner diagram's own lines.

A scope is the path of subsystem names from the top (`["plant"]`, `["plant", "arm"]`). The
inner diagram of `plant: {type: Subsystem, diagram: ...}` is the block-style mapping under
`diagram:`; its lines, taken out and moved left by their indent, are a diagram text of their
own, which every gesture of blocksim/serve/edits.py edits as it edits a file; the edited
lines go back, moved right again. So a gesture inside changes only the lines it changes
there, in the one file, and the whole text is validated as `blocksim validate` does. A file
subsystem (`file: arm.yaml`) opens on a page of its own, which edits that file (app.py); as a
scope here, its inside is drawn and its gestures refused.
"""

from __future__ import annotations

from ruamel.yaml.nodes import MappingNode

from ..framework.graph import port_graph
from .edits import NAME, Document, Refused

MAX_DEPTH = 8  # subsystems inside subsystems, at most, in a scope from the page


def checked(scope) -> tuple[str, ...]:
    """A scope from the page: a list of at most MAX_DEPTH block names; ValueError if not."""
    if not isinstance(scope, list) or len(scope) > MAX_DEPTH or not all(
            isinstance(name, str) and NAME.fullmatch(name) for name in scope):
        raise ValueError(f"a scope is a list of at most {MAX_DEPTH} subsystem names")
    return tuple(scope)


def _region(text: str, name: str) -> tuple[int, int, int]:
    """(start, end, indent) of the lines of the inner diagram of the subsystem `name`."""
    key, value = Document(text).block(name)
    entries = {k.value: v for k, v in value.value} if isinstance(value, MappingNode) else {}
    if entries.get("type") is None or entries["type"].value != "Subsystem":
        raise Refused(f"block '{name}' is not a Subsystem")
    inner = entries.get("diagram")
    if inner is None:
        where = entries["file"].value if "file" in entries else "its file"
        raise Refused(f"subsystem '{name}' is the diagram of {where}: double-click it at the "
                      "top to edit that file on a page of its own")
    if not isinstance(inner, MappingNode) or inner.flow_style or not inner.value:
        raise Refused(f"subsystem '{name}': its diagram is written in flow style {{...}}; "
                      "the canvas opens a diagram written one item a line")
    start, end = Document(text).lines(inner)
    return start, end, inner.start_mark.column


def _moved(lines: str, by: int) -> str:
    """The lines moved right by `by` columns (left, for `by` < 0); blank lines stay blank."""
    out = []
    for line in lines.splitlines(keepends=True):
        if not line.strip():
            out.append(line)
        elif by >= 0:
            out.append(" " * by + line)
        else:
            out.append(line[min(-by, len(line) - len(line.lstrip(" "))):])
    return "".join(out)


def inner_text(text: str, scope) -> str:
    """The text of the diagram the scope names, as a file of its own."""
    for name in scope:
        start, end, indent = _region(text, name)
        text = _moved(text[start:end], -indent)
    return text


def inside(text: str, scope, gesture) -> str:
    """The text with `gesture(inner text) -> new inner text` made on the scope's diagram."""
    if not scope:
        return gesture(text)
    start, end, indent = _region(text, scope[0])
    new = inside(_moved(text[start:end], -indent), scope[1:], gesture)
    return text[:start] + _moved(new if new.endswith("\n") else new + "\n", indent) + text[end:]


class Inside:
    """A built subsystem's diagram as Picture draws it: its blocks (Inports and Outports
    too), its wires, its own subsystems as boxes."""

    def __init__(self, sub, file: str):
        built = sub.built
        self.spec, self.file, self.title = built.spec, file, sub.name
        self.blocks, self.wires, self.outline = built.blocks, list(built.wires), built.outline
        self.subsystems = built.subsystems
        self.graph = port_graph(self.blocks, self.wires)


def view(diagram, scope) -> tuple[object, tuple[str, ...]]:
    """The diagram to draw for a scope, and the scope drawn: as far down the scope as the
    diagram's subsystems go (a subsystem renamed or taken out in the text closes it). The
    inside of a file subsystem is drawn too; its gestures are refused (see `_region`)."""
    drawn, shown = diagram, []
    for name in scope:
        sub = getattr(drawn, "subsystems", {}).get(name)
        if sub is None:
            break
        drawn, shown = Inside(sub, diagram.file), [*shown, name]
    return drawn, tuple(shown)
