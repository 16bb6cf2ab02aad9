"""The generated module's Python subset, and the types of its functions' variables.

The subset is what blocksim.backends.fused writes: scalars of three types (float64, int64,
bool; a variable assigned two takes the wider, as in numba), arrays of them (the arguments,
the module's np.array constants, and np.empty/np.zeros in a function), `for ... in
range(...)` with a literal step, if/else, break, continue, return, Python's operators, and,
or and a if c else b, min, max, abs, float, int, len, math's functions, math's and numpy's
constants (pi, e, inf, nan), a.any() and lanes' sin4/cos4. blocksim.backends.lowering translates it to LLVM IR. What is outside it is
Unsupported here, before any code is made: by its form (Source, _Check), or by its types
(Typing), where Python's result would not be what the machine code computes (~ of a bool,
int ** a computed int, and/or of values that are not bools, a float index).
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
CONSTANTS = {"math.pi": math.pi, "math.e": math.e, "math.tau": math.tau, "math.inf": math.inf,
             "math.nan": math.nan, "np.pi": math.pi, "np.e": math.e, "np.inf": math.inf,
             "np.nan": math.nan}
INTRINSICS = {"sin": 1, "cos": 1, "sqrt": 1, "exp": 1, "log": 1, "fabs": 1, "copysign": 2}
LIBM = {"tan": 1, "asin": 1, "acos": 1, "atan": 1, "sinh": 1, "cosh": 1, "tanh": 1,
        "log10": 1, "log1p": 1, "expm1": 1, "atan2": 2, "hypot": 2}


OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow, ast.BitAnd,
             ast.BitOr, ast.BitXor)
SIGNS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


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
    does not depend on the arguments' types; Typing checks the rest)."""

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


