"""A batched diagram: many variants of one diagram in one vectorised run (a sweep's pass).

A swept value is a numpy array with more axes than the parameter it sets (`Gamma`,
`gamma.gain`, `robot.q0`): its leading axes are batch axes, `(*batch, *shape)`, and the
swept values broadcast against each other as numpy arrays do (a grid: give each its own axis).
`prepare` makes every affected block once per variant, so each is checked as in a single
run, then asks the block for one batched block computing them all (block rule 8); blocks
that cannot are evaluated variant by variant. States and signals then carry the batch axes
in front and one pass of the solver runs every variant.
"""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

import numpy as np

from ..errors import DiagramError, DiagramErrors, suggest
from ..framework.block import Block, Signature, bound
from ..framework.diagram import Diagram
from ..library import CATALOGUE
from .build import Built, build, inport_errors, locate, rebuild
from .parts import RATE_KEYS, number
from .spec import SUBSYSTEM, DiagramSpec, inside


def prepare(spec: DiagramSpec, overrides: Mapping[str, Any]) -> Diagram:
    """The diagram with `overrides`; a batched one when some values carry batch axes."""
    arrays = {k: v for k, v in overrides.items() if isinstance(v, np.ndarray) and v.ndim}
    single = {k: v for k, v in overrides.items() if k not in arrays}
    base = single_run(spec, single) if arrays else single_run(spec, overrides)
    swept, batches, plain = {}, {}, {}
    for name, value in arrays.items():
        shape = own_shape(spec, base, name)
        if value.ndim <= len(shape):
            plain[name] = value
        elif value.shape[value.ndim - len(shape):] != shape:
            raise DiagramError(f"sweep '{name}': values of shape {value.shape} do not end in the "
                               f"shape of '{name}', {shape}", file=spec.file,
                               hint="give an array of shape (variants, "
                                    f"{', '.join(map(str, shape))})" if shape else
                                    "give a 1-D array, one value per variant")
        else:
            swept[name] = value.astype(float)
            batches[name] = value.shape[:value.ndim - len(shape)]
    if plain:
        single.update(plain)
        base = single_run(spec, single)
    if not swept:
        return base
    try:
        batch = np.broadcast_shapes(*batches.values())
    except ValueError:
        shown = ", ".join(f"'{n}' {b}" for n, b in batches.items())
        raise DiagramError(f"the sweeps' batch shapes do not broadcast: {shown}", file=spec.file,
                           hint="give each swept value the same leading shape, or its own axis "
                                "(values[:, None]) for a grid") from None
    size = math.prod(batch)
    flat = {name: np.broadcast_to(value, batch + value.shape[len(batches[name]):])
            .reshape((size,) + value.shape[len(batches[name]):]) for name, value in swept.items()}
    blocks, variants = _batched_blocks(spec, base, single, flat, batch)
    diagram = base.batched(blocks, batch, variants)
    diagram.overrides = dict(overrides)
    return diagram


def single_run(spec: DiagramSpec, overrides: Mapping[str, Any] | None = None) -> Diagram:
    """The diagram of `spec` with `overrides` (no batch axes); it remakes itself for `set=`.
    It keeps its subsystems and the wires as its file has them, for pictures and sweeps."""
    built = build(spec, overrides)
    try:
        diagram = Diagram(built, overrides, lambda given: prepare(spec, given))
    except DiagramError as error:
        raise locate(error, built) from None
    errors = inport_errors(built, lambda block, port: diagram.signatures[block].inputs[port])
    if errors:
        raise DiagramErrors(errors)
    diagram.subsystems, diagram.outline = built.subsystems, built.outline
    return diagram


