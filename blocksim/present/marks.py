"""What a laid-out Picture draws, as plain marks: boxes, circles, glyph lines, arrows and
texts, each with its style, its id and the SVG metadata of that id.

One list, two writers: `Picture.render` makes matplotlib artists of it (for `blocksim draw`,
SVG and PNG), and `blocksim.present.vector` writes SVG from it directly (the editor's canvas,
redrawn after every gesture without building a figure).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .routing import junctions

SIZES = {"box": 12.5, "label": 12.5, "name": 7.5, "port": 7.5, "sign": 11, "title": 11}
INK, NAME_INK = "#1b2437", "#6b7280"
FILL = {"source": "#eaf4ea", "sink": "#f1f1f1", "feedback": "#fbefe2", "forward": "#e9f0fb"}
ARROW = {"head_length": 0.55, "head_width": 0.22, "mutation_scale": 13}  # a wire's head
DOT = 0.035  # inches, a junction's radius


@dataclass(slots=True)
class Mark:
    """One thing drawn: `kind` rect (x, y, w, h), circle (x, y, r), line or arrow (points),
    text (x, y) with its `text`; `style` in matplotlib's keywords; `gid` its SVG id."""

    kind: str
    at: tuple
    style: dict = field(default_factory=dict)
    gid: str | None = None
    text: str = ""

    @property
    def zorder(self) -> float:
        return self.style.get("zorder", 3 if self.kind == "text" else 1)


def _kind(block) -> str:
    return "source" if not block.inputs else "sink" if not block.outputs else "forward"


