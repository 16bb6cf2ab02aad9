"""`blocksim draw`: a diagram drawn as the lecture draws it, into SVG or PNG (matplotlib only).

Blocks are boxes showing what they compute (a Sum is a circle with each input's sign beside
it), wires are arrows labelled with their signal in the lecture's notation (see
`blocksim.notation`), feedback runs back under the forward path (see `blocksim.layout`).
A block's YAML `layout: {column: C, row: R}` puts it in a given cell of the grid instead.
A subsystem is one box, its name inside and its ports named at its edges, wired as the file
wires it; `expand` draws the flattened diagram instead, each subsystem's blocks in a dashed
frame captioned with its name, nested as the subsystems are (its blocks drawn upright, on
the path, where flipping one under it would put other blocks inside its frame).

The SVG is meant to be read by programs too: every block, wire, label and sign is a `<g>`
with an id, a class (`block`, `block-text`, `name`, `port`, `wire`, `label`, `sign`,
`junction`, `subsystem`, `subsystem-name`, `title`), `data-` attributes naming what it stands
for, `data-bbox="x0 y0 x1 y1"` in SVG units, and a `<title>` shown as a tooltip.
"""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from ..atomic import atomic_path
from ..errors import DiagramError
from ..framework.block import Block, Port
from .layout import Layout, Link, Node
from .marks import ARROW, INK, SIZES, scene  # noqa: F401 (INK: the palette draws with it)
from .notation import Notation
from .placement import overlap, place_labels

STYLE = {"font.family": "serif", "font.serif": ["DejaVu Serif"], "mathtext.fontset": "cm",
         "svg.fonttype": "path", "svg.hashsalt": "blocksim", "path.simplify": False}
SUM_DIAMETER = 0.36
FRAME_PAD = 0.26    # from a subsystem's blocks (and the frames inside it) to its frame
OUTLINE_PAD = 0.05  # from a block and its name to its own frame, where one would take in others
LAYOUT_KEYS = ("column", "row")
SVG_NS = "http://www.w3.org/2000/svg"
FORMATS = ("svg", "png")


@contextmanager
def _style():
    import matplotlib
    with matplotlib.rc_context(STYLE):
        yield


class _Measure:
    """Text sizes in inches, from an Agg renderer at 72 dpi (1 px = 1 pt); each text measured
    once a process under one style (mathtext parses a label in milliseconds, and a diagram
    redrawn after a gesture has the labels it had)."""

    _sizes: dict = {}
    FONT_KEYS = ("font.family", "font.serif", "mathtext.fontset")
    KEPT = 20_000  # texts remembered, at most: a server's labels are those its users type

    def __init__(self):
        from matplotlib import rcParams
        self.style = tuple(str(rcParams[key]) for key in self.FONT_KEYS)
        self.renderer = None

    def __call__(self, text: str, size: float) -> tuple[float, float]:
        key = (text, size, self.style)
        if key not in self._sizes:
            if len(self._sizes) >= self.KEPT:
                self._sizes.clear()
            self._sizes[key] = self._measure(text, size)
        return self._sizes[key]

    def _measure(self, text: str, size: float) -> tuple[float, float]:
        if self.renderer is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
            self.figure = Figure(dpi=72)
            FigureCanvasAgg(self.figure)
            self.renderer = self.figure.canvas.get_renderer()
        artist = self.figure.text(0, 0, text, fontsize=size)
        box = artist.get_window_extent(self.renderer)
        artist.remove()
        return float(box.width) / 72, float(box.height) / 72  # floats: numpy's scalars are slow


@dataclass
class _View:
    """What a picture shows of a diagram: its blocks and wires, and the subsystems framed."""

    spec: Any
    file: str
    title: str
    blocks: dict
    wires: list
    frames: dict        # name ("plant", "plant.inner") -> its build.Subsystem
    space: Any = None   # each planner's space in the flattened diagram (blocksim.notation)


