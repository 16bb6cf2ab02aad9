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


def scene(picture) -> tuple[tuple, list[Mark], dict]:
    """The picture's frame (x0, y0, x1, y1) in inches, its marks in the order drawn (before
    sorting by zorder), and each id's class, title and `data-` attributes (`data-bbox` in
    SVG units, texts' left to whoever typesets them)."""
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
    title = diagram.title or Path(diagram.file).stem
    y1 += 0.45
    marks, meta = [], {}

    def add(mark, cls=None, tooltip="", rect=None, **data):
        marks.append(mark)
        if cls is not None:
            meta[mark.gid] = {"class": cls, "title": tooltip,
                              **{f"data-{k}": str(v) for k, v in data.items()}}
        if rect is not None:
            meta[mark.gid]["data-bbox"] = (f"{(rect[0] - x0) * 72:.2f} {(y1 - rect[3]) * 72:.2f} "
                                           f"{(rect[2] - x0) * 72:.2f} {(y1 - rect[1]) * 72:.2f}")

    def text(x, y, words, size, gid, cls, tooltip, ink=INK, **data):
        style = {"ha": "center", "va": "center", "fontsize": SIZES[size], "color": ink,
                 "zorder": 3}
        if size == "name":
            style["style"] = "italic"
        if size == "box":
            style["linespacing"] = 1.25
        add(Mark("text", (x, y), style, gid, words), cls, tooltip, **data)

    for name, node in layout.nodes.items():
        block = diagram.blocks[name]
        fill = FILL["feedback" if node.feedback else _kind(block)]
        style = {"facecolor": fill, "edgecolor": INK, "linewidth": 1.3, "zorder": 2}
        shape = (Mark("circle", (node.x, node.y, node.w / 2), style, f"block-{name}")
                 if node.circle else Mark("rect", (node.x - node.w / 2, node.y - node.h / 2,
                                                   node.w, node.h), style, f"block-{name}"))
        add(shape, "block", f"{name} ({block.type_name}): {block.equation}", node.rect(),
            block=name, type=block.type_name)
        for line in block.glyph() or ():  # a textbook symbol, in the box's inner part
            points = tuple((node.x + x * (node.w / 2 - 0.14), node.y + y * (node.h / 2 - 0.1))
                           for x, y in line)
            add(Mark("line", points, {"color": INK, "linewidth": 1.2, "zorder": 3,
                                      "solid_capstyle": "butt"}))
        if picture.texts[name]:
            text(node.x, node.y, picture.texts[name], "box", f"block-text-{name}", "block-text",
                 picture.texts[name], block=name, text=picture.texts[name])
        cx, cy = places[("name", name)]
        text(cx, cy, name, "name", f"name-{name}", "name", f"block '{name}'", NAME_INK,
             block=name, text=name)
    for name, port, written, rect in picture.ports:
        text((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2, written, "port",
             f"port-{name}-{port}", "port", f"{name}.{port}", block=name, port=port, text=written)
    for name, sub, rects, grouped in picture.frames:
        where = sub.spec.params.get("file") or "written inline"
        for k, rect in enumerate(rects):
            gid = f"subsystem-{name}" + (f"-{k}" if k else "")
            style = {"facecolor": "none", "edgecolor": NAME_INK, "linewidth": 0.9,
                     "linestyle": (0, (4, 3)), "zorder": 0.5}
            add(Mark("rect", (*rect[:2], rect[2] - rect[0], rect[3] - rect[1]), style, gid),
                "subsystem", f"subsystem {name} ({where})", rect, subsystem=name,
                grouped=grouped)
        if grouped:
            cx, cy = places[("frame", name)]
            text(cx, cy, name, "name", f"subsystem-name-{name}", "subsystem-name",
                 f"subsystem {name} ({where})", NAME_INK, subsystem=name, text=name)
    for link, wire, label in zip(layout.links, diagram.wires, picture.labels):
        xs, ys = [p[0] for p in link.points], [p[1] for p in link.points]
        add(Mark("arrow", tuple(link.points), {"color": INK, "linewidth": 1.15, "zorder": 1},
                 f"wire-{link.index}"), "wire", str(wire),
            (min(xs), min(ys), max(xs), max(ys)), source=wire.source_signal,
            target=wire.target_signal, kind=link.kind)
        cx, cy = places[link.index]
        text(cx, cy, label, "label", f"label-{link.index}", "label", f"{wire.source_signal}",
             wire=link.index, signal=wire.source_signal, text=label)
    for name, port, sign, rect in picture.signs:
        text((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2, sign, "sign",
             f"sign-{name}-{port}", "sign", f"{name}.{port}: {sign[1]}", block=name, port=port,
             text=sign[1])
    for k, (x, y) in enumerate(junctions(layout.links)):
        add(Mark("circle", (x, y, DOT), {"facecolor": INK, "edgecolor": INK, "zorder": 2},
                 f"junction-{k}"), "junction", "branch point",
            (x - DOT, y - DOT, x + DOT, y + DOT))
    add(Mark("text", (x0 + 0.2, y1 - 0.25), {"ha": "left", "va": "center",
                                              "fontsize": SIZES["title"], "color": INK,
                                              "weight": "bold"}, "title", title),
        "title", title, text=title)
    return (x0, y0, x1, y1), marks, meta