def scene(picture, kept: dict | None = None) -> tuple[tuple, list[Mark], dict]:
    """The picture's frame (x0, y0, x1, y1) in inches, its marks in the order drawn (before
    sorting by zorder), and each id's class, title and `data-` attributes (`data-bbox` in
    SVG units, texts' left to whoever typesets them). Each item (a block, a port's text, a
    frame, a wire, a sign, a junction, the title) is made by a function of what it shows
    alone; `kept` (vector.draw's, redrawing after each gesture) keeps their marks by those
    arguments, so that an item that did not change brings the very marks it brought before."""
    layout, diagram, places = picture.layout, picture.diagram, picture.places
    boxes = [n.rect() for n in layout.nodes.values()] + [s[3] for s in picture.signs]
    boxes += [rect for *_, rects, _ in picture.frames for rect in rects]
    for link in layout.links:
        cx, cy = places[link.index]
        boxes.append((cx - link.label_w / 2, cy - link.label_h / 2,
                      cx + link.label_w / 2, cy + link.label_h / 2))
        boxes += [(x, y, x, y) for x, y in link.points]
    for key, (w, h) in picture.sizes.items():
        cx, cy = places[key]
        boxes.append((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
    x0, y0 = min(b[0] for b in boxes) - 0.2, min(b[1] for b in boxes) - 0.2
    x1, y1 = max(b[2] for b in boxes) + 0.2, max(b[3] for b in boxes) + 0.2
    y1 += 0.45
    marks, meta = [], {}

    def item(make, *args):
        key = (make, x0, y1, *args)
        found = None if kept is None else kept.get(key)
        if found is None:
            made = _Marks(x0, y1)
            make(made, *args)
            found = made.marks, made.meta
            if kept is not None:
                kept[key] = found
        marks.extend(found[0])
        meta.update(found[1])

    for name, node in layout.nodes.items():
        block = diagram.blocks[name]
        item(_block, name, node.x, node.y, node.w, node.h, node.circle,
             "feedback" if node.feedback else _kind(block), block.type_name, block.equation,
             tuple(tuple(map(tuple, line)) for line in block.glyph() or ()), picture.texts[name],
             places[("name", name)])
    for name, port, written, rect in picture.ports:
        item(_port, name, port, written, rect)
    for name, sub, rects, grouped in picture.frames:
        item(_frame, name, sub.spec.params.get("file") or "written inline", tuple(rects),
             grouped, places[("frame", name)] if grouped else None)
    for link, wire, label in zip(layout.links, diagram.wires, picture.labels):
        item(_wire, link.index, tuple(link.points), str(wire), wire.source_signal,
             wire.target_signal, link.kind, label, places[link.index])
    for name, port, sign, rect in picture.signs:
        item(_sign, name, port, sign, rect)
    for k, (x, y) in enumerate(junctions(layout.links)):
        item(_junction, k, x, y)
    item(_title, diagram.title or Path(diagram.file).stem)
    return (x0, y0, x1, y1), marks, meta


class _Marks:
    """The marks of one item of a scene and the metadata of their ids, in a frame whose top
    left is (x0, y1)."""

    def __init__(self, x0: float, y1: float):
        self.x0, self.y1, self.marks, self.meta = x0, y1, [], {}

    def add(self, mark, cls=None, tooltip="", rect=None, **data):
        self.marks.append(mark)
        if cls is not None:
            self.meta[mark.gid] = {"class": cls, "title": tooltip,
                                   **{f"data-{k}": str(v) for k, v in data.items()}}
        if rect is not None:
            x0, y1 = self.x0, self.y1
            self.meta[mark.gid]["data-bbox"] = (
                f"{(rect[0] - x0) * 72:.2f} {(y1 - rect[3]) * 72:.2f} "
                f"{(rect[2] - x0) * 72:.2f} {(y1 - rect[1]) * 72:.2f}")

    def text(self, x, y, words, size, gid, cls, tooltip, ink=INK, **data):
        style = {"ha": "center", "va": "center", "fontsize": SIZES[size], "color": ink,
                 "zorder": 3}
        if size == "name":
            style["style"] = "italic"
        if size == "box":
            style["linespacing"] = 1.25
        self.add(Mark("text", (x, y), style, gid, words), cls, tooltip, **data)


def _block(marks, name, x, y, w, h, circle, kind, type_name, equation, glyph, text, name_at):
    rect = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)  # as Node.rect()
    style = {"facecolor": FILL[kind], "edgecolor": INK, "linewidth": 1.3, "zorder": 2}
    shape = (Mark("circle", (x, y, w / 2), style, f"block-{name}") if circle
             else Mark("rect", (x - w / 2, y - h / 2, w, h), style, f"block-{name}"))
    marks.add(shape, "block", f"{name} ({type_name}): {equation}", rect, block=name,
              type=type_name)
    for line in glyph:  # a textbook symbol, in the box's inner part
        points = tuple((x + px * (w / 2 - 0.14), y + py * (h / 2 - 0.1)) for px, py in line)
        marks.add(Mark("line", points, {"color": INK, "linewidth": 1.2, "zorder": 3,
                                        "solid_capstyle": "butt"}))
    if text:
        marks.text(x, y, text, "box", f"block-text-{name}", "block-text", text, block=name,
                   text=text)
    marks.text(*name_at, name, "name", f"name-{name}", "name", f"block '{name}'", NAME_INK,
               block=name, text=name)


def _port(marks, name, port, written, rect):
    marks.text((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2, written, "port",
               f"port-{name}-{port}", "port", f"{name}.{port}", block=name, port=port,
               text=written)


def _frame(marks, name, where, rects, grouped, name_at):
    for k, rect in enumerate(rects):
        gid = f"subsystem-{name}" + (f"-{k}" if k else "")
        style = {"facecolor": "none", "edgecolor": NAME_INK, "linewidth": 0.9,
                 "linestyle": (0, (4, 3)), "zorder": 0.5}
        marks.add(Mark("rect", (*rect[:2], rect[2] - rect[0], rect[3] - rect[1]), style, gid),
                  "subsystem", f"subsystem {name} ({where})", rect, subsystem=name,
                  grouped=grouped)
    if grouped:
        marks.text(*name_at, name, "name", f"subsystem-name-{name}", "subsystem-name",
                   f"subsystem {name} ({where})", NAME_INK, subsystem=name, text=name)


def _wire(marks, index, points, wire, source, target, kind, label, label_at):
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    marks.add(Mark("arrow", points, {"color": INK, "linewidth": 1.15, "zorder": 1},
                   f"wire-{index}"), "wire", wire, (min(xs), min(ys), max(xs), max(ys)),
              source=source, target=target, kind=kind)
    marks.text(*label_at, label, "label", f"label-{index}", "label", source, wire=index,
               signal=source, text=label)


def _sign(marks, name, port, sign, rect):
    marks.text((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2, sign, "sign",
               f"sign-{name}-{port}", "sign", f"{name}.{port}: {sign[1]}", block=name,
               port=port, text=sign[1])


def _junction(marks, k, x, y):
    marks.add(Mark("circle", (x, y, DOT), {"facecolor": INK, "edgecolor": INK, "zorder": 2},
                   f"junction-{k}"), "junction", "branch point",
              (x - DOT, y - DOT, x + DOT, y + DOT))


def _title(marks, title):
    marks.add(Mark("text", (marks.x0 + 0.2, marks.y1 - 0.25), {
        "ha": "left", "va": "center", "fontsize": SIZES["title"], "color": INK,
        "weight": "bold"}, "title", title), "title", title, text=title)