class _Box(Block):
    """A subsystem drawn as one block: its name in the box, its Inports and Outports as ports;
    an output's symbol and feedthrough are those of the inner signal it is."""

    def __init__(self, name: str, sub, diagram, notation: Notation):
        self.type_name = "Subsystem"
        self.name = name
        where = sub.spec.params.get("file")
        self.equation = f"the diagram of {where}" if where else "the diagram written inline"
        starts = [(f"{name}.{block}", port, "in") for feeds in sub.feeds.values()
                  for block, port in feeds]
        outputs, self.symbols = [], {}
        for port in sub.outputs:
            block, out = sub.sources[port.name]
            if block in sub.feeds:   # an input wired straight through
                outputs.append(Port(port.name))
                continue
            end = (f"{name}.{block}", out)
            self.symbols[port.name] = notation.signal(*end)
            outputs.append(Port(port.name, feedthrough=any(
                nx.has_path(diagram.graph, start, (*end, "out")) for start in starts)))
        self.inputs, self.outputs = sub.inputs, tuple(outputs)

    def label(self) -> str:
        return self.name


def _frames(subsystems, prefix: str = "") -> dict:
    """Every subsystem, nested ones too, by its name in the flattened diagram."""
    found = {}
    for name, sub in subsystems.items():
        found[f"{prefix}{name}"] = sub
        found.update(_frames(sub.built.subsystems, f"{prefix}{name}."))
    return found


def _view(diagram, expand: bool) -> _View:
    """The diagram as its file wires it, each subsystem one box; or, with `expand`, flattened."""
    subsystems = getattr(diagram, "subsystems", {})
    if expand or not subsystems:
        return _View(diagram.spec, diagram.file, diagram.title, diagram.blocks,
                     list(diagram.wires), _frames(subsystems) if expand else {})
    notation = Notation(diagram)
    blocks = {name: _Box(name, subsystems[name], diagram, notation) if name in subsystems
              else diagram.blocks[name] for name in diagram.spec.blocks
              if name in subsystems or name in diagram.blocks}
    return _View(diagram.spec, diagram.file, diagram.title, blocks, list(diagram.outline), {},
                 notation.space)


def _hints(diagram) -> dict[str, dict]:
    """Each block's `layout:` hint, checked: {column: C, row: R}, whole numbers, C >= 0."""
    hints, cells = {}, {}
    for name, spec in diagram.spec.blocks.items():
        raw = spec.params.get("layout")
        if raw is None or name not in diagram.blocks:
            continue
        line = spec.params.line_of("layout")
        where = dict(file=diagram.file, line=line, block=name)
        if not isinstance(raw, dict) or not raw:
            raise DiagramError(f"block '{name}': layout must be a mapping", **where,
                               hint="e.g. layout: {column: 3, row: 1}")
        for key, value in raw.items():
            if key not in LAYOUT_KEYS:
                raise DiagramError(f"block '{name}': layout has no key '{key}'", **where,
                                   hint="layout takes column and row, e.g. {column: 3, row: 1}")
            if isinstance(value, bool) or not isinstance(value, int) or (key == "column" and value < 0):
                raise DiagramError(f"block '{name}': layout {key} must be a whole number"
                                   f"{' >= 0' if key == 'column' else ''}, not {value!r}", **where)
        hints[name] = dict(raw)
        if "column" in raw and "row" in raw:
            cell = (raw["column"], raw["row"])
            if cell in cells:
                raise DiagramError(f"blocks '{cells[cell]}' and '{name}' are both at layout "
                                   f"column {cell[0]}, row {cell[1]}", **where,
                                   hint="give each block a cell of its own")
            cells[cell] = name
    return hints


