"""Sensitivities: the derivative of every trace with respect to parameters, in one run (SPEC 9).

Forward-mode differentiation by the complex step: the numpy engine's own loop (the same
generated block calls, the same tableau, the same steps) runs on complex numbers, each
direction of differentiation a variant of a batch whose parameter is p + i h e_j, h = 1e-30.
Every analytic operation (arithmetic, @, einsum, solve, inv, sin, cos, exp, sqrt, ...)
carries the derivative in the imaginary part, f(p + i h) = f(p) + i h f'(p) + O(h^2), and
the O(h^2) term lies 10^-60 below: Im / h is the derivative of the solver's discrete map to
rounding, and the real part is the plain run's traces. A block whose math casts a signal to
real numbers, or fails on complex ones, is named in a DiagramError; abs(), norms and comparisons act on the real part
(the derivative of |x| is not carried, of min/max and clip it follows the branch taken).

The parameter reaches the blocks through the sweep machinery (blocksim.files.batch): the
diagram is made for p and p +- delta, p +- 2 delta per direction (one batched diagram),
and each array of a block (and of its robot) that carries those variants gives the
tangent of that array: a central difference, which is exact to rounding where the array is
affine in p (a gain, an initial state, a link length), and its Richardson extrapolation,
O(delta^4), where an expression makes it otherwise (omega: 2*pi/period). The fused
engine's compiled code is real, so a run with sensitivities always takes the numpy engine.
"""

from __future__ import annotations

import copy
import math
import time
import types
import warnings

import numpy as np

from .. import solvers
from ..backends.numpy import ELEMENTS, chunk, loop_function
from ..errors import BlockFailure, DiagramError, suggest
from ..files.expr import evaluate_value
from ..library import CATALOGUE
from ..simulation.result import Result
from ..simulation.traces import Traces

H = 1e-30          # the complex step
RELATIVE = 1e-3    # delta, of max(1, |p|), for the tangents of a block's arrays
EXACT = 64 * np.finfo(float).eps  # central differences at delta and 2 delta agree this
                                  # closely (of the arrays' size) where an array is affine


def run(diagram, names, settings, kept, engine: str = "auto") -> Result:
    """The run of `diagram` with the sensitivities of the `kept` signals to `names`."""
    started = time.perf_counter()
    if engine == "fused":
        raise DiagramError("sensitivities run in the numpy engine: the fused engine's compiled "
                           "code computes real numbers only", file=diagram.file,
                           hint="use engine='numpy' or 'auto'")
    if settings.solver not in solvers.FIXED_STEP:
        raise DiagramError(f"sensitivities need a fixed-step solver, not {settings.solver}: an "
                           "adaptive one's steps would depend on the derivatives too",
                           file=diagram.file, hint=f"solver: {' or '.join(solvers.FIXED_STEP)}")
    names = list(dict.fromkeys(names))
    base = {name: _value(diagram, name) for name in names}
    directions = [(name, index) for name in names for index in np.ndindex(*base[name][1])]
    m, batch = len(directions), diagram.batch
    deltas = [RELATIVE * max(1.0, float(np.max(np.abs(np.asarray(base[n][0])[(...,) + i]))))
              for n, i in directions]
    rows = {name: _rows(value, shape, batch, directions, deltas, name)
            for name, (value, shape) in base.items()}
    variants = diagram.remade(rows)  # DiagramError when no block depends on them
    squeezed = m == 1 and not batch  # one direction of one run: no batch axis at all, so
    tangent = _Tangent(1 + 4 * m, deltas, squeezed)  # the blocks take their single-run paths
    memo: dict = {}
    blocks = {name: _converted(block, diagram.blocks[name], tangent, memo, name)
              for name, block in variants.blocks.items()}
    for name, block in blocks.items():
        if getattr(block, "per_variant", False):
            raise DiagramError(f"sensitivities: block '{name}' ({block.type_name}) cannot batch "
                               "its parameters (no `batched`, block rule 11), so it cannot carry "
                               "them", file=diagram.file, block=name)
    with warnings.catch_warnings():  # the plan's real x0 is not used: x0 below is complex
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
        complex_diagram = diagram.batched(blocks, () if squeezed else (m,) + batch)
    x0 = tangent(variants.plan.x0, diagram.plan.x0)
    traces, slopes = _loop(complex_diagram, settings, kept, x0, squeezed)
    result = Result(diagram, settings, traces, time.perf_counter() - started)
    result.sensitivities = {}
    for name in names:
        picked = [j for j, (n, _) in enumerate(directions) if n == name]
        shape = base[name][1]
        result.sensitivities[name] = {
            s.name: _per_parameter(slopes[s.name], picked, shape) for s in kept}
    result.approximate = tuple(sorted(tangent.approximate))
    return result


