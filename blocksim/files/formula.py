"""Block expressions: the language of parameter expressions (blocksim.files.expr) over signals.

A Function's or an ODE's `Formula` (the text, with the diagram's parameters) is compiled by
its block to an `Expression` over the signals it names: the block's inputs, `t`, `x`. Signals
carry batch axes in front (block rule 9) and the language acts on their own axes: `q[0]` is `q[..., 0]`, `@` multiplies
the matrices and vectors behind the batch axes, a list stacks its items on a new axis there,
and slices `q[1:3]` are allowed. The parts that read no signal are evaluated once, when the
block is made, with every check of blocksim.files.expr; the shape of the rest is found on zeros, with every
check but finiteness, which bounds the work of each later evaluation; those evaluations check
nothing (the simulator names a signal that is not finite). The same tree gives the fused
mode's scalar code.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from numbers import Real

import numpy as np

from ..backends.emit import dot, matmul, matvec, reshaped, transpose
from ..errors import DiagramError, suggest
from .expr import (_BINARY, _KEYWORD, _TOO_DEEP, _UNARY, CONSTANTS, FUNCTIONS, MAX_DEPTH,
                   _callee, _dunder, _Evaluator, _forbid, _indices, _parse, _quote, _Reject)


class _Constants(_Evaluator):
    """Evaluates the parts of a block expression that read no signal (slices allowed)."""

    slices = True


class _Zeros(_Constants):
    """Evaluates a block expression on zeros of its signals' and constants' shapes: its shape,
    with every check but finiteness (a zero input may divide by zero), bounding its work."""

    finite = False

    def __init__(self, expression: "Expression", shapes: Mapping):
        super().__init__({name: np.zeros(shapes[name]) for name in expression.reads})
        self.constants = {node: np.zeros(expression.own[k]) for node, k in expression.slots.items()}

    def value(self, node: ast.AST, depth: int = 1):
        if node in self.constants:
            return self.constants[node]
        return super().value(node, depth)


class _Folder:
    """Splits a block expression's tree: the parts that read a signal, each node checked here,
    and the rest, constants evaluated once (numbers as written are kept as literals)."""

    def __init__(self, tree: ast.AST, signals: tuple[str, ...], parameters: Mapping):
        self.evaluator = _Constants(parameters)
        self.names = {*signals, *parameters}
        self.reading = _reading(tree, set(signals))
        self.slots: dict[ast.AST, int] = {}   # a constant part -> its index in `constants`
        self.constants: list[np.ndarray] = []
        self.literals: set[int] = set()
        self.reads: set[str] = set()

    def visit(self, node: ast.AST, depth: int = 1) -> None:
        if depth > MAX_DEPTH:
            raise _Reject(*_TOO_DEEP)
        if node not in self.reading:
            if isinstance(node, ast.Constant):
                self.literals.add(len(self.constants))
            self.slots[node] = len(self.constants)
            self.constants.append(np.asarray(self.evaluator.value(node), dtype=float))
            return
        if isinstance(node, ast.Name):
            self.reads.add(node.id.removeprefix(_KEYWORD))
            return
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            children = [node.operand]
        elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            children = [node.left, node.right]
        elif isinstance(node, ast.List):
            children = node.elts
        elif isinstance(node, ast.Subscript):
            _indices(node, slices=True)
            children = [node.value]
        elif isinstance(node, ast.Call):
            name = _callee(node, self.names)
            if name in _SIZED:
                raise _Reject(f"the arguments of {name}() must be constants, not signals",
                              "they fix the shape of its result")
            children = node.args
        elif isinstance(node, ast.Tuple):
            raise _Reject("a tuple is not allowed here; write a list [a, b]")
        else:
            _forbid(node)
        for child in children:
            self.visit(child, depth + 1)


_SIZED = ("eye", "zeros", "ones", "linspace")  # their arguments give the result's shape


def _reading(tree: ast.AST, signals: set[str]) -> set[ast.AST]:
    """The nodes of `tree` whose value depends on a signal."""
    reading: set[ast.AST] = set()
    for node in reversed(list(ast.walk(tree))):  # breadth first, reversed: children first
        if (isinstance(node, ast.Name) and node.id.removeprefix(_KEYWORD) in signals
                or any(child in reading for child in ast.iter_child_nodes(node))):
            reading.add(node)
    return reading


def _check_names(tree: ast.AST, signals: tuple[str, ...], parameters: Mapping) -> None:
    """Reject the first name, in reading order, that is no signal, parameter or constant."""
    called = {node.func for node in ast.walk(tree) if isinstance(node, ast.Call)}
    names = [node for node in ast.walk(tree) if isinstance(node, ast.Name) and node not in called]
    for node in sorted(names, key=lambda node: node.col_offset):
        name = node.id.removeprefix(_KEYWORD)
        _dunder(name)
        if name in signals or name in parameters or name in CONSTANTS:
            continue
        if name in FUNCTIONS:
            raise _Reject(f"function '{name}' needs arguments, e.g. {name}(x)")
        # names in expressions are short: 'err' is 0.5 from 'e', below difflib's usual 0.6
        raise _Reject(f"unknown name '{name}'",
                      suggest(name, [*signals, *parameters, *CONSTANTS], cutoff=0.5)
                      or f"a name is one of {', '.join(signals)}, a parameter, pi or e")


class Formula:
    """An expression parameter of a block (Function, ODE) as the file gives it, with the
    diagram's parameters; the block compiles it against its own signal names."""

    def __init__(self, text: str, parameters: Mapping):
        self.text, self.parameters = text, parameters

    def compile(self, signals, label: str) -> "Expression":
        """Parsed once, every name checked, the parts that read no signal evaluated (they are
        constants); DiagramError `label "text": what is wrong`."""
        head = f'{label} "{_quote(self.text)}"'
        signals = tuple(dict.fromkeys(signals))
        try:
            with np.errstate(all="ignore"):
                tree = _parse(self.text, {**self.parameters, **dict.fromkeys(signals)})
                _check_names(tree, signals, self.parameters)
                folder = _Folder(tree, signals, self.parameters)
                folder.visit(tree)
        except _Reject as reason:
            raise DiagramError(f"{head}: {reason.message}", hint=reason.hint) from None
        except Exception as error:  # untrusted input: whatever else fails is the diagram's error
            raise DiagramError(f"{head}: cannot be evaluated ({type(error).__name__}: {error})") from None
        return Expression(head, tree, folder.slots, folder.constants, folder.reads, folder.literals)


