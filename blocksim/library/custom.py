"""Blocks of your own, written in the diagram file: Function (memoryless) and ODE (a state).

Their math is expressions in the restricted language of the parameters (blocksim.files.expr),
extended with the block's signals: its inputs by name, `t`, and `x` (ODE). The file layer
hands each expression over as a Formula (the text with the diagram's parameters); the block
compiles it once, here, against its signal names, and from then on evaluates it on arrays
with batch axes, finds its shape, stacks its constants for a sweep and writes its fused code.
"""

from __future__ import annotations

import copy
import re

import numpy as np

from ..errors import DiagramError, ParameterError, ShapeError, suggest
from ..framework.block import MAX_PORTS, Block, Param, Port
from .linear import signal_shape

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
OWN = {"t": "the time", "x": "the state"}  # signals a block's expressions have of their own
MISFIT = ("dx/dt must have one entry per component of x0, e.g. [x[1], -wn**2 * x[0]], or "
          "give x0 the shape of dx/dt")


def _names(param: str, names, taken: tuple[str, ...]) -> tuple[str, ...]:
    """Port names as the file lists them: identifiers, each once, none of `taken`."""
    if isinstance(names, str) or not isinstance(names, (list, tuple)):
        raise ParameterError(param, f"{param} must be a list of names, e.g. [q, e]")
    if len(names) > MAX_PORTS:
        raise ParameterError(param, f"{len(names)} names are too many (at most {MAX_PORTS})")
    for name in names:
        if not isinstance(name, str) or not NAME.fullmatch(name) or name.startswith("__"):
            raise ParameterError(param, f"{param}: '{name}' is not a name",
                                 hint="a name is letters, digits and _, not starting with a digit or __")
        if name in taken:
            raise ParameterError(param, f"{param}: '{name}' is taken: it names {OWN[name]}")
    if len(set(names)) < len(names):
        twice = next(name for name in names if names.count(name) > 1)
        raise ParameterError(param, f"{param}: '{twice}' is named twice")
    return tuple(names)


def _compiled(param: str, label: str, formula, signals):
    """The Formula compiled against the block's signals; ParameterError naming `param`."""
    if isinstance(formula, dict):
        raise ParameterError(param, f"{label} must be one expression, not a mapping")
    if not hasattr(formula, "compile"):
        raise ParameterError(param, f"{label} must be an expression (a blocksim.files.formula.Formula, "
                                    f"as the diagram file gives it), not {type(formula).__name__}")
    try:
        return formula.compile(signals, label)
    except DiagramError as error:
        raise ParameterError(param, error.message, hint=error.hint) from None


def _shape(expression, shapes, ports, param: str):
    """The expression's shape for these signal shapes. When they do not fit: a ShapeError on
    the first of `ports` it reads, or, reading none (found when the block is made), a
    ParameterError naming `param`."""
    try:
        return expression.shape(shapes)
    except DiagramError as error:
        port = next((p.name for p in ports if p.name in expression.reads), None)
        if port is None:
            raise ParameterError(param, error.message, hint=error.hint) from None
        raise ShapeError(port, error.message, hint=error.hint) from None