def own_shape(spec: DiagramSpec, base, name: str, full: str | None = None) -> tuple[int, ...]:
    """The shape of the value `name` sets in one run of `base` (a Diagram, or a subsystem's
    Built, `full` naming it from outside); DiagramError when there is no such value."""
    full = full or name
    head, dot, key = name.partition(".")
    if not dot:
        if head not in spec.parameters:
            raise DiagramError(f"sweep '{full}': the diagram has no parameter '{head}'",
                               file=spec.file, hint=suggest(head, spec.parameters) or
                               f"parameters: {', '.join(spec.parameters) or '(none)'}")
        return np.shape(base.parameters[head])
    if head in spec.blocks and spec.blocks[head].type == SUBSYSTEM:
        sub = base.subsystems[head]
        try:
            return own_shape(sub.spec.inner, sub.built, key, full)
        except DiagramError as error:
            raise inside(error, sub.spec, spec.file) from None
    if head in spec.blocks:
        block = base.blocks[head]
        params = {p.name: p for p in CATALOGUE[spec.blocks[head].type].params}
        if key not in params:
            raise DiagramError(f"sweep '{full}': block '{head}' ({block.type_name}) has no "
                               f"parameter '{key}'", file=spec.file,
                               line=spec.blocks[head].line, block=head,
                               hint=suggest(key, params)
                               or f"its parameters: {', '.join(params) or '(none)'}")
        if params[key].kind != "number":
            raise DiagramError(f"sweep '{full}': parameter '{key}' of block '{head}' is not a "
                               "number; only numbers can be swept", file=spec.file,
                               line=spec.blocks[head].params.line_of(key), block=head)
        given = {**spec.blocks[head].params, **_block_overrides(base, head)}
        if key in given:
            return np.shape(number(given[key], base.parameters))
        if hasattr(block, key):
            return np.shape(getattr(block, key))
        if params[key].default is not None:
            return np.shape(params[key].default)
        raise DiagramError(f"sweep '{full}': give '{key}' of block '{head}' a value in the file "
                           "to sweep it", file=spec.file, line=spec.blocks[head].line, block=head)
    if head in spec.robots:
        entry = spec.robots[head]
        if not isinstance(entry, dict) or key not in entry:
            raise DiagramError(f"sweep '{full}': robot '{head}' has no '{key}' in the file",
                               file=spec.file, line=spec.robots.line_of(head),
                               hint=suggest(key, entry) if isinstance(entry, dict) else None)
        if isinstance(entry[key], dict):
            raise DiagramError(f"sweep '{full}': '{key}' of robot '{head}' is a mapping, not a "
                               "number", file=spec.file, line=entry.line_of(key),
                               hint="sweep a parameter it uses, or give it as a 4x4 matrix")
        return np.shape(number(entry[key], base.parameters))
    raise DiagramError(f"sweep '{full}': the diagram has no parameter, block or robot '{head}'",
                       file=spec.file, hint=suggest(head, [*spec.parameters, *spec.blocks,
                                                           *spec.robots]))


def _block_overrides(base: Diagram, block: str) -> dict:
    prefix = f"{block}."
    return {k[len(prefix):]: v for k, v in base.overrides.items() if k.startswith(prefix)}


def _mentions(raw, names) -> bool:
    """Whether a raw value (an expression, or a list of them) names any of `names`."""
    if isinstance(raw, str):
        return any(re.search(rf"(?<![\w.]){re.escape(n)}(?!\w)", raw) for n in names)
    if isinstance(raw, (list, tuple)):
        return any(_mentions(item, names) for item in raw)
    if isinstance(raw, dict):
        return any(_mentions(item, names) for item in raw.values())
    return False


def _affected(spec: DiagramSpec, base, single, swept) -> tuple[list[str], list[str]]:
    """The blocks and robots whose values depend on the swept names (`sub.x` inside the
    subsystem `sub`, through its `set:` values or a swept `sub.NAME`)."""
    names = {n for n in swept if "." not in n}
    for name, raw in spec.parameters.items():
        if name not in names and _mentions(single.get(name, raw), names):
            names.add(name)
    heads = {n.partition(".")[0] for n in swept if "." in n}
    robots = [r for r, entry in spec.robots.items() if r in heads or _mentions(entry, names)]
    blocks = []
    for name, block_spec in spec.blocks.items():
        given = {**block_spec.params, **{k.partition(".")[2]: v for k, v in single.items()
                                         if k.startswith(f"{name}.")}}
        if block_spec.type == SUBSYSTEM:
            sub = base.subsystems[name]
            values = given.get("set") if isinstance(given.get("set"), dict) else {}
            inner = {n.partition(".")[2] for n in swept if n.startswith(f"{name}.")}
            inner |= {str(k) for k, v in values.items() if _mentions(v, names)}
            if inner:
                within = _affected(block_spec.inner, sub.built, sub.built.overrides, inner)
                blocks += [f"{name}.{b}" for b in within[0]]
                robots += [f"{name}.{r}" for r in within[1]]
            continue
        kinds = {p.name: p.kind for p in CATALOGUE[block_spec.type].params}
        for key in RATE_KEYS:
            if key not in kinds and _mentions(given.get(key), names):
                raise DiagramError(f"sweep: the {key} of block '{name}' depends on what is "
                                   "swept", file=spec.file, line=block_spec.params.line_of(key),
                                   block=name, hint="every variant of a sweep runs at the same "
                                                    "sample times")
        if name in heads or any(kinds.get(k) in ("number", "expression") and _mentions(v, names)
                                or kinds.get(k) == "robot" and v in robots
                                for k, v in given.items()):
            blocks.append(name)
    return blocks, robots


