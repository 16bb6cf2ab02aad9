"""The restricted evaluator for parameter expressions, and block expressions, in diagram files.

Diagram files are untrusted input, so an expression never reaches `eval`: `ast.parse(text,
mode="eval")` gives a tree that a small interpreter walks over float64 values, knowing only the
nodes below. Length, nesting, array sizes and total work are bounded, so an expression cannot
run code, hang, or fail with anything but DiagramError.

Allowed: int and float literals; names of earlier parameters (they shadow CONSTANTS); lists
`[a, b]` and lists of lists (2 dimensions at most); unary `+ -`; binary `+ - * / // % **`
(elementwise, numpy broadcasting) and `@`; whole-number literal indices `q0[1]`, `M[0, 1]`;
positional calls of FUNCTIONS, where a tuple may be a shape, `zeros((2, 3))`. Anything else
(attributes, other calls, keywords, strings, comparisons, and/or, if/else, lambda, :=, `__`
names...) is rejected. Every intermediate value must be finite: overflow, division by zero and
domain errors (sqrt(-1), log(0)) are errors that quote the subexpression.

FUNCTIONS:
    sin cos tan asin acos atan sinh cosh tanh exp log log10 log2 sqrt abs floor ceil round
    radians degrees: elementwise, one argument (log is natural, round halves to even)
    atan2(y, x), hypot(x, y): elementwise
    min(v), max(v): of the elements of v; min(a, b, ...), max(a, b, ...): elementwise
    eye(n), eye(n, m); zeros(n), zeros(n, m), zeros((n, m)); ones likewise
    diag(v): the matrix with diagonal v; diag(M): the diagonal of M
    linspace(start, stop, n): n evenly spaced numbers

Block expressions (blocksim.files.formula) are this language over signals too.
"""

from __future__ import annotations

import ast
import inspect
import io
import keyword
import math
import tokenize
from collections.abc import Mapping
from functools import reduce
from numbers import Real
from types import MappingProxyType

import numpy as np

from ..errors import DiagramError, suggest

MAX_LENGTH = 10_000   # characters of one expression
MAX_DEPTH = 100       # levels of its syntax tree
MAX_ELEMENTS = 10**6  # elements of any array
MAX_WORK = 10**7      # element operations of one evaluation

CONSTANTS = MappingProxyType({"pi": math.pi, "e": math.e})

_ALLOWED = ("an expression may use numbers, earlier parameters, pi, e, + - * / // % ** @, "
            "lists [a, b], indices q0[1] and the functions in blocksim.files.expr.FUNCTIONS")
_NOT_FINITE = "overflow, division by zero and math domain errors such as sqrt(-1) or log(0) are not allowed"
_KEYWORD = "_kw_"      # prefix of a parameter named like a Python keyword, while parsed
_TOO_LARGE = "a number is too large (limit about 1.8e308)"
_TOO_DEEP = (f"nested too deeply (limit {MAX_DEPTH} levels)", "split it into several parameters")


class _Reject(Exception):
    """Why an expression or value is rejected; `evaluate` puts the quoted expression in front."""

    def __init__(self, message: str, hint: str | None = None):
        super().__init__(message)
        self.message, self.hint = message, hint


def _quote(text: str) -> str:
    """`text` on one line, printable, cut to 60 characters."""
    short = "".join(c if c.isprintable() else "?" for c in " ".join(text[:200].split()))
    return short if len(short) <= 60 else short[:57] + "..."


def _what(subject) -> str:
    """A (fully evaluated) node quoted as source, or a description as it is."""
    return f"'{_quote(ast.unparse(subject))}'" if isinstance(subject, ast.AST) else subject


def _check_size(subject, count) -> None:
    """Reject an array of more than MAX_ELEMENTS elements, before it is made."""
    if count > MAX_ELEMENTS:
        raise _Reject(f"{_what(subject)} would have {int(count)} elements (limit {MAX_ELEMENTS})")