class Function(Block):
    """out = f(inputs, t): memoryless; one expression, or one per named output.

    Ports: the names in `inputs` -> out, or the names in `outputs` (direct feedthrough).
    """

    params = (Param("inputs", "names of the input ports, e.g. [qd_dot, e]", (), kind="any"),
              Param("expr", "the output 'out' as an expression of the inputs, t and the "
                            "parameters, e.g. \"qd_dot + lam * e\"", None, kind="expression"),
              Param("outputs", "named outputs instead of expr: {name: expression, ...}", None,
                    kind="expression"),
              Param("shape", "the shape out must have, e.g. [2], checked when the diagram is "
                             "built; with outputs, {name: shape, ...}", None, kind="any"))
    equation = "out = expr(inputs, t), or out_k = outputs[k](inputs, t)"

    def __init__(self, inputs=(), expr=None, outputs=None, shape=None):
        names = _names("inputs", inputs, ("t",))
        if (expr is None) == (outputs is None):
            raise ParameterError("expr", "give expr (one output 'out') or outputs (named "
                                         "outputs), one of the two",
                                 hint='e.g. expr: "qd_dot + lam * e"')
        if outputs is not None and not isinstance(outputs, dict):
            raise ParameterError("outputs", "outputs must be a mapping of names to expressions",
                                 hint='e.g. outputs: {u: "-K @ x"}')
        given = {"out": ("expr", "expr", expr)} if outputs is None else {
            name: ("outputs", f"outputs.{name}", f) for name, f in outputs.items()}
        _names("outputs", list(given), ())
        signals = (*names, "t")
        self.expressions = {name: _compiled(param, label, f, signals)
                            for name, (param, label, f) in given.items()}
        self.declared = _declared(shape, list(given), outputs is None)
        for name, (param, _, _) in given.items():
            if not self.expressions[name].reads & set(names):
                self._check(name, _shape(self.expressions[name], {"t": ()}, (), param))
        self.inputs = tuple(Port(name) for name in names)
        self.outputs = tuple(Port(name) for name in given)

    def _check(self, name: str, shape: tuple, ports=()) -> tuple:
        """`shape`, the one output `name` has, when it is the one declared; else a ShapeError
        on the first of `ports` the expression reads, or reading none, a ParameterError."""
        declared, expression = self.declared.get(name), self.expressions[name]
        if declared is None or tuple(shape) == declared:
            return shape
        key, fix = (("shape", f"shape: {list(shape)}") if name == "out" else
                    (f"shape.{name}", f"shape: {{{name}: {list(shape)}}}"))
        message = f"{expression.head} has shape {tuple(shape)}; {key} declares {declared}"
        hint = f"write the expression so that it has shape {declared}, or declare {fix}"
        port = next((p.name for p in ports if p.name in expression.reads), None)
        if port is None:
            raise ParameterError("shape", message, hint=hint)
        raise ShapeError(port, message, hint=hint)

    def shapes(self, inputs):
        shapes = {**inputs, "t": ()}
        return {name: self._check(name, _shape(expression, shapes, self.inputs, "outputs"),
                                  self.inputs)
                for name, expression in self.expressions.items()}

    def output(self, t, x, u, sig):
        values, shapes = {**u, "t": t}, {**sig.inputs, "t": ()}
        return {name: expression(values, shapes) for name, expression in self.expressions.items()}

    def fused(self, e, x, u, sig):
        out = {name: expression.fused(e, {**u, "t": ["t"]}, {**sig.inputs, "t": ()})
               for name, expression in self.expressions.items()}
        return None if None in out.values() else out

    def batched(self, variants, batch):
        """The expressions' constants stacked over the batch axes (a swept parameter)."""
        stacked = {name: expression.stacked([v.expressions[name] for v in variants], batch)
                   for name, expression in self.expressions.items()}
        if None in stacked.values():
            return None
        block = copy.copy(self)
        block.expressions = stacked
        return block

    def label(self):
        return "$f(u)$"


def _declared(shape, names: list[str], single: bool) -> dict[str, tuple]:
    """A Function's `shape` parameter as {output: shape}: one shape for `out`, or a mapping
    for named outputs."""
    if shape is None:
        return {}
    if single:
        return {"out": signal_shape(shape)}
    if not isinstance(shape, dict):
        raise ParameterError("shape", "with outputs, shape must be a mapping of output names to "
                                      "shapes", hint="e.g. shape: {u: [2]}")
    unknown = next((name for name in shape if name not in names), None)
    if unknown is not None:
        raise ParameterError("shape", f"shape: '{unknown}' is not one of the outputs",
                             hint=suggest(unknown, names) or f"outputs: {', '.join(names)}")
    return {name: signal_shape(value, f"shape.{name}") for name, value in shape.items()}


