"""Linearisation: x' = A x + B u, y = C x + D u about a diagram's trajectory at a time T.

The diagram's compiled plan is simulated to T (scipy's DOP853 at tight tolerances, from the
plan's own f), then differentiated there: central differences at steps h and h/2, scaled to
each coordinate, extrapolated to O(h^4) (Richardson), every perturbed point evaluated in one
vectorised pass of the plan (block math broadcasts over leading axes, rule 9). An input
`B.P` is a perturbation added to that signal where its block makes it, so every block it
feeds sees it; an output `B.P` is that signal read. A and its eigenvalues are the closed
loop's: with no inputs and outputs named, they are what is computed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import DiagramError, SimulationError, suggest
from ..simulation.states import discrete_names, state_names
from ..simulation.traces import column_names
from . import sampled

STEP = np.finfo(float).eps ** 0.2  # the step of a 4th-order difference, relative to the value
TOLERANCE = 1e-12                  # rtol and atol of the simulation to T


@dataclass(frozen=True)
class Linearization:
    """A, B, C, D about the state `x` at time `t`, with the names of their rows and columns;
    with a `period`, the discrete-time one about the hit at t (blocksim.analysis.sampled)."""

    t: float
    x: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    period: float | None = None

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A, the closed loop's poles about the trajectory, sorted."""
        return np.sort_complex(np.linalg.eigvals(self.A)) if self.A.size else np.zeros(0)

    def table(self) -> str:
        """The matrices and eigenvalues as text tables, rows and columns named."""
        state = ", ".join(f"{v:.6g}" for v in self.x)
        parts = [f"linearised about t = {self.t:g} s, x = [{state}]" if self.period is None
                 else f"discrete-time, linearised about the hit at t = {self.t:g} s, one step "
                      f"T = {self.period:g} s, z = [{state}]"]
        for name, M, rows, columns in (("A", self.A, self.states, self.states),
                                       ("B", self.B, self.states, self.inputs),
                                       ("C", self.C, self.outputs, self.states),
                                       ("D", self.D, self.outputs, self.inputs)):
            if M.size:
                parts.append(f"{name}:\n{_grid(M, rows, columns)}")
        shown = ", ".join(_complex(v) for v in self.eigenvalues) or "(no states)"
        parts.append(f"eigenvalues of A: {shown}" if self.period is None else
                     f"eigenvalues of A (in z: stable inside the unit circle): {shown}; largest "
                     f"|z| = {max(abs(self.eigenvalues), default=0):.6g}")
        return "\n\n".join(parts)

    def as_dict(self) -> dict:
        """What linearize.json holds."""
        values = self.eigenvalues
        return {"t": self.t, **({} if self.period is None else {"period": self.period}),
                "x": self.x.tolist(), "states": self.states, "inputs": self.inputs,
                "outputs": self.outputs, "A": self.A.tolist(), "B": self.B.tolist(),
                "C": self.C.tolist(), "D": self.D.tolist(),
                "eigenvalues": {"real": values.real.tolist(), "imag": values.imag.tolist()}}


def linearize(diagram, t: float, inputs=(), outputs=()) -> Linearization:
    """The linearisation of `diagram` about its trajectory at time `t`; `inputs` and `outputs`
    name signals `block.port`. DiagramError for a diagram it cannot take or an unknown signal,
    SimulationError when the run to `t` fails."""
    t = _time(t, diagram.file)
    _check_single(diagram)
    given = [_signal(diagram, name) for name in inputs]
    read = [_signal(diagram, name) for name in outputs]
    if diagram.plan.hits.sampled:
        return _sampled(diagram, t, given, read)
    x = _state_at(diagram, t)
    n = x.size
    _, nominal = _evaluate(diagram, np.array([t]), x[None], {})
    scale = np.concatenate([np.abs(x), *(np.abs(np.broadcast_to(nominal[s.slot], (1,) + s.shape))
                                         .ravel() for s in given)])
    steps = STEP * np.maximum(1.0, scale)
    offsets, perturb = _offsets(steps, n, given)
    rates, values = _evaluate(diagram, np.full(len(offsets), t), x + offsets[:, :n], perturb)
    J = _jacobian(rates, [values[s.slot] for s in read], read, steps)
    return Linearization(t, x, J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:],
                         state_names(diagram.plan), _columns(given), _columns(read))


def _sampled(diagram, t: float, given, read) -> Linearization:
    """The discrete-time linearisation about the hit at t (blocksim.analysis.sampled)."""
    sampled.check_hit(diagram, t)
    hits = diagram.plan.hits
    x, states = sampled.state_at(diagram, t)
    n, parts = x.shape[-1], [(s.name, hits.sizes[s.name]) for s in hits.discrete]
    z = np.concatenate([x, *(np.reshape(states[name], (-1,)) for name, _ in parts)])
    nominal = sampled.after_hit(diagram, t, x[None], states, {})
    scale = np.concatenate([np.abs(z), *(np.abs(np.broadcast_to(nominal[s.slot], (1,) + s.shape))
                                         .ravel() for s in given)])
    steps = STEP * np.maximum(1.0, scale)
    offsets, perturb = _offsets(steps, z.size, given)
    points = z + offsets[:, :z.size]
    split = np.cumsum([n, *(size for _, size in parts)])
    pieces = np.split(points, split, axis=-1)
    x_next, states_next, outputs = sampled.map_and_read(
        diagram, t, pieces[0], {name: piece for (name, _), piece in zip(parts, pieces[1:])},
        perturb, read)
    following = np.concatenate([np.broadcast_to(x_next, (len(points), n)),
                                *(np.broadcast_to(states_next[name], (len(points), size))
                                  for name, size in parts)], axis=-1)
    J = _jacobian(following, outputs, read, steps)
    m = z.size
    return Linearization(t, z, J[:m, :m], J[:m, m:], J[m:, :m], J[m:, m:],
                         state_names(diagram.plan) + discrete_names(hits), _columns(given),
                         _columns(read), period=sampled.period(diagram))


