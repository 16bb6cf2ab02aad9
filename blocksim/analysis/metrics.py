"""Metrics of traces, and objectives and constraints written over them (SPEC 9).

A metric reduces one trace, shape (samples, *batch, *shape), to one number per variant,
shape (*batch): `ise`, `iae` and `itae` integrate the squared, absolute and time-weighted
absolute signal over the run (the trapezoidal rule on the samples), summed over the
signal's components; `max_abs` and `final_abs` are the largest |component| over the run and
at its end; `overshoot(S, target)` is how far S passes beyond `target`, as a fraction of the
move from S(0) to the target (the largest over the components; 0 when it never passes it);
`settling_time(S, tol)` is the time from which every component of S stays within +-tol
(inf when S ends outside that band).

An objective is an expression in the parameters' language (blocksim.files.expr) whose names
are the metrics, called on a signal `block.port`, e.g. "ise(error.out) + 0.0625 *
ise(gain.out)"; a constraint is "EXPRESSION <= VALUE" (or >=). Both are parsed once and
evaluated on every variant of a batched run at once; nothing reaches Python's eval.

The metrics and the expressions also take complex traces s + i h ds (the complex step of
blocksim.analysis.sensitivity): |x| is written x sign(Re x), and max picks by the real
part, so the imaginary part of a metric is h times its derivative (the gradient method's).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

import numpy as np

from ..errors import DiagramError, suggest
from ..files.expr import CONSTANTS, _Evaluator, _parse, _quote, _Reject


def _components(trace: np.ndarray, batch: int) -> np.ndarray:
    """The trace as (samples, *batch, components)."""
    return trace.reshape(trace.shape[:1 + batch] + (-1,))


def _abs(x):
    """|x|, and for a complex step x + i h dx, |x| + i h sign(x) dx."""
    return x * np.sign(x.real) if np.iscomplexobj(x) else np.abs(x)


def _integral(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The trapezoidal rule over the leading (time) axis."""
    weights = np.zeros(len(t))
    if len(t) > 1:
        steps = np.diff(t)
        weights[:-1] += steps / 2
        weights[1:] += steps / 2
    return np.tensordot(weights, values, axes=(0, 0))


def ise(t, trace, batch: int = 0):
    """The integral of the squared signal, summed over its components."""
    flat = _components(trace, batch)
    return _integral(t, np.einsum("...i,...i->...", flat, flat))


def iae(t, trace, batch: int = 0):
    """The integral of the absolute signal, summed over its components."""
    return _integral(t, _abs(_components(trace, batch)).sum(axis=-1))


def itae(t, trace, batch: int = 0):
    """The integral of t times the absolute signal, summed over its components."""
    weighted = _abs(_components(trace, batch)).sum(axis=-1)
    return _integral(t, weighted * t.reshape((-1,) + (1,) * batch))


def max_abs(t, trace, batch: int = 0):
    """The largest |component| over the run."""
    return _abs(_components(trace, batch)).max(axis=(0, -1))


def final_abs(t, trace, batch: int = 0):
    """The largest |component| at the end of the run."""
    return _abs(_components(trace, batch)[-1]).max(axis=-1)


def overshoot(t, trace, batch: int = 0, target=0.0):
    """How far the signal passes beyond `target`, a fraction of its move from S(0)."""
    flat = _components(trace, batch)
    goal = np.broadcast_to(np.asarray(target, dtype=float).reshape(-1), flat.shape[-1:])
    move = goal - flat[0]
    moves = move.real != 0
    beyond = ((flat - goal) * np.sign(move.real)).max(axis=0)
    fraction = np.where(moves, beyond / np.where(moves, _abs(move), 1.0), 0.0)
    return np.maximum(fraction, 0.0).max(axis=-1)


def settling_time(t, trace, batch: int = 0, tol=0.02):
    """The time from which every component stays within +-tol; inf when it ends outside."""
    outside = (np.abs(_components(trace, batch).real) > tol).any(axis=-1)
    samples = len(t)
    last = samples - 1 - np.argmax(outside[::-1], axis=0)  # the last sample outside the band
    settled = np.where(outside.any(axis=0), t[np.minimum(last + 1, samples - 1)], t[0])
    return np.where(outside[-1], np.inf, settled)


METRICS = {"ise": (ise, ()), "iae": (iae, ()), "itae": (itae, ()), "max_abs": (max_abs, ()),
           "final_abs": (final_abs, ()), "overshoot": (overshoot, ("target",)),
           "settling_time": (settling_time, ("tol",))}
_EXAMPLE = "e.g. ise(error.out) + 0.0625 * ise(gain.out)"


@dataclass(frozen=True)
class Use:
    """One metric call of an expression: the metric, its signal, its constant arguments."""

    metric: str
    signal: str
    args: tuple

    def value(self, t, trace, batch: int):
        function, names = METRICS[self.metric]
        return function(t, trace, batch, *self.args)


def _signal(node: ast.AST) -> str | None:
    """`block.port` as written, or None when the node is not a signal's name."""
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        return f"{node.value.id}.{node.attr}"
    return None


