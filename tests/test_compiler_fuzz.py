"""Differential fuzz of the native compiler (blocksim.backends.native): generated programs of
its subset, compiled, against CPython running the same source, bit for bit; programs outside
the subset refused as Unsupported before anything is compiled.

A program is a function of floats, ints and a bool, two arrays and three output arrays:
assignments, if/else, for over range() with break, every operator (floor division and
modulo of negative numbers, ~, & | ^, powers), comparisons with NaN, and/or, a if c else b,
min, max, abs, int, float, math's functions, math's and numpy's constants (nan among them),
arrays read and written at literal, negative and computed indices. Each is run on several sets of arguments (NaN, infinities, -0.0 among
them); where CPython raises IndexError so must the compiled code; where it raises an
ArithmeticError or a ValueError (x / 0, math.log(-1)) the compiled code follows numpy's error
model instead (numba's): compared with CPython running the program on numpy's scalars, and
with numba where numba is installed.

PROGRAMS programs share one compiled module (a `run(s, ...)` calls the s-th), so that
compiling, not running, does not dominate. CI's profile runs EXAMPLES modules; set
BLOCKSIM_FUZZ_EXAMPLES for more (400: 10,000 programs).
"""

import math
import os
import struct
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings, strategies as st

from blocksim.backends.native import Module
from blocksim.backends.subset import Unsupported

PROGRAMS = 25
EXAMPLES = int(os.environ.get("BLOCKSIM_FUZZ_EXAMPLES") or 12)
ARGUMENTS = "a, c, n, m, p, x, k, F, I, B"   # floats a c, ints n m, bool p, arrays x (5
SIZE = 5                                     # floats) k (5 ints), outputs F I B
MATH1 = ["sin", "cos", "tan", "atan", "sinh", "tanh", "exp", "expm1", "log1p", "fabs",
         "sqrt", "log", "log10", "asin", "acos", "cosh"]
MATH2 = ["atan2", "hypot", "copysign"]
CONSTANTS = ["math.pi", "math.e", "math.tau", "math.inf", "math.nan", "np.pi", "np.e",
             "np.inf", "np.nan"]
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])

FLOATS = [0.0, -0.0, 0.5, -1.5, 2.0, 3.0, -7.25, 1e-300, 1e300, 0.1, math.inf, -math.inf,
          math.nan]
floats = st.sampled_from(FLOATS)
small = st.integers(-7, 7)