def _stack(items: list, subject) -> np.ndarray:
    """The array whose rows are `items`, which must share one shape; at most 2 dimensions."""
    shapes = list(dict.fromkeys(np.shape(item) for item in items))
    if len(shapes) > 1:
        raise _Reject(f"the items of {_what(subject)} have different shapes {shapes[0]} and {shapes[1]}",
                      "every row of a matrix needs the same length")
    if shapes and len(shapes[0]) > 1:
        raise _Reject(f"{_what(subject)} would have {len(shapes[0]) + 1} dimensions; "
                      "only scalars, vectors and matrices are allowed")
    _check_size(subject, len(items) * (math.prod(shapes[0]) if shapes else 1))
    return np.array(items, dtype=float)


def _size(name: str, n) -> int:
    """A size given to `name`(): a whole number from 0 to MAX_ELEMENTS."""
    if np.ndim(n) != 0 or n < 0 or n % 1:
        shown = f"{float(n):g}" if np.ndim(n) == 0 else f"an array of shape {np.shape(n)}"
        raise _Reject(f"{name}() needs sizes that are whole numbers >= 0, got {shown}")
    _check_size(f"{name}()", n)
    return int(n)


def _shape(name: str, n, m) -> list[int]:
    """The shape [n], [n, m], or list(n) for a tuple n, of an eye/zeros/ones result."""
    dims = list(n) if m is None and np.ndim(n) == 1 else [n] if m is None else [n, m]
    if not 1 <= len(dims) <= 2:
        raise _Reject(f"{name}() needs 1 or 2 sizes, got {len(dims)}")
    shape = [_size(name, d) for d in dims]
    _check_size(f"{name}()", math.prod(shape))
    return shape


def _diag(v):
    """diag(v): the matrix with diagonal v; diag(M): the diagonal of M."""
    if np.ndim(v) == 0:
        raise _Reject("diag() needs a vector or a matrix, got a scalar")
    _check_size("diag()", np.size(v) ** 2 if np.ndim(v) == 1 else 0)
    return np.diag(v)


def _linspace(start, stop, n):
    """n evenly spaced numbers from start to stop."""
    if np.ndim(start) or np.ndim(stop):
        raise _Reject("linspace() needs a scalar start and stop")
    return np.linspace(start, stop, _size("linspace", n))


FUNCTIONS = MappingProxyType({
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos,
    "atan": np.arctan, "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh, "exp": np.exp,
    "log": np.log, "log10": np.log10, "log2": np.log2, "sqrt": np.sqrt, "abs": np.abs,
    "floor": np.floor, "ceil": np.ceil, "round": np.rint, "radians": np.radians,
    "degrees": np.degrees, "atan2": np.arctan2, "hypot": np.hypot,
    "min": lambda x, *more: reduce(np.minimum, more, x) if more else np.min(x),
    "max": lambda x, *more: reduce(np.maximum, more, x) if more else np.max(x),
    "eye": lambda n, m=None: np.eye(*_shape("eye", n, m)),
    "zeros": lambda n, m=None: np.zeros(_shape("zeros", n, m)),
    "ones": lambda n, m=None: np.ones(_shape("ones", n, m)),
    "diag": _diag,
    "linspace": _linspace,
})


def _arity(function) -> tuple[int, int | None]:
    """(least, most) positional arguments of `function`; most is None with *args."""
    if isinstance(function, np.ufunc):
        return function.nin, function.nin
    params = inspect.signature(function).parameters.values()
    least = sum(p.default is p.empty and p.kind is p.POSITIONAL_OR_KEYWORD for p in params)
    return least, None if any(p.kind is p.VAR_POSITIONAL for p in params) else len(params)


_ARITY = {name: _arity(function) for name, function in FUNCTIONS.items()}
_UNARY = {ast.UAdd: np.positive, ast.USub: np.negative}
_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.true_divide,
           ast.FloorDiv: np.floor_divide, ast.Mod: np.mod, ast.Pow: np.power, ast.MatMult: np.matmul}
_FORBIDDEN = {ast.Lambda: "a lambda", ast.IfExp: "if/else", ast.Compare: "a comparison",
              ast.And: "'and'", ast.Or: "'or'", ast.Not: "'not'", ast.NamedExpr: "':='",
              ast.Starred: "a starred argument", ast.JoinedStr: "an f-string", ast.Dict: "a dict",
              ast.Set: "a set", ast.Slice: "a slice", ast.Invert: "'~'", ast.BitAnd: "'&'",
              ast.BitOr: "'|'", ast.BitXor: "'^'", ast.LShift: "'<<'", ast.RShift: "'>>'",
              **dict.fromkeys([ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp], "a comprehension")}