def _value(diagram, name: str):
    """The value `name` has in this run (with the batch axes of a sweep, if swept), and its
    own shape in one run."""
    spec, parameters = diagram.spec, diagram.parameters
    head, dot, key = name.partition(".")
    if not dot:
        if head not in spec.parameters:
            raise DiagramError(f"sensitivities: the diagram has no parameter '{head}'",
                               file=diagram.file, hint=suggest(head, spec.parameters))
        raw = spec.parameters[head]
    elif head in spec.blocks:
        params = {p.name: p for p in CATALOGUE[spec.blocks[head].type].params}
        if key not in params or params[key].kind != "number":
            raise DiagramError(f"sensitivities: block '{head}' has no numeric parameter '{key}'",
                               file=diagram.file, block=head,
                               hint=suggest(key, [p for p in params
                                                  if params[p].kind == "number"]))
        raw = spec.blocks[head].params.get(key, params[key].default)
    elif head in spec.robots and isinstance(spec.robots[head], dict) and key in spec.robots[head]:
        raw = spec.robots[head][key]
    else:
        raise DiagramError(f"sensitivities: the diagram has no parameter, block or robot "
                           f"value '{name}'", file=diagram.file,
                           hint=suggest(head, [*spec.parameters, *spec.blocks, *spec.robots]))
    if raw is None:
        raise DiagramError(f"sensitivities: give '{name}' a value in the file",
                           file=diagram.file)
    own = np.shape(evaluate_value(raw, parameters))
    given = diagram.overrides.get(name)
    if isinstance(given, np.ndarray) and given.ndim > len(own):
        return np.asarray(given, dtype=float), own
    if given is not None:
        return np.asarray(evaluate_value(given, parameters), dtype=float), own
    if not dot:
        return np.asarray(parameters[head], dtype=float), own
    return np.asarray(evaluate_value(raw, parameters), dtype=float), own


def _rows(value, shape, batch, directions, deltas, name) -> np.ndarray:
    """The values of `name` in the variants: p, then p +- delta, p +- 2 delta for each
    direction, (1 + 4 m, *batch, *shape)."""
    value = np.broadcast_to(value, batch + shape)
    rows = np.repeat(value[None], 1 + 4 * len(directions), axis=0)
    for j, ((owner, index), delta) in enumerate(zip(directions, deltas)):
        if owner == name:
            for k, step in enumerate((delta, -delta, 2 * delta, -2 * delta)):
                rows[(1 + 4 * j + k, ...) + index] += step
    return rows


class _Tangent:
    """Turns an array that carries the variants (1 + 4 m, ...) into the complex array
    (m, ...) of the directions: its value plus i h times its derivative along each."""

    def __init__(self, count: int, deltas: list[float], squeezed: bool = False):
        self.count, self.deltas, self.squeezed = count, np.array(deltas), squeezed
        self.approximate: set[str] = set()

    def carries(self, array, base) -> bool:
        return (isinstance(array, np.ndarray) and array.dtype.kind == "f" and array.ndim
                and array.shape[0] == self.count
                and not (isinstance(base, np.ndarray) and base.shape == array.shape))

    def __call__(self, array: np.ndarray, base, where: str = "the initial state"):
        if not self.carries(array, base):
            return array
        m = len(self.deltas)
        delta = self.deltas.reshape((m,) + (1,) * (array.ndim - 1))
        plus, minus, plus2, minus2 = (array[1 + k::4][:m] for k in range(4))
        near = (plus - minus) / (2 * delta)
        far = (plus2 - minus2) / (4 * delta)
        size = np.abs(array).max(axis=0) / delta
        if np.all(np.abs(near - far) <= EXACT * size):
            slope = near
        else:
            slope = (4 * near - far) / 3
            self.approximate.add(where)
        if self.squeezed:
            return array[0] + 1j * H * slope[0]
        return array[0][None] + 1j * H * slope