class _Reader(_Evaluator):
    """Evaluates an expression whose metric calls have been computed (`values`: node -> the
    metric's values per variant); inf and nan are allowed (a settling time never reached)."""

    finite = False

    def __init__(self, values: dict):
        super().__init__({})
        self.values = values

    def compute(self, node, depth):
        if isinstance(node, ast.Call) and node in self.values:
            return self.values[node]
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id == "abs" and len(node.args) == 1:
            return _abs(self.value(node.args[0], depth))
        if isinstance(node, ast.Attribute):
            shown = _signal(node) or ast.unparse(node)
            raise _Reject(f"the signal '{shown}' must be inside a metric, e.g. ise({shown})",
                          f"the metrics: {', '.join(METRICS)}")
        if isinstance(node, ast.Compare):
            raise _Reject("a comparison is allowed only in a constraint, "
                          "e.g. --subject-to 'overshoot(joint.out, 1) <= 0.05'")
        return super().compute(node, depth)


class Objective:
    """An expression over metrics of signals, parsed and checked against `signals` once."""

    def __init__(self, text: str, signals, what: str = "--minimize"):
        self.text, self.what = text, what
        self.tree = self._parsed(text)
        self.uses: dict[ast.AST, Use] = {}
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                    node.func.id in METRICS:
                self.uses[node] = self._use(node, set(signals))
        self._read(dict.fromkeys(self.uses, np.float64(1.0)))  # its form checked now
        if not self.uses:
            self._fail("it measures no signal", f"use the metrics {', '.join(METRICS)}: "
                                                f"{_EXAMPLE}")

    def _parsed(self, text: str) -> ast.AST:
        try:
            return _parse(text, {})
        except _Reject as reason:
            self._fail(reason.message, reason.hint)

    def _fail(self, message: str, hint: str | None = None):
        raise DiagramError(f"{self.what} '{_quote(self.text)}': {message}", hint=hint)

    def _use(self, node: ast.Call, signals: set) -> Use:
        name = node.func.id
        extra = METRICS[name][1]
        usage = f"{name}(BLOCK.PORT{''.join(', ' + a.upper() for a in extra)})"
        if node.keywords or not 1 <= len(node.args) <= 1 + len(extra):
            self._fail(f"{name}() takes a signal{' and ' + ', '.join(extra) if extra else ''}",
                       f"write {usage}")
        signal = _signal(node.args[0])
        if signal is None:
            self._fail(f"the first argument of {name}() must be a signal BLOCK.PORT, not "
                       f"'{_quote(ast.unparse(node.args[0]))}'", f"write {usage}")
        if signal not in signals:
            self._fail(f"the diagram has no signal '{signal}'",
                       suggest(signal, signals) or f"signals: {', '.join(sorted(signals))}")
        try:
            args = tuple(_Evaluator(CONSTANTS).value(arg) for arg in node.args[1:])
        except _Reject as reason:
            self._fail(f"in {name}(): {reason.message}", reason.hint)
        return Use(name, signal, args)

    @property
    def signals(self) -> list[str]:
        return list(dict.fromkeys(use.signal for use in self.uses.values()))

    def _read(self, values: dict) -> np.ndarray:
        try:
            with np.errstate(all="ignore"):
                value = np.asarray(_Reader(values).value(self.tree))
                return value if np.iscomplexobj(value) else value.astype(float)
        except _Reject as reason:
            self._fail(reason.message, reason.hint)

    def values(self, t, traces, batch: int = 0) -> np.ndarray:
        """The value per variant from `traces` (signal -> (samples, *batch, *shape))."""
        return self._read({node: use.value(t, traces[use.signal], batch)
                           for node, use in self.uses.items()})

    def __call__(self, t, traces, batch: int = 0) -> np.ndarray:
        """The values, nan (a variant whose value cannot be computed) as inf."""
        value = self.values(t, traces, batch)
        return np.where(np.isnan(value), np.inf, value)


_SIDES = {ast.LtE: 1.0, ast.Lt: 1.0, ast.GtE: -1.0, ast.Gt: -1.0}


class Constraint:
    """"EXPRESSION <= VALUE" (or >=): `violation(...)` is how far each variant is outside."""

    def __init__(self, text: str, signals):
        try:
            tree = _parse(text, {})
        except _Reject as reason:
            raise DiagramError(f"--subject-to '{_quote(text)}': {reason.message}",
                               hint=reason.hint) from None
        if not (isinstance(tree, ast.Compare) and len(tree.ops) == 1 and
                type(tree.ops[0]) in _SIDES):
            raise DiagramError(f"--subject-to '{_quote(text)}': expected METRIC <= VALUE or "
                               "METRIC >= VALUE", hint="e.g. --subject-to "
                                                       "'overshoot(joint.out, 1) <= 0.05'")
        self.text, self.sign = text, _SIDES[type(tree.ops[0])]
        difference = ast.BinOp(tree.left, ast.Sub(), tree.comparators[0])
        self.gap = Objective(ast.unparse(difference), signals, "--subject-to")
        self.gap.text = text

    @property
    def signals(self) -> list[str]:
        return self.gap.signals

    def violation(self, t, traces, batch: int = 0) -> np.ndarray:
        """max(0, lhs - rhs) for <=, max(0, rhs - lhs) for >=; inf where it is not a number."""
        gap = self.sign * self.gap.values(t, traces, batch)
        return np.where(np.isnan(gap), np.inf, np.maximum(gap, 0.0))

    def gap_values(self, t, traces, batch: int = 0) -> np.ndarray:
        """lhs - rhs for <=, rhs - lhs for >=: the constraint holds where it is <= 0."""
        return self.sign * self.gap.values(t, traces, batch)