def _forbid(node: ast.AST):
    """Reject a node, or the operator of a node, outside the whitelist."""
    kind = type(node.op) if isinstance(node, (ast.UnaryOp, ast.BinOp, ast.BoolOp)) else type(node)
    what = _FORBIDDEN.get(kind, kind.__name__)
    if kind is ast.Attribute:
        what = f"attribute access '.{node.attr}'"
    raise _Reject(f"{what} is not allowed", "write ** for a power" if kind is ast.BitXor else _ALLOWED)


def _number(value) -> np.float64:
    """A literal or YAML number as a finite float64."""
    if isinstance(value, (str, bytes)):
        raise _Reject("strings are not allowed", _ALLOWED)
    if isinstance(value, complex):
        raise _Reject("complex numbers are not allowed")
    if isinstance(value, bool) or not isinstance(value, Real):
        raise _Reject(f"'{value!r}' is not a number")
    try:
        number = np.float64(value)
    except OverflowError:
        raise _Reject(_TOO_LARGE) from None
    if not np.isfinite(number):
        raise _Reject(f"number {number} is too large or not finite (limit about 1.8e308)")
    return number


def _dunder(name: str) -> None:
    """Reject a name starting with `__`, wherever it appears."""
    if name.startswith("__"):
        raise _Reject(f"name '{name}' is not allowed", "names starting with '__' are reserved")


class _Evaluator:
    """Walks a syntax tree over float64 values, rejecting unknown nodes and bounding size and work."""

    finite = True    # every value must be finite (not when shapes are found on zeros)
    slices = False   # indices may be slices q[1:3] (in block expressions)

    def __init__(self, names: Mapping):
        self.names, self.work = names, 0

    def value(self, node: ast.AST, depth: int = 1):
        """The value of `node`, finite and within the limits."""
        if depth > MAX_DEPTH:
            raise _Reject(*_TOO_DEEP)
        result = self.compute(node, depth + 1)
        _check_size(node, np.size(result))
        self.spend(np.size(result))
        if self.finite:
            finite = np.isfinite(result)
            if not np.all(finite):
                raise _Reject(f"{_what(node)} is not finite ({np.asarray(result)[~finite].flat[0]})",
                              _NOT_FINITE)
        return result

    def spend(self, count) -> None:
        """Charge `count` element operations to the work budget."""
        self.work += count
        if self.work > MAX_WORK:
            raise _Reject(f"needs too much computation (more than {MAX_WORK} element operations)",
                          "use smaller arrays")

    def compute(self, node: ast.AST, depth: int):
        """The raw value of `node`, dispatched on its type; unknown types are rejected."""
        if isinstance(node, ast.Constant):
            return _number(node.value)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            return _UNARY[type(node.op)](self.value(node.operand, depth))
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return self.binary(node, self.value(node.left, depth), self.value(node.right, depth))
        if isinstance(node, ast.List):
            return _stack([self.value(item, depth) for item in node.elts], node)
        if isinstance(node, ast.Tuple):
            raise _Reject("a tuple is not allowed here; write a list [a, b]")
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        if isinstance(node, ast.Subscript):
            return self.index(node, depth)
        _forbid(node)

    def name(self, name: str):
        """A parameter or a constant, or a rejection with a hint."""
        name = name.removeprefix(_KEYWORD)
        _dunder(name)
        if name in self.names or name in CONSTANTS:
            return np.asarray(self.names[name] if name in self.names else CONSTANTS[name], dtype=float)
        if name in FUNCTIONS:
            raise _Reject(f"function '{name}' needs arguments, e.g. {name}(x)")
        hint = ("expressions are evaluated once, before the simulation; for values that change with time "
                "use a block such as Clock or TrajectoryPlanner") if name == "t" else None
        raise _Reject(f"unknown name '{name}'", hint or suggest(name, [*self.names, *CONSTANTS, *FUNCTIONS])
                      or "a name must be a parameter defined earlier, pi or e")

    def call(self, node: ast.Call, depth: int):
        """A call of FUNCTIONS, checked (name, keywords, arity) before its arguments are evaluated."""
        name, args = _callee(node, self.names), node.args
        values = [_stack([self.value(item, depth) for item in arg.elts], arg) if isinstance(arg, ast.Tuple)
                  else self.value(arg, depth) for arg in args]
        if len(values) > 1:
            self.broadcast(node, values)
        return FUNCTIONS[name](*values)

    def broadcast(self, node: ast.AST, operands: list) -> None:
        """Reject operands whose shapes do not broadcast, or broadcast too large."""
        shapes = [np.shape(operand) for operand in operands]
        try:
            shape = np.broadcast_shapes(*shapes)
        except ValueError:
            raise _Reject(f"shapes {' and '.join(map(str, shapes))} do not match in {_what(node)}") from None
        _check_size(node, math.prod(shape))

    def binary(self, node: ast.BinOp, left, right):
        """`left op right`, after checking shapes, size, work and division by zero."""
        op = type(node.op)
        if op is ast.MatMult:
            a, b = np.shape(left), np.shape(right)
            if not a or not b or a[-1] != b[0]:
                raise _Reject(f"shapes {a} and {b} do not match in {_what(node)}",
                              "@ multiplies matrices and vectors whose inner sizes agree; use * for scalars")
            self.spend(np.size(left) * (b[-1] if len(b) == 2 else 1))
        else:
            self.broadcast(node, [left, right])
            if self.finite and op in (ast.Div, ast.FloorDiv, ast.Mod) and np.any(right == 0):
                raise _Reject(f"division by zero in {_what(node)}")
        return _BINARY[op](left, right)

    def index(self, node: ast.Subscript, depth: int):
        """`value[i]` or `value[i, j]` with whole-number literals (or slices), bound-checked."""
        index, value = _indices(node, self.slices), self.value(node.value, depth)
        shape = np.shape(value)
        if not _in_range(index, shape):
            raise _Reject(f"index [{', '.join(map(_shown_index, index))}] is out of range for "
                          f"{_what(node.value)} of shape {shape}")
        return value[index]


