"""The port-level graph of a diagram: evaluation order, signal shapes, algebraic loops.

Nodes are ports, `(block, port, "in" | "out")`. A wire is an edge from an output to an input;
inside a block with direct feedthrough every input has an edge to every output. A cycle in
this graph is an algebraic loop. Blocks are ordered so that each feedthrough block comes
after the blocks that feed it (a block without feedthrough needs nothing to give its output).
The order is found without networkx (importing it costs more than a short run); networkx
builds the port graph where it is asked for (a loop to spell, `blocksim draw`).
"""

from __future__ import annotations

import heapq

from ..errors import AlgebraicLoopError, DiagramErrors, ShapeError


def port_graph(blocks: dict, wires):
    """The port graph, a networkx DiGraph."""
    import networkx as nx
    graph = nx.DiGraph()
    for name, block in blocks.items():
        graph.add_nodes_from((name, p.name, "in") for p in block.inputs)
        graph.add_nodes_from((name, p.name, "out") for p in block.outputs)
        for out in block.outputs:
            if out.feedthrough:
                graph.add_edges_from(((name, p.name, "in"), (name, out.name, "out"))
                                     for p in block.inputs)
    for wire in wires:
        graph.add_edge((wire.source, wire.source_port, "out"), (wire.target, wire.target_port, "in"),
                       wire=wire)
    return graph


def check_loops(graph, file: str) -> None:
    """AlgebraicLoopError spelling the first loop port by port."""
    import networkx as nx
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        return
    wires = {i: graph.edges[e]["wire"] for i, e in enumerate(cycle) if "wire" in graph.edges[e]}
    start = min(wires, key=lambda i: (wires[i].line or 0, i))
    cycle = cycle[start:] + cycle[:start]
    hops = [f"{u[0]}.{u[1]}" for u, _ in cycle] + [f"{cycle[0][0][0]}.{cycle[0][0][1]}"]
    blocks = list(dict.fromkeys(u[0] for u, _ in cycle if u[2] == "out"))
    line = wires[start].line
    raise AlgebraicLoopError(
        f"algebraic loop through {', '.join(repr(b) for b in blocks)}: {' -> '.join(hops)}",
        file=file, line=line, block=blocks[0],
        hint="every block on it passes its input straight to its output; break it with an "
             "Integrator (or another block with state, such as RobotKinematics or UnitDelay)")


def block_order(blocks: dict, wires, file: str) -> list[str]:
    """Blocks in evaluation order: file order, except where a feedthrough block must wait
    (Kahn's sort, the earliest ready block first, as networkx's lexicographical one); an
    AlgebraicLoopError where they cannot be ordered (a block's outputs are all feedthrough
    or none, so a cycle of blocks is a loop of ports)."""
    names = list(blocks)
    feeds = {name: [] for name in names}
    waits = dict.fromkeys(names, 0)
    through = {name: block.feedthrough for name, block in blocks.items()}
    for wire in {(w.source, w.target) for w in wires if through[w.target]}:
        feeds[wire[0]].append(wire[1])
        waits[wire[1]] += 1
    index = {name: i for i, name in enumerate(names)}
    ready = [index[name] for name in names if not waits[name]]
    order = []
    while ready:
        name = names[heapq.heappop(ready)]
        order.append(name)
        for target in feeds[name]:
            waits[target] -= 1
            if not waits[target]:
                heapq.heappush(ready, index[target])
    if len(order) < len(names):
        check_loops(port_graph(blocks, wires), file)
        raise AssertionError("blocks that cannot be ordered, but no loop of ports")
    return order


def signal_shapes(blocks: dict, wires, order, file: str, lines: dict) -> dict[tuple, tuple]:
    """The shape of every output `(block, port)`, checking every input against its block."""
    feeds = {(w.target, w.target_port): w for w in wires}
    shapes: dict[tuple, tuple] = {}
    errors = []

    def check(name, inputs):
        block = blocks[name]
        try:
            outputs = block.shapes(inputs)
        except ShapeError as exc:
            wire = feeds.get((name, exc.port))
            source = f" (from {wire.source_signal})" if wire else ""
            exc.message = f"block '{name}' ({block.type_name}), input '{exc.port}'{source}: {exc.message}"
            exc.file, exc.block = file, name
            exc.line = wire.line if wire and wire.line else lines.get(name)
            errors.append(exc)
            return False
        shapes.update(((name, port), tuple(shape)) for port, shape in outputs.items())
        return True

    for name in order:
        if not blocks[name].feedthrough:
            check(name, {})
    # blocks with state last: they may be fed by blocks that come after them in the order
    for name in sorted(order, key=lambda name: not blocks[name].feedthrough):
        sources = [(port.name, feeds[(name, port.name)]) for port in blocks[name].inputs]
        if all((w.source, w.source_port) in shapes for _, w in sources):
            check(name, {port: shapes[(w.source, w.source_port)] for port, w in sources})
    if errors:
        raise DiagramErrors(errors)
    return shapes
