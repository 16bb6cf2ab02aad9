"""A Picture written as SVG straight from its marks (blocksim.present.marks), without
matplotlib building and drawing a figure: the editor's canvas, redrawn after every gesture.

What takes matplotlib the time is typesetting every text (mathtext) as it saves the SVG.
Here each text is typeset once a process, by matplotlib itself in a figure of the texts not
seen yet, and kept as its SVG snippet (`<use>` of shared glyph paths) with its box; a
redrawn diagram reuses the snippets of its labels, so a gesture only typesets the texts it
brings. Boxes, circles, glyph lines and arrows are written from the marks' geometry and
style as matplotlib writes them, in its drawing order (by zorder, then as added), with the
same ids, classes, `data-` attributes and titles as `blocksim draw`'s SVG. The drawing is
kept as pieces, one a mark, each with the attribute values that move it apart, so that the
editor can send the page what changed (blocksim/serve/canvas.py). A gesture changes few
items (a block, a wire and its label, ...), so each item's marks are kept by what they
show (marks.scene) and each mark's piece by the mark: a redrawn diagram of 200 blocks takes
4 to 6 ms, against 23 made afresh.
"""

from __future__ import annotations

import functools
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
_HREF = re.compile(r'xlink:href="#([^"]+)"')
ET.register_namespace("", SVG_NS)
ET.register_namespace("xlink", XLINK)


class Snippets:
    """Each text's SVG as matplotlib writes it, drawn at an anchor, and its box from there."""

    def __init__(self):
        self.texts: dict = {}   # key -> (svg, (x0, y0, x1, y1) from the anchor, y up)
        self.glyphs: dict = {}  # glyph id -> its <path> element, as text
        self.items: dict = {}   # an item's maker and arguments -> its marks (marks.scene)
        self.pieces: dict = {}  # id(mark) -> draw's (mark, fonts, Piece, ...)

    @staticmethod
    def keyer():
        """The key of a text mark's snippet (its text, style and the fonts in use, read once
        here: a drawing has a thousand texts), and those fonts."""
        from matplotlib import rcParams
        fonts = (str(rcParams["font.serif"]), rcParams["mathtext.fontset"])
        return lambda mark: (mark.text, tuple(sorted(
            (k, v) for k, v in mark.style.items() if k != "zorder")), *fonts), fonts

    def learn(self, marks, keys=None) -> None:
        """Typeset the texts not known yet, all in one figure; `keys`: theirs, if known."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        new, (key, _) = {}, self.keyer()
        for mark, known in zip(marks, keys or [key(mark) for mark in marks]):
            new.setdefault(known, mark)
        new = {key: mark for key, mark in new.items() if key not in self.texts}
        if not new:
            return
        if len(self.texts) + len(new) > KEPT:  # (the pieces made of them hold their markup)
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


def _attribute(value) -> str:
    """A value as an XML attribute's text; a newline kept (a parser reads a bare one as a space)."""
    return escape(str(value)).replace("\n", "&#10;").replace("\t", "&#9;").replace("\r", "&#13;")


@functools.lru_cache(maxsize=KEPT)
def _opening(gid: str, info: tuple) -> tuple[str, str]:
    """A mark's `<g` with its id, class and data- attributes (`info`: its metadata but the
    box) up to where its `data-bbox` goes, and the rest, its title and the shape's start."""
    attributes = "".join(f' {name}="{_attribute(value)}"' for name, value in info
                         if name != "title")
    return f'<g id="{gid}"{attributes}', f"><title>{escape(dict(info)['title'])}</title>"


@functools.lru_cache(maxsize=KEPT)
def _glyphs_of(markup: str) -> tuple:
    return tuple(_HREF.findall(markup))


class Piece:
    """One element of the drawing (a mark, wrapped in its `<g>` when it has an id) as its
    text cut in two: `static`, the parts that stay when the mark only moves, and `values`,
    the attribute values between them, each at `slots[k]` = (the element's index in the
    piece, in document order; the attribute's name). So the page can move a mark by setting
    the values that changed, not parse it again (blocksim/serve/canvas.py)."""

    __slots__ = ("static", "values", "slots")

    def __init__(self, static: list, values: list, slots: tuple):
        self.static, self.values, self.slots = static, values, slots

    def text(self) -> str:
        parts = [self.static[0]]
        for value, static in zip(self.values, self.static[1:]):
            parts += (value, static)
        return "".join(parts)


