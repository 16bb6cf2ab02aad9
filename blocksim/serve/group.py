"""The editor's grouping gesture: selected blocks made into one Subsystem with its diagram
written inline (`diagram:`), as SPEC 6.4 has it.

The blocks' own lines move inside, comments and all, indented one level deeper. A wire
between two of them moves with them; a wire from outside into one of them becomes an Inport
(named after the input it feeds), one from one of them to outside an Outport (named after
the output), and the outer wire then runs to or from the subsystem's port. The inner diagram
gets the file's robots: and parameters: sections where its blocks name one of theirs, each
parameter passed in with `set:`, so the file's value (and a slider on it) still reaches inside.
The blocks' `layout:` hints are taken out: the cells of the outer grid mean nothing inside.
"""

from __future__ import annotations

import re

from . import nested
from .edits import NAME, Document, Refused, _check_name, _ends, _splice, clear_layout

DEEPER = 4  # the inner diagram's blocks stand this much further right: `diagram:`, `blocks:`


def _port_names(diagram, block: str, io: str) -> list[str]:
    ports = diagram.blocks[block].inputs if io == "in" else diagram.blocks[block].outputs
    return [port.name for port in ports]


def _signal(diagram, block: str, port: str, io: str) -> str:
    """`block.port` with the port the file leaves out (the block's only one) filled in."""
    return f"{block}.{port or _port_names(diagram, block, io)[0]}"


def _indented(text: str, by: int) -> str:
    return "".join(" " * by + line if line.strip() else line for line in text.splitlines(True))


def _fresh(wanted: str, taken: set[str]) -> str:
    name = wanted.replace(".", "_")
    while name in taken:
        name += "_"
    taken.add(name)
    return name


def group(text: str, blocks: list, name: str, diagram=None) -> str:
    """The blocks `blocks` of the valid diagram `text` (built as `diagram`) made into the
    Subsystem `name`, written inline where the first of them was."""
    document = Document(text)
    _check_name(document, name)
    entries = document.blocks()
    chosen = [block for block in entries if block in set(blocks)]
    if len(chosen) < 1 or len(chosen) != len(set(blocks)):
        missing = sorted(set(blocks) - set(entries))
        raise Refused(f"there is no block '{missing[0]}'" if missing else "select the blocks to group")
    if diagram is None or any(block not in diagram.blocks for block in chosen):
        raise Refused("group blocks of a diagram that validates (not a draft, not a subsystem)")
    if getattr(document.section("blocks")[1], "flow_style", False):
        raise Refused("blocks: is written in flow style {...}; the editor groups blocks written one a line")
    inside, taken = set(chosen), set(chosen)
    inports, outports, inner, outer, changes = {}, {}, [], [], []
    for wire in document.wires():
        ends = _ends(wire.value)
        if ends is None:
            continue
        source, sport, target, tport = ends
        if source not in inside and target not in inside:
            continue
        changes.append((*document.lines(wire), ""))
        if source in inside and target in inside:
            inner.append(wire.value.strip())
            continue
        if target in inside:
            feed = _signal(diagram, source, sport, "out")
            if feed not in inports:
                port = tport or _port_names(diagram, target, "in")[0]
                inports[feed] = _fresh(port, taken)
                outer.append(f"{feed} -> {name}.{inports[feed]}")
            inner.append(f"{inports[feed]} -> {_signal(diagram, target, tport, 'in')}")
        else:
            made = _signal(diagram, source, sport, "out")
            if made not in outports:
                outports[made] = _fresh(made.split(".")[1], taken)
                inner.append(f"{made} -> {outports[made]}")
            outer.append(f"{name}.{outports[made]} -> {_signal(diagram, target, tport, 'in')}")
    first_key, _ = entries[chosen[0]]
    indent = first_key.start_mark.column
    lines = [document.lines(entries[block][1], entries[block][0]) for block in chosen]
    moved = "".join(_indented(text[start:end], DEEPER + 2) for start, end in lines)
    moved += "".join(f"{' ' * (indent + DEEPER + 2)}{port}: {{type: Inport}}\n" for port in inports.values())
    moved += "".join(f"{' ' * (indent + DEEPER + 2)}{port}: {{type: Outport}}\n" for port in outports.values())
    pad = " " * indent
    head = [f"{pad}{name}:\n", f"{pad}  type: Subsystem\n"]
    used = _named(document, "parameters", text, lines)
    if used:
        head.append(f"{pad}  set: {{{', '.join(f'{p}: {p}' for p in used)}}}\n")
    head.append(f"{pad}  diagram:\n")
    for section in ("parameters", "robots"):
        found = document.section(section)
        if found is not None and (used if section == "parameters"
                                  else _named(document, "robots", text, lines)):
            start, end = document.lines(found[1], found[0])
            head.append(_indented(text[start:end].rstrip("\n") + "\n", indent + DEEPER))
    body = "".join(head) + f"{pad}    blocks:\n" + moved
    body += f"{pad}    wires:\n" + "".join(f"{pad}      - {wire}\n" for wire in inner)
    changes.append((lines[0][0], lines[0][1], body))
    changes += [(start, end, "") for start, end in lines[1:]]
    grouped = _splice(text, changes)
    for wire in outer:
        grouped = Document(grouped).append("wires", f"- {wire}")
    return nested.inside(grouped, (name,), clear_layout)  # the outer grid's cells mean nothing inside


def _named(document: Document, section: str, text: str, lines) -> list[str]:
    """The names of a section (parameters, robots) the moved blocks' lines use."""
    found = document.section(section)
    if found is None or not hasattr(found[1], "value") or not isinstance(found[1].value, list):
        return []
    names = [key.value for key, _ in found[1].value if NAME.fullmatch(str(key.value))]
    values = " ".join(line.split(":", 1)[-1] for start, end in lines
                      for line in re.sub(r"#.*", "", text[start:end]).splitlines())
    return [p for p in names if re.search(rf"(?<![\w.]){re.escape(p)}(?!\w)", values)]
