"""The discrete-time linearisation of a diagram with sample times, about a hit:
z_(k+1) = A_d z_k + B_d u_k, y_k = C_d z_k + D_d u_k.

z is the state just before a hit of every rate: the continuous state x and every block's
discrete state (a held output is not in it: the hit computes it afresh from them). One step
of the map is the hyperperiod H (the least common multiple of the sample times): the hit,
the hits of faster rates inside it, and the continuous motion between them (scipy's DOP853
at tight tolerances, the held outputs constant). An input `B.P` is a perturbation added to
that signal where its block makes it, held over the period; an output `B.P` is read at the
hit, after it, as the traces show it. The eigenvalues of A_d are the loop's poles in z: inside
the unit circle it converges. Differentiation as for the continuous case (central
differences at h and h/2, extrapolated), every perturbed point in one batched pass.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..errors import DiagramError, SimulationError

TOLERANCE = 1e-12
RESOLUTION = 10 ** 9  # sample times as fractions of at most this denominator


def period(diagram) -> float:
    """The hyperperiod: the least common multiple of the diagram's sample times."""
    times = [Fraction(T).limit_denominator(RESOLUTION) for T, _ in diagram.plan.hits.rates]
    numerator = math.lcm(*(f.numerator for f in times))
    denominator = math.gcd(*(f.denominator for f in times))
    return float(Fraction(numerator, denominator))


def check_hit(diagram, t: float) -> None:
    """DiagramError unless every rate hits at t."""
    rates = diagram.plan.hits.rates
    for T, offset in rates:
        k = (t - offset) / T
        if k < -1e-9 or abs(k - round(k)) > 1e-9 * max(1.0, abs(k)):
            H = period(diagram)
            first = max(offset for _, offset in rates)
            shown = first + H * max(0, round((t - first) / H))
            raise DiagramError(f"linearize a sampled diagram at a hit of every rate: t = {t:g} "
                               f"s is no hit of sample time {T:g} (offset {offset:g})",
                               file=diagram.file, hint=f"e.g. --at {shown:g}")


def state_at(diagram, t: float):
    """x and the discrete states just before the hit at t, from the start."""
    hits = diagram.plan.hits
    memory = hits.start()
    x = np.asarray(diagram.x0, dtype=float)
    return _flow(diagram, 0.0, t, x, dict(memory.states), list(memory.values), {})[:2]


def after_hit(diagram, t: float, x, states, perturb) -> list:
    """Every signal at the hit of every rate at t, after it, from x and the discrete states
    just before it; `perturb` {slot: (P, *shape)} added where each signal is made."""
    values = list(diagram.plan.hits.start().values)
    every = tuple(range(len(diagram.plan.hits.rates)))
    _, held = _hit(diagram, every, t, x, dict(states), values, perturb)
    return _continuous(diagram, t, x, held, perturb)


def map_and_read(diagram, t: float, x, states, perturb, read):
    """For points (P, ...): z just before the next hit at t + H, and the signals `read` at t,
    after its hit; `perturb` {slot: (P, *shape)} added where each signal is made."""
    values = after_hit(diagram, t, x, states, perturb)
    x_next, states_next, _ = _flow(diagram, t, t + period(diagram), x, dict(states),
                                   list(diagram.plan.hits.start().values), perturb)
    return x_next, states_next, [values[s.slot] for s in read]


def _hits_between(diagram, t0: float, t1: float):
    """(t, rates) of every hit in [t0, t1), in order."""
    found: dict[float, list[int]] = {}
    for g, (T, offset) in enumerate(diagram.plan.hits.rates):
        k = max(0, math.ceil((t0 - offset) / T - 1e-9))
        while offset + k * T < t1 - 1e-9 * T:
            t = offset + k * T
            key = next((s for s in found if abs(s - t) <= 1e-9 * T), t)
            found.setdefault(key, []).append(g)
            k += 1
    return [(t, tuple(found[t])) for t in sorted(found)]


def _flow(diagram, t0: float, t1: float, x, states: dict, values: list, perturb):
    """From just before t0 to just before t1: the hits in [t0, t1) and the motion between."""
    t = t0
    for when, event in _hits_between(diagram, t0, t1):
        x = _move(diagram, t, when, x, values, perturb)
        states, values = _hit(diagram, event, when, x, states, values, perturb)
        t = when
    return _move(diagram, t, t1, x, values, perturb), states, values


def _hit(diagram, event, t: float, x, states: dict, held: list, perturb):
    """The hit of the rates `event` at t (as blocksim.simulation.hits.Hits.jump computes it,
    the signals in `perturb` perturbed): the discrete states and held outputs after it."""
    calls, hitting, updates = diagram.plan.hits.plan(event)
    values, held, states = list(held), list(held), dict(states)
    for step, given in calls:
        state = x[..., step.state] if step.state is not None else states.get(step.name)
        out = step.output(t, state, {port: values[k] for port, k in given})
        for port, k in step.outputs:
            values[k] = out[port] + perturb[k] if k in perturb else out[port]
    for step in updates:
        states[step.name] = step.update(t, states[step.name],
                                        {port: values[k] for port, k in step.inputs})
    for step in hitting:
        for _, k in step.outputs:
            held[k] = values[k]
    return states, held


def _continuous(diagram, t, x, held: list, perturb) -> list:
    """Every signal at (t, x), the held outputs `held`, the perturbed ones perturbed."""
    plan = diagram.plan
    values = list(held)
    for step in plan.computed:
        plan.evaluate(t, x, values, steps=(step,))
        for _, k in step.outputs:
            if k in perturb:
                values[k] = values[k] + perturb[k]
    return values


def _move(diagram, t0: float, t1: float, x, held: list, perturb):
    """x at t1 from x at t0, the held outputs constant."""
    plan = diagram.plan
    if t1 <= t0 or not x.shape[-1]:
        return x
    from scipy.integrate import solve_ivp
    shape = x.shape

    def f(t, flat):
        state = flat.reshape(shape)
        values = _continuous(diagram, t, state, held, perturb)
        return np.broadcast_to(plan.derivative(t, state, values), shape).ravel()

    with np.errstate(all="ignore"):
        solution = solve_ivp(f, (t0, t1), x.ravel(), method="DOP853", rtol=TOLERANCE,
                             atol=TOLERANCE)
    end = solution.y[:, -1]
    if not solution.success or not np.isfinite(end).all():
        raise SimulationError(f"linearize: the run from t = {t0:g} to {t1:g} s failed: "
                              f"{solution.message}", time=float(solution.t[-1]))
    return end.reshape(shape)


__all__ = ["after_hit", "check_hit", "map_and_read", "period", "state_at"]