class Writer:
    """Draws the statements and expressions of one program, each of a known Python type:
    "f" a float, "i" an int, "b" a bool (so that CPython's type is the compiler's)."""

    def __init__(self, random, exponents=("2", "3", "0", "-1", "0.5", "2.5")):
        self.random, self.exponents = random, exponents

    def pick(self, *options):
        return self.random.choice(options)

    def integer(self, low: int, high: int) -> int:
        return self.random.randint(low, high)

    def expression(self, type_: str, depth: int) -> str:
        leaf = depth <= 0 or self.integer(0, 3) == 0
        return getattr(self, type_ + ("_leaf" if leaf else "_node"))(depth - 1)

    def f_leaf(self, depth):
        kind = self.integer(0, 3)
        if kind == 0:
            return self.element("x", depth)
        if kind == 1:
            value = self.pick(*FLOATS)
            return (self.pick("math.nan", "np.nan", "(math.inf - math.inf)")
                    if math.isnan(value) else
                    repr(value).replace("inf", self.pick("math.inf", "np.inf")))
        return self.pick("a", "c", "f0", "f1", "x[0]", "x[-1]", *CONSTANTS)

    def f_node(self, depth):
        e = lambda t="f": self.expression(t, depth)  # noqa: E731
        kind = self.integer(0, 9)
        if kind <= 2:
            return f"({e()} {self.pick('+', '-', '*', '/', '//', '%')} {e(self.pick('f', 'i'))})"
        if kind == 3:
            return f"({e('i')} / {e('i')})" if self.integer(0, 1) else f"(-{e()})"
        if kind == 4:
            return f"math.{self.pick(*MATH1)}({e()})"
        if kind == 5:  # a NaN's sign is the processor's, or LLVM's where it folds constants
            function, sign = self.pick(*MATH2), e()
            if function == "copysign":
                sign = f"({sign} if not math.isnan({sign}) else 1.0)"
            return f"math.{function}({e()}, {sign})"
        if kind == 6:
            return f"{self.pick('min', 'max')}({e()}, {e()})"
        if kind == 7:
            return f"({e()} if {e('b')} else {e()})"
        if kind == 8:
            kind = self.integer(0, 2)
            return (f"abs({e()})" if kind == 0 else f"float({e('i')})" if kind == 1 else
                    f"({e()} ** {self.pick(*self.exponents)})")
        return f"({e()} {self.pick('+', '*', '-')} {e('b')})"

    def i_leaf(self, depth):
        kind = self.integer(0, 3)
        if kind == 0:
            return self.element("k", depth)
        if kind == 1:
            return str(self.integer(-7, 7))
        return self.pick("n", "m", "i0", "k[0]", "k[-2]", "len(x)", "x.shape[0]")

    def i_node(self, depth):
        e = lambda t="i": self.expression(t, depth)  # noqa: E731
        kind = self.integer(0, 7)
        if kind <= 1:  # bounded: int64 never overflows where CPython's ints would not
            return f"({e()} {self.pick('+', '-', '//', '%', '&', '|', '^')} {e()})"
        if kind == 2:
            return f"({e()} * {self.integer(-7, 7)})" if self.integer(0, 1) else f"(~{e()})"
        if kind == 3:
            clamped = f"max(min({self.expression('f', depth)}, 1e6), -1e6)"
            return f"{self.pick('int', 'math.floor', 'math.ceil')}({clamped})"
        if kind == 4:
            return f"{self.pick('min', 'max')}({e()}, {e()})"
        if kind == 5:
            return f"({e()} if {e('b')} else {e()})"
        if kind == 6:
            kind = self.integer(0, 2)
            return (f"abs({e()})" if kind == 0 else f"(-{e()})" if kind == 1 else
                    f"({self.i_leaf(0)} ** {self.pick('0', '2', '3')})")
        return f"({e('b')} {self.pick('+', '-')} {e()})"

    def b_leaf(self, depth):
        if self.integer(0, 1):
            return f"math.isnan({self.f_leaf(0)})"
        return self.pick("p", "b0", "True", "False")

    def b_node(self, depth):
        e = lambda t="b": self.expression(t, depth)  # noqa: E731
        kind = self.integer(0, 5)
        if kind <= 1:
            t = self.pick("f", "i", "f")
            chain = f" {self.pick('<', '<=', '==')} {self.expression(t, depth)}" \
                if self.integer(0, 1) else ""
            return (f"({self.expression(t, depth)} {self.pick('<', '<=', '>', '>=', '==', '!=')}"
                    f" {self.expression(t, depth)}{chain})")
        if kind == 2:
            return f"({e()} {self.pick('and', 'or')} {e()})"
        if kind == 3:
            return f"({e()} {self.pick('&', '|', '^')} {e()})"
        if kind == 4:
            return f"(not {e()})"
        return f"math.{self.pick('isnan', 'isinf', 'isfinite')}({self.expression('f', depth)})"

    def element(self, array: str, depth: int) -> str:
        """An index: literal (negative too), computed within the bounds, or any small int
        (out of the bounds: IndexError)."""
        kind = self.integer(0, 3)
        index = (str(self.integer(-SIZE, SIZE - 1)) if kind == 0 else
                 f"{self.i_leaf(depth - 1)} % {SIZE}" if kind == 1 and depth > 0 else
                 f"-1 - {self.i_leaf(depth - 1)} % {SIZE}" if kind == 2 and depth > 0 else
                 self.pick("n", "m", "i0"))
        return f"{array}[{index}]"

    def statements(self, depth: int, indent: str, loops: int) -> list[str]:
        lines = []
        for _ in range(self.integer(1, 4 if depth > 0 else 3)):
            kind = self.integer(0, 9 if depth > 0 else 6)
            target = self.pick("f", "i", "b")
            value = self.expression(target, 2)
            if kind <= 2:
                out = {"f": "F", "i": "I", "b": "B"}[target]
                lines.append(f"{indent}{out}[{self.integer(-SIZE, SIZE - 1)}] = {value}")
            elif kind == 3:
                lines.append(f"{indent}{self.pick('x', 'F')}"
                             f"[{self.expression('i', 1)} % {SIZE}] = {self.expression('f', 2)}")
            elif kind <= 5:
                name = {"f": self.pick("f0", "f1"), "i": "i0", "b": "b0"}[target]
                op = self.pick("=", "+=", "-=") if target != "b" else "="
                lines.append(f"{indent}{name} {op} {value}")
            elif kind == 6 and loops:
                lines.append(f"{indent}if {self.expression('b', 1)}:")
                lines.append(f"{indent}    {self.pick('break', 'continue')}")
            elif kind <= 7:
                lines.append(f"{indent}if {self.expression('b', 2)}:")
                lines += self.statements(depth - 1, indent + "    ", loops)
                if self.integer(0, 1):
                    lines.append(f"{indent}else:")
                    lines += self.statements(depth - 1, indent + "    ", loops)
            else:
                bounds = self.pick(f"range({SIZE})", f"range(n % 4, {SIZE})",
                                   f"range({SIZE} - 1, -1, -1)", "range(-3, 4, 2)",
                                   "range(m, n)")
                lines.append(f"{indent}for i0 in {bounds}:")
                lines += self.statements(depth - 1, indent + "    ", loops + 1)
            if not lines:
                lines.append(f"{indent}pass")
        return lines