def formula(raw, parameters: Mapping) -> Formula | dict[str, Formula]:
    """A block's "expression" parameter: a Formula, or {name: Formula} for a mapping of them."""
    if isinstance(raw, Mapping):
        return {str(name): _formula(value, parameters) for name, value in raw.items()}
    return _formula(raw, parameters)


def _formula(raw, parameters: Mapping) -> Formula:
    """One expression string (a number is one too) as a Formula."""
    if isinstance(raw, bool) or not isinstance(raw, (str, Real)):
        shown = "null" if raw is None else str(raw).lower() if isinstance(raw, bool) else type(raw).__name__
        raise DiagramError(f"expected an expression string, got {shown}", hint='e.g. "-K @ x"')
    return Formula(str(raw), parameters)


class Expression:
    """A block's compiled expression over its signals: evaluated on arrays with batch axes in
    front, its shape found on zeros, and its scalar code for the fused mode, all from the one
    parsed tree. `reads`: the signals it names; its constants may carry batch axes (a sweep)."""

    def __init__(self, head: str, tree: ast.AST, slots: dict, constants: list, reads,
                 literals: set[int], own: list | None = None):
        self.head, self.tree, self.slots, self.constants = head, tree, slots, constants
        self.reads, self.literals = frozenset(reads), frozenset(literals)
        self.own = own or [np.shape(c) for c in constants]  # each constant's shape in one variant
        self.batch = np.broadcast_shapes(*(np.shape(c)[:np.ndim(c) - len(s)]
                                           for c, s in zip(constants, self.own)))
        self._constants = dict(enumerate(constants))
        self._run = _batched(tree, slots)

    def __call__(self, values: Mapping, shapes: Mapping, like: tuple | None = None) -> np.ndarray:
        """The value on `values` (name -> array of shape (*batch, *shapes[name])), the batch
        axes of them all in front; its own axes broadcast to `like` when given."""
        batches = {self.batch}
        for name, value in values.items():
            shape = getattr(value, "shape", ())  # t may be a float
            batches.add(shape[:len(shape) - len(shapes[name])])
        batch = batches.pop() if len(batches) == 1 else np.broadcast_shapes(*batches)
        nb = len(batch)
        leaves = dict(self._constants) if nb == 0 else {
            k: _lift(c, len(s), nb) for k, (c, s) in enumerate(zip(self.constants, self.own))}
        for name in self.reads:
            leaves[name] = _lift(values[name], len(shapes[name]), nb)
        out = self._run(leaves, nb)
        shape = batch + (out.shape[nb:] if like is None else like)
        return out if out.shape == shape else np.broadcast_to(out, shape)

    def shape(self, shapes: Mapping) -> tuple[int, ...]:
        """The value's shape for signals of `shapes`, found on zeros within the limits of every
        evaluation (so each step's work is bounded); DiagramError when the shapes do not fit."""
        try:
            with np.errstate(all="ignore"):
                return np.shape(_Zeros(self, shapes).value(self.tree))
        except _Reject as reason:
            raise DiagramError(f"{self.head}: {reason.message}", hint=reason.hint) from None

    def fused(self, e, elements: Mapping, shapes: Mapping, like: tuple | None = None):
        """The value's elements (C order) as scalar code (block rule 12) on the signals' element
        names, spread to `like` when given; None when a part has no scalar form (t, floor...)."""
        try:
            names, shape = _Fuser(self, e, elements, shapes).visit(self.tree)
        except _Unfused:
            return None
        return names if like is None else _spread(names, shape, like)

    def stacked(self, variants: list["Expression"], batch: tuple[int, ...]) -> "Expression | None":
        """One expression computing every variant (compiled from the same text) at once: the
        constants that differ stacked with batch axes `batch` in front; None when one differs
        in shape."""
        if any(v.head != self.head or v.reads != self.reads or v.own != self.own for v in variants):
            return None
        constants = []
        for k, own in enumerate(self.own):
            values = [v.constants[k] for v in variants]
            same = all(np.array_equal(value, values[0]) for value in values)
            constants.append(values[0] if same else np.stack(values).reshape(batch + own))
        return Expression(self.head, self.tree, self.slots, constants, self.reads, self.literals, self.own)


