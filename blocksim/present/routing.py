"""Where the wires of a laid-out diagram run (blocksim.present.layout places the blocks):
wires that go round, and the chains of feedback blocks flipped under the path, are grouped
into lane items, each given the nearest level above or below the path that fits (packed like
intervals, shorter ones nearer the path, never letting a wire cross a block); then every
wire is routed, orthogonally, through the gaps between columns and its lane. Each function
takes the Layout being solved, its blocks placed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

MARGIN = 0.16       # from a box to the first vertical wire beside it
LANE_GAP = 0.5      # between lanes, and from the boxes to the first lane


@dataclass
class Item:
    """What one lane level holds over [lo, hi]: wires of one signal, or a feedback chain."""

    links: list
    side: str
    lo: float = 0.0
    hi: float = 0.0
    verticals: list = field(default_factory=list)
    box: tuple | None = None
    height: float = 0.0
    chain: list | None = None
    min_level: int = 0
    level: int = 0
    owner: "Item | None" = None
    y: float = 0.0


class Blocked(Exception):
    """No lane level fits an item; `blocks` are the flipped chains in its way."""

    def __init__(self, blocks: set[str]):
        super().__init__(sorted(blocks))
        self.blocks = blocks


def lanes(layout) -> list[Item]:
    """Group wires into lane items, then give each item the nearest level that fits;
    Blocked when a flipped chain stands in the way of a wire."""
    items, groups = [], {}
    for link in layout.links:
        if link.kind in ("upper", "lower", "chain_far"):
            key = (link.signal, link.kind)
            if key not in groups:
                groups[key] = Item([], "up" if link.kind == "upper" else "down")
                items.append(groups[key])
            groups[key].links.append(link)
    chain_items = {}
    for chain in layout.chains:
        links = [layout.into[chain[0].name][0]] + [l for n in chain for l in layout.out[n.name]
                                                 if l.kind in ("chain_out", "chain_link")]
        item = Item(links, "down", chain=chain, height=max(n.h for n in chain))
        item.box = (min(n.x - n.w / 2 for n in chain), max(n.x + n.w / 2 for n in chain))
        for node in chain:
            chain_items[node.name] = item
        items.append(item)
    for item in items:
        xs = []
        for link in item.links:
            if link.kind == "chain_far":
                tail = layout.nodes[link.source]
                xs.append(tail.x - tail.w / 2 - MARGIN)
            elif link.kind != "chain_link" and not layout.nodes[link.source].feedback:
                xs.append(layout.exit_x(link.signal))
            if link.kind not in ("chain_in", "chain_link"):
                xs.append(layout.entry_x(link))
        item.verticals = xs
        item.lo, item.hi = min(xs + list(item.box or ())), max(xs + list(item.box or ()))
    ordered = sorted((i for i in items if i.links[0].kind != "chain_far"), key=lambda i: i.hi - i.lo)
    ordered += sorted((i for i in items if i.links[0].kind == "chain_far"), key=lambda i: i.hi - i.lo)
    placed: list[Item] = []
    for item in ordered:
        if item.links[0].kind == "chain_far":
            item.owner = chain_items[item.links[0].source]
            item.min_level = item.owner.level + 1
        item.level = next((k for k in range(item.min_level, item.min_level + len(items) + 1)
                           if _fits(item, k, placed)), None)
        if item.level is None:
            chains = [i for i in placed + [item] if i.chain and (i is item or i is item.owner or any(
                i.box[0] <= v <= i.box[1] for v in item.verticals))]
            blocks = {n.name for i in chains for n in i.chain}
            if blocks - layout.upright:
                raise Blocked(blocks)
            # every chain in its way is upright already: above the rest, not to loop forever
            item.level = max([item.min_level - 1, *(i.level for i in placed)]) + 1
        placed.append(item)
        for link in item.links:
            link.level = item.level
    top = max((n.y + n.h / 2 for n in layout.forward), default=0.0)
    bottom = min((n.y - n.h / 2 for n in layout.forward), default=0.0)
    for side, start, sign in (("up", top, 1), ("down", bottom, -1)):
        levels = sorted({i.level for i in items if i.side == side})
        height = {k: max(i.height for i in items if i.side == side and i.level == k) for k in levels}
        y, previous = start, 0.0
        at = {}
        for k in range(max(levels, default=-1) + 1):
            h = height.get(k, 0.0)
            y += sign * (previous / 2 + LANE_GAP + h / 2)
            at[k], previous = y, h
        for item in items:
            if item.side == side:
                item.y = at[item.level]
    for item in items:
        for node in item.chain or ():
            node.y = item.y
            layout.set_ports(node)
    return items


def _fits(item: Item, level: int, placed: list[Item]) -> bool:
    pad = 0.25
    for other in placed:
        if other.side != item.side or other is item.owner:
            continue
        if other.level == level and item.lo < other.hi + pad and other.lo < item.hi + pad:
            return False
        if other.box and other.level < level and any(
                other.box[0] - pad <= v <= other.box[1] + pad for v in item.verticals):
            return False
        if item.box and other.level > level and any(
                item.box[0] - pad <= v <= item.box[1] + pad for v in other.verticals):
            return False
    return True


def order_ports(layout) -> None:
    """Top and bottom ports in the order that keeps lane wires from crossing there."""
    for node in layout.forward:
        for side in ("top", "bottom"):
            entries = node.sides.get(side)
            if not entries or len(entries) < 2:
                continue
            link = {e: next(l for l in layout.into[node.name] if l.target_port == e[0]) for e in entries}

            def key(entry):
                l = link[entry]
                other = (layout.exit_x(l.signal) if l.kind in ("upper", "lower")
                         else layout.nodes[l.source].x)
                from_left = other < node.x
                return (not from_left, l.level if from_left else -l.level)
            node.sides[side] = sorted(entries, key=key)
        layout.set_ports(node)


def route(layout) -> None:
    """Each wire's points, from its source's port to its target's."""
    lane = {id(l): item.y for item in layout.items for l in item.links}
    for link in layout.links:
        s, t = layout.nodes[link.source], layout.nodes[link.target]
        sx, sy, _ = s.ports[(link.source_port, "out")]
        tx, ty, _ = t.ports[(link.target_port, "in")]
        if link.kind == "chain_link":
            points = [(sx, sy), (tx, ty)]
        elif link.kind in ("chain_out", "chain_far"):
            y = sy if link.kind == "chain_out" else lane[id(link)]
            points = [(sx, sy), (sx - MARGIN, sy), (sx - MARGIN, y)] + _enter(layout, link, y)
        else:
            xt = layout.exit_x(link.signal) if s.column in layout.exits and link.signal in layout.exits[s.column] else None
            start = [(sx, sy)] + ([(xt, sy)] if xt is not None else [])
            if link.kind == "direct" and link.entry != "left":
                points = start + [(tx, sy), (tx, ty)]
            elif link.kind == "direct":
                points = start + ([(xt, ty)] if xt is not None else []) + [(tx, ty)]
            elif link.kind == "chain_in":
                points = start + [(xt, ty), (tx, ty)]
            else:
                y = lane[id(link)]
                points = start + [(xt, y)] + _enter(layout, link, y)
        link.points = [p for i, p in enumerate(points) if i == 0 or p != points[i - 1]]