def program(random, *exponents) -> str:
    """One function p(...) of the subset, drawn from `random` (a float's powers:
    `exponents`)."""
    body = Writer(random, *exponents).statements(2, "    ", 0)
    return "\n".join([f"def p({ARGUMENTS}):", "    f0 = a", "    f1 = 0.0", "    i0 = n",
                      "    b0 = p", *body, "    F[0] = F[0] + f0 + f1", "    I[0] = I[0] + i0",
                      "    B[0] = B[0] ^ b0"])


def programs(*exponents, count: int = PROGRAMS):
    """`count` programs, written from a random seed hypothesis draws (drawing each choice
    through hypothesis would take more entropy than it allows an example)."""
    return st.randoms(use_true_random=True).map(
        lambda random: [program(random, *exponents) for _ in range(count)])


@st.composite
def arguments(draw) -> tuple:
    return (draw(floats), draw(floats), draw(small), draw(small), draw(st.booleans()),
            np.array([draw(floats) for _ in range(SIZE)]),
            np.array([draw(small) for _ in range(SIZE)], dtype=np.int64))


def module(functions: list[str]) -> str:
    """The programs as p0, p1, ... and run(s, ...) calling the s-th."""
    text = ["import math", "import numpy as np", ""]
    for number, function in enumerate(functions):
        text += [function.replace("def p(", f"def p{number}(", 1), ""]
    text += [f"def run(s, {ARGUMENTS}):"]
    text += [f"    if s == {number}:\n        p{number}({ARGUMENTS})"
             for number in range(len(functions))]
    return "\n".join(text) + "\n"


def outputs():
    return np.zeros(SIZE), np.zeros(SIZE, dtype=np.int64), np.zeros(SIZE, dtype=bool)


def python(text: str) -> dict:
    """The module run by CPython, the reference; but for math.hypot, which CPython computes
    its own way (correctly rounded), C's, as numpy's and numba's are."""
    namespace: dict = {}
    exec(compile(text, "<fuzz>", "exec"), namespace)
    namespace["math"] = types.SimpleNamespace(**{**vars(math), "hypot": _hypot})
    return namespace


def _hypot(x: float, y: float) -> float:
    return float(np.hypot(x, y))