def _callee(node: ast.Call, names: Mapping) -> str:
    """The name of the function a call names, after checking its form (name, keywords, arity)."""
    if not isinstance(node.func, ast.Name):
        if isinstance(node.func, ast.Attribute):
            _forbid(node.func)
        raise _Reject("only the functions in blocksim.files.expr.FUNCTIONS can be called", _ALLOWED)
    name, args = node.func.id, node.args
    if name not in FUNCTIONS:
        if name in names or name in CONSTANTS:
            raise _Reject(f"'{name}' is not a function")
        _dunder(name)
        raise _Reject(f"unknown function '{name}'",
                      suggest(name, FUNCTIONS) or f"the functions are {', '.join(FUNCTIONS)}")
    if node.keywords:
        raise _Reject("keyword arguments are not allowed", "pass arguments by position, e.g. zeros(2, 3)")
    if any(isinstance(arg, ast.Starred) for arg in args):
        _forbid(ast.Starred())
    least, most = _ARITY[name]
    if not least <= len(args) <= (len(args) if most is None else most):
        count = (f"{least}" if least == most else f"at least {least}" if most is None
                 else f"{least} or {most}")
        plural = "" if (least if most is None else most) == 1 else "s"
        raise _Reject(f"{name}() takes {count} argument{plural}, got {len(args)}")
    return name


def _indices(node: ast.Subscript, slices: bool) -> tuple:
    """The literal index of `value[...]`: whole numbers from 0 and, with `slices`, `a:b` of them."""
    items = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]

    def whole(i):
        return isinstance(i, ast.Constant) and type(i.value) is int

    if not all(whole(i) or slices and isinstance(i, ast.Slice) and i.step is None
               and all(b is None or whole(b) for b in (i.lower, i.upper)) for i in items):
        raise _Reject("an index must be a whole-number literal from 0, e.g. q[1], M[0, 1] or q[1:3]"
                      if slices else
                      "an index must be a whole-number literal from 0, e.g. q0[1] or M[0, 1]")
    return tuple(slice(*(None if b is None else b.value for b in (i.lower, i.upper)))
                 if isinstance(i, ast.Slice) else i.value for i in items)