class Drawing:
    """A picture as SVG: its size, its pieces in the order drawn with a key each (the mark's
    id, or the id before it and a count), the glyphs its texts use, each id's metadata."""

    def __init__(self, width: str, height: str, keys: list, pieces: list, glyphs: dict,
                 meta: dict):
        self.width, self.height, self.keys, self.pieces = width, height, keys, pieces
        self.glyphs, self.meta = glyphs, meta

    def text(self) -> str:
        width, height = self.width, self.height
        return (f'<svg xmlns="{SVG_NS}" xmlns:xlink="{XLINK}" width="{width}pt" '
                f'height="{height}pt" viewBox="0 0 {width} {height}" '
                f'version="1.1"><defs><style type="text/css">*{{stroke-linejoin: round; '
                f'stroke-linecap: butt}}</style>{"".join(self.glyphs.values())}</defs>'
                f'<g id="figure_1"><rect width="{width}" height="{height}" '
                f'style="fill: #ffffff"/><g id="axes_1">'
                f'{"".join(piece.text() for piece in self.pieces)}</g></g></svg>')


def svg(picture, snippets: Snippets = SNIPPETS) -> tuple[str, dict]:
    """The picture's SVG and the metadata of each id, as `blocksim draw` writes them."""
    drawing = draw(picture, snippets)
    return drawing.text(), drawing.meta


def draw(picture, snippets: Snippets = SNIPPETS) -> Drawing:
    """The picture as a Drawing, its texts typeset once a process (see Snippets)."""
    if len(snippets.pieces) > KEPT or len(snippets.items) > KEPT:
        snippets.pieces.clear()
        snippets.items.clear()
    (x0, y0, x1, y1), marks, meta = scene(picture, snippets.items)
    width, height = (x1 - x0) * 72, (y1 - y0) * 72
    keys, last, count = [], "", 0
    for mark in marks:  # in the order added: a glyph line is keyed by its block's box
        if mark.gid:
            last, count = mark.gid, 0
            keys.append(mark.gid)
        else:
            count += 1
            keys.append(f"{last}+{count}")
    key, fonts = snippets.keyer()
    # id(mark) -> (mark, fonts, its Piece, its id's metadata, glyphs): an entry holds its
    # mark, so that no other mark has its id while it is kept
    made = snippets.pieces
    new = [mark for mark in marks if id(mark) not in made or made[id(mark)][1] != fonts]
    if new:  # the marks of items not kept: their pieces made
        texts = [mark for mark in new if mark.kind == "text"]
        keys_of = [key(mark) for mark in texts]
        snippets.learn(texts, keys_of)
        snippets_of = {id(mark): snippets.texts[k] for mark, k in zip(texts, keys_of)}

        def at(x, y):
            return (x - x0) * 72, (y1 - y) * 72
        for mark in new:
            info = meta[mark.gid] if mark.gid else None
            piece, box, glyphs = _piece(mark, info, snippets_of.get(id(mark)), at)
            made[id(mark)] = (mark, fonts, piece,
                              {**info, "data-bbox": box} if box is not None else info, glyphs)
    order = sorted(range(len(marks)), key=lambda k: marks[k].zorder)
    pieces, used, meta = [], set(), dict(meta)
    for k in order:
        _, _, piece, info, glyphs = made[id(marks[k])]
        if info is not None:
            meta[marks[k].gid] = info
        used.update(glyphs)
        pieces.append(piece)
    glyphs = {glyph: snippets.glyphs[glyph] for glyph in sorted(used) if glyph in snippets.glyphs}
    return Drawing(_number(width), _number(height), [keys[k] for k in order], pieces, glyphs,
                   meta)


