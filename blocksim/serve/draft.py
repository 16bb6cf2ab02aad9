"""A diagram's text as the editor sees it: complete, a draft, or wrong; and its drawing with
the geometry the canvas needs to drag blocks and draw wires.

A diagram being drawn has inputs not wired yet and blocks whose parameters are still to set:
`blocksim validate` says so ("input 'b.in2' is not connected", "block 'fk' (ForwardKinematics)
needs parameter 'robot'"), and nothing else is wrong with it. Such a draft is drawn (a block
still to set as a box with the ports its type lists) but not run or saved. A gesture is
refused when it brings an error the text did not have, other than these two: a second wire
into one input, an algebraic loop, a shape mismatch, each with validate's message. A loop
or a shape mismatch among the wires drawn so far is such an error at once, though other
inputs are still unwired: validate would say so as soon as they are.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import DiagramError, DiagramErrors
from ..files import spec as spec_module
from ..files.batch import single_run
from ..files.build import resolve_wires
from ..files.parts import Collector, evaluate_parameters, make_block, make_robots
from ..files.spec import SUBSYSTEM, Marked
from ..framework.block import Block, Port
from ..framework.graph import block_order, signal_shapes
from ..library import CATALOGUE
from ..present import vector
from ..present.catalogue import _names, _ports
from ..present.draw import Picture, _style
from . import nested
from .edits import Refused
from .messages import blocks

TO_DO = re.compile(r"input '[\w.]+' is not connected|block '\w+' \(\w+\) needs parameter '\w+'")


def each(error: DiagramError) -> list[DiagramError]:
    return list(error.errors) if isinstance(error, DiagramErrors) else [error]


@dataclass
class Examined:
    """What a text is: its spec (None when it is not a diagram file), its diagram when it is
    complete and valid, validate's errors, and `to_do`: those of them that are inputs still to
    wire and parameters still to set; `runs_as`: the text it runs as, the one it was moved
    from (a move changes no trace), or None: its own."""

    text: str
    spec: object = None
    diagram: object = None
    errors: list = field(default_factory=list)
    runs_as: str | None = None

    @property
    def to_do(self) -> list:
        return [e for e in self.errors if TO_DO.fullmatch(e.message)]

    @property
    def draft(self) -> bool:
        """Valid but for inputs still to wire and parameters still to set."""
        return self.spec is not None and bool(self.errors) and len(self.to_do) == len(self.errors)

    def brings(self, before: "Examined") -> list:
        """The errors of this text that `before` did not have, those still to do aside."""
        had = {(e.message, e.hint) for e in before.errors}
        return [e for e in self.errors if not TO_DO.fullmatch(e.message)
                and (e.message, e.hint) not in had]


def examine(text: str, file: str) -> Examined:
    """The text checked as `blocksim validate` checks it; a draft's wires drawn so far
    checked too, for algebraic loops and shapes (see `drawn_so_far`)."""
    found = Examined(text)
    try:
        if len(text.encode("utf-8")) > spec_module.MAX_BYTES:
            raise DiagramError(f"the file is larger than {spec_module.MAX_BYTES} bytes",
                               file=file, hint="a diagram holds parameters, blocks and wires, "
                               "not data sets")
        found.spec = spec_module.from_data(spec_module.parse_yaml(text, file), file, text,
                                           chain=(Path(file).resolve(),))
        found.diagram = single_run(found.spec, {})
    except DiagramError as error:
        found.errors = each(error)
    if found.draft:
        found.errors += drawn_so_far(found.spec)
    return found


def moved(before: Examined, text: str, block: str, column: int, row: int) -> Examined | None:
    """What `text` is, `before`'s text with only the `layout:` hint of `block` changed to
    {column, row} (a move): nothing validate checks reads a layout hint, so it is `before`
    with that one value set, its errors as they were, not the text checked again. None
    where that is not known so: a line added or taken out (each line after it would be
    another), a block inside a subsystem, a text that is not a diagram."""
    spec = before.spec
    if spec is None or not (before.diagram is not None or before.draft) \
            or text.count("\n") != before.text.count("\n") or block not in spec.blocks \
            or spec.blocks[block].type == SUBSYSTEM or not isinstance(
                spec.top.get("blocks"), Marked) or not isinstance(spec.top["blocks"].get(block), Marked):
        return None
    old = spec.blocks[block]
    line = _first_change(before.text, text)  # the hint's line: the whole hint is on it
    if "layout" in old.params and (old.params.lines.get("layout") != line or getattr(
            old.params["layout"], "line", None) != line):  # a hint written over lines
        return None
    hint = _with(Marked(line=line), {"column": column, "row": row}, line)
    blocks = spec_module.Blocks(spec.blocks)
    blocks[block] = replace(old, params=_with(old.params, {"layout": hint}, line))
    written = spec.top["blocks"]  # the file as read, for the spec to equal the file's
    top = _with(spec.top, {"blocks": _with(written, {block: _with(
        written[block], {"layout": hint}, line)}, written.lines[block])}, spec.top.lines["blocks"])
    found = Examined(text, replace(spec, text=text, blocks=blocks, top=top),
                     errors=list(before.errors), runs_as=before.runs_as or before.text)
    if before.diagram is not None:
        found.diagram = copy.copy(before.diagram)
        found.diagram.spec = found.spec
    return found


def _with(mapping: Marked, values: dict, line: int) -> Marked:
    """A copy of `mapping` with `values` set, each key on `line`."""
    found = Marked(mapping, line=mapping.line)
    found.lines = {**mapping.lines, **dict.fromkeys(values, line)}
    found.update(values)
    return found


def _first_change(a: str, b: str) -> int:
    """The line (from 1) of the first character where `b` differs from `a`."""
    low, high = 0, min(len(a), len(b))
    while low < high:  # the longest common prefix, by halves
        middle = (low + high + 1) // 2
        if a[:middle] == b[:middle]:
            low = middle
        else:
            high = middle - 1
    return b.count("\n", 0, low) + 1


def drawn_so_far(spec) -> list[DiagramError]:
    """What validate will say of the draft's wires once it is wired, known already: an
    algebraic loop among the blocks made (a block still to set is left out: its
    feedthrough is not known), and a shape mismatch at a block whose inputs are all wired;
    each with validate's message."""
    parts = _parts(spec)
    if parts is None:
        return []
    blocks, wires = parts
    made = {name: block for name, block in blocks.items() if not isinstance(block, _Unset)}
    among = [w for w in wires if w.source in made and w.target in made]
    try:
        order = block_order(made, among, spec.file)
    except DiagramError as error:
        return [error]
    fed = {w.target_signal for w in wires}
    whole = {name: block for name, block in made.items()
             if all(f"{name}.{port.name}" in fed for port in block.inputs)}
    lines = {name: b.line for name, b in spec.blocks.items()}
    try:
        signal_shapes(whole, [w for w in wires if w.target in whole],
                      [name for name in order if name in whole], spec.file, lines)
    except DiagramErrors as errors:
        return list(errors.errors)
    return []


