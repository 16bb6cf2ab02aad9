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
from ..simulation.traces import column_names

STEP = np.finfo(float).eps ** 0.2  # the step of a 4th-order difference, relative to the value
TOLERANCE = 1e-12                  # rtol and atol of the simulation to T


@dataclass(frozen=True)
class Linearization:
    """A, B, C, D about the state `x` at time `t`, with the names of their rows and columns."""

    t: float
    x: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A, the closed loop's poles about the trajectory, sorted."""
        return np.sort_complex(np.linalg.eigvals(self.A)) if self.A.size else np.zeros(0)

    def table(self) -> str:
        """The matrices and eigenvalues as text tables, rows and columns named."""
        state = ", ".join(f"{v:.6g}" for v in self.x)
        parts = [f"linearised about t = {self.t:g} s, x = [{state}]"]
        for name, M, rows, columns in (("A", self.A, self.states, self.states),
                                       ("B", self.B, self.states, self.inputs),
                                       ("C", self.C, self.outputs, self.states),
                                       ("D", self.D, self.outputs, self.inputs)):
            if M.size:
                parts.append(f"{name}:\n{_grid(M, rows, columns)}")
        shown = ", ".join(_complex(v) for v in self.eigenvalues) or "(no states)"
        parts.append(f"eigenvalues of A: {shown}")
        return "\n\n".join(parts)

    def as_dict(self) -> dict:
        """What linearize.json holds."""
        values = self.eigenvalues
        return {"t": self.t, "x": self.x.tolist(), "states": self.states, "inputs": self.inputs,
                "outputs": self.outputs, "A": self.A.tolist(), "B": self.B.tolist(),
                "C": self.C.tolist(), "D": self.D.tolist(),
                "eigenvalues": {"real": values.real.tolist(), "imag": values.imag.tolist()}}


def linearize(diagram, t: float, inputs=(), outputs=()) -> Linearization:
    """The linearisation of `diagram` about its trajectory at time `t`; `inputs` and `outputs`
    name signals `block.port`. DiagramError for a diagram it cannot take or an unknown signal,
    SimulationError when the run to `t` fails."""
    t = _time(t, diagram.file)
    _check_continuous(diagram)
    given = [_signal(diagram, name) for name in inputs]
    read = [_signal(diagram, name) for name in outputs]
    x = _state_at(diagram, t)
    n = x.size
    _, nominal = _evaluate(diagram, np.array([t]), x[None], {})
    scale = np.concatenate([np.abs(x), *(np.abs(np.broadcast_to(nominal[s.slot], (1,) + s.shape))
                                         .ravel() for s in given)])
    steps = STEP * np.maximum(1.0, scale)
    offsets = np.concatenate([np.diag(steps), -np.diag(steps), np.diag(steps / 2),
                              -np.diag(steps / 2)])  # +h, -h, +h/2, -h/2 along each coordinate
    points, start, perturb = len(offsets), n, {}
    for s in given:
        size = max(1, int(np.prod(s.shape)))
        perturb[s.slot] = offsets[:, start:start + size].reshape((points,) + s.shape)
        start += size
    rates, values = _evaluate(diagram, np.full(points, t), x + offsets[:, :n], perturb)
    F = np.concatenate([rates, *(np.broadcast_to(values[s.slot], (points,) + s.shape)
                                 .reshape(points, -1) for s in read)], axis=-1)
    plus, minus, half_plus, half_minus = np.split(F, 4)
    wide = (plus - minus) / (2 * steps[:, None])
    narrow = (half_plus - half_minus) / steps[:, None]
    J = ((4 * narrow - wide) / 3).T  # (rates + outputs, states + inputs)
    return Linearization(t, x, J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:], _state_names(diagram),
                         [c for s in given for c in column_names(s.name, s.shape)],
                         [c for s in read for c in column_names(s.name, s.shape)])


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


def _check_continuous(diagram) -> None:
    if diagram.batch:
        raise DiagramError("linearize takes a single diagram, not a sweep", file=diagram.file,
                           hint="linearize each variant with its --set values")
    for name, block in diagram.blocks.items():
        if block.sample_time is not None:
            raise DiagramError(f"linearize takes continuous diagrams: block '{name}' "
                               f"({block.type_name}) has a sample time", file=diagram.file,
                               block=name, hint="linearize the diagram without sample_time")


def _signal(diagram, name):
    for s in diagram.signals:
        if s.name == name:
            return s
    known = [s.name for s in diagram.signals]
    raise DiagramError(f"linearize: no signal '{name}'", file=diagram.file,
                       hint=suggest(name, known) or f"signals: {', '.join(known)}")


def _state_names(diagram) -> list[str]:
    names = []
    for step in diagram.plan.stateful:
        size = step.state.stop - step.state.start
        names += [step.name] if size == 1 else [f"{step.name}[{i}]" for i in range(size)]
    return names


def _evaluate(diagram, t, x, perturb):
    """dx/dt (P, n) and every signal's value at times t (P,) and states x (P, n), each signal
    in `perturb` (slot -> (P, *shape)) perturbed where its block makes it."""
    values: list = [None] * len(diagram.signals)
    with np.errstate(all="ignore"):
        for step in diagram.plan.steps:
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