def _converted(obj, base, tangent: _Tangent, memo: dict, where: str = ""):
    """`obj` (a block, or something it holds) with every array that carries the variants
    made complex (_Tangent), copied where anything in it changed; `base` is the same part
    of the diagram's own block, for the shapes of its arrays."""
    key = id(obj)
    if key in memo:
        return memo[key]
    memo[key] = obj  # a cycle comes back to the object as it is
    if isinstance(obj, np.ndarray):
        new = tangent(obj, base, where)
    elif isinstance(obj, (list, tuple)):
        bases = list(base) if isinstance(base, (list, tuple)) and len(base) == len(obj) \
            else [None] * len(obj)
        items = [_converted(o, b, tangent, memo, where) for o, b in zip(obj, bases)]
        new = obj if all(a is b for a, b in zip(items, obj)) else (
            type(obj)(*items) if hasattr(obj, "_fields") else type(obj)(items))
    elif isinstance(obj, dict):
        items = {k: _converted(v, base.get(k) if isinstance(base, dict) else None, tangent,
                               memo, f"{where}[{k!r}]") for k, v in obj.items()}
        new = obj if all(items[k] is obj[k] for k in obj) else type(obj)(items)
    elif hasattr(obj, "__dict__") and not isinstance(obj, (type, types.ModuleType,
                                                          types.FunctionType,
                                                          types.MethodType)):
        attributes = vars(obj)
        changed = {}
        for name, value in attributes.items():
            if isinstance(value, types.MethodType):
                continue
            new_value = _converted(value, getattr(base, name, None), tangent, memo,
                                   f"{where}.{name}" if where else name)
            if new_value is not value:
                changed[name] = new_value
        new = obj
        if changed:
            new = copy.copy(obj)
            for name, value in changed.items():
                object.__setattr__(new, name, value)
            for name, value in attributes.items():  # methods bound to the old object
                if isinstance(value, types.MethodType) and value.__self__ is obj:
                    object.__setattr__(new, name, types.MethodType(value.__func__, new))
    else:
        new = obj
    memo[key] = new
    return new


def _loop(diagram, settings, kept, x0, squeezed: bool):
    """The numpy engine's loop on the complex diagram: the traces (real parts, one
    direction's) and the slopes (imaginary parts / h, every direction's) of `kept`; a
    `squeezed` run has one direction and no batch axis."""
    plan = diagram.plan
    if plan.hits.sampled:
        step = plan.hits.sampled[0]
        raise DiagramError(f"sensitivities: block '{step.name}' has a sample time; they are "
                           "computed for continuous diagrams only", file=diagram.file,
                           block=step.name)
    grid = settings.grid()
    # Hybrid time (SPEC 7): the steps cut at breakpoints are the discrete map's own, but an
    # event's jump terms are not carried: a run whose fixed-step solver locates events is
    # refused, not stepped as if it had none.
    events = [s.name for s in plan.event_steps
              if any(e.fixed_step for e in plan.events_of[s.name])]
    breaks = plan.breakpoints(grid)
    if events:
        raise DiagramError(f"sensitivities: block '{events[0]}' has events; the derivatives "
                           "are not carried across them yet", file=diagram.file,
                           block=events[0])
    traces = Traces(kept, grid, settings.log_every)
    times = traces.times
    states = np.empty((len(times),) + x0.shape, dtype=complex)
    count = [0]

    def observe(k, t, x):
        if k % settings.log_every == 0:
            states[count[0]] = x
            count[0] += 1
    values: list = [None] * len(plan.signals)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            if x0.shape[-1]:
                f = loop_function(plan, settings.solver, grid, values, (),
                                  plan.hits.start().values, breaks)
                solvers.fixed_step(settings.solver, f, x0, grid, observe, breaks=breaks)
            else:
                states[:] = x0
            widest = max((math.prod(s.shape) for s in kept), default=1)
            rows = max(1, ELEMENTS // (widest * max(1, math.prod(x0.shape[:-1]))))
            parts = [chunk(plan, times[a:a + rows], states[a:a + rows], kept)
                     for a in range(0, len(times), rows)]
        except BlockFailure as error:  # a block's own exception: complex numbers, in this run
            block = plan.by_name[error.block].block
            cause = error.message.partition(" failed: ")[2]
            raise DiagramError(f"sensitivities: block '{error.block}' ({block.type_name}) does "
                               f"not support them: its math fails on complex numbers ({cause})",
                               file=diagram.file, block=error.block,
                               hint="a block of your own carries them when its numpy math is "
                                    "analytic on complex arrays (no casts to float, no "
                                    "float buffers)") from None
    columns = [np.concatenate([p[i] for p in parts]) for i in range(len(kept))]
    if squeezed:
        columns = [c[:, None] for c in columns]
    traces.extend([c[:, 0].real.copy() for c in columns])
    slopes = {s.name: c.imag / H for s, c in zip(kept, columns)}
    return traces, slopes


def _per_parameter(slopes: np.ndarray, picked: list[int], shape: tuple) -> np.ndarray:
    """(samples, *batch, *signal shape, *parameter shape) from the directions' slopes
    (samples, m, *batch, *signal shape)."""
    part = np.moveaxis(slopes[:, picked], 1, -1)
    return part.reshape(part.shape[:-1] + shape)