def _batched_blocks(spec, base: Diagram, single, flat, batch):
    """Each affected block made for every variant (`flat`: name -> (variants, *shape)), then
    batched (rule 8) or looped over; and every variant's own blocks."""
    blocks, robots = _affected(spec, base, single, flat)
    blocks = [name for name in blocks if name in base.blocks]  # not a subsystem's ports
    if not blocks:
        raise DiagramError(f"sweep {', '.join(repr(n) for n in flat)}: no block depends on "
                           f"{'it' if len(flat) == 1 else 'them'}", file=spec.file,
                           hint="sweep a parameter that a block or robot uses")
    made, built = [], _built(base)
    for j in range(math.prod(batch)):
        values = {name: value[j] for name, value in flat.items()}
        try:
            made.append(rebuild(spec, built, {**single, **values}, blocks, robots))
        except DiagramErrors as errors:
            shown = ", ".join(f"{n} = {shown_value(v)}" for n, v in values.items())
            for error in errors.errors:
                error.message = f"sweep variant {j} ({shown}): {error.message}"
            raise DiagramErrors(errors.errors) from None
    shapes = {(s.block, s.port): s.shape for s in base.signals}
    feeds = {(w.target, w.target_port): shapes[(w.source, w.source_port)] for w in base.wires}
    result = {}
    for name in blocks:
        variants = [each[name] for each in made]
        block = bound(base.blocks[name].batched, base.signatures[name])(variants, batch)
        if block is None:
            block = Variants(base.blocks[name], variants, batch,
                             {p.name: feeds[(name, p.name)] for p in base.blocks[name].inputs},
                             {p.name: shapes[(name, p.name)] for p in base.blocks[name].outputs})
        result[name] = block
    return result, made


def _built(diagram: Diagram):
    return Built(diagram.spec, diagram.parameters, diagram.robots, diagram.blocks,
                 list(diagram.wires), diagram.parameters_used, diagram.subsystems)


def shown_value(value) -> str:
    value = np.asarray(value)
    return f"{float(value):g}" if value.ndim == 0 else str(np.round(value, 12).tolist())


class Variants(Block):
    """The variants of one block, one per point of the batch, evaluated one after another.

    The fallback for a block type that cannot batch its parameters (rule 11): correct for any
    block, at the cost of a Python loop over the variants in each evaluation. It runs at the
    base block's sample time; when the variants' differ, the diagram runs them one by one.
    """

    per_variant = True  # the fused mode cannot run it

    def __init__(self, base: Block, variants: list[Block], batch: tuple[int, ...],
                 inputs: dict[str, tuple], outputs: dict[str, tuple]):
        self.type_name = base.type_name
        self.inputs, self.outputs = base.inputs, base.outputs
        self.sample_time, self.offset = base.sample_time, base.offset
        self.variants, self.batch = variants, batch
        self._in, self._out = inputs, outputs
        self._sig = Signature(inputs, outputs)

    def initial_state(self):
        return np.stack([v.initial_state() for v in self.variants]).reshape(self.batch + (-1,))

    def initial_discrete(self):
        return np.stack([v.initial_discrete() for v in self.variants]).reshape(self.batch + (-1,))

    def label(self):
        return self.variants[0].label()

    def _each(self, method, t, x, u):
        """variant.method(t, x_j, u_j) for every variant j; t is a float, or an array of the
        leading (time) axes followed by one 1 per batch axis."""
        lead = np.shape(t)[:np.ndim(t) - len(self.batch)] if np.ndim(t) else ()
        t = np.reshape(t, lead) if np.ndim(t) else t
        inputs = {name: np.broadcast_to(u[name], lead + self.batch + shape)
                  .reshape(lead + (-1,) + shape)
                  for name, shape in self._in.items() if name in u}  # none, for rule 5's outputs
        states = (None if x is None else
                  np.broadcast_to(x, lead + self.batch + x.shape[-1:])
                  .reshape(lead + (-1, x.shape[-1])))
        results = [bound(getattr(variant, method), self._sig)(
                       t, None if states is None else states[..., j, :],
                       {name: value[(Ellipsis, j) + (slice(None),) * len(self._in[name])]
                        for name, value in inputs.items()})
                   for j, variant in enumerate(self.variants)]
        return lead, results

    def output(self, t, x, u):
        lead, results = self._each("output", t, x, u)
        return {name: self._stacked([r[name] for r in results], lead, shape)
                for name, shape in self._out.items()}

    def derivative(self, t, x, u):
        lead, results = self._each("derivative", t, x, u)
        return self._stacked(results, lead, x.shape[-1:])

    def update(self, t, x, u):
        lead, results = self._each("update", t, x, u)
        return self._stacked(results, lead, x.shape[-1:])

    def _stacked(self, results, lead, shape):
        """The variants' results, (*lead, *shape) each, as one (*lead, *batch, *shape)."""
        return np.stack([np.broadcast_to(r, lead + shape) for r in results],
                        axis=len(lead)).reshape(lead + self.batch + shape)