class Plain(np.ndarray):
    """An array whose elements read as Python's float, int and bool (numpy's scalars have
    numpy's arithmetic: np.float64(-inf) // 0 is -inf where CPython raises)."""

    def __getitem__(self, index):
        value = super().__getitem__(index)
        return value.item() if isinstance(value, np.generic) else value


def run(function, *args, plain: bool = False):
    """The arrays after function(*args) (`plain`: read as Python's numbers), or the
    exception CPython would raise: IndexError, or numpy's error model's values (None: not
    comparable with CPython)."""
    a, c, n, m, p, x, k = args[-7:]
    arrays = [x.copy(), k.copy(), *outputs()]
    x, k, F, I, B = [array.view(Plain) for array in arrays] if plain else arrays
    try:
        with np.errstate(all="ignore"):
            function(*args[:-7], a, c, n, m, p, x, k, F, I, B)
    except IndexError:
        return "IndexError"
    except (ArithmeticError, ValueError, TypeError):  # TypeError: (-8.0) ** 0.5 is complex
        return None
    return [bits(np.asarray(v)) for v in (x, k, F, I, B)]


def bits(array) -> bytes:
    """The array's bytes, every NaN made the one quiet NaN (Python and numpy write NaNs of
    their own signs: they are equal as values)."""
    if array.dtype == np.float64:
        array = np.where(np.isnan(array), math.nan, array)
    return array.tobytes()


def compare(functions, argument_sets, compiled=None):
    """Each program on each set of arguments, compiled and in CPython; how many compared."""
    text = module(functions)
    compiled = compiled or Module(text).run
    reference = python(text)
    compared = 0
    for number in range(len(functions)):
        for args in argument_sets:
            expected = run(reference[f"p{number}"], *args, plain=True)
            if expected is None:
                event("CPython raised an ArithmeticError or ValueError")
                continue
            got = run(compiled, number, *args)
            assert got == expected, (f"{functions[number]}\nwith {args}:\n"
                                     f"compiled {_decoded(got)}\nCPython  {_decoded(expected)}")
            compared += 1
    return compared


def _decoded(result):
    if not isinstance(result, list):
        return result
    kinds = ["d", "q", "d", "q", "?"]
    return [struct.unpack(f"{len(r) // struct.calcsize(t)}{t}", r)
            for r, t in zip(result, kinds)]


@FUZZ
@given(programs(), st.lists(arguments(), min_size=3, max_size=3))
def test_generated_programs_compute_what_cpython_computes(functions, argument_sets):
    assume(compare(functions, argument_sets) > 0)


REVIEWED = [  # the review's defects, each once wrong in silence or a crash
    ("def p(a, c, n, m, p, x, k, F, I, B):\n    I[0] = ~n\n    I[1] = ~m\n", ()),
    ("def p(a, c, n, m, p, x, k, F, I, B):\n    I[0] = n ** 3\n    F[1] = 2 ** 5\n"
     "    F[2] = n ** -1 if n != 0 else 0.0\n    F[3] = 2.0 ** n\n    I[4] = m ** 0\n", ()),
    ("def p(a, c, n, m, p, x, k, F, I, B):\n    F[0] = x[n]\n    I[1] = k[m]\n"
     "    x[m] = 1.5\n", ()),
    ("def p(a, c, n, m, p, x, k, F, I, B):\n    F[0] = x[n - 9]\n", ()),
]


@pytest.mark.parametrize("function, _", REVIEWED, ids=["invert", "power", "negative index",
                                                        "out of bounds"])
def test_the_reviews_defects_compute_what_cpython_computes(function, _):
    sets = [(0.5, 1.0, n, m, True, np.arange(5.0), np.arange(5, dtype=np.int64))
            for n, m in ((-1, -5), (3, -2), (0, 4), (2, 7), (-6, 1))]
    assert compare([function], sets) == len(sets)


