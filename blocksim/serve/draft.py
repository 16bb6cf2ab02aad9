"""A diagram's text as the editor sees it: complete, a draft, or wrong; and its drawing with
the geometry the canvas needs to drag blocks and draw wires.

A diagram being drawn has inputs not wired yet: `blocksim validate` says so ("input 'b.in2' is
not connected"), and nothing else is wrong with it. Such a draft is drawn (the blocks it has,
the wires it has) but not run or saved. A gesture is refused when it brings an error the
text did not have, other than an input still to be wired: a second wire into one input, an
algebraic loop, a shape mismatch, each with validate's message.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DiagramError, DiagramErrors
from ..files import spec as spec_module
from ..files.batch import single_run
from ..files.build import resolve_wires
from ..files.parts import Collector, evaluate_parameters, make_block, make_robots
from ..files.spec import SUBSYSTEM
from ..present.draw import Picture, _annotate, _style

UNWIRED = re.compile(r"input '[\w.]+' is not connected")


def each(error: DiagramError) -> list[DiagramError]:
    return list(error.errors) if isinstance(error, DiagramErrors) else [error]


@dataclass
class Examined:
    """What a text is: its spec (None when it is not a diagram file), its diagram when it is
    complete and valid, validate's errors, and those of them that are inputs still to wire."""

    text: str
    spec: object = None
    diagram: object = None
    errors: list = field(default_factory=list)

    @property
    def unwired(self) -> list:
        return [e for e in self.errors if UNWIRED.fullmatch(e.message)]

    @property
    def draft(self) -> bool:
        """Valid but for inputs still to wire."""
        return self.spec is not None and bool(self.errors) and len(self.unwired) == len(self.errors)

    def brings(self, before: "Examined") -> list:
        """The errors of this text that `before` did not have, inputs to wire aside."""
        had = {(e.message, e.hint) for e in before.errors}
        return [e for e in self.errors if not UNWIRED.fullmatch(e.message)
                and (e.message, e.hint) not in had]


def examine(text: str, file: str) -> Examined:
    """The text checked as `blocksim validate` checks it."""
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
    return found


@dataclass
class _Sketch:
    """A draft as Picture draws it: its blocks and the wires it has."""

    spec: object
    file: str
    title: str
    blocks: dict
    wires: list


def _sketch(spec) -> _Sketch | None:
    """The draft's blocks, built one by one, and its wires; None where a block cannot be
    built or a subsystem would need its inside (the draft is then not drawn)."""
    errors = Collector(spec.file)
    parameters = evaluate_parameters(spec, {}, errors)
    robots = make_robots(spec, parameters, {}, errors)
    blocks = {}
    for name, block in spec.blocks.items():
        if block.type == SUBSYSTEM:
            return None
        made = make_block(name, block, parameters, robots, {}, errors)
        if made is not None:
            blocks[name] = made
    wires = resolve_wires(spec, blocks, errors)
    if any(not UNWIRED.fullmatch(e.message) for e in errors.errors):
        return None
    return _Sketch(spec, spec.file, spec.title, blocks, wires)


def drawing(examined: Examined) -> tuple[str, dict]:
    """The SVG of a complete diagram or a draft, and its geometry in SVG units: each block's
    box, cell and ports, and the x of each column and y of each row of the grid that
    `layout:` hints name. ("", {}) when there is nothing to draw."""
    diagram = examined.diagram
    if diagram is None and examined.draft:
        diagram = _sketch(examined.spec)
    if diagram is None or not diagram.blocks:
        return "", {"blocks": {}, "columns": {}, "rows": {}}
    with _style():
        picture = Picture(diagram)
        figure, meta = picture.render()
        buffer = io.StringIO()
        figure.savefig(buffer, format="svg", metadata={"Date": None})
    return _annotate(buffer.getvalue(), meta), _geometry(picture, meta)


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
            x = node.x - node.w / 2 if left else node.x + node.w / 2
            for k, port in enumerate(free):  # a port not wired yet: spread along its side
                y = node.y + node.h / 2 - node.h * (k + 1) / (len(free) + 1)
                placed[(port, io)] = (x, y, "left" if left else "right")
        ports = [{"port": port, "io": io, "x": at(px, py)[0], "y": at(px, py)[1], "side": side}
                 for (port, io), (px, py, side) in placed.items()]
        blocks[name] = {"bbox": [float(v) for v in meta[f"block-{name}"]["data-bbox"].split()],
                        "column": node.column, "row": node.row, "feedback": node.feedback,
                        "ports": ports}
        if not node.feedback:
            columns[node.column], rows[node.row] = at(node.x, node.y)
    return {"blocks": blocks, "columns": columns, "rows": rows}