def _offsets(steps, n: int, given):
    """+h, -h, +h/2, -h/2 along each coordinate (states, then inputs), and the inputs'
    perturbations {slot: (points, *shape)}."""
    offsets = np.concatenate([np.diag(steps), -np.diag(steps), np.diag(steps / 2),
                              -np.diag(steps / 2)])
    points, start, perturb = len(offsets), n, {}
    for s in given:
        size = max(1, int(np.prod(s.shape)))
        perturb[s.slot] = offsets[:, start:start + size].reshape((points,) + s.shape)
        start += size
    return offsets, perturb


def _jacobian(rates, outputs, read, steps) -> np.ndarray:
    """(rates + outputs, states + inputs) from their values at the offsets' points, O(h^4)."""
    points = len(rates)
    F = np.concatenate([rates, *(np.broadcast_to(value, (points,) + s.shape).reshape(points, -1)
                                 for value, s in zip(outputs, read))], axis=-1)
    plus, minus, half_plus, half_minus = np.split(F, 4)
    wide = (plus - minus) / (2 * steps[:, None])
    narrow = (half_plus - half_minus) / steps[:, None]
    return ((4 * narrow - wide) / 3).T


def _columns(signals) -> list[str]:
    return [c for s in signals for c in column_names(s.name, s.shape)]


def write(linearization: Linearization, path) -> Path:
    """linearization.as_dict() as JSON into `path`, written atomically."""
    path = Path(path)
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(linearization.as_dict(), indent=2) + "\n",
                             encoding="utf-8")
    return path


def _time(t, file) -> float:
    try:
        value = float(t)
    except (TypeError, ValueError):
        value = float("nan")
    if not np.isfinite(value) or value < 0:
        raise DiagramError(f"linearize at t = {t}: the time must be a number >= 0", file=file,
                           hint="e.g. --at 5")
    return value


def _check_single(diagram) -> None:
    if diagram.batch:
        raise DiagramError("linearize takes a single diagram, not a sweep", file=diagram.file,
                           hint="linearize each variant with its --set values")


def _signal(diagram, name):
    for s in diagram.signals:
        if s.name == name:
            return s
    known = [s.name for s in diagram.signals]
    raise DiagramError(f"linearize: no signal '{name}'", file=diagram.file,
                       hint=suggest(name, known) or f"signals: {', '.join(known)}")


def _evaluate(diagram, t, x, perturb):
    """dx/dt (P, n) and every signal's value at times t (P,) and states x (P, n), each signal
    in `perturb` (slot -> (P, *shape)) perturbed where its block makes it."""
    values: list = [None] * len(diagram.signals)
    with np.errstate(all="ignore"):
        for step in diagram.plan.steps:  # no block has a sample time here
            diagram.plan.evaluate(t, x, values, steps=(step,))
            for _, k in step.outputs:
                if k in perturb:
                    values[k] = values[k] + perturb[k]
        if not x.shape[-1]:
            return np.zeros((len(t), 0)), values
        rates = diagram.plan.derivative(t, x, values)
    return np.broadcast_to(rates, x.shape), values


def _state_at(diagram, t: float) -> np.ndarray:
    """The state at t on the diagram's trajectory from x0."""
    x0 = np.asarray(diagram.x0, dtype=float)
    if t == 0 or not x0.size:
        return x0.copy()
    from scipy.integrate import solve_ivp

    def f(time, x):
        values: list = [None] * len(diagram.signals)
        diagram.plan.evaluate(time, x, values)
        return diagram.plan.derivative(time, x, values)

    with np.errstate(all="ignore"):
        solution = solve_ivp(f, (0.0, t), x0, method="DOP853", rtol=TOLERANCE, atol=TOLERANCE)
    if not solution.success or not np.isfinite(solution.y[:, -1]).all():
        raise SimulationError(f"linearize: the run to t = {t:g} s failed: {solution.message}",
                              time=float(solution.t[-1]))
    return solution.y[:, -1]


def _grid(M, rows, columns) -> str:
    cells = [[f"{v:.6g}" for v in row] for row in M]
    width = max(len(c) for c in [*columns, *(c for row in cells for c in row)])
    first = max(len(r) for r in rows)
    lines = [" " * first + "  " + "  ".join(f"{c:>{width}}" for c in columns)]
    lines += [f"{r:<{first}}  " + "  ".join(f"{c:>{width}}" for c in row)
              for r, row in zip(rows, cells)]
    return "\n".join(lines)


def _complex(value) -> str:
    if abs(value.imag) <= 1e-12 * max(1.0, abs(value.real)):
        return f"{value.real:.6g}"
    return f"{value.real:.6g}{value.imag:+.6g}j"
