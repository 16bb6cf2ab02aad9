"""The generated module's Python subset: its forms, its types and its constants.

The subset is what blocksim.backends.fused writes: scalars of three types (float64, int64,
bool; a variable assigned two takes the wider, as in numba), arrays of them (the arguments,
the module's np.array constants, and np.empty/np.zeros in a function), `for ... in
range(...)` with a literal step, if/else, break, continue, return, Python's operators, and,
or and a if c else b, min, max, abs, float, int, len, math's functions, math's and numpy's
constants (pi, e, inf, nan), a.any() and lanes' sin4/cos4. blocksim.backends.lowering
translates it to LLVM IR. What is outside it is Unsupported before any code is made: by its
form here (Source, _Check), or by its types (blocksim.backends.inference.Typing), where
Python's result would not be what the machine code computes (~ of a bool, int ** a computed
int, and/or of values that are not bools, a float index).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass

import numpy as np

F8, I8, B1 = "f8", "i8", "b1"
DTYPES = {np.dtype(np.float64): F8, np.dtype(np.int64): I8, np.dtype(np.bool_): B1}
NAMES = {"float64": F8, "int64": I8, "bool_": B1}
CONSTANTS = {"math.pi": math.pi, "math.e": math.e, "math.tau": math.tau, "math.inf": math.inf,
             "math.nan": math.nan, "np.pi": math.pi, "np.e": math.e, "np.inf": math.inf,
             "np.nan": math.nan}
INTRINSICS = {"sin": 1, "cos": 1, "sqrt": 1, "exp": 1, "log": 1, "fabs": 1, "copysign": 2}
LIBM = {"tan": 1, "asin": 1, "acos": 1, "atan": 1, "sinh": 1, "cosh": 1, "tanh": 1,
        "log10": 1, "log1p": 1, "expm1": 1, "atan2": 2, "hypot": 2}


OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow, ast.BitAnd,
             ast.BitOr, ast.BitXor)
SIGNS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
FAULTS = {1: (IndexError, "index out of bounds"),  # the status word's bits, as the compiled
          2: (ValueError, "negative dimensions")}  # code sets them and its caller raises


class Unsupported(Exception):
    """A construct outside the subset, found before any code is made: numba compiles the
    module instead, or the numpy engine runs the diagram (blocksim.backends.modules)."""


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
    """A generated module: its functions and its constants, checked against the subset (what
    does not depend on the arguments' types; inference.Typing checks the rest)."""

    def __init__(self, text: str):
        try:
            tree = ast.parse(text)
            compile(tree, "<generated>", "exec")  # what CPython's compiler refuses too
        except SyntaxError as error:
            raise Unsupported(f"{error.msg} (line {error.lineno})") from None
        self.functions, self.constants, self.typings = {}, {}, {}
        for node in tree.body:
            if isinstance(node, ast.FunctionDef):
                self.functions[node.name] = node
            elif isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
                self.constants[node.targets[0].id] = _constant(node.targets[0].id, node.value)
            elif not isinstance(node, (ast.Import, ast.ImportFrom, ast.Expr)):
                raise Unsupported(f"a module statement {type(node).__name__}")
        for node in self.functions.values():
            _Check(node).body(node.body)

    def typeof_constant(self, name: str):
        value = self.constants[name]
        if isinstance(value, np.ndarray):
            return Array(DTYPES[value.dtype], value.ndim)
        return kind(value)


class _Check:
    """The statements and expressions of one function against the subset, by their form."""

    STATEMENTS = (ast.Assign, ast.AugAssign, ast.For, ast.If, ast.Break, ast.Continue,
                  ast.Return, ast.Pass, ast.Expr)
    EXPRESSIONS = (ast.Name, ast.Constant, ast.Attribute, ast.Subscript, ast.BinOp,
                   ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp, ast.Call, ast.Tuple)

    def __init__(self, function: ast.FunctionDef):
        self.name = function.name
        arguments = function.args
        if (arguments.vararg or arguments.kwarg or arguments.kwonlyargs or arguments.defaults
                or arguments.posonlyargs):
            raise Unsupported(f"the arguments of {self.name}(): positional ones only")

    def refuse(self, node, what: str | None = None):
        raise Unsupported(f"{what or type(node).__name__} in {self.name}()")

    def body(self, statements):
        for node in statements:
            if isinstance(node, ast.FunctionDef):
                self.refuse(node, f"a def {node.name}")
            if not isinstance(node, self.STATEMENTS):
                self.refuse(node)
            if isinstance(node, ast.Assign):
                if len(node.targets) != 1:
                    self.refuse(node, "a chained assignment")
                self.target(node.targets[0])
                self.expression(node.value)
            elif isinstance(node, ast.AugAssign):
                self.target(node.target)
                self.operator(node.op)
                self.expression(node.value)
            elif isinstance(node, ast.For):
                self.loop(node)
                self.body(node.body)
            elif isinstance(node, ast.If):
                self.expression(node.test)
                self.body(node.body)
                self.body(node.orelse)
            elif isinstance(node, ast.Return) and node.value is not None:
                self.expression(node.value)
            elif isinstance(node, ast.Expr):
                self.expression(node.value, docstring=True)

    def target(self, node):
        if isinstance(node, ast.Tuple):
            if not all(isinstance(e, ast.Name) for e in node.elts):
                self.refuse(node, f"the target {ast.unparse(node)}")
        elif isinstance(node, ast.Subscript):
            if not isinstance(node.value, ast.Name):
                self.refuse(node, f"the target {ast.unparse(node)}")
            self.expression(node)
        elif not isinstance(node, ast.Name):
            self.refuse(node, f"the target {ast.unparse(node)}")

    def loop(self, node: ast.For):
        call = node.iter
        if node.orelse:
            self.refuse(node)
        if not isinstance(node.target, ast.Name):
            self.refuse(node, f"the loop variable {ast.unparse(node.target)}")
        if not (isinstance(call, ast.Call) and ast.unparse(call.func) == "range"
                and 1 <= len(call.args) <= 3 and not call.keywords):
            self.refuse(node, f"for over {ast.unparse(call)}")
        if len(call.args) == 3 and literal_int(call.args[2]) in (None, 0):
            self.refuse(node, f"the step {ast.unparse(call.args[2])} (a literal int, not 0)")
        for argument in call.args:
            self.expression(argument)

    def operator(self, op):
        if not isinstance(op, OPERATORS):
            raise Unsupported(f"the operator {type(op).__name__} in {self.name}()")

    def expression(self, node, docstring: bool = False):
        if not isinstance(node, self.EXPRESSIONS):
            self.refuse(node)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.expr):
                self.expression(child)
            elif isinstance(child, ast.keyword):
                self.expression(child.value)
        if isinstance(node, ast.Constant) and not isinstance(node.value, (bool, int, float)):
            if not (docstring and isinstance(node.value, str)):
                self.refuse(node, f"the constant {ast.unparse(node)}")
        elif isinstance(node, ast.Constant) and isinstance(node.value, int) and not (
                -2 ** 63 <= node.value < 2 ** 63):
            self.refuse(node, f"the int {node.value} (beyond 64 bits)")
        elif isinstance(node, ast.BinOp):
            self.operator(node.op)
        elif isinstance(node, ast.Compare) and not all(isinstance(op, tuple(SIGNS))
                                                       for op in node.ops):
            self.refuse(node, f"the comparison {ast.unparse(node)}")
        elif isinstance(node, ast.Call) and any(k.arg != "dtype" for k in node.keywords):
            self.refuse(node, f"the keywords of {ast.unparse(node)}")
        elif isinstance(node, ast.Attribute) and not isinstance(node.value, ast.Name):
            self.refuse(node, f"the attribute {ast.unparse(node)}")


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


def literal_int(node) -> int | None:
    """The value of a literal int (negative ones too), else None."""
    try:
        value = ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return None
    return value if isinstance(value, int) and not isinstance(value, bool) else None