def _listed(ports: str) -> list[str]:
    """Port names as the catalogue lists them; `in1 ... inN` as in1, in2."""
    names = [p.strip() for p in _names(ports).split(",") if p.strip() and p.strip() != "(none)"]
    return [n for name in names for n in ((f"{name.split()[0][:-1]}1", f"{name.split()[0][:-1]}2")
                                          if " ... " in name else (name,))]


class _Unset(Block):
    """A block whose parameters are still to set, drawn with the ports its type lists."""

    def __init__(self, name: str, cls):
        self.type_name = cls.type_name if cls is not None else None
        self.name = name
        if cls is not None:
            inputs, outputs = _ports(cls)
            self.inputs = tuple(Port(p) for p in _listed(inputs))
            self.outputs = tuple(Port(p) for p in _listed(outputs))
            self.equation = cls.equation

    def label(self) -> str:
        return self.type_name


@dataclass
class _Sketch:
    """A draft as Picture draws it: its blocks and the wires it has."""

    spec: object
    file: str
    title: str
    blocks: dict
    wires: list


def _parts(spec) -> tuple[dict, list] | None:
    """The draft's blocks, built one by one (a block still to set as an _Unset), and its
    wires; None where a block cannot be built or a subsystem would need its inside."""
    errors = Collector(spec.file)
    parameters = evaluate_parameters(spec, {}, errors)
    robots = make_robots(spec, parameters, {}, errors)
    blocks = {}
    for name, block in spec.blocks.items():
        if block.type == SUBSYSTEM:
            return None
        made = make_block(name, block, parameters, robots, {}, errors)
        blocks[name] = made if made is not None else _Unset(name, CATALOGUE.get(block.type))
    wires = resolve_wires(spec, blocks, errors)
    if any(not TO_DO.fullmatch(e.message) for e in errors.errors):
        return None
    return blocks, wires