class Picture:
    """A diagram laid out and labelled: what `render` draws and the SVG's metadata; with
    `expand`, its subsystems drawn flattened, in frames."""

    def __init__(self, diagram, expand: bool = False):
        measure = _Measure()
        diagram = self.diagram = _view(diagram, expand)
        self.notation = Notation(diagram, diagram.space)
        hints = _hints(diagram)
        self.texts, nodes = {}, {}
        for name, block in diagram.blocks.items():
            is_sum = "sum" in block.roles
            text = "" if is_sum else self.notation.box(name)
            self.texts[name] = text
            w, h = measure(text, SIZES["box"]) if text else (0.0, 0.0)
            if isinstance(block, _Box):   # room for the port names at both sides
                w += sum(max((measure(p.name, SIZES["port"])[0] + 0.1 for p in ports), default=0)
                         for ports in (block.inputs, block.outputs))
            d = SUM_DIAMETER + 0.1 * max(0, len(block.inputs) - 2)
            size = (d, d) if is_sum else (max(0.78, w + 0.4), max(0.58, h + 0.3))
            nodes[name] = Node(name, *size, [p.name for p in block.inputs],
                               [p.name for p in block.outputs], block.feedthrough, is_sum,
                               hints.get(name, {}).get("column"), hints.get(name, {}).get("row"))
        self.labels = [self.notation.wire(wire) for wire in diagram.wires]
        links = []
        for i, (wire, label) in enumerate(zip(diagram.wires, self.labels)):
            w, h = measure(label, SIZES["label"])
            links.append(Link(i, wire.source, wire.source_port, wire.target, wire.target_port,
                              w + 0.06, h + 0.04))
        hinted = {name: (node.column, node.row) for name, node in nodes.items()}
        self.layout = Layout(nodes, links)
        groups = self._groups()
        apart = {block for name, rect in groups.items() if rect is None
                 for block in nodes if block.startswith(f"{name}.")}
        if apart:  # a subsystem's blocks with others among them: none of its blocks flipped
            for name, node in nodes.items():  # the layout solved them in place
                node.column, node.row = hinted[name]
            self.layout = Layout(nodes, links, apart)
            groups = self._groups()
        signs = self._signs(measure)
        extra = []
        for name, node in nodes.items():
            w, h = measure(name, SIZES["name"])
            x0, y0, x1, y1 = node.rect()
            spots = [(node.x, y1 + h / 2 + 0.05), (node.x, y0 - h / 2 - 0.05),
                     (x0 + w / 2, y1 + h / 2 + 0.05), (x1 - w / 2, y1 + h / 2 + 0.05),
                     (x0 + w / 2, y0 - h / 2 - 0.05), (x1 - w / 2, y0 - h / 2 - 0.05),
                     (x0 - w / 2 - 0.06, node.y), (x1 + w / 2 + 0.06, node.y)]
            extra.append((("name", name), w, h, spots))
        edges = []
        for name, rect in groups.items():
            if rect is not None:
                x0, y0, x1, y1 = rect
                w, h = measure(name, SIZES["name"])
                left, right = x0 + w / 2 + 0.04, x1 - w / 2 - 0.04
                above, below = y1 + h / 2 + 0.03, y0 - h / 2 - 0.03
                extra.append((("frame", name), w, h,
                              [(left, above), (right, above), (left, below), (right, below)]))
                edges += [(x0, y0, x1, y0), (x0, y1, x1, y1), (x0, y0, x0, y1), (x1, y0, x1, y1)]
        self.places = place_labels(self.layout, signs, extra, edges)
        self.sizes = {key: (w, h) for key, w, h, _ in extra}
        self.frames = self._frames(groups)
        self.signs = []
        for key, w, h, _ in signs:
            cx, cy = self.places[key]
            self.signs.append((key[1], key[2], "$+$" if key[3] == "+" else "$-$",
                               (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)))
        self.ports = self._ports(measure)

    def _ports(self, measure) -> list:
        """(block, port, text, rect) of each port's text inside its box, by the port: every
        port's name in a subsystem's box, a block's own `port_texts()` in the others'."""
        found = []
        for name, block in self.diagram.blocks.items():
            texts = (None if isinstance(block, _Box) else block.port_texts())
            if texts == {}:
                continue
            for (port, _), (px, py, side) in self.layout.nodes[name].ports.items():
                text = port if texts is None else texts.get(port)
                if text is None:
                    continue
                w, h = measure(text, SIZES["port"])
                cx, cy = {"left": (px + 0.05 + w / 2, py), "right": (px - 0.05 - w / 2, py),
                          "top": (px, py - 0.04 - h / 2), "bottom": (px, py + 0.04 + h / 2)}[side]
                found.append((name, port, text, (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)))
        return found

    def _groups(self) -> dict:
        """The frame round each subsystem drawn expanded: round its blocks and the frames
        inside it; None where that frame would take in other blocks."""
        nodes, rects = self.layout.nodes, {}
        for name in sorted(self.diagram.frames, key=lambda n: -n.count(".")):  # innermost first
            parts = [node.rect() for block, node in nodes.items() if block.startswith(f"{name}.")]
            if not parts:
                continue
            parts += [r for other, r in rects.items() if other.startswith(f"{name}.")
                      and r is not None]
            rect = (min(r[0] for r in parts) - FRAME_PAD, min(r[1] for r in parts) - FRAME_PAD,
                    max(r[2] for r in parts) + FRAME_PAD, max(r[3] for r in parts) + FRAME_PAD)
            alone = any(overlap(rect, node.rect()) for block, node in nodes.items()
                        if not block.startswith(f"{name}."))
            rects[name] = None if alone else rect
        return rects

    def _frames(self, groups: dict) -> list:
        """(name, subsystem, rects, grouped) of each framed subsystem: its one frame, or one
        round each of its blocks with its name (a group of None)."""
        found = []
        for name, rect in groups.items():
            if rect is not None:
                found.append((name, self.diagram.frames[name], [rect], True))
                continue
            rects = []
            for block, node in self.layout.nodes.items():
                if block.startswith(f"{name}."):
                    (cx, cy), (w, h) = self.places[("name", block)], self.sizes[("name", block)]
                    x0, y0, x1, y1 = node.rect()
                    pad = OUTLINE_PAD
                    rects.append((min(x0, cx - w / 2) - pad, min(y0, cy - h / 2) - pad,
                                  max(x1, cx + w / 2) + pad, max(y1, cy + h / 2) + pad))
            found.append((name, self.diagram.frames[name], rects, False))
        return found

    def _signs(self, measure) -> list:
        """(key, w, h, candidates) for the sign beside each input of every Sum: by default
        above a side input and left of a top or bottom one, else around the port."""
        signs = []
        for name, block in self.diagram.blocks.items():
            if "sum" not in block.roles:
                continue
            node = self.layout.nodes[name]
            for port, sign in zip(block.inputs, block.signs):
                if (port.name, "in") not in node.ports:
                    continue
                px, py, side = node.ports[(port.name, "in")]
                w, h = measure("$+$" if sign == "+" else "$-$", SIZES["sign"])
                around = {"left": [(-0.11, 0.12), (-0.11, -0.12), (-0.2, 0.0)],
                          "right": [(0.11, 0.12), (0.11, -0.12), (0.2, 0.0)],
                          "top": [(-0.13, 0.1), (0.13, 0.1), (0.0, 0.22)],
                          "bottom": [(-0.13, -0.1), (0.13, -0.1), (0.0, -0.22)]}[side]
                if (py < node.y - 1e-6) if side in ("left", "right") else (px > node.x + 1e-6):
                    around[:2] = around[1::-1]
                around += [(1.6 * dx, 1.6 * dy) for dx, dy in around]
                signs.append((("sign", name, port.name, sign), w, h,
                              [(px + dx, py + dy) for dx, dy in around]))
        return signs

    def render(self, measured: bool = True):
        """The matplotlib Figure (1 data unit = 1 inch) and the metadata of each element id;
        the texts' `data-bbox` only when `measured` (laying out every text takes the time)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import ArrowStyle, Circle, FancyArrowPatch, Rectangle
        from matplotlib.path import Path as MplPath

        (x0, y0, x1, y1), marks, meta = scene(self)
        figure = Figure(figsize=(x1 - x0, y1 - y0), dpi=72)
        FigureCanvasAgg(figure)
        ax = figure.add_axes((0, 0, 1, 1))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_axis_off()
        head = ArrowStyle("-|>", head_length=ARROW["head_length"], head_width=ARROW["head_width"])
        texts = []
        for mark in marks:
            if mark.kind == "text":
                artist = ax.text(*mark.at, mark.text, **mark.style)
                texts.append(artist)
            elif mark.kind == "line":
                xs, ys = np.transpose(mark.at)
                artist, = ax.plot(xs, ys, **mark.style)
            elif mark.kind == "arrow":
                artist = ax.add_patch(FancyArrowPatch(
                    path=MplPath(mark.at), arrowstyle=head, mutation_scale=ARROW["mutation_scale"],
                    shrinkA=0, shrinkB=0, joinstyle="miter", capstyle="butt", **mark.style))
            elif mark.kind == "circle":
                artist = ax.add_patch(Circle(mark.at[:2], mark.at[2], **mark.style))
            else:
                artist = ax.add_patch(Rectangle(mark.at[:2], *mark.at[2:], **mark.style))
            if mark.gid:
                artist.set_gid(mark.gid)
        renderer = figure.canvas.get_renderer()
        for text in texts if measured else ():
            box = text.get_window_extent(renderer)
            meta[text.get_gid()]["data-bbox"] = " ".join(f"{v:.2f}" for v in (
                box.x0, (y1 - y0) * 72 - box.y1, box.x1, (y1 - y0) * 72 - box.y0))
        return figure, meta


def _annotate(svg: str, meta: dict) -> str:
    """The SVG with each tagged group's class, data- attributes and <title> added."""
    ET.register_namespace("", SVG_NS)
    ET.register_namespace("xlink", "http://www.w3.org/1999/xlink")
    root = ET.fromstring(re.sub(r"<!DOCTYPE[^>]*>", "", svg, count=1))
    for group in root.iter(f"{{{SVG_NS}}}g"):
        info = meta.get(group.get("id"))
        if info is None:
            continue
        for key, value in info.items():
            if key != "title":
                group.set(key, value)
        title = ET.Element(f"{{{SVG_NS}}}title")
        title.text = info["title"]
        group.insert(0, title)
    return ET.tostring(root, encoding="unicode")


