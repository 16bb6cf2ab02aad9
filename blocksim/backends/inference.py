"""The types of a generated function's variables, as numba would infer them, for
blocksim.backends.lowering: every assignment applied until nothing changes, then every
statement checked with them, so that where Python's result would not be what the machine
code computes (blocksim.backends.subset) it is Unsupported before any code is made.
"""

from __future__ import annotations

import ast
import functools

from .subset import (B1, CONSTANTS, F8, I8, INTRINSICS, LIBM, NAMES, Array, Source, Unsupported,
                     kind, literal_int, unify)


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


def _unsupported(node):
    raise Unsupported(f"{ast.unparse(node)}")


__all__ = ["Typing", "typing"]