def _sketch(spec) -> _Sketch | None:
    """The draft as Picture draws it; None where it cannot be (see `_parts`)."""
    parts = _parts(spec)
    return None if parts is None else _Sketch(spec, spec.file, spec.title, *parts)


def drawing(examined: Examined, scope=()) -> tuple[vector.Drawing | None, dict, dict]:
    """The Drawing of a complete diagram or a draft, its geometry in SVG units (each block's
    box, cell and ports, and the x of each column and y of each row of the grid that
    `layout:` hints name), and what the page shows of the scope: the scope drawn (as far
    into `scope`'s subsystems as the diagram has them) and, inside one, its blocks for the
    side panel. None when there is nothing to draw."""
    diagram, shown = examined.diagram, ()
    if diagram is None and examined.draft:
        diagram = _sketch(examined.spec)
    elif diagram is not None and scope:
        diagram, shown = nested.view(diagram, scope)
    extra = {"scope": list(shown)}
    if shown:
        try:
            written = nested.inner_text(examined.text, shown)
        except Refused:  # a file subsystem: its own file's text
            written = diagram.spec.text or ""
        extra["blocks"] = blocks(diagram.spec, diagram, written)
    if diagram is None or not diagram.blocks:
        return None, {"blocks": {}, "columns": {}, "rows": {}}, extra
    with _style():
        picture = Picture(diagram)
        drawn = vector.draw(picture)
    return drawn, _geometry(picture, drawn.meta), extra


def _geometry(picture, meta) -> dict:
    nodes = picture.layout.nodes
    name, node = next(iter(nodes.items()))
    box = [float(v) for v in meta[f"block-{name}"]["data-bbox"].split()]
    x0, y1 = node.rect()[0] - box[0] / 72, node.rect()[3] + box[1] / 72

    def at(x, y):
        return round(float(x - x0) * 72, 2), round(float(y1 - y) * 72, 2)
    blocks, columns, rows = {}, {}, {}
    for name, node in nodes.items():
        placed = dict(node.ports)
        for io, names in (("in", node.inputs), ("out", node.outputs)):
            free = [port for port in names if (port, io) not in placed]
            left = (io == "in") != node.feedback  # a flipped block takes its inputs at the right
            side = "left" if left else "right"
            x = node.x - node.w / 2 if left else node.x + node.w / 2
            taken = [py for px, py, where in placed.values() if where == side]
            spots = len(taken) + len(free)
            for port in free:  # a port not wired yet: the free spot of its side farthest from the others
                y = max((node.y + node.h / 2 - node.h * (k + 1) / (spots + 1) for k in range(spots)),
                        key=lambda y: min((abs(y - t) for t in taken), default=0.0))
                taken.append(y)
                placed[(port, io)] = (x, y, side)
        ports = [{"port": port, "io": io, "x": at(px, py)[0], "y": at(px, py)[1], "side": side}
                 for (port, io), (px, py, side) in placed.items()]
        blocks[name] = {"bbox": [float(v) for v in meta[f"block-{name}"]["data-bbox"].split()],
                        "column": node.column, "row": node.row, "feedback": node.feedback,
                        "ports": ports}
        if not node.feedback:
            columns[node.column], rows[node.row] = at(node.x, node.y)
    return {"blocks": blocks, "columns": columns, "rows": rows}