class ODE(Block):
    """dx/dt = dxdt(t, x, inputs), out = output(t, x, inputs): a state of x0's shape.

    Ports: the names in `inputs` -> out (no direct feedthrough unless `output` reads an input).
    """

    params = (Param("inputs", "names of the input ports, e.g. [u]", (), kind="any"),
              Param("x0", "initial state; its shape is the state's"),
              Param("dxdt", "dx/dt as an expression of t, x, the inputs and the parameters, "
                            "e.g. \"(u - x) / tau\"", kind="expression"),
              Param("output", "the output 'out' as an expression of t, x (and the inputs)", "x",
                    kind="expression"))
    equation = "dx/dt = dxdt(t, x, inputs), x(0) = x0, out = output(t, x, inputs)"

    def __init__(self, x0, dxdt, inputs=(), output="x"):
        names = _names("inputs", inputs, ("t", "x"))
        self.x0 = np.asarray(x0, dtype=float)
        self.shape = self.x0.shape  # of the state; x0 has batch axes in front when batched
        if self.x0.size == 0 or self.x0.ndim > 2:
            raise ParameterError("x0", f"x0 must be a scalar, a vector or a matrix, not an array "
                                       f"of shape {self.shape}")
        signals = (*names, "t", "x")
        own = {"t": (), "x": self.shape}
        self.dxdt = _compiled("dxdt", "dxdt", dxdt, signals)
        self.out = None if output == "x" else _compiled("output", "output", output, signals)
        feedthrough = self.out is not None and bool(self.out.reads & set(names))
        if not self.dxdt.reads & set(names):
            misfit = self._misfit(_shape(self.dxdt, own, (), "dxdt"))
            if misfit:
                raise ParameterError("dxdt", misfit, hint=MISFIT)
        if self.out is not None and not feedthrough:
            _shape(self.out, own, (), "output")
        self.inputs = tuple(Port(name) for name in names)
        self.outputs = (Port("out", feedthrough=feedthrough),)

    def _misfit(self, shape) -> str | None:
        """Why dx/dt of `shape` does not fit the state (it must have x0's shape), or None: a
        scalar rate for a vector state would silently drive every component alike."""
        if tuple(shape) == self.shape:
            return None
        return f"{self.dxdt.head} has shape {shape}; the state (x0) has shape {self.shape}"

    def initial_state(self):
        return self.x0.reshape(self.x0.shape[:self.x0.ndim - len(self.shape)] + (-1,))

    def _signals(self, t, x, u, sig):
        state = x.reshape(x.shape[:-1] + self.shape)
        return {**u, "t": t, "x": state}, {**sig.inputs, "t": (), "x": self.shape}

    def shapes(self, inputs):
        shapes = {**inputs, "t": (), "x": self.shape}
        if len(inputs) == len(self.inputs):  # all given: dx/dt can be checked
            misfit = self._misfit(_shape(self.dxdt, shapes, self.inputs, "dxdt"))
            if misfit:
                port = next(p.name for p in self.inputs if p.name in self.dxdt.reads)
                raise ShapeError(port, misfit, hint=MISFIT)
        if self.out is None:
            return {"out": self.shape}
        return {"out": _shape(self.out, shapes, self.inputs, "output")}

    def output(self, t, x, u, sig):
        values, shapes = self._signals(t, x, u, sig)
        return {"out": values["x"] if self.out is None else self.out(values, shapes)}

    def derivative(self, t, x, u, sig):
        values, shapes = self._signals(t, x, u, sig)
        rate = self.dxdt(values, shapes, like=self.shape)
        return rate.reshape(rate.shape[:rate.ndim - len(self.shape)] + (-1,))

    def fused(self, e, x, u, sig):
        if self.out is None:
            return {"out": x}
        out = self.out.fused(e, {**u, "t": ["t"], "x": x}, {**sig.inputs, "t": (), "x": self.shape})
        return None if out is None else {"out": out}

    def fused_derivative(self, e, x, u, sig):
        return self.dxdt.fused(e, {**u, "t": ["t"], "x": x}, {**sig.inputs, "t": (), "x": self.shape},
                               like=self.shape)

    def batched(self, variants, batch):
        """The initial states and the expressions' constants stacked over the batch axes."""
        dxdt = self.dxdt.stacked([v.dxdt for v in variants], batch)
        out = None if self.out is None else self.out.stacked([v.out for v in variants], batch)
        if dxdt is None or (self.out is not None and out is None):
            return None
        block = copy.copy(self)
        block.x0 = np.stack([v.x0 for v in variants]).reshape(batch + self.shape)
        block.dxdt, block.out = dxdt, out
        return block

    def label(self):
        return "$\\dot{x} = f$"
