"""Tuning: the values of a diagram's parameters that minimise an objective over its traces.

`Problem` is what is tuned: the varied parameters with their bounds, the objective and the
constraints (blocksim.analysis.metrics), and the run's settings. It evaluates many points
in one batched run (blocksim.files.batch), so the population method runs each generation
of scipy's differential evolution (`vectorized=True`) as one pass of the solver. The
gradient method feeds scipy.optimize (L-BFGS-B, SLSQP under constraints) with exact
derivatives from one run with sensitivities (blocksim.analysis.sensitivity) per point.
`tune` picks one (`auto`: the gradient where every metric is smooth and the run has
sensitivities, else the population) and returns what `blocksim tune` prints and writes: the
best values, the objective, the runs, the history.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import DiagramError, SimulationError
from ..files import expr
from .metrics import Constraint, Objective

METHODS = ("auto", "gradient", "population")
GENERATIONS = 20       # the population method's default number of generations (batched runs)
GRADIENT_RUNS = 30     # the gradient method's default number of runs
POPULATION = 20        # members of a generation per varied parameter
INFEASIBLE = 1e100     # an infeasible point's objective is this times (1 + its violation): so
                       # any feasible point beats it, and a smaller violation a larger one
SMOOTH = ("ise", "iae", "itae", "max_abs", "final_abs", "overshoot")  # have a derivative
SMOOTHEST = ("ise", "iae", "itae", "final_abs")  # have no kinks where a maximum moves
STEP = 1e-30           # the complex step that carries the sensitivities into the metrics


@dataclass(frozen=True)
class Vary:
    """A varied parameter (a diagram parameter, `block.param` or `robot.key`) and its bounds."""

    name: str
    low: float
    high: float


def varied(diagram, items) -> list[Vary]:
    """`NAME=LO:HI` items as Vary; DiagramError naming a wrong one."""
    if isinstance(items, Mapping):
        items = [f"{name}={bounds[0]}:{bounds[1]}" if not isinstance(bounds, str)
                 else f"{name}={bounds}" for name, bounds in items.items()]
    found: list[Vary] = []
    for item in items:
        name, equals, text = str(item).partition("=")
        name, text = name.strip(), text.strip()
        parts = text.split(":")
        if not equals or not name or len(parts) != 2:
            raise DiagramError(f"--vary {item!r}: expected NAME=LO:HI", hint="e.g. --vary "
                                                                              "lambda=0.5:20")
        if any(v.name == name for v in found):
            raise DiagramError(f"--vary {name}: given twice", hint="give each parameter once")
        try:
            low, high = (float(expr.evaluate_value(p.strip(), diagram.parameters))
                         for p in parts)
        except (DiagramError, TypeError) as error:
            raise DiagramError(f"--vary {item}: {getattr(error, 'message', error)}",
                               hint="LO and HI are numbers, e.g. --vary lambda=0.5:20") from None
        if not low < high:
            raise DiagramError(f"--vary {item}: LO must be less than HI ({low:g} >= {high:g})")
        # both bounds made as a sweep: an unknown name, or a value a block refuses, is named
        if diagram.remade({name: np.array([low, high])}).batch != (2,):
            raise DiagramError(f"--vary {name}: '{name}' is not a number; only a number can "
                               "be tuned", hint="tune a scalar parameter that it is made of")
        found.append(Vary(name, low, high))
    if not found:
        raise DiagramError("nothing to tune", hint="give one --vary NAME=LO:HI or more")
    return found


@dataclass
class Problem:
    """A diagram, what is varied, minimised and constrained, and the run's settings."""

    diagram: Any  # blocksim.framework.diagram.Diagram
    vary: list[Vary]
    objective: Objective
    constraints: list[Constraint]
    settings: dict = field(default_factory=dict)
    runs: int = 0        # passes of the solver so far
    variants: int = 0    # points simulated so far
    history: list = field(default_factory=list)

    @property
    def signals(self) -> list[str]:
        names = self.objective.signals + [s for c in self.constraints for s in c.signals]
        return list(dict.fromkeys(names))

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return [(v.low, v.high) for v in self.vary]

    def values(self, point) -> dict[str, float]:
        return {v.name: float(x) for v, x in zip(self.vary, point)}

    def evaluate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The objective and the total violation at each of `points` (S, N), in one batched
        run; a batch that fails is split until the failing points are alone (theirs: inf)."""
        points = np.atleast_2d(points)
        try:
            traces, t = self._traces(points)
        except SimulationError:
            if len(points) == 1:
                self.history.append({"run": self.runs, **self.values(points[0]),
                                     "objective": np.inf, "violation": np.inf})
                return np.array([np.inf]), np.array([np.inf])
            half = len(points) // 2
            parts = [self.evaluate(points[:half]), self.evaluate(points[half:])]
            return tuple(np.concatenate(p) for p in zip(*parts))
        objective = self.objective(t, traces, 1)
        violation = sum((c.violation(t, traces, 1) for c in self.constraints),
                        np.zeros(len(points)))
        for point, j, v in zip(points, objective, violation):
            self.history.append({"run": self.runs, **self.values(point),
                                 "objective": float(j), "violation": float(v)})
        return objective, violation

    def _traces(self, points: np.ndarray):
        swept = {v.name: np.ascontiguousarray(points[:, i]) for i, v in enumerate(self.vary)}
        self.runs += 1
        self.variants += len(points)
        result = self.diagram.run(**self.settings, set=swept, signals=self.signals)
        return {name: result[name] for name in self.signals}, result.t

    def derivatives(self, point: np.ndarray):
        """The objective and the constraints' gaps (<= 0 where they hold) at `point`, and
        their gradients, from one run with the sensitivities to the varied parameters: the
        traces s + i STEP ds/dp, one complex variant per parameter, through the metrics."""
        names = [v.name for v in self.vary]
        self.runs += 1
        self.variants += 1
        try:
            result = self.diagram.run(**self.settings, set=self.values(point),
                                      sensitivities=names, signals=self.signals)
        except SimulationError:
            self.history.append({"run": self.runs, **self.values(point),
                                 "objective": np.inf, "violation": np.inf})
            return np.inf, np.zeros(len(names)), [np.inf] * len(self.constraints), \
                [np.zeros(len(names))] * len(self.constraints)
        traces = {s: result[s][:, None] + 1j * STEP * np.stack(
                      [result.sensitivity(s, n) for n in names], axis=1) for s in self.signals}
        objective = self.objective.values(result.t, traces, 1)
        gaps = [c.gap_values(result.t, traces, 1) for c in self.constraints]
        value = float(objective.real[0])
        violation = float(sum(max(0.0, g.real[0]) for g in gaps))
        self.history.append({"run": self.runs, **self.values(point),
                             "objective": value if np.isfinite(value) else np.inf,
                             "violation": violation})
        return (value, objective.imag / STEP, [float(g.real[0]) for g in gaps],
                [g.imag / STEP for g in gaps])

    def penalised(self, points: np.ndarray) -> np.ndarray:
        """The objective where feasible, else INFEASIBLE * (1 + violation)."""
        objective, violation = self.evaluate(points)
        return np.where(violation > 0, INFEASIBLE * (1 + violation), objective)


def population(problem: Problem, generations: int, seed=0) -> None:
    """scipy's differential evolution, each generation one batched run (the first is the
    initial population), then one run at the vertex of the quadratic through its best
    points: `generations` runs in all, their points in the history."""
    from scipy.optimize import differential_evolution
    found = differential_evolution(
        lambda x: problem.penalised(x.T), problem.bounds, vectorized=True, updating="deferred",
        maxiter=max(0, generations - 2), popsize=POPULATION, polish=False, tol=0, atol=0,
        init="latinhypercube", seed=seed)
    if generations > 1:
        vertex = _vertex(found.population_energies, found.population, problem.bounds)
        if vertex is not None:
            problem.evaluate(vertex[None])


def _vertex(energies: np.ndarray, points: np.ndarray, bounds) -> np.ndarray | None:
    """The least point of the quadratic fitted (least squares) to the best points, within
    the bounds; None when the fit has no minimum. DE closes in on an optimum fast but
    settles it slowly; a smooth objective is near a quadratic there."""
    n = points.shape[1]
    terms = (n + 1) * (n + 2) // 2
    usable = np.flatnonzero(energies < INFEASIBLE)
    best = usable[np.argsort(energies[usable])][:2 * terms]
    if len(best) < terms + 1:
        return None
    center = points[best[0]]
    scale = np.ptp(points[best], axis=0)
    scale[scale == 0] = 1.0
    z = (points[best] - center) / scale
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    design = np.column_stack([np.ones(len(z)), z, *(z[:, i] * z[:, j] for i, j in pairs)])
    coefficients = np.linalg.lstsq(design, energies[best] - energies[best[0]], rcond=None)[0]
    slope, hessian = coefficients[1:n + 1], np.zeros((n, n))
    for (i, j), a in zip(pairs, coefficients[n + 1:]):
        hessian[i, j] += a
        hessian[j, i] += a
    if not np.all(np.linalg.eigvalsh(hessian) > 0):
        return None
    low, high = np.array(bounds).T
    return np.clip(center + scale * np.linalg.solve(hessian, -slope), low, high)


def gradient(problem: Problem, runs: int) -> None:
    """scipy's L-BFGS-B (SLSQP under constraints) from the middle of the bounds, the
    objective, the constraints and their gradients from one run with sensitivities per
    point, `runs` at most; its points go into the history."""
    from scipy.optimize import minimize
    start = np.array([(v.low + v.high) / 2 for v in problem.vary])
    cache: dict = {}

    def at(point):
        key = tuple(np.asarray(point, dtype=float).tolist())
        if key not in cache:
            if problem.runs >= runs:
                raise _Spent()
            cache[key] = problem.derivatives(np.asarray(point, dtype=float))
        return cache[key]

    def gap(i, part):
        return lambda point: -at(point)[2 + part][i]
    constraints = [{"type": "ineq", "fun": gap(i, 0), "jac": gap(i, 1)}
                   for i in range(len(problem.constraints))]
    try:
        if constraints:
            minimize(lambda x: at(x)[:2], start, jac=True, method="SLSQP",
                     bounds=problem.bounds, constraints=constraints,
                     options={"maxiter": runs, "ftol": 1e-15})
        else:
            minimize(lambda x: at(x)[:2], start, jac=True, method="L-BFGS-B",
                     bounds=problem.bounds,
                     options={"maxfun": runs, "ftol": 1e-15, "gtol": 1e-12})
    except _Spent:
        pass


class _Spent(Exception):
    """The gradient method has used its runs."""


def choose(method: str, problem: Problem) -> str:
    """`auto`: the gradient where every metric is smooth in the parameters (integrals and
    final values: a maximum over time has kinks) and the run has sensitivities (a
    fixed-step solver, no sample times), else the population."""
    if method not in METHODS:
        raise DiagramError(f"--method {method}: unknown", hint=f"methods: {', '.join(METHODS)}")
    uses = [*problem.objective.uses.values(), *(u for c in problem.constraints
                                                for u in c.gap.uses.values())]
    if method == "gradient":
        rough = [u.metric for u in uses if u.metric not in SMOOTH]
        if rough:
            raise DiagramError(f"--method gradient: {rough[0]}() has no derivative",
                               hint="use --method population")
    if method != "auto":
        return method
    from ..solvers import FIXED_STEP
    solver = problem.settings.get("solver") or problem.diagram.settings.solver
    smooth = all(u.metric in SMOOTHEST for u in uses)
    runs = solver in FIXED_STEP and not problem.diagram.plan.hits.sampled
    return "gradient" if smooth and runs else "population"


def tune(diagram, vary, minimize: str, subject_to=(), method: str = "auto",
         max_evals: int | None = None, settings: Mapping[str, Any] | None = None,
         seed=0) -> dict:
    """Tune `diagram`: {"best": {NAME: value}, "objective", "violation", "runs", "variants",
    "method", "history", "wall_time"}. `vary` is NAME=LO:HI items or {NAME: (LO, HI)};
    `max_evals` the runs (passes of the solver: a generation is one)."""
    names = [s.name for s in diagram.signals]
    objective = Objective(minimize, names)
    constraints = [Constraint(text, names) for text in subject_to]
    if max_evals is not None and max_evals < 1:
        raise DiagramError(f"--max-evals {max_evals}: must be at least 1")
    settings = {k: v for k, v in (settings or {}).items() if v is not None}
    problem = Problem(diagram, varied(diagram, vary), objective, constraints, settings)
    chosen = choose(method, problem)
    started = time.perf_counter()
    if chosen == "population":
        population(problem, max_evals or GENERATIONS, seed)
    else:
        gradient(problem, max_evals or GRADIENT_RUNS)
    best = min(problem.history, key=lambda h: (h["violation"] > 0, h["violation"] if
                                               h["violation"] > 0 else h["objective"]))
    return {"best": {v.name: best[v.name] for v in problem.vary},
            "objective": best["objective"], "violation": best["violation"],
            "runs": problem.runs, "variants": problem.variants, "method": chosen,
            "minimize": minimize, "subject_to": list(subject_to),
            "bounds": {v.name: [v.low, v.high] for v in problem.vary},
            "history": problem.history, "wall_time": round(time.perf_counter() - started, 6)}


def write(out, diagram, tuned: dict):
    """tune.json and tuned.yaml (the file with the tuned values written in, its comments
    kept) into `out`, each atomically."""
    import json
    from pathlib import Path

    from ..atomic import write_text
    from ..files.rewrite import rewritten
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "tune.json", json.dumps(_jsonable(tuned), indent=2) + "\n")
    if diagram.spec.text is not None:
        write_text(out / "tuned.yaml", rewritten(diagram.spec, tuned["best"]))
    return out


def _jsonable(value):
    """inf as a string JSON can hold ("inf"); everything else as it is."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