def _piece(mark, info, snippet, at) -> tuple:
    """A mark's Piece, the `data-bbox` of a text mark's id (None for others: scene gives
    theirs) and the glyphs its text uses; `snippet`: its text's (markup, box), `at`: inches
    to SVG units."""
    box, glyphs = None, ()
    if mark.gid:  # its <g>: its id, class, data- attributes (the box a value), its title
        items = tuple(info.items())  # scene gives the box last, if it gives one
        if items[-1][0] == "data-bbox":
            items = items[:-1]
        if mark.kind == "text":
            markup, (bx0, by0, bx1, by1) = snippet
            px, py = at(*mark.at)
            box = f"{px + bx0:.2f} {py - by1:.2f} {px + bx1:.2f} {py - by0:.2f}"
        head, tail = _opening(mark.gid, items)
        if box is not None or "data-bbox" in info:
            static, values, slots = [head + ' data-bbox="', '"' + tail], \
                [box or info["data-bbox"]], [(0, "data-bbox")]
        else:
            static, values, slots = [head + tail], [], []
        shape = 2
    else:
        static, values, slots, shape = [""], [], [], 0
    if mark.kind == "text":
        markup = snippet[0]
        px, py = at(*mark.at)
        glyphs = _glyphs_of(markup)
        static[-1] += '<g transform="'
        static.append(f'">{markup}</g>')
        values.append(f"translate({_number(px - ANCHOR)} "
                      f"{_number(py - (SNIPPET_FIGURE * 72 - ANCHOR))})")
        slots.append((shape, "transform"))
    elif mark.kind == "rect":
        x, y, w, h = mark.at
        left, top = at(x, y + h)
        static[-1] += '<rect x="'
        static += ['" y="', f'" width="{_number(w * 72)}" height="{_number(h * 72)}" '
                   f'style="{_paint(mark.style)}"/>']
        values += (_number(left), _number(top))
        slots += ((shape, "x"), (shape, "y"))
    elif mark.kind == "circle":
        cx, cy = at(*mark.at[:2])
        static[-1] += '<circle cx="'
        static += ['" cy="', f'" r="{_number(mark.at[2] * 72)}" style="{_paint(mark.style)}"/>']
        values += (_number(cx), _number(cy))
        slots += ((shape, "cx"), (shape, "cy"))
    elif mark.kind == "arrow":
        _arrow(static, values, slots, shape, [at(*p) for p in mark.at], mark.style)
    else:
        static[-1] += '<polyline points="'
        static.append(f'" style="fill: none; stroke: {mark.style["color"]}; stroke-width: '
                      f'{_number(mark.style["linewidth"])}; stroke-linecap: '
                      f'{mark.style.get("solid_capstyle", "butt")}"/>')
        values.append(" ".join(f"{_number(x)},{_number(y)}" for x, y in (at(*p) for p in mark.at)))
        slots.append((shape, "points"))
    if mark.gid:
        static[-1] += "</g>"
    return Piece(static, values, tuple(slots)), box, glyphs


def _paint(style: dict) -> str:
    """A patch's fill and outline, as matplotlib's SVG writes them (1 pt wide by default)."""
    fill = style.get("facecolor", "none")
    stroke = style.get("edgecolor", "none")
    width = style.get("linewidth", 1.0)
    css = f"fill: {fill}; stroke: {stroke}; stroke-width: {_number(width)}"
    if "linestyle" in style:
        css += "; stroke-dasharray: " + ",".join(_number(d * width) for d in style["linestyle"][1])
    return css


def _arrow(static: list, values: list, slots: list, element: int, points: list,
           style: dict) -> None:
    """A wire's line and its filled head (SVG units, y down), as matplotlib's -|> draws it:
    the tip drawn back by half the line's width over the head's half angle, so that the
    mitred outline ends at the port; added to a piece's parts, each path's `d` a value."""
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
    static[-1] += '<path d="'
    static += [f'" style="fill: none; stroke: {ink}; stroke-width: {width}; '
               f'stroke-linejoin: miter"/><path d="',
               f'" style="fill: {ink}; stroke: {ink}; stroke-width: {width}; '
               f'stroke-linejoin: miter"/>']
    values += (d(line), f"{d([wings[1], tip, wings[0]])} z")
    slots += ((element, "d"), (element + 1, "d"))