def _lift(value, own: int, nb: int) -> np.ndarray:
    """`value` (with `own` signal axes last) with exactly nb batch axes in front."""
    value = np.asarray(value)
    missing = nb - (value.ndim - own)
    return value.reshape((1,) * missing + value.shape) if missing else value


def _aligned(nb: int, *values) -> list[np.ndarray]:
    """Operands with one count of signal axes (size-1 ones put in after the batch axes), so
    numpy broadcasting pairs signal axes with signal axes and batch axes with batch axes
    (without batch axes, numpy's own broadcasting does)."""
    if nb == 0:
        return values
    most = max(v.ndim for v in values)
    return [v if v.ndim == most else v.reshape(v.shape[:nb] + (1,) * (most - v.ndim) + v.shape[nb:])
            for v in values]


def _matmul(a: np.ndarray, b: np.ndarray, nb: int) -> np.ndarray:
    """a @ b over the signal axes (matrices and vectors), the batch axes broadcast."""
    if nb == 0:
        return np.matmul(a, b)
    vector_a, vector_b = a.ndim - nb == 1, b.ndim - nb == 1
    out = np.matmul(a[..., None, :] if vector_a else a, b[..., None] if vector_b else b)
    if vector_b:
        out = out[..., 0]
    if vector_a:
        out = out[..., 0] if vector_b else out[..., 0, :]
    return out


