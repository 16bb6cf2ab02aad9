"""Where the labels of a laid-out diagram go: beside their wire, over no box or other label.

Each candidate place is scored by what it overlaps; the boxes, labels and wires are kept in
a grid of square cells (`Grid`), so a candidate is checked against those near it, not
against all of them: placing a label costs the same in a diagram of 20 blocks or 2000.
"""

from __future__ import annotations

from collections import Counter
from functools import partial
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
    other `lines`, (x0, y0, x1, y1) each) as can be.

    A diagram redrawn after a gesture is mostly as it was: each label is placed where the
    last placement put its step (the label placed as many steps before) when that had the
    same size and candidates and nothing it looked at (the boxes, labels and wires near the
    candidates it tried) has changed since (see `_Placing`); the centres are those of a
    placement made afresh."""
    global _last
    rects = [node.rect() for node in layout.nodes.values()]
    lines = [seg for _, seg in segments(layout.links)] + list(lines)
    by_signal = {}
    for link in layout.links:
        by_signal.setdefault(link.signal, []).append(link)
    steps = [(key, w, h, tuple(spots), partial(_given, spots)) for key, w, h, spots in first]
    for link in layout.links:
        siblings = [l for l in by_signal[link.signal] if l is not link]
        steps.append((link.index, link.label_w, link.label_h, (tuple(link.points), tuple(
            tuple(other.points) for other in siblings)), partial(_along, link, siblings)))
    steps += [(key, w, h, tuple(spots), partial(_given, spots)) for key, w, h, spots in extra]
    placing = _Placing(rects, lines, steps, _last)
    _last = placing
    return placing.result


_last = None  # the last placement made (this process's): what the next one can reuse


class _Placing:
    """One placement of labels in turn, kept for the next: the boxes and wires placed among,
    and each step's size and what its candidates are made of, the box it was given and the
    box round the candidates it tried. A step is given the box the same step of `last` was
    where nothing that step looked at differs: it would try the same candidates and find
    each as it found it."""

    def __init__(self, rects: list, lines: list, steps: list, last: "_Placing | None"):
        self.rects, self.lines, self.result = rects, lines, {}
        self.steps, self.centres, self.boxes, self.tried = [], [], [], []
        self.taken, self.wires = Grid(rects), Grid(lines)
        changed = None if last is None else last._changed(rects, lines)
        for k, (key, w, h, made, candidates) in enumerate(steps):
            was = last.steps[k] if last is not None and k < len(last.steps) else None
            if was == (w, h, made) and not changed.count(last.tried[k], 0.03):
                centre, box, tried = last.centres[k], last.boxes[k], last.tried[k]  # as it was
            else:
                centre, tried = self._best(candidates(), w, h)
                box = _box(centre, w, h)
                if changed is not None and (was is None or box != last.boxes[k]):
                    changed.add(box)
                    if was is not None:
                        changed.add(last.boxes[k])
            self.taken.add(box)
            self.result[key] = centre
            self.steps.append((w, h, made))
            self.centres.append(centre)
            self.boxes.append(box)
            self.tried.append(tried)

    def _changed(self, rects: list, lines: list) -> "Grid":
        """The boxes and wires that are not as they were here, as they are and as they were
        (the labels placed are added as they are placed)."""
        changed = Grid()
        for now, was in ((rects, self.rects), (lines, self.lines)):
            if now != was:
                now, was = Counter(now), Counter(was)
                for rect in (now - was) + (was - now):
                    changed.add(rect)
        return changed

    def _best(self, candidates, w, h):
        """The candidate of the lowest score, the first of them; the first one that touches
        nothing (and is not short) is it, since each later one scores more by its rank; and
        the box round the candidates tried."""
        chosen, lowest, tried = None, None, None
        for rank, (cx, cy, short) in enumerate(candidates):
            box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            tried = box if tried is None else (min(tried[0], box[0]), min(tried[1], box[1]),
                                               max(tried[2], box[2]), max(tried[3], box[3]))
            bad = self.taken.count(box, 0.03)
            touch = self.wires.count(box, 0.02)
            score = 1000 * bad + 10 * touch + 5 * short + 0.01 * rank
            if lowest is None or score < lowest:
                chosen, lowest = (cx, cy), score
            if not (bad or touch or short):
                break
        return chosen, tried


def _box(centre, w, h) -> tuple:
    cx, cy = centre
    return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


def _given(spots):
    """Places given as (x, y), as candidates (x, y, short)."""
    return ((x, y, 0) for x, y in spots)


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