def svg(diagram, expand: bool = False) -> str:
    """The diagram's picture as annotated SVG text (no XML declaration, ready to inline);
    `expand`: its subsystems drawn flattened."""
    with _style():
        figure, meta = Picture(diagram, expand).render()
        buffer = io.StringIO()
        figure.savefig(buffer, format="svg", metadata={"Date": None})
    return _annotate(buffer.getvalue(), meta)


def draw(diagram, out, expand: bool = False) -> Path:
    """Write the diagram's picture to `out`, an .svg or .png file (written atomically);
    `expand`: its subsystems drawn flattened."""
    out = Path(out)
    kind = out.suffix.lower().lstrip(".")
    if kind not in FORMATS:
        raise DiagramError(f"cannot draw into '{out.name}': unknown picture format "
                           f"'{out.suffix or '(none)'}'", hint="name a .svg or .png file, e.g. -o diagram.svg")
    if kind == "svg":
        text = ('<?xml version="1.0" encoding="utf-8" standalone="no"?>\n' + svg(diagram, expand)
                + "\n")
        with atomic_path(out) as temporary:
            temporary.write_text(text, encoding="utf-8")
        return out
    with _style():
        figure, _ = Picture(diagram, expand).render()
        with atomic_path(out) as temporary:
            figure.savefig(temporary, format="png", dpi=160, facecolor="white")
    return out
