"""The generated module's Python subset, and the types of its functions' variables.

The subset is what blocksim.backends.fused writes: scalars of three types (float64, int64,
bool; a variable assigned two takes the wider, as in numba), arrays of them (the arguments,
the module's np.array constants, and np.empty/np.zeros in a function), `for ... in
range(...)` with a literal step, if/else, break, continue, return, Python's operators, and,
or and a if c else b, min, max, abs, float, int, len, math's functions, a.any() and lanes'
sin4/cos4. blocksim.backends.lowering translates it to LLVM IR.
"""

from __future__ import annotations

import ast
import functools
import math
from dataclasses import dataclass

import numpy as np

F8, I8, B1 = "f8", "i8", "b1"
DTYPES = {np.dtype(np.float64): F8, np.dtype(np.int64): I8, np.dtype(np.bool_): B1}
NAMES = {"float64": F8, "int64": I8, "bool_": B1}
CONSTANTS = {"math.pi": math.pi, "math.e": math.e, "math.inf": math.inf, "np.pi": math.pi,
             "np.inf": math.inf}
INTRINSICS = {"sin": 1, "cos": 1, "sqrt": 1, "exp": 1, "log": 1, "fabs": 1, "copysign": 2}
LIBM = {"tan": 1, "asin": 1, "acos": 1, "atan": 1, "sinh": 1, "cosh": 1, "tanh": 1,
        "log10": 1, "log1p": 1, "expm1": 1, "atan2": 2, "hypot": 2}


class Unsupported(Exception):
    """A construct outside the subset: numba compiles the module instead."""


@dataclass(frozen=True)
class Array:
    dtype: str
    ndim: int


def kind(value):
    """The type a Python value is compiled as; TypeError for what the subset has not."""
    if isinstance(value, np.ndarray):
        if value.dtype not in DTYPES or not value.flags.c_contiguous:
            raise TypeError(f"an array of {value.dtype} (C-contiguous: "
                            f"{value.flags.c_contiguous})")
        return Array(DTYPES[value.dtype], value.ndim)
    if isinstance(value, (bool, np.bool_)):
        return B1
    if isinstance(value, (int, np.integer)):
        return I8
    if isinstance(value, (float, np.floating)):
        return F8
    raise TypeError(f"a value of type {type(value).__name__}")


def unify(a, b):
    """The type of a variable given values of types a and b."""
    if a is None or a == b:
        return b
    if {a, b} == {I8, B1}:
        return I8
    if {a, b} <= {F8, I8, B1}:
        return F8
    raise Unsupported(f"a variable of types {a} and {b}")


class Source:
    """A generated module: its functions and its constants, checked against the subset."""

    ALLOWED = (ast.Assign, ast.AugAssign, ast.For, ast.If, ast.Break, ast.Continue,
               ast.Return, ast.Pass, ast.Expr, ast.Name, ast.Constant, ast.Attribute,
               ast.Subscript, ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp,
               ast.Call, ast.Tuple, ast.keyword, ast.expr_context, ast.operator, ast.unaryop,
               ast.cmpop, ast.boolop, ast.arguments, ast.arg, ast.FunctionDef)

    def __init__(self, text: str):
        tree = ast.parse(text)
        self.functions, self.constants, self.typings = {}, {}, {}
        for node in tree.body:
            if isinstance(node, ast.FunctionDef):
                self.functions[node.name] = node
                for inner in ast.walk(node):
                    if not isinstance(inner, self.ALLOWED) or getattr(inner, "orelse", None) \
                            and isinstance(inner, ast.For):
                        raise Unsupported(f"{type(inner).__name__} in {node.name}()")
            elif isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
                self.constants[node.targets[0].id] = _constant(node.targets[0].id, node.value)
            elif not isinstance(node, (ast.Import, ast.ImportFrom, ast.Expr)):
                raise Unsupported(f"a module statement {type(node).__name__}")

    def typeof_constant(self, name: str):
        value = self.constants[name]
        if isinstance(value, np.ndarray):
            return Array(DTYPES[value.dtype], value.ndim)
        return kind(value)


def _constant(name: str, node):
    """A module constant: a literal bool, int or float, or np.array of a literal list."""
    array = isinstance(node, ast.Call) and ast.unparse(node.func) == "np.array"
    try:
        value = np.array(ast.literal_eval(node.args[0])) if array else ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, IndexError):
        raise Unsupported(f"the constant {name}") from None
    if array and value.dtype not in DTYPES or not array and not isinstance(
            value, (bool, int, float)):
        raise Unsupported(f"the constant {name}")
    return value


