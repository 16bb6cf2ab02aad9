"""A Picture written as SVG straight from its marks (blocksim.present.marks), without
matplotlib building and drawing a figure: the editor's canvas, redrawn after every gesture.

What takes matplotlib the time is typesetting every text (mathtext) as it saves the SVG.
Here each text is typeset once a process, by matplotlib itself in a figure of the texts not
seen yet, and kept as its SVG snippet (`<use>` of shared glyph paths) with its box; a
redrawn diagram reuses the snippets of its labels, so a gesture only typesets the texts it
brings. Boxes, circles, glyph lines and arrows are written from the marks' geometry and
style as matplotlib writes them, in its drawing order (by zorder, then as added), with the
same ids, classes, `data-` attributes and titles as `blocksim draw`'s SVG.
"""

from __future__ import annotations

import io
import math
import re
import xml.etree.ElementTree as ET
from html import escape

from .marks import ARROW, scene

SVG_NS, XLINK = "http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"
ANCHOR = 72.0       # points from the snippet figure's left and bottom edges to each text
SNIPPET_FIGURE = 10  # inches, the side of that figure
KEPT = 20_000       # snippets remembered, at most
_NAMESPACES = re.compile(r' xmlns(:\w+)?="[^"]*"')
ET.register_namespace("", SVG_NS)
ET.register_namespace("xlink", XLINK)


class Snippets:
    """Each text's SVG as matplotlib writes it, drawn at an anchor, and its box from there."""

    def __init__(self):
        self.texts: dict = {}   # key -> (svg, (x0, y0, x1, y1) from the anchor, y up)
        self.glyphs: dict = {}  # glyph id -> its <path> element, as text

    @staticmethod
    def key(mark) -> tuple:
        from matplotlib import rcParams
        return (mark.text, tuple(sorted((k, v) for k, v in mark.style.items() if k != "zorder")),
                str(rcParams["font.serif"]), rcParams["mathtext.fontset"])

    def learn(self, marks) -> None:
        """Typeset the texts not known yet, all in one figure."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        new = {}
        for mark in marks:
            new.setdefault(self.key(mark), mark)
        new = {key: mark for key, mark in new.items() if key not in self.texts}
        if not new:
            return
        if len(self.texts) + len(new) > KEPT:
            self.texts.clear()
        figure = Figure(figsize=(SNIPPET_FIGURE, SNIPPET_FIGURE), dpi=72)
        FigureCanvasAgg(figure)
        at = ANCHOR / 72 / SNIPPET_FIGURE
        made = [(key, figure.text(at, at, mark.text, gid=f"snippet-{k}", **{
            name: value for name, value in mark.style.items() if name != "zorder"}))
            for k, (key, mark) in enumerate(new.items())]
        renderer = figure.canvas.get_renderer()
        boxes = {key: artist.get_window_extent(renderer) for key, artist in made}
        buffer = io.StringIO()
        figure.savefig(buffer, format="svg", metadata={"Date": None})
        root = ET.fromstring(re.sub(r"<!DOCTYPE[^>]*>", "", buffer.getvalue(), count=1))
        groups = {group.get("id"): group for group in root.iter(f"{{{SVG_NS}}}g")}
        for k, (key, _) in enumerate(made):
            group = groups[f"snippet-{k}"]
            for defs in list(group.iter(f"{{{SVG_NS}}}defs")):
                for path in defs:
                    self.glyphs.setdefault(path.get("id"), _text(path))
            for parent in list(group.iter()):
                for defs in parent.findall(f"{{{SVG_NS}}}defs"):
                    parent.remove(defs)
            box = boxes[key]
            self.texts[key] = ("".join(_text(child) for child in group),
                               (box.x0 - ANCHOR, box.y0 - ANCHOR, box.x1 - ANCHOR, box.y1 - ANCHOR))


SNIPPETS = Snippets()


def _text(element) -> str:
    """An element as SVG text, without the namespace declarations the document has, nor the
    white space between its tags (each a text node on the page)."""
    for node in element.iter():
        node.tail = None
        if node.text is not None and not node.text.strip():
            node.text = None
    return _NAMESPACES.sub("", ET.tostring(element, encoding="unicode"))


def _number(value: float) -> str:
    return f"{value:.6g}" if abs(value) < 1e5 else f"{value:.1f}"


def _attributes(gid: str, meta: dict) -> str:
    info = meta.get(gid, {})
    pairs = [("id", gid)] + [(k, v) for k, v in info.items() if k != "title"]
    return " ".join(f'{k}="{_attribute(v)}"' for k, v in pairs)


def _attribute(value) -> str:
    """A value as an XML attribute's text; a newline kept (a parser reads a bare one as a space)."""
    return escape(str(value)).replace("\n", "&#10;").replace("\t", "&#9;").replace("\r", "&#13;")