def test_the_constants_are_pythons_bit_for_bit():
    """math.nan is the one quiet NaN, never equal to itself; the others the floats they
    name."""
    names = CONSTANTS + ["-math.inf", "-np.nan"]
    lines = [f"    F[{n}] = {name}" for n, name in enumerate(names)]
    lines += ["    B[0] = math.nan == math.nan", "    B[1] = np.nan != np.nan",
              "    B[2] = math.isnan(math.nan + 1.0)", "    B[3] = math.inf > 1e308"]
    text = "import math\nimport numpy as np\n\ndef p(F, B):\n" + "\n".join(lines) + "\n"
    F, B = np.zeros(len(names)), np.zeros(4, dtype=bool)
    Module(text).p(F, B)
    namespace = {}
    exec(text, namespace)
    expected_F, expected_B = np.zeros(len(names)), np.zeros(4, dtype=bool)
    namespace["p"](expected_F, expected_B)
    assert F.tobytes() == expected_F.tobytes()
    assert B.tolist() == [False, True, True, True] == expected_B.tolist()


OUTSIDE = [
    ("def p(x, n):\n    def f(y):\n        return y\n    x[0] = f(1.0)\n", "a def f in p()"),
    ("def p(x, n):\n    x[0] = n ** x.shape[0]\n",
     "n ** x.shape[0]: an int to a power that is not a literal int"),
    ("def p(x, n):\n    x[0] = ~x[1]\n", "~x[1]: ~ of a f8 (of ints only)"),
    ("def p(x, n):\n    x[0] = 1.0 if n and x[0] else 2.0\n",
     "n and x[0]: and/or of values that are not bools (Python's result would be an operand)"),
    ("def p(x, n):\n    x[0] = n << 2\n", "the operator LShift in p()"),
    ("def p(x, n):\n    x[0] = x[0] @ x[1]\n", "the operator MatMult in p()"),
    ("def p(x, n):\n    x[0] = 1.0 if x[0] is x[1] else 0.0\n",
     "the comparison x[0] is x[1] in p()"),
    ("def p(x, n):\n    x[0] = x[1.5]\n", "x[1.5]: its index 1.5 is not an int"),
    ("def p(x, n):\n    break\n", "'break' outside loop (line 4)"),
    ("def p(x, n):\n    for i in range(0, 3, 0):\n        pass\n",
     "the step 0 (a literal int, not 0) in p()"),
    ("def p(x, n):\n    x[0] = f(x)\n\ndef f(x):\n    return f(x)\n", "f() calls itself"),
    ("def p(x, n):\n    x[0] = math.log(x[0], 2.0)\n", "math.log(x[0], 2.0): 2 arguments"),
    ("def p(x, n):\n    y = x\n    y[0] = 1.0\n",
     "the array y assigned x (np.empty or np.zeros only)"),
    ("C = np.array([1.0])\n\ndef p(x, n):\n    C[0] = x[0]\n",
     "a write into the module constant C"),
    ("def p(x, n):\n    if n > 0:\n        return 1.0\n", "p() returns a value, and nothing elsewhere"),
    ("def p(x, n):\n    n[0] = 1\n", "n[0]: n is not an array"),
    ("def p(x, n):\n    x[0, 1] = 1.0\n", "x[0, 1]: x has 1 axes"),
    ("def p(x, n):\n    x[0] = x\n", "x stored into x[0], an array of f8"),
    ("def p(x, n):\n    x[0] = 2.5\n    n = x[0] // 2\n    x[n] = 1.0\n",
     "x[n]: its index n is not an int"),
    ("def p(x, n):\n    x[0] = y\n", "the name y (no value of the subset)"),
    ("def p(x, n):\n    x[0] = [1.0][0]\n", "List in p()"),
    ("def p(x, n):\n    x[0] = (lambda: 1.0)()\n", "Lambda in p()"),
    ("def p(x, n):\n    x[0] = 10 ** 30\n", "10 ** 30 is beyond 64 bits"),
    ("def p(x, n):\n    x[0] = 99999999999999999999\n",
     "the int 99999999999999999999 (beyond 64 bits) in p()"),
    ("def p(x, n, *more):\n    pass\n", "the arguments of p(): positional ones only"),
]


