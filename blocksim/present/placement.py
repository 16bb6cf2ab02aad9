"""Where the labels of a laid-out diagram go: beside their wire, over no box or other label.

Each candidate place is scored by what it overlaps; the boxes, labels and wires are kept in
a grid of square cells (`Grid`), so a candidate is checked against those near it, not
against all of them: placing a label costs the same in a diagram of 20 blocks or 2000.
"""

from __future__ import annotations

from math import floor

from .layout import Layout, Link
from .routing import segments

CELL = 1.0  # inches, the side of a grid cell: about a box and its gap


def overlap(a, b, pad=0.0) -> bool:
    """Rectangles (x0, y0, x1, y1) a and b overlap, or come nearer than `pad`."""
    return a[0] < b[2] + pad and b[0] < a[2] + pad and a[1] < b[3] + pad and b[1] < a[3] + pad


class Grid:
    """Rectangles filed under the grid cells they cover, to count those a rectangle overlaps."""

    def __init__(self, rects=()):
        self.rects, self.cells = [], {}
        for rect in rects:
            self.add(rect)

    def add(self, rect) -> None:
        index = len(self.rects)
        self.rects.append(rect)
        cells = self.cells
        i0, i1 = floor(rect[0] / CELL), floor(rect[2] / CELL)
        j0, j1 = floor(rect[1] / CELL), floor(rect[3] / CELL)
        if i0 == i1 and j0 == j1:  # most: within one cell
            cells.setdefault((i0, j0), []).append(index)
            return
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                cells.setdefault((i, j), []).append(index)

    def count(self, box, pad: float) -> int:
        """How many of the rectangles overlap `box`, or come nearer than `pad`."""
        x0, y0, x1, y1 = box
        i0, i1 = floor((x0 - pad) / CELL), floor((x1 + pad) / CELL)
        j0, j1 = floor((y0 - pad) / CELL), floor((y1 + pad) / CELL)
        cells, rects = self.cells, self.rects
        if i0 == i1 and j0 == j1:  # most boxes: within one cell, each rectangle there once
            near = cells.get((i0, j0), ())
        else:
            near = {k for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)
                    for k in cells.get((i, j), ())}
        found = 0
        for k in near:
            r = rects[k]
            if x0 < r[2] + pad and r[0] < x1 + pad and y0 < r[3] + pad and r[1] < y1 + pad:
                found += 1  # overlap(box, r, pad)
        return found


def place_labels(layout: Layout, first: list, extra: list, lines=()) -> dict:
    """A centre for each of `first` (key, w, h, candidates), each wire's label, then each of
    `extra`: the first candidate that overlaps no box or placed label, and as few wires (and
    other `lines`, (x0, y0, x1, y1) each) as can be."""
    taken = Grid(n.rect() for n in layout.nodes.values())
    wires = Grid([seg for _, seg in segments(layout.links)] + list(lines))
    result = {}

    def best(candidates, w, h):
        """The candidate of the lowest score, the first of them; the first one that touches
        nothing (and is not short) is it, since each later one scores more by its rank."""
        chosen, lowest = None, None
        for rank, (cx, cy, short) in enumerate(candidates):
            box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            bad = taken.count(box, 0.03)
            touch = wires.count(box, 0.02)
            score = 1000 * bad + 10 * touch + 5 * short + 0.01 * rank
            if lowest is None or score < lowest:
                chosen, lowest = (cx, cy), score
            if not (bad or touch or short):
                break
        cx, cy = chosen
        taken.add((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        return cx, cy

    by_signal = {}
    for link in layout.links:
        by_signal.setdefault(link.signal, []).append(link)
    for key, w, h, candidates in first:
        result[key] = best(((x, y, 0) for x, y in candidates), w, h)
    for link in layout.links:
        siblings = [l for l in by_signal[link.signal] if l is not link]
        result[link.index] = best(_along(link, siblings), link.label_w, link.label_h)
    for key, w, h, candidates in extra:
        result[key] = best(((x, y, 0) for x, y in candidates), w, h)
    return result


def _pieces(a, b, others) -> list:
    """The parts of the horizontal segment a-b that no horizontal segment of `others` covers."""
    lo, hi = sorted((a[0], b[0]))
    cuts = sorted((max(lo, min(c[0], d[0])), min(hi, max(c[0], d[0])))
                  for other in others for c, d in zip(other.points, other.points[1:])
                  if abs(c[1] - a[1]) < 1e-9 and abs(d[1] - a[1]) < 1e-9
                  and min(c[0], d[0]) < hi and max(c[0], d[0]) > lo)
    pieces, x = [], lo
    for c0, c1 in cuts:
        if c0 > x + 1e-9:
            pieces.append((x, c0))
        x = max(x, c1)
    return pieces + ([(x, hi)] if hi > x + 1e-9 else [])


def _along(link: Link, siblings: list):
    """Places beside a wire for its label, in turn (the first free one is taken, so most
    are never reckoned): above, then below its horizontal segments (its own parts before
    those it shares with wires of the same signal, the last segment first, long ones before
    short), then beside its vertical segments."""
    w, h = link.label_w, link.label_h
    pairs = list(zip(link.points, link.points[1:]))
    spans = []
    for a, b in reversed(pairs):
        if abs(a[1] - b[1]) < 1e-9:
            spans += [(False, lo, hi, a[1]) for lo, hi in _pieces(a, b, siblings)]
            spans.append((True, *sorted((a[0], b[0])), a[1]))
    spans.sort(key=lambda span: (span[2] - span[1] < w + 0.12, span[0]))
    for _, lo, hi, y in spans:
        short = hi - lo < w + 0.12
        for frac in (0.5, 0.3, 0.7, 0.15, 0.85):
            cx = lo + frac * (hi - lo)
            if not short:
                cx = min(max(cx, lo + w / 2 + 0.06), hi - w / 2 - 0.06)
            for dy in (1, -1):
                yield cx, y + dy * (h / 2 + 0.05), short
    for a, b in pairs:
        if abs(a[0] - b[0]) < 1e-9:
            cy = (a[1] + b[1]) / 2
            for dx in (1, -1):
                yield a[0] + dx * (w / 2 + 0.06), cy, 1