def _diag(v: np.ndarray, nb: int) -> np.ndarray:
    """diag() over the signal axes: a vector's diagonal matrix, or a matrix's diagonal."""
    return v[..., None] * np.eye(v.shape[-1]) if v.ndim - nb == 1 else np.diagonal(v, axis1=-2, axis2=-1)


def _batched(node: ast.AST, slots: dict):
    """The numpy function of a compiled tree: f(leaves, nb), every leaf (signal name or constant
    index) with nb batch axes in front, gives the value with nb batch axes in front."""
    if node in slots:
        k = slots[node]
        return lambda leaves, nb: leaves[k]
    if isinstance(node, ast.Name):
        name = node.id.removeprefix(_KEYWORD)
        return lambda leaves, nb: leaves[name]
    if isinstance(node, ast.UnaryOp):
        f, a = _UNARY[type(node.op)], _batched(node.operand, slots)
        return lambda leaves, nb: f(a(leaves, nb))
    if isinstance(node, ast.BinOp):
        a, b = _batched(node.left, slots), _batched(node.right, slots)
        if isinstance(node.op, ast.MatMult):
            return lambda leaves, nb: _matmul(a(leaves, nb), b(leaves, nb), nb)
        f = _BINARY[type(node.op)]

        def elementwise(leaves, nb):
            x, y = a(leaves, nb), b(leaves, nb)
            return f(x, y) if x.ndim == y.ndim else f(*_aligned(nb, x, y))
        return elementwise
    if isinstance(node, ast.List):
        items = [_batched(item, slots) for item in node.elts]
        return lambda leaves, nb: np.stack(np.broadcast_arrays(*(i(leaves, nb) for i in items)), axis=nb)
    if isinstance(node, ast.Subscript):
        a, index = _batched(node.value, slots), _indices(node, slices=True)
        return lambda leaves, nb: a(leaves, nb)[(slice(None),) * nb + index]
    name, args = node.func.id, [_batched(arg, slots) for arg in node.args]  # a call: _Folder checked
    if name in ("min", "max") and len(args) == 1:
        f = np.min if name == "min" else np.max
        return lambda leaves, nb: (lambda v: f(v, axis=tuple(range(nb, v.ndim))))(args[0](leaves, nb))
    if name == "diag":
        return lambda leaves, nb: _diag(args[0](leaves, nb), nb)
    f = FUNCTIONS[name]
    return lambda leaves, nb: f(*_aligned(nb, *(arg(leaves, nb) for arg in args)))


class _Unfused(Exception):
    """A part of a block expression has no scalar form for the fused mode."""


_MATH = {**{name: f"math.{name}" for name in (
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "log10",
    "log2", "sqrt", "radians", "degrees", "atan2", "hypot")}, "abs": "abs", "min": "min", "max": "max"}
_SYMBOLS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Pow: "**", ast.Div: "/",
            ast.FloorDiv: "//", ast.Mod: "%"}


def _spread(names: list[str], shape: tuple, target: tuple) -> list[str]:
    """The elements of a value of `shape` broadcast to `target`, C order."""
    if tuple(shape) == tuple(target):
        return list(names)
    return [names[i] for i in np.broadcast_to(np.arange(len(names)).reshape(shape), target).ravel()]


def _nonzero_number(name: str) -> bool:
    """Whether an element is a number as written, other than 0."""
    try:
        return float(name) != 0.0
    except ValueError:
        return False