class Typing:
    """The types of a function's variables when called with `signature`: every assignment
    applied until nothing changes; and the type it returns (None: nothing)."""

    def __init__(self, source: Source, name: str, signature: tuple):
        self.source, self.function = source, source.functions[name]
        self.types = dict(zip((a.arg for a in self.function.args.args), signature))
        self.returns = None
        for _ in range(20):
            before = (dict(self.types), self.returns)
            self._block(self.function.body)
            if (self.types, self.returns) == before:
                return
        raise Unsupported(f"the types of {name}() do not settle")

    def _block(self, body):
        for node in body:
            if isinstance(node, ast.Assign):
                self._assign(node.targets, node.value)
            elif isinstance(node, ast.AugAssign):
                self._assign([node.target], ast.BinOp(node.target, node.op, node.value))
            elif isinstance(node, ast.For):
                self._set(node.target.id, I8)
                self._block(node.body)
            elif isinstance(node, ast.If):
                self._block(node.body)
                self._block(node.orelse)
            elif isinstance(node, ast.Return) and node.value is not None:
                type_ = self.of(node.value)
                if type_ is not None:
                    self.returns = unify(self.returns, type_)

    def _assign(self, targets, value):
        if len(targets) != 1:
            raise Unsupported("a chained assignment")
        target, = targets
        if isinstance(target, ast.Name):
            type_ = self.of(value)
            if type_ is not None:
                self._set(target.id, type_)
        elif isinstance(target, ast.Tuple):
            for name in target.elts:  # sin4/cos4
                self._set(name.id, F8)

    def _set(self, name: str, type_):
        old = self.types.get(name)
        if isinstance(type_, Array) or isinstance(old, Array):
            if old not in (None, type_):
                raise Unsupported(f"the array variable {name} changes type")
            self.types[name] = type_
        else:
            self.types[name] = unify(old, type_)

    def of(self, node):
        """The expression's type; None while a name it reads has none yet."""
        try:
            return self.type_of(node)
        except KeyError:
            return None

    def type_of(self, node):
        """The expression's type (KeyError: a name without one)."""
        if isinstance(node, ast.Constant):
            return kind(node.value) if isinstance(node.value, (bool, int, float)) else \
                _unsupported(node)
        if isinstance(node, ast.Name):
            return self.types[node.id] if node.id in self.types else \
                self.source.typeof_constant(node.id)
        if isinstance(node, ast.Attribute):
            return F8 if ast.unparse(node) in CONSTANTS else _unsupported(node)
        if isinstance(node, ast.Subscript):
            if isinstance(node.value, ast.Attribute) and node.value.attr == "shape":
                return I8
            array = self.type_of(node.value)
            return array.dtype if isinstance(array, Array) else _unsupported(node)
        if isinstance(node, ast.BinOp):
            a, b = self.type_of(node.left), self.type_of(node.right)
            if isinstance(node.op, ast.Div):
                return F8
            if isinstance(node.op, (ast.BitAnd, ast.BitOr, ast.BitXor)):
                return B1 if a == b == B1 else I8 if F8 not in (a, b) else _unsupported(node)
            return F8 if F8 in (a, b) else I8
        if isinstance(node, ast.UnaryOp):
            a = self.type_of(node.operand)
            return B1 if isinstance(node.op, ast.Not) else I8 if a == B1 else a
        if isinstance(node, (ast.BoolOp, ast.Compare)):
            return B1
        if isinstance(node, ast.IfExp):
            return unify(self.type_of(node.body), self.type_of(node.orelse))
        if isinstance(node, ast.Call):
            return self._call(node)
        return _unsupported(node)

    def _call(self, node):
        name, args = ast.unparse(node.func), node.args
        short = name.removeprefix("math.")
        if name in ("min", "max"):
            return functools.reduce(unify, [self.type_of(a) for a in args])
        if name == "abs":
            return self.type_of(args[0])
        if name in ("math.isfinite", "math.isnan", "math.isinf", "bool") or \
                name.endswith(".any"):
            return B1
        if name in ("math.floor", "math.ceil", "int", "len"):
            return I8
        if name == "float" or name.startswith("math.") and short in INTRINSICS | LIBM:
            return F8
        if name in ("np.empty", "np.zeros"):
            shape = args[0]
            dtype = next((NAMES[k.value.attr] for k in node.keywords if k.arg == "dtype"), F8)
            return Array(dtype, len(shape.elts) if isinstance(shape, ast.Tuple) else 1)
        if name in self.source.functions:
            return typing(self.source, name, tuple(self.type_of(a) for a in args)).returns
        return _unsupported(node)


def typing(source: Source, name: str, signature: tuple) -> Typing:
    """The Typing of `name` for `signature`, found once a source."""
    key = (name, signature)
    if key not in source.typings:
        source.typings[key] = Typing(source, name, signature)
    return source.typings[key]


def _unsupported(node):
    raise Unsupported(f"{ast.unparse(node)}")
