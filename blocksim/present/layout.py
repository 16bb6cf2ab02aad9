"""Where the blocks and wires of a diagram go in its picture (geometry only, in inches).

Forward blocks stand in columns, left to right in the order the signal flows (the longest
path from a source, after a depth-first search has marked the wires that close loops), and
in rows, row 0 being the forward path. A feedback block (memoryless, one input, whose output
only goes back or to a sink, like FK) is drawn flipped, right to left, in a lane under the
forward path. Wires run orthogonally: between neighbouring columns through the gap between
them, otherwise through lanes above (signals fed forward) or below (signals fed back), which
blocksim.present.routing packs and routes them through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .routing import MARGIN, Blocked, lanes, order_ports, route

PORT_STEP = 0.22    # between two ports on one side of a box
TRACK = 0.15        # between two vertical wires in a gap
ROW_GAP = 0.8       # between rows of boxes
MIN_GAP = 0.6       # the narrowest gap between columns
LABEL_PAD = 0.34    # room around a wire's label on its segment


@dataclass
class Node:
    """A block in the picture: its box size, ports, and (once solved) its place."""

    name: str
    w: float
    h: float
    inputs: list[str]
    outputs: list[str]
    feedthrough: bool = True
    circle: bool = False
    column: int | None = None
    row: int | None = None
    feedback: bool = False
    x: float = 0.0
    y: float = 0.0
    sides: dict = field(default_factory=dict)   # side -> [(port, io)] in order
    ports: dict = field(default_factory=dict)   # (port, io) -> (x, y, side)

    @property
    def sink(self) -> bool:
        return not self.outputs

    def rect(self):
        return (self.x - self.w / 2, self.y - self.h / 2, self.x + self.w / 2, self.y + self.h / 2)


@dataclass
class Link:
    """A wire: its ends, its label's size, its route kind and (once solved) its points."""

    index: int
    source: str
    source_port: str
    target: str
    target_port: str
    label_w: float = 0.3
    label_h: float = 0.2
    kind: str = ""
    entry: str = "left"
    level: int = 0
    points: list = field(default_factory=list)

    @property
    def signal(self):
        return (self.source, self.source_port)