def _enter(layout, link, y: float) -> list:
    t = layout.nodes[link.target]
    tx, ty, side = t.ports[(link.target_port, "in")]
    if side in ("top", "bottom"):
        return [(tx, y), (tx, ty)]
    xe = layout.entry_x(link)
    return [(xe, y), (xe, ty), (tx, ty)]


def segments(links):
    """Every wire segment as (link, (x0, y0, x1, y1))."""
    for link in links:
        for a, b in zip(link.points, link.points[1:]):
            yield link, (min(a[0], b[0]), min(a[1], b[1]), max(a[0], b[0]), max(a[1], b[1]))


def junctions(links) -> list[tuple[float, float]]:
    """Where wires of one signal part: the first point where two of them go apart."""
    found, of_signal = [], {}
    for j, link in enumerate(links):
        of_signal.setdefault(link.signal, []).append(j)
    for i, a in enumerate(links):
        for b in (links[j] for j in of_signal[a.signal] if j > i):
            k = 0
            while k < min(len(a.points), len(b.points)) and a.points[k] == b.points[k]:
                k += 1
            if k == 0 or k >= min(len(a.points), len(b.points)):
                continue
            point = a.points[k - 1]
            for p, q in ((a, b), (b, a)):
                if _on(p.points[k], q.points[k - 1], q.points[k]):
                    point = p.points[k]
            if point != a.points[0] and point not in found:
                found.append(point)
    return found


def _on(p, a, b) -> bool:
    """p lies on the axis-parallel segment a-b."""
    return (min(a[0], b[0]) - 1e-9 <= p[0] <= max(a[0], b[0]) + 1e-9
            and min(a[1], b[1]) - 1e-9 <= p[1] <= max(a[1], b[1]) + 1e-9)
