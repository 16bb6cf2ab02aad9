"""The names of the state's components, by the signals that show them: `robot.q[0]`.

A block whose outputs depend on its state alone (no direct feedthrough) shows its state on
them when an output component equals a state component: RobotDynamics's state [q, qdot] is
`robot.q[0], robot.q[1], robot.qdot[0], robot.qdot[1]`. The match is found by evaluating the
outputs at two probe states of distinct values, so no block need declare it; a component no
output shows is `block.x[i]` (`block.x` for a state of one).
"""

from __future__ import annotations

import numpy as np

from .traces import column_names


def state_names(plan) -> list[str]:
    """One name per component of the plan's state vector, in order."""
    names: list[str] = []
    for step in plan.stateful:
        size = step.state.stop - step.state.start
        shown = _shown(step, size)
        own = [f"{step.name}.x"] if size == 1 else [f"{step.name}.x[{i}]" for i in range(size)]
        names += [shown.get(i, own[i]) for i in range(size)]
    return names


def _shown(step, size: int) -> dict[int, str]:
    """{state component: the output component equal to it at both probes}."""
    if step.block.feedthrough:
        return {}
    probes = [1.0 + np.arange(size) / (2.0 * size + 1.0), -2.0 - np.arange(size) / 7.0]
    try:
        with np.errstate(all="ignore"):
            outs = [step.output(0.0, probe, {}) for probe in probes]
        columns = []
        for port, _ in step.outputs:
            shape = step.sig.outputs[port]
            values = [np.reshape(np.asarray(out[port], dtype=float), (-1, *shape))[0].ravel()
                      for out in outs]  # the first variant of a batch
            columns += list(zip(column_names(f"{step.name}.{port}", shape), *values))
    except Exception:  # a block whose output cannot be probed keeps its own names
        return {}
    shown = {}
    for i in range(size):
        equal = [name for name, a, b in columns if a == probes[0][i] and b == probes[1][i]]
        if equal:
            shown[i] = equal[0]
    return shown


def discrete_names(hits) -> list[str]:
    """One name per component of the discrete states of the blocks that have them, in the
    order of `hits.discrete` (blocksim.simulation.hits.Hits): `delay.out`, or `block.z[i]`."""
    names: list[str] = []
    for step in hits.discrete:
        size = hits.sizes[step.name]
        shown = _shown(step, size)
        own = [f"{step.name}.z"] if size == 1 else [f"{step.name}.z[{i}]" for i in range(size)]
        names += [shown.get(i, own[i]) for i in range(size)]
    return names