class _Fuser:
    """Writes a compiled tree as straight-line scalar code with the fused mode's Emitter `e`:
    each node gives its elements (C order) and its shape. Constants are read with e.param;
    numbers as written become the float's repr; names are the ones the Emitter makes."""

    def __init__(self, expression: Expression, e, elements: Mapping, shapes: Mapping):
        self.expression, self.e, self.elements, self.shapes = expression, e, elements, shapes

    def visit(self, node: ast.AST) -> tuple[list[str], tuple[int, ...]]:
        e, expression = self.e, self.expression
        k = expression.slots.get(node)
        if k is not None:
            if k in expression.literals:
                return [repr(float(expression.constants[k]))], ()
            return e.param(expression.constants[k], expression.own[k]), expression.own[k]
        if isinstance(node, ast.Name):
            name = node.id.removeprefix(_KEYWORD)
            return list(self.elements[name]), tuple(self.shapes[name])
        if isinstance(node, ast.UnaryOp):
            names, shape = self.visit(node.operand)
            return ([e.let(f"-{n}") for n in names] if isinstance(node.op, ast.USub) else names), shape
        if isinstance(node, ast.BinOp):
            a, b = self.visit(node.left), self.visit(node.right)
            return self.matmul(a, b) if isinstance(node.op, ast.MatMult) else self.elementwise(node.op, a, b)
        if isinstance(node, ast.List):
            items = [self.visit(item) for item in node.elts]
            return [n for names, _ in items for n in names], (len(items),) + items[0][1]
        if isinstance(node, ast.Subscript):
            names, shape = self.visit(node.value)
            picked = np.arange(len(names)).reshape(shape)[_indices(node, slices=True)]
            return [names[i] for i in picked.ravel()], picked.shape
        return self.call(node.func.id, [self.visit(arg) for arg in node.args])

    def elementwise(self, op: ast.operator, a, b):
        """a op b element by element; a division by zero fails the variant (the numpy loop then
        says where) instead of raising in compiled code."""
        shape = np.broadcast_shapes(a[1], b[1])
        pairs = list(zip(_spread(*a, shape), _spread(*b, shape)))
        symbol = _SYMBOLS[type(op)]
        if symbol not in ("/", "//", "%"):
            return [self.e.let(f"{x} {symbol} {y}") for x, y in pairs], shape
        for y in dict.fromkeys(y for _, y in pairs if not _nonzero_number(y)):
            self.e.check(f"{y} == 0.0")
        return [self.e.let(f"{x} {symbol} {y}" if _nonzero_number(y) else
                           f"({x} {symbol} {y} if {y} != 0.0 else math.nan)") for x, y in pairs], shape

    def matmul(self, a, b):
        (A, sa), (B, sb) = a, b
        if len(sa) == 1 and len(sb) == 1:
            return [self.e.let(dot(A, B))], ()
        if len(sb) == 1:
            return matvec(self.e, reshaped(A, sa), B), sa[:1]
        if len(sa) == 1:
            return matvec(self.e, transpose(reshaped(B, sb)), A), sb[1:]
        return [n for row in matmul(self.e, reshaped(A, sa), reshaped(B, sb)) for n in row], (sa[0], sb[1])

    def call(self, name: str, args: list):
        if name in ("min", "max") and len(args) == 1:
            names = args[0][0]
            return [names[0] if len(names) == 1 else self.e.let(f"{name}({', '.join(names)})")], ()
        if name == "diag":
            names, shape = args[0]
            if len(shape) == 2:
                return names[::shape[1] + 1][:min(shape)], (min(shape),)
            n = len(names)
            return [names[i] if i == j else "0.0" for i in range(n) for j in range(n)], (n, n)
        if name not in _MATH:  # floor, ceil, round: numba's give integers
            raise _Unfused
        shape = np.broadcast_shapes(*(s for _, s in args))
        columns = zip(*(_spread(names, s, shape) for names, s in args))
        return [self.e.let(f"{_MATH[name]}({', '.join(column)})") for column in columns], shape