@pytest.mark.parametrize("source, message", OUTSIDE, ids=[m.split(":")[0] for _, m in OUTSIDE])
def test_what_is_outside_the_subset_is_refused_before_anything_is_compiled(source, message,
                                                                          monkeypatch):
    from blocksim.backends import native
    monkeypatch.setattr(native.Machine, "compile", lambda self, m: pytest.fail("compiled"))
    with pytest.raises(Unsupported) as caught:
        Module("import math\nimport numpy as np\n" + source).p(np.zeros(3), 2)
    assert str(caught.value) == message


@settings(max_examples=max(2, EXAMPLES // 6), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.filter_too_much])
@given(programs(("0.5", "2.5", "2.0"), count=8), st.lists(arguments(), min_size=3, max_size=3))
def test_where_cpython_raises_the_native_build_follows_numpys_error_model(functions,
                                                                          argument_sets):
    """x / 0, math.log(-1.0), int // 0: numpy's error model (inf, nan, 0), as CPython computes
    it on numpy's scalars (`numpy_model`), on the plain install too; and as numba computes it,
    where numba is installed (numba does not check bounds, so programs that index out of them
    are left out of that; and numba's float ** int is its own product, not C's pow: only float
    exponents here)."""
    try:
        import numba
    except ImportError:
        numba = None
    text = module(functions)
    native_run, numba_run = Module(text).run, None
    reference, model = python(text), numpy_model(text)
    compared = 0
    for number in range(len(functions)):
        for args in argument_sets:
            if run(reference[f"p{number}"], *args, plain=True) is not None:
                continue  # CPython computes it (or raises IndexError): the fuzz above compares
            got = run(native_run, number, *args)
            expected = run(model[f"p{number}"], *numpys(args))
            if expected is not None:  # not where CPython raises on numpy's scalars too
                assert got == expected, (f"{functions[number]}\nwith {args}:\n"
                                         f"compiled {_decoded(got)}\n"
                                         f"numpy's  {_decoded(expected)}")
                compared += 1
            if numba is not None and got != "IndexError":
                numba_run = numba_run or _numba(numba, text)
                assert got == run(numba_run, number, *args), functions[number]
    event(f"compared with numpy's error model: {compared > 0}")


NUMPYS = {"asin": "arcsin", "acos": "arccos", "atan": "arctan", "atan2": "arctan2"}


def numpy_model(text: str) -> dict:
    """The module run by CPython with numpy's error model: its numbers numpy's scalars (x / 0
    is inf, n // 0 is 0), math's functions libm's as in `python`, numpy's value (nan, inf)
    only where math raises; int, float, math.floor, math.ceil and range give numpy's
    scalars too."""
    namespace = python(text)

    def libm_or_numpys(name):
        exact, instead = getattr(math, name), getattr(np, NUMPYS.get(name, name))

        def function(*values):
            try:
                return np.float64(exact(*map(float, values)))
            except (ValueError, OverflowError):
                with np.errstate(all="ignore"):
                    return np.float64(instead(*values))
        return function

    namespace["math"] = types.SimpleNamespace(**{
        **vars(namespace["math"]),
        **{name: libm_or_numpys(name) for name in MATH1 + MATH2 if name != "hypot"},
        "floor": lambda value: np.int64(math.floor(value)),
        "ceil": lambda value: np.int64(math.ceil(value))})
    namespace.update(int=lambda value: np.int64(int(value)), float=np.float64,
                     range=lambda *bounds: map(np.int64, range(*bounds)))
    return namespace


def numpys(args) -> tuple:
    """A set of arguments with its numbers as numpy's scalars (its arrays as they are)."""
    a, c, n, m, p, x, k = args
    return (np.float64(a), np.float64(c), np.int64(n), np.int64(m), np.bool_(p), x, k)


def _numba(numba, text: str):
    """The module's run() and its programs compiled by numba, as the fused engine's are."""
    namespace = python(text)
    namespace["math"] = math  # numba's own math (its hypot is C's)
    for name in [name for name in namespace if name.startswith("p")]:
        namespace[name] = numba.njit(error_model="numpy")(namespace[name])
    return numba.njit(error_model="numpy")(namespace["run"])