class Layout:
    """Solve once: `nodes` get x, y and ports; `links` get points; `labels` their centres."""

    def __init__(self, nodes: dict[str, Node], links: list[Link], upright=()):
        """`upright`: blocks never drawn flipped under the path (a subsystem's, kept with
        the rest of it in one frame)."""
        self.nodes, self.links = nodes, links
        self.out = {name: [] for name in nodes}
        self.into = {name: [] for name in nodes}
        for link in links:
            self.out[link.source].append(link)
            self.into[link.target].append(link)
        self.back = self._back_edges()
        given = {name: (n.column, n.row, n.w, n.h) for name, n in nodes.items()}
        self.upright: set[str] = set(upright)  # blocks not drawn flipped, though they could be
        while True:
            for name, node in nodes.items():
                node.column, node.row, node.w, node.h = given[name]
                node.feedback = False
            self.chains = self._chains()
            self.forward = [n for n in nodes.values() if not n.feedback]
            self._columns()
            self._rows()
            self._kinds()
            self._sides()
            self._steps = {}  # (block, side) -> each port's offset there (_offsets)
            try:
                self._place()
                self.items = lanes(self)
                break
            except Blocked as blocked:   # a flipped chain has no room, or stands in a wire's
                self.upright |= blocked.blocks  # way: draw it upright
        order_ports(self)
        route(self)

    def _back_edges(self) -> set[int]:
        """Wires that close a loop, found depth first from the sources in file order."""
        state, back = {}, set()

        def visit(name):
            state[name] = 1
            for link in self.out[name]:
                seen = state.get(link.target, 0)
                if seen == 1:
                    back.add(link.index)
                elif seen == 0:
                    visit(link.target)
            state[name] = 2

        for name in [n for n in self.nodes if not self.into[n]] + list(self.nodes):
            if not state.get(name):
                visit(name)
        return back

    def _chains(self) -> list[list[Node]]:
        """Feedback blocks in chains, each from the one fed by the forward path onwards."""
        flagged: set[str] = set()
        changed = True
        while changed:
            changed = False
            for node in self.nodes.values():
                links = self.into[node.name]
                if (node.name in flagged or node.name in self.upright or not node.feedthrough or node.sink or len(links) != 1
                        or links[0].index in self.back):
                    continue
                outs = self.out[node.name]
                back = [l for l in outs if l.index in self.back or l.target in flagged]
                if back and all(l in back or self.nodes[l.target].sink for l in outs):
                    flagged.add(node.name)
                    changed = True
        chains = []
        for name in flagged:
            if self.into[name][0].source in flagged:
                continue
            chain = [self.nodes[name]]
            while True:
                nxt = [l.target for l in self.out[chain[-1].name] if l.target in flagged]
                if len(nxt) != 1:
                    break
                chain.append(self.nodes[nxt[0]])
            chains.append(chain)
        for chain in chains:
            for node in chain:
                node.feedback = True
        return chains

    def _columns(self) -> None:
        forward = {n.name for n in self.forward}
        preds = {n: [l.source for l in self.into[n] if l.source in forward and l.index not in self.back]
                 for n in forward}
        done: dict[str, int] = {}
        pending = [n.name for n in self.forward]
        while pending:
            ready = next(n for n in pending if all(p in done for p in preds[n]))
            pending.remove(ready)
            node = self.nodes[ready]
            done[ready] = node.column if node.column is not None else max(
                (done[p] + 1 for p in preds[ready]), default=0)
        last = max((done[n] for n in done if not self.nodes[n].sink), default=-1)
        for name in done:
            node = self.nodes[name]
            if node.column is None:
                node.column = last + 1 if node.sink and self.into[name] else done[name]

    def _rows(self) -> None:
        forward = {n.name for n in self.forward}
        taken = {(n.column, n.row) for n in self.forward if n.row is not None}
        for node in sorted(self.forward, key=lambda n: n.column):
            if node.row is not None:
                continue
            rows = [self.nodes[l.source].row for l in self.into[node.name]
                    if l.source in forward and l.index not in self.back
                    and self.nodes[l.source].row is not None]
            mean = sum(rows) / len(rows) if rows else 0.0
            want = int(math.copysign(math.floor(abs(mean) + 0.5 - 1e-9), mean))
            row = next(r for step in range(51) for r in (want + step, want - step)
                       if (node.column, r) not in taken)  # the nearest free row, below first
            node.row = row
            taken.add((node.column, row))

    def _alone(self, node: Node, below: bool) -> bool:
        """No forward block under (below=True) or over `node` in its column."""
        return not any(o.column == node.column and (o.row > node.row if below else o.row < node.row)
                       for o in self.forward)

    def _kinds(self) -> None:
        cells = {(n.column, n.row) for n in self.forward}
        for link in self.links:
            s, t = self.nodes[link.source], self.nodes[link.target]
            if s.feedback and t.feedback:
                link.kind, link.entry = "chain_link", "right"
            elif t.feedback:
                link.kind, link.entry = "chain_in", "right"
            elif s.feedback:
                link.kind = "chain_out" if link.index in self.back else "chain_far"
                link.entry = "bottom" if self._alone(t, below=True) else "left"
            elif t.column == s.column + 1 or (t.column > s.column and t.row == s.row and not any(
                    (c, s.row) in cells for c in range(s.column + 1, t.column))):
                link.kind, link.entry = "direct", "left"
                below = s.row > t.row
                if t.circle and t.column == s.column + 1 and s.row != t.row and self._alone(t, below):
                    link.entry = "bottom" if below else "top"   # into a Sum as the lecture does
            elif t.column > s.column:
                if self._alone(t, below=False):
                    link.kind, link.entry = "upper", "top"
                elif self._alone(t, below=True):
                    link.kind, link.entry = "lower", "bottom"
                else:
                    link.kind, link.entry = "upper", "left"
            else:
                link.kind = "lower"
                link.entry = "bottom" if self._alone(t, below=True) else "left"

    def _sides(self) -> None:
        """Which side of its box each connected port is on, in order (top or left first)."""
        for node in self.nodes.values():
            node.sides = {}
            for i, port in enumerate(node.inputs):
                links = [l for l in self.into[node.name] if l.target_port == port]
                if links:
                    key = self._in_key(links[0], node)
                    node.sides.setdefault(links[0].entry, []).append((key, i, (port, "in")))
            for i, port in enumerate(node.outputs):
                links = [l for l in self.out[node.name] if l.source_port == port]
                if links:
                    key = self._key(node, port, "out")
                    side = "left" if node.feedback else "right"
                    node.sides.setdefault(side, []).append((key, i, (port, "out")))
            for side, entries in node.sides.items():
                node.sides[side] = [e[2] for e in sorted(entries)]
                count = len(entries)
                if side in ("left", "right") and not node.circle:
                    node.h = max(node.h, (count + 1) * PORT_STEP)
                elif not node.circle:
                    node.w = max(node.w, (count + 1) * PORT_STEP)

    def _key(self, node: Node, port: str, io: str) -> int:
        """Where a port's wires head: -2 up, -1 a row up, 0 straight on, 1, 2 down."""
        if io == "in":
            return min(self._in_key(l, node) for l in self.into[node.name] if l.target_port == port)
        keys = [self._out_key(l, node) for l in self.out[node.name] if l.source_port == port]
        return 0 if 0 in keys else min(keys)

    def _in_key(self, link: Link, node: Node) -> int:
        if link.kind == "direct":
            return (self.nodes[link.source].row > node.row) - (self.nodes[link.source].row < node.row)
        return -2 if link.kind == "upper" else 2

    def _out_key(self, link: Link, node: Node) -> int:
        if link.kind == "direct":
            return (self.nodes[link.target].row > node.row) - (self.nodes[link.target].row < node.row)
        return -2 if link.kind == "upper" else 2

    def _offsets(self, node: Node, side: str) -> dict:
        """Each port's offset along a side: the one going straight at the middle (at the left
        and right, reckoned once a solve: the sides' order and the rows are set by then)."""
        entries = node.sides.get(side, [])
        if side in ("top", "bottom"):  # ordered again by routing.order_ports
            return {e: (i - (len(entries) - 1) / 2) for i, e in enumerate(entries)}
        if (node.name, side) not in self._steps:
            keys = [self._key(node, port, io) for port, io in entries]
            centre = keys.index(0) if 0 in keys else (len(entries) - 1) / 2
            self._steps[node.name, side] = {e: centre - i for i, e in enumerate(entries)}
        return self._steps[node.name, side]

    def _port_xy(self, node: Node, side: str, step: float):
        if node.circle:
            r = node.w / 2
            base, turn = {"left": (180, -50), "right": (0, 50), "top": (90, -50),
                          "bottom": (270, 50)}[side]
            angle = math.radians(base + turn * step)
            return (round(node.x + r * math.cos(angle), 9), round(node.y + r * math.sin(angle), 9))
        if side in ("left", "right"):
            return node.x + (node.w / 2 if side == "right" else -node.w / 2), node.y + step * PORT_STEP
        return node.x + step * PORT_STEP, node.y + (node.h / 2 if side == "top" else -node.h / 2)

    def set_ports(self, node: Node) -> None:
        node.ports = {}
        for side in node.sides:
            for entry, step in self._offsets(node, side).items():
                node.ports[entry] = (*self._port_xy(node, side, step), side)

    def _place(self) -> None:
        """Row heights and y, column widths and x, the tracks in each gap, then the chains."""
        height, width = {}, {}
        for n in self.forward:
            height[n.row] = max(height.get(n.row, n.h), n.h)
            width[n.column] = max(width.get(n.column, n.w), n.w)
        rows = sorted(height)
        self.row_y, y = {}, 0.0
        for i, r in enumerate(rows):
            if i:
                y -= height[rows[i - 1]] / 2 + ROW_GAP * (r - rows[i - 1]) + height[r] / 2
            self.row_y[r] = y
        zero = self.row_y.get(0, 0.0)
        for node in self.forward:
            node.y = self.row_y[node.row] - zero
        columns = sorted(width)
        for node in self.forward:
            self.set_ports(node)          # offsets only: x is set below
        self.exits, self.entries = {}, {}
        for link in self.links:
            s, t = self.nodes[link.source], self.nodes[link.target]
            if not s.feedback and link.kind != "direct" or (link.kind == "direct" and self._jogs(link)):
                self.exits.setdefault(s.column, []).append(link.signal)
            if not t.feedback and link.entry == "left" and link.kind != "direct":
                self.entries.setdefault(t.column - 1, []).append(link)
        for gap in self.exits:
            self.exits[gap] = sorted(dict.fromkeys(self.exits[gap]), key=self._exit_order)
        labels = {}  # (column, column) -> the widest label of a direct wire between them
        for l in self.links:
            if l.kind == "direct":
                key = (self.nodes[l.source].column, self.nodes[l.target].column)
                labels[key] = max(labels.get(key, l.label_w), l.label_w)
        self.col_x, x = {}, 0.0
        for i, c in enumerate(columns):
            if i:
                prev = columns[i - 1]
                need = (2 * MARGIN + TRACK * (len(self.exits.get(prev, [])) + len(self.entries.get(prev, [])))
                        + labels.get((prev, c), 0) + LABEL_PAD)
                x += width[prev] / 2 + max(MIN_GAP, need) * (c - prev if c - prev > 1 else 1) + width[c] / 2
            self.col_x[c] = x
        self.col_w = width
        for node in self.forward:
            node.x = self.col_x[node.column]
            self.set_ports(node)
        for chain in self.chains:
            self._place_chain(chain)

    def _exit_order(self, signal) -> tuple:
        """Nearest the box: wires going up from its top ports, then the rest from the bottom."""
        y = self.nodes[signal[0]].ports[(signal[1], "out")][1]
        up = any(l.kind == "upper" for l in self.out[signal[0]] if l.signal == signal)
        return (0, -y) if up else (1, y)

    def _jogs(self, link: Link) -> bool:
        s, t = self.nodes[link.source], self.nodes[link.target]
        moves = abs(s.ports[(link.source_port, "out")][1] - t.ports[(link.target_port, "in")][1]) > 1e-9
        return (moves and link.entry == "left") or any(
            l.kind != "direct" for l in self.out[s.name] if l.signal == link.signal)

    def exit_x(self, signal) -> float:
        node = self.nodes[signal[0]]
        k = self.exits[node.column].index(signal)
        return self.col_x[node.column] + self.col_w[node.column] / 2 + MARGIN + k * TRACK

    def entry_x(self, link: Link) -> float:
        t = self.nodes[link.target]
        if link.entry in ("top", "bottom"):
            return t.ports[(link.target_port, "in")][0]
        k = self.entries[t.column - 1].index(link)
        return self.col_x[t.column] - self.col_w[t.column] / 2 - MARGIN - k * TRACK

    def _place_chain(self, chain: list[Node]) -> None:
        """The chain right to left between its targets and its source's vertical wire."""
        head_in = self.into[chain[0].name][0]
        gaps = [max(l.label_w for l in self.into[n.name]) + LABEL_PAD for n in chain[1:]]
        total = sum(n.w for n in chain) + sum(gaps)
        hi = self.exit_x(head_in.signal) - head_in.label_w - LABEL_PAD
        outs = [l for n in chain for l in self.out[n.name] if l.kind == "chain_out"]
        lo = max((self.entry_x(l) + l.label_w + LABEL_PAD for l in outs), default=hi - total)
        hinted = next((n for n in chain if n.column is not None and n.column in self.col_x), None)
        centre = self.col_x[hinted.column] if hinted else (lo + hi) / 2
        right = centre + total / 2
        if right >= self.exit_x(head_in.signal):  # the wire into it would come down through it
            raise Blocked({node.name for node in chain})
        for node, gap in zip(chain, gaps + [0.0]):
            node.x = right - node.w / 2
            right -= node.w + gap