def svg(picture, snippets: Snippets = SNIPPETS) -> tuple[str, dict]:
    """The picture's SVG and the metadata of each id, as `blocksim draw` writes them."""
    (x0, y0, x1, y1), marks, meta = scene(picture)
    width, height = (x1 - x0) * 72, (y1 - y0) * 72
    marks = sorted(marks, key=lambda mark: mark.zorder)
    snippets.learn([mark for mark in marks if mark.kind == "text"])

    def at(x, y):
        return (x - x0) * 72, (y1 - y) * 72

    body, used = [], set()
    for mark in marks:
        if mark.kind == "text":
            markup, (bx0, by0, bx1, by1) = snippets.texts[snippets.key(mark)]
            px, py = at(*mark.at)
            used.update(re.findall(r'xlink:href="#([^"]+)"', markup))
            meta[mark.gid]["data-bbox"] = " ".join(f"{v:.2f}" for v in (
                px + bx0, py - by1, px + bx1, py - by0))
            shape = (f'<g transform="translate({_number(px - ANCHOR)} '
                     f'{_number(py - (SNIPPET_FIGURE * 72 - ANCHOR))})">{markup}</g>')
        elif mark.kind == "rect":
            x, y, w, h = mark.at
            left, top = at(x, y + h)
            shape = (f'<rect x="{_number(left)}" y="{_number(top)}" width="{_number(w * 72)}" '
                     f'height="{_number(h * 72)}" style="{_paint(mark.style)}"/>')
        elif mark.kind == "circle":
            cx, cy = at(*mark.at[:2])
            shape = (f'<circle cx="{_number(cx)}" cy="{_number(cy)}" '
                     f'r="{_number(mark.at[2] * 72)}" style="{_paint(mark.style)}"/>')
        elif mark.kind == "arrow":
            shape = _arrow([at(*p) for p in mark.at], mark.style)
        else:
            points = " ".join(f"{_number(x)},{_number(y)}" for x, y in (at(*p) for p in mark.at))
            shape = (f'<polyline points="{points}" style="fill: none; stroke: '
                     f'{mark.style["color"]}; stroke-width: {_number(mark.style["linewidth"])}; '
                     f'stroke-linecap: {mark.style.get("solid_capstyle", "butt")}"/>')
        if mark.gid:
            title = escape(meta[mark.gid]["title"])
            shape = f'<g {_attributes(mark.gid, meta)}><title>{title}</title>{shape}</g>'
        body.append(shape)
    defs = "".join(snippets.glyphs[glyph] for glyph in sorted(used) if glyph in snippets.glyphs)
    return (f'<svg xmlns="{SVG_NS}" xmlns:xlink="{XLINK}" width="{_number(width)}pt" '
            f'height="{_number(height)}pt" viewBox="0 0 {_number(width)} {_number(height)}" '
            f'version="1.1"><defs><style type="text/css">*{{stroke-linejoin: round; '
            f'stroke-linecap: butt}}</style>{defs}</defs><g id="figure_1">'
            f'<rect width="{_number(width)}" height="{_number(height)}" style="fill: #ffffff"/>'
            f'<g id="axes_1">{"".join(body)}</g></g></svg>'), meta


def _paint(style: dict) -> str:
    """A patch's fill and outline, as matplotlib's SVG writes them (1 pt wide by default)."""
    fill = style.get("facecolor", "none")
    stroke = style.get("edgecolor", "none")
    width = style.get("linewidth", 1.0)
    css = f"fill: {fill}; stroke: {stroke}; stroke-width: {_number(width)}"
    if "linestyle" in style:
        css += "; stroke-dasharray: " + ",".join(_number(d * width) for d in style["linestyle"][1])
    return css


def _arrow(points: list, style: dict) -> str:
    """A wire's line and its filled head (SVG units, y down), as matplotlib's -|> draws it:
    the tip drawn back by half the line's width over the head's half angle, so that the
    mitred outline ends at the port."""
    length, half = (ARROW[key] * ARROW["mutation_scale"] for key in ("head_length", "head_width"))
    side = math.hypot(length, half)
    (ax, ay), (bx, by) = points[-2], points[-1]
    run = math.hypot(bx - ax, by - ay) or 1.0
    ux, uy = (ax - bx) / run, (ay - by) / run   # from the end back along the last segment
    pad = 0.5 * style["linewidth"] * side / half
    tip = (bx + pad * ux, by + pad * uy)
    cos, sin = length / side, half / side
    dx, dy = ux * side, uy * side
    wings = [(tip[0] + cos * dx + sin * dy, tip[1] - sin * dx + cos * dy),
             (tip[0] + cos * dx - sin * dy, tip[1] + sin * dx + cos * dy)]
    line = [*points[:-1], tip]
    ink, width = style["color"], _number(style["linewidth"])

    def d(path):
        return " ".join(f"{'M' if k == 0 else 'L'} {_number(x)} {_number(y)}"
                        for k, (x, y) in enumerate(path))
    return (f'<path d="{d(line)}" style="fill: none; stroke: {ink}; stroke-width: {width}; '
            f'stroke-linejoin: miter"/><path d="{d([wings[1], tip, wings[0]])} z" style="fill: '
            f'{ink}; stroke: {ink}; stroke-width: {width}; stroke-linejoin: miter"/>')