def _in_range(index: tuple, shape: tuple) -> bool:
    """Whether each item of `index` falls inside `shape` (a slice takes at least one element)."""
    return len(index) <= len(shape) and all(
        (i.start or 0) < (n if i.stop is None else i.stop) <= n if isinstance(i, slice) else i < n
        for i, n in zip(index, shape))


def _shown_index(i) -> str:
    return (f"{'' if i.start is None else i.start}:{'' if i.stop is None else i.stop}"
            if isinstance(i, slice) else str(i))


def _spell_keywords(source: str, names: Mapping) -> str:
    """A parameter may be named like a Python keyword (`lambda`): respell it so ast parses it."""
    if not any(keyword.iskeyword(name) for name in names):
        return source
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    except (tokenize.TokenError, SyntaxError):
        return source
    return tokenize.untokenize(
        (token.type, _KEYWORD + token.string if token.type == tokenize.NAME
         and keyword.iskeyword(token.string) and token.string in names else token.string)
        for token in tokens)


def _parse(text: str, names: Mapping) -> ast.AST:
    """The syntax tree of `text`, whitespace runs read as one space."""
    if len(text) > MAX_LENGTH:
        raise _Reject(f"too long ({len(text)} characters, limit {MAX_LENGTH})")
    source = _spell_keywords(" ".join(text.split()), names)
    if not source:
        raise _Reject("empty", "write a number or an expression")
    try:
        return ast.parse(source, mode="eval").body
    except (SyntaxError, ValueError) as error:
        message = getattr(error, "msg", str(error))
        if "integer string conversion" in message:
            raise _Reject(_TOO_LARGE) from None
        raise _Reject(f"syntax error {_position(text, source, error)}: {message}") from None
    except (RecursionError, MemoryError):
        raise _Reject(*_TOO_DEEP) from None


def _position(text: str, source: str, error) -> str:
    """Where the parser stopped, as the messages quote `text` (whitespace runs as one
    space): `at character N ('c')`, or `at the end`; `source` is the text as parsed."""
    shown = " ".join(text.split())
    offset = getattr(error, "offset", None) or 0
    at = offset - 1 - len(_KEYWORD) * source[:max(offset - 1, 0)].count(_KEYWORD)
    return f"at character {at + 1} ('{shown[at]}')" if 0 <= at < len(shown) else "at the end"


def _result(value) -> float | np.ndarray:
    """A Python float for a scalar, else a fresh float64 array."""
    return float(value) if np.ndim(value) == 0 else np.array(value, dtype=float)


def evaluate(text: str, names: Mapping[str, float | np.ndarray]) -> float | np.ndarray:
    """Value of one expression string over `names` (earlier parameters)."""
    if not isinstance(text, str):
        raise DiagramError(f"expected an expression string, got {type(text).__name__}")
    try:
        with np.errstate(all="ignore"):
            return _result(_Evaluator(names).value(_parse(text, names)))
    except _Reject as reason:
        message, hint = reason.message, reason.hint
    except Exception as error:  # untrusted input: whatever else fails is still the diagram's error
        message, hint = f"cannot be evaluated ({type(error).__name__}: {error})", None
    raise DiagramError(f"expression '{_quote(text)}': {message}", hint=hint)


def _plain(value, names: Mapping, depth: int):
    """The float or array of one YAML value; lists nest at most 2 deep."""
    if isinstance(value, str):
        return evaluate(value, names)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, bool):
        raise _Reject(f"expected a number, got {str(value).lower()}",
                      "true and false are not numbers; write 1 or 0")
    if isinstance(value, Real):
        return _number(value)
    if isinstance(value, (list, tuple)):
        if depth == 2:
            raise _Reject("a list nested more than 2 deep; only vectors and matrices are allowed")
        return _stack([_plain(item, names, depth + 1) for item in value], "the list")
    shown = "null" if value is None else type(value).__name__
    raise _Reject(f"expected a number, a list or an expression string, got {shown}")


def evaluate_value(value, names: Mapping[str, float | np.ndarray]) -> float | np.ndarray:
    """A YAML value (number, expression string, or nested list of them) as a float or float64 array."""
    try:
        return _result(_plain(value, names, 0))
    except _Reject as reason:
        raise DiagramError(reason.message, hint=reason.hint) from None