class Typing:
    """The types of a function's variables when called with `signature`: every assignment
    applied until nothing changes; the type it returns (None: nothing); then every
    statement checked with them, so that what the subset has not is Unsupported here and
    never at the lowering."""

    def __init__(self, source: Source, name: str, signature: tuple):
        self.source, self.function = source, source.functions[name]
        self.arguments = [a.arg for a in self.function.args.args]
        if len(self.arguments) != len(signature):
            raise Unsupported(f"{name}() called with {len(signature)} arguments, not "
                              f"{len(self.arguments)}")
        self.types = dict(zip(self.arguments, signature))
        self.returns, self.bare = None, False
        self.settling = True
        for _ in range(20):
            before = (dict(self.types), self.returns)
            self._block(self.function.body)
            if (self.types, self.returns) == before:
                break
        else:
            raise Unsupported(f"the types of {name}() do not settle")
        self.settling = False
        self._block(self.function.body)
        if isinstance(self.returns, Array):
            raise Unsupported(f"{name}() returns an array")
        if self.returns is not None and (self.bare or not _ends(self.function.body)):
            raise Unsupported(f"{name}() returns a value, and nothing elsewhere")

    def _block(self, body):
        for node in body:
            if isinstance(node, ast.Assign):
                self._assign(node.targets[0], node.value)
            elif isinstance(node, ast.AugAssign):
                load = (ast.Name(node.target.id, ast.Load()) if isinstance(node.target, ast.Name)
                        else node.target)
                self._assign(node.target, ast.BinOp(load, node.op, node.value))
            elif isinstance(node, ast.For):
                for argument in node.iter.args:
                    self._index(argument)
                self._set(node.target.id, I8)
                self._block(node.body)
            elif isinstance(node, ast.If):
                self._scalar(node.test)
                self._block(node.body)
                self._block(node.orelse)
            elif isinstance(node, ast.Return) and node.value is not None:
                type_ = self.of(node.value)
                if type_ is not None:
                    self.returns = unify(self.returns, type_)
            elif isinstance(node, ast.Return):
                self.bare = True
            elif isinstance(node, ast.Expr) and not isinstance(node.value, ast.Constant):
                self.of(node.value)

    def _assign(self, target, value):
        if isinstance(target, ast.Tuple):
            self._vector(target, value)
            return
        type_ = self.of(value)
        if isinstance(target, ast.Subscript):
            if target.value.id not in self.types and target.value.id in self.source.constants:
                raise Unsupported(f"a write into the module constant {target.value.id}")
            element = self.of(target)
            if element is not None and type_ is not None and not self.settling and (
                    isinstance(type_, Array) or element == I8 and type_ == F8):
                raise Unsupported(f"{ast.unparse(value)} stored into {ast.unparse(target)}, "
                                  f"an array of {element}")
            return
        if isinstance(type_, Array) and not self.settling and not (
                isinstance(value, ast.Call) and ast.unparse(value.func) in ("np.empty",
                                                                            "np.zeros")):
            raise Unsupported(f"the array {target.id} assigned {ast.unparse(value)} (np.empty "
                              f"or np.zeros only)")
        if isinstance(type_, Array) and target.id in self.arguments:
            raise Unsupported(f"the argument {target.id} assigned a new array")
        if type_ is not None:
            self._set(target.id, type_)

    def _vector(self, target, value):
        """`a, b, c, d = sin4(w, x, y, z)` (or cos4): libmvec's four-wide form."""
        from . import lanes
        name = ast.unparse(value.func) if isinstance(value, ast.Call) else None
        if (name not in ("sin4", "cos4") or len(target.elts) != lanes.WIDTH
                or len(value.args) != lanes.WIDTH):
            raise Unsupported(f"an assignment of {ast.unparse(value)} to a tuple")
        if not lanes.available():
            raise Unsupported(f"{name}(): this machine has no libmvec with AVX2")
        for argument in value.args:
            self._scalar(argument)
        for element in target.elts:
            self._set(element.id, F8)

    def _set(self, name: str, type_):
        old = self.types.get(name)
        if isinstance(type_, Array) or isinstance(old, Array):
            if old not in (None, type_):
                raise Unsupported(f"the array variable {name} changes type")
            self.types[name] = type_
        else:
            self.types[name] = unify(old, type_)

    def of(self, node):
        """The expression's type; None while the types settle and it has none yet (a name
        without one, an operation whose operands' types may still widen)."""
        if not self.settling:
            return self.type_of(node)
        try:
            return self.type_of(node)
        except (KeyError, Unsupported):
            return None

    def _scalar(self, node):
        type_ = self.of(node)
        if isinstance(type_, Array):
            raise Unsupported(f"the truth or value of the array {ast.unparse(node)}")
        return type_

    def _index(self, node):
        """An int expression: an index, a size, range()'s bounds."""
        type_ = self.of(node)
        if type_ is not None and type_ != I8 and not self.settling:
            raise Unsupported(f"{ast.unparse(node)} is a {type_}, not an int")
        return type_

    def type_of(self, node):
        """The expression's type (KeyError: a name without one while the types settle;
        Unsupported: what the subset has not)."""
        if isinstance(node, ast.Constant):
            return kind(node.value)
        if isinstance(node, ast.Name):
            return self._name(node.id)
        if isinstance(node, ast.Attribute):
            return F8 if ast.unparse(node) in CONSTANTS else _unsupported(node)
        if isinstance(node, ast.Subscript):
            return self._subscript(node)
        if isinstance(node, ast.BinOp):
            return self._binary(node)
        if isinstance(node, ast.UnaryOp):
            a = self.scalar(node.operand)
            if isinstance(node.op, ast.Not):
                return B1
            if isinstance(node.op, ast.Invert) and a != I8:
                raise Unsupported(f"{ast.unparse(node)}: ~ of a {a} (of ints only)")
            return I8 if a == B1 else a
        if isinstance(node, ast.BoolOp):
            if any(self.scalar(v) != B1 for v in node.values):
                raise Unsupported(f"{ast.unparse(node)}: and/or of values that are not bools "
                                  f"(Python's result would be an operand)")
            return B1
        if isinstance(node, ast.Compare):
            for operand in [node.left, *node.comparators]:
                self.scalar(operand)
            return B1
        if isinstance(node, ast.IfExp):
            self.scalar(node.test)
            return unify(self.scalar(node.body), self.scalar(node.orelse))
        if isinstance(node, ast.Call):
            return self._call(node)
        return _unsupported(node)

    def scalar(self, node):
        """The type of an expression that must be a scalar."""
        type_ = self.type_of(node)
        if isinstance(type_, Array):
            raise Unsupported(f"the array {ast.unparse(node)} where a scalar is wanted")
        return type_

    def _name(self, name: str):
        if name in self.types:
            return self.types[name]
        if name in self.source.constants:
            return self.source.typeof_constant(name)
        if self.settling:
            raise KeyError(name)
        raise Unsupported(f"the name {name} (no value of the subset)")

    def _subscript(self, node):
        if isinstance(node.value, ast.Attribute) and node.value.attr == "shape":
            array = self.type_of(node.value.value)
            axis = literal_int(node.slice)
            if not isinstance(array, Array) or axis is None or not -array.ndim <= axis < array.ndim:
                raise Unsupported(f"{ast.unparse(node)}: a literal axis of an array")
            return I8
        if not isinstance(node.value, ast.Name):
            raise Unsupported(f"{ast.unparse(node)}: an element of a named array only")
        array = self.type_of(node.value)
        indices = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if not isinstance(array, Array):
            raise Unsupported(f"{ast.unparse(node)}: {node.value.id} is not an array")
        if len(indices) != array.ndim:
            raise Unsupported(f"{ast.unparse(node)}: {node.value.id} has {array.ndim} axes")
        for index in indices:
            if self.scalar(index) != I8:
                raise Unsupported(f"{ast.unparse(node)}: its index {ast.unparse(index)} is not "
                                  f"an int")
        return array.dtype

    def _binary(self, node):
        a, b, op = self.scalar(node.left), self.scalar(node.right), node.op
        if isinstance(op, ast.Div):
            return F8
        if isinstance(op, (ast.BitAnd, ast.BitOr, ast.BitXor)):
            if F8 in (a, b):
                raise Unsupported(f"{ast.unparse(node)}: a bitwise operator on a float")
            return B1 if a == b == B1 else I8
        if isinstance(op, ast.Pow) and F8 not in (a, b):
            exponent = literal_int(node.right)
            if exponent is None:  # Python's type would be that of the exponent's sign
                raise Unsupported(f"{ast.unparse(node)}: an int to a power that is not a "
                                  f"literal int")
            base = literal_int(node.left)
            if exponent >= 0 and base is not None and not -2 ** 63 <= base ** min(
                    exponent, 64) < 2 ** 63:
                raise Unsupported(f"{ast.unparse(node)} is beyond 64 bits")
            return I8 if exponent >= 0 else F8
        return F8 if F8 in (a, b) else I8

    def _call(self, node):
        name, args = ast.unparse(node.func), node.args
        arity = {"abs": 1, "float": 1, "int": 1, "bool": 1, "len": 1, "math.isfinite": 1,
                 "math.isnan": 1, "math.isinf": 1, "math.floor": 1, "math.ceil": 1,
                 **{f"math.{f}": n for f, n in (INTRINSICS | LIBM).items()}}
        if name in arity and len(args) != arity[name] or name in ("min", "max") and len(
                args) < 2:
            raise Unsupported(f"{ast.unparse(node)}: {len(args)} arguments")
        if node.keywords and name not in ("np.empty", "np.zeros"):
            raise Unsupported(f"{ast.unparse(node)}: keywords")
        if name in ("min", "max"):
            return functools.reduce(unify, [self.scalar(a) for a in args])
        if name == "len":
            array = self.type_of(args[0])
            if not isinstance(array, Array) or array.ndim < 1:
                raise Unsupported(f"{ast.unparse(node)}: len of a scalar")
            return I8
        if name in arity:
            type_ = self.scalar(args[0])
            for argument in args[1:]:
                self.scalar(argument)
            if name == "abs":
                return I8 if type_ == B1 else type_
            return (B1 if name in ("math.isfinite", "math.isnan", "math.isinf", "bool") else
                    I8 if name in ("math.floor", "math.ceil", "int") else F8)
        if name.endswith(".any") and isinstance(node.func, ast.Attribute) and not args:
            array = self.type_of(node.func.value)
            if not isinstance(array, Array) or array.ndim != 1:
                raise Unsupported(f"{ast.unparse(node)}: any() of an array of one axis only")
            return B1
        if name in ("np.empty", "np.zeros") and len(args) == 1:
            shape = args[0]
            sizes = shape.elts if isinstance(shape, ast.Tuple) else [shape]
            for size in sizes:
                if self.scalar(size) != I8:
                    raise Unsupported(f"{ast.unparse(node)}: a size not an int")
            dtypes = [k.value for k in node.keywords]
            if dtypes and not (isinstance(dtypes[0], ast.Attribute) and
                               ast.unparse(dtypes[0]).removeprefix("np.") in NAMES):
                raise Unsupported(f"{ast.unparse(node)}: dtype float64, int64 or bool_ only")
            dtype = NAMES[dtypes[0].attr] if dtypes else F8
            return Array(dtype, len(sizes))
        if name in self.source.functions:
            signature = []
            for argument in args:
                type_ = self.type_of(argument)
                if isinstance(type_, Array) and not (isinstance(argument, ast.Name) and
                                                     argument.id in self.types):
                    raise Unsupported(f"{ast.unparse(node)}: an array argument that is not a "
                                      f"variable (a module constant is read-only)")
                signature.append(type_)
            return typing(self.source, name, tuple(signature)).returns
        return _unsupported(node)


def typing(source: Source, name: str, signature: tuple) -> Typing:
    """The Typing of `name` for `signature`, found once a source."""
    key = (name, signature)
    if key not in source.typings:
        source.typings[key] = None  # under way: a call of itself is recursion
        try:
            source.typings[key] = Typing(source, name, signature)
        except BaseException:
            del source.typings[key]
            raise
    if source.typings[key] is None:
        raise Unsupported(f"{name}() calls itself")
    return source.typings[key]


def _ends(body) -> bool:
    """Whether every way through `body` ends in a return."""
    last = body[-1] if body else None
    return isinstance(last, ast.Return) or isinstance(last, ast.If) and _ends(last.body) \
        and _ends(last.orelse)


def literal_int(node) -> int | None:
    """The value of a literal int (negative ones too), else None."""
    try:
        value = ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return None
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _unsupported(node):
    raise Unsupported(f"{ast.unparse(node)}")
