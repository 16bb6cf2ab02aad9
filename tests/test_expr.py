"""blocksim.expr: values against math and numpy, every rejection with its exact message, work
bombs rejected fast, and fuzzing that only finite values or DiagramError ever come out."""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from blocksim.errors import DiagramError
from blocksim.files.expr import CONSTANTS, FUNCTIONS, MAX_LENGTH, evaluate, evaluate_value

NAMES = {"Gamma": 5.0, "l1": 1.0, "l2": 0.8, "q0": np.array([0.3, 1.2, -0.5]),
         "M": np.array([[1.0, 2.0], [3.0, 4.0]])}
ALLOWED = ("an expression may use numbers, earlier parameters, pi, e, + - * / // % ** @, "
           "lists [a, b], indices q0[1] and the functions in blocksim.files.expr.FUNCTIONS")
NOT_FINITE = "overflow, division by zero and math domain errors such as sqrt(-1) or log(0) are not allowed"
ALL_FUNCTIONS = "the functions are " + ", ".join(FUNCTIONS)


def rejection(text, names=NAMES) -> DiagramError:
    with pytest.raises(DiagramError) as info:
        evaluate(text, names)
    return info.value


def assert_finite(value) -> None:
    if isinstance(value, float):
        assert math.isfinite(value)
    else:
        assert isinstance(value, np.ndarray) and value.dtype == np.float64 and np.isfinite(value).all()


@pytest.mark.parametrize("text, expected", [
    ("2*pi/5", 2 * math.pi / 5),
    ("1 + 2*3 - 4/8", 6.5),
    ("(1 + 2) * 3", 9.0),
    ("7 // 2", 3.0),
    ("-7 % 3", 2.0),
    ("-2**2", -4.0),
    ("2**-1", 0.5),
    ("2**3**2", 512.0),
    ("+e", math.e),
    ("0x10 + 1_000", 1016.0),
    ("1e-3 * Gamma", 0.005),
    ("atan2(1, -1)", math.atan2(1, -1)),
    ("hypot(3, 4)", 5.0),
    ("min(3, 1, 2)", 1.0),
    ("max(q0)", 1.2),
    ("min(q0)", -0.5),
    ("round(2.5) + round(3.5)", 6.0),
    ("q0[1]", 1.2),
    ("M[1, 0]", 3.0),
    ("[1, 2] @ [3, 4]", 11.0),
    ("sqrt(l1**2 + l2**2)", math.hypot(1.0, 0.8)),
])
def test_scalar_values(text, expected):
    value = evaluate(text, NAMES)
    assert type(value) is float
    assert value == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("name, reference, x", [
    ("sin", math.sin, 0.3), ("cos", math.cos, 0.3), ("tan", math.tan, 0.3), ("asin", math.asin, 0.5),
    ("acos", math.acos, 0.5), ("atan", math.atan, 2.0), ("sinh", math.sinh, 0.7), ("cosh", math.cosh, 0.7),
    ("tanh", math.tanh, 0.7), ("exp", math.exp, 1.5), ("log", math.log, 2.0), ("log10", math.log10, 2.0),
    ("log2", math.log2, 3.0), ("sqrt", math.sqrt, 2.0), ("abs", abs, -2.5), ("floor", math.floor, -2.5),
    ("ceil", math.ceil, -2.5), ("round", round, 2.5), ("radians", math.radians, 90.0),
    ("degrees", math.degrees, 1.0),
])
def test_functions_of_one_argument(name, reference, x):
    assert evaluate(f"{name}({x})", {}) == pytest.approx(reference(x), rel=1e-15)
    assert evaluate(f"{name}([{x}, {x}])", {}) == pytest.approx([reference(x)] * 2, rel=1e-15)


@pytest.mark.parametrize("text, expected", [
    ("[l1, 2*l2]", [1.0, 1.6]),
    ("[[l1, 0], [0, l2]]", [[1.0, 0.0], [0.0, 0.8]]),
    ("eye(2)", np.eye(2)),
    ("eye(2, 3)", np.eye(2, 3)),
    ("diag([1, 2])", [[1.0, 0.0], [0.0, 2.0]]),
    ("diag(M)", [1.0, 4.0]),
    ("zeros(2, 3)", np.zeros((2, 3))),
    ("zeros((2, 3))", np.zeros((2, 3))),
    ("ones(3)", [1.0, 1.0, 1.0]),
    ("linspace(0, 1, 5)", [0.0, 0.25, 0.5, 0.75, 1.0]),
    ("M @ [1, 1]", [3.0, 7.0]),
    ("M @ M", [[7.0, 10.0], [15.0, 22.0]]),
    ("Gamma * eye(2) - M", [[4.0, -2.0], [-3.0, 1.0]]),
    ("M * [10, 100]", [[10.0, 200.0], [30.0, 400.0]]),
    ("max(q0, 0)", [0.3, 1.2, 0.0]),
    ("2*q0 + 1", [1.6, 3.4, 0.0]),
    ("M[0]", [1.0, 2.0]),
    ("sin((0, 0))", [0.0, 0.0]),
    ("[]", np.zeros(0)),
])
def test_array_values(text, expected):
    value = evaluate(text, NAMES)
    assert isinstance(value, np.ndarray) and value.dtype == np.float64
    np.testing.assert_allclose(value, expected, rtol=1e-15, atol=1e-15)


def test_parameters_may_use_earlier_ones():
    parameters = {"Gamma": 5.0, "period": 5, "omega": "2*pi/period", "K": "Gamma*eye(2)",
                  "q0": [0.3, "omega/2"], "A": [["period", 0], [0, "-omega"]]}
    names = {}
    for name, raw in parameters.items():
        names[name] = evaluate_value(raw, names)
    assert names["period"] == 5.0 and type(names["period"]) is float
    assert names["omega"] == pytest.approx(2 * math.pi / 5)
    np.testing.assert_array_equal(names["K"], 5 * np.eye(2))
    np.testing.assert_allclose(names["q0"], [0.3, math.pi / 5])
    np.testing.assert_allclose(names["A"], [[5.0, 0.0], [0.0, -2 * math.pi / 5]])


def test_values_from_the_yaml_loader_and_python():
    assert evaluate_value(3, {}) == 3.0 and type(evaluate_value(3, {})) is float
    assert evaluate_value(np.int64(3), {}) == 3.0
    np.testing.assert_array_equal(evaluate_value(np.array([1, 2]), {}), [1.0, 2.0])
    np.testing.assert_array_equal(evaluate_value(["q0", (1, 2, 3)], NAMES), [[0.3, 1.2, -0.5], [1, 2, 3]])


def test_parameters_shadow_constants_and_results_are_fresh():
    assert evaluate("e", {"e": 2.0}) == 2.0
    q0 = evaluate("q0", NAMES)
    q0[0] = 99.0
    assert NAMES["q0"][0] == 0.3
    assert CONSTANTS == {"pi": math.pi, "e": math.e}


def test_whitelists_are_read_only():
    with pytest.raises(TypeError):
        FUNCTIONS["system"] = print
    with pytest.raises(TypeError):
        CONSTANTS["pi"] = 3


@pytest.mark.parametrize("text, message, hint", [
    ("2*Gama", "unknown name 'Gama'", "did you mean 'Gamma'?"),
    ("zzz", "unknown name 'zzz'", "a name must be a parameter defined earlier, pi or e"),
    ("t", "unknown name 't'", "expressions are evaluated once, before the simulation; for values that "
     "change with time use a block such as Clock or TrajectoryPlanner"),
    ("sin", "function 'sin' needs arguments, e.g. sin(x)", None),
    ("sinn(1)", "unknown function 'sinn'", "did you mean 'sin'?"),
    ("open('x')", "unknown function 'open'", ALL_FUNCTIONS),
    ("Gamma(2)", "'Gamma' is not a function", None),
    ("__import__('os')", "name '__import__' is not allowed", "names starting with '__' are reserved"),
    ("__builtins__", "name '__builtins__' is not allowed", "names starting with '__' are reserved"),
    ("x.real", "attribute access '.real' is not allowed", ALLOWED),
    ("().__class__", "attribute access '.__class__' is not allowed", ALLOWED),
    ("q0.sum()", "attribute access '.sum' is not allowed", ALLOWED),
    ("[1][0](2)", "only the functions in blocksim.files.expr.FUNCTIONS can be called", ALLOWED),
    ("sin(x=1)", "keyword arguments are not allowed", "pass arguments by position, e.g. zeros(2, 3)"),
    ("sin(*q0)", "a starred argument is not allowed", ALLOWED),
    ("lambda: 1", "a lambda is not allowed", ALLOWED),
    ("[x for x in q0]", "a comprehension is not allowed", ALLOWED),
    ("sum(x for x in q0)", "unknown function 'sum'", ALL_FUNCTIONS),
    ("max(x for x in q0)", "a comprehension is not allowed", ALLOWED),
    ("f'{Gamma}'", "an f-string is not allowed", ALLOWED),
    ("(y := 1)", "':=' is not allowed", ALLOWED),
    ("1 if Gamma else 2", "if/else is not allowed", ALLOWED),
    ("Gamma > 1", "a comparison is not allowed", ALLOWED),
    ("Gamma and 1", "'and' is not allowed", ALLOWED),
    ("Gamma or 1", "'or' is not allowed", ALLOWED),
    ("not Gamma", "'not' is not allowed", ALLOWED),
    ("~1", "'~' is not allowed", ALLOWED),
    ("2 ^ 3", "'^' is not allowed", "write ** for a power"),
    ("2 << 3", "'<<' is not allowed", ALLOWED),
    ("{1: 2}", "a dict is not allowed", ALLOWED),
    ("{1}", "a set is not allowed", ALLOWED),
    ("'abc'", "strings are not allowed", ALLOWED),
    ("b'abc'", "strings are not allowed", ALLOWED),
    ("1j", "complex numbers are not allowed", None),
    ("True", "'True' is not a number", None),
    ("None", "'None' is not a number", None),
    ("...", "'Ellipsis' is not a number", None),
    ("(1, 2)", "a tuple is not allowed here; write a list [a, b]", None),
    ("q0[0:2]", "an index must be a whole-number literal from 0, e.g. q0[1] or M[0, 1]", None),
    ("q0[-1]", "an index must be a whole-number literal from 0, e.g. q0[1] or M[0, 1]", None),
    ("q0[l1]", "an index must be a whole-number literal from 0, e.g. q0[1] or M[0, 1]", None),
    ("q0[3]", "index [3] is out of range for 'q0' of shape (3,)", None),
    ("M[0, 2]", "index [0, 2] is out of range for 'M' of shape (2, 2)", None),
    ("Gamma[0]", "index [0] is out of range for 'Gamma' of shape ()", None),
    ("sin(1, 2)", "sin() takes 1 argument, got 2", None),
    ("atan2(1)", "atan2() takes 2 arguments, got 1", None),
    ("zeros()", "zeros() takes 1 or 2 arguments, got 0", None),
    ("min()", "min() takes at least 1 argument, got 0", None),
    ("linspace(0, 1)", "linspace() takes 3 arguments, got 2", None),
    ("eye(2.5)", "eye() needs sizes that are whole numbers >= 0, got 2.5", None),
    ("zeros(-1)", "zeros() needs sizes that are whole numbers >= 0, got -1", None),
    ("ones(2, M)", "ones() needs sizes that are whole numbers >= 0, got an array of shape (2, 2)", None),
    ("zeros((1, 2, 3))", "zeros() needs 1 or 2 sizes, got 3", None),
    ("diag(1)", "diag() needs a vector or a matrix, got a scalar", None),
    ("linspace(q0, 1, 3)", "linspace() needs a scalar start and stop", None),
    ("1/0", "division by zero in '1 / 0'", None),
    ("Gamma % 0", "division by zero in 'Gamma % 0'", None),
    ("q0 // [1, 0, 1]", "division by zero in 'q0 // [1, 0, 1]'", None),
    ("sqrt(-1)", "'sqrt(-1)' is not finite (nan)", NOT_FINITE),
    ("log(0)", "'log(0)' is not finite (-inf)", NOT_FINITE),
    ("1 + acos([0, 2])", "'acos([0, 2])' is not finite (nan)", NOT_FINITE),
    ("min(exp(1000), 1)", "'exp(1000)' is not finite (inf)", NOT_FINITE),
    ("0**-1", "'0 ** (-1)' is not finite (inf)", NOT_FINITE),
    ("1e308 * 10", "'1e+308 * 10' is not finite (inf)", NOT_FINITE),
    ("1e400", "number inf is too large or not finite (limit about 1.8e308)", None),
    ("eye(10**9)", "eye() would have 1000000000 elements (limit 1000000)", None),
    ("diag(ones(2000))", "diag() would have 4000000 elements (limit 1000000)", None),
    ("zeros(10**6, 1) + zeros(1, 10**6)",
     "'zeros(10 ** 6, 1) + zeros(1, 10 ** 6)' would have 1000000000000 elements (limit 1000000)", None),
    ("ones(1000, 1000) @ ones(1000, 1000)",
     "needs too much computation (more than 10000000 element operations)", "use smaller arrays"),
    ("[1, 2] @ [1, 2, 3]", "shapes (2,) and (3,) do not match in '[1, 2] @ [1, 2, 3]'",
     "@ multiplies matrices and vectors whose inner sizes agree; use * for scalars"),
    ("2 @ M", "shapes () and (2, 2) do not match in '2 @ M'",
     "@ multiplies matrices and vectors whose inner sizes agree; use * for scalars"),
    ("[1, 2] + [1, 2, 3]", "shapes (2,) and (3,) do not match in '[1, 2] + [1, 2, 3]'", None),
    ("atan2(q0, [1, 2])", "shapes (3,) and (2,) do not match in 'atan2(q0, [1, 2])'", None),
    ("[[1, 2], [3]]", "the items of '[[1, 2], [3]]' have different shapes (2,) and (1,)",
     "every row of a matrix needs the same length"),
    ("[M, M]", "'[M, M]' would have 3 dimensions; only scalars, vectors and matrices are allowed", None),
    ("", "empty", "write a number or an expression"),
    ("2*", "syntax error at the end: invalid syntax", None),
    ("(1", "syntax error at character 1 ('('): '(' was never closed", None),

])
def test_rejections_and_their_messages(text, message, hint):
    error = rejection(text)
    assert error.message == f"expression '{text}': {message}"
    assert error.hint == hint


def test_a_syntax_error_gives_its_position_in_the_expression_as_quoted():
    def message(text, names):
        with pytest.raises(DiagramError) as caught:
            evaluate(text, names)
        return caught.value.message
    assert message("2  *  Kd +* 1", {"Kd": 1.0}) == (
        "expression '2 * Kd +* 1': syntax error at character 9 ('*'): invalid syntax")
    assert message("lambda +* 2", {"lambda": 1.0}) == (  # respelled for the parser
        "expression 'lambda +* 2': syntax error at character 9 ('*'): invalid syntax")


def test_long_text_is_quoted_short_and_on_one_line():
    assert rejection("   ").message == "expression '': empty"
    assert rejection("1 +\n  Gama").message == "expression '1 + Gama': unknown name 'Gama'"
    assert rejection("1\x1b[2J+").message.startswith("expression '1?[2J+': syntax error")
    text = "x" * (MAX_LENGTH + 1)
    assert rejection(text).message == f"expression '{'x' * 57}...': too long (10001 characters, limit 10000)"


def test_non_string_and_nesting_messages():
    with pytest.raises(DiagramError, match=r"^expected an expression string, got int$"):
        evaluate(3, {})
    deep = rejection("-" * 150 + "1")
    assert deep.message == f"expression '{'-' * 57}...': nested too deeply (limit 100 levels)"
    assert deep.hint == "split it into several parameters"
    huge = rejection("1" * 5000)
    assert huge.message == f"expression '{'1' * 57}...': a number is too large (limit about 1.8e308)"
    hexadecimal = rejection("0x" + "f" * 300)
    assert hexadecimal.message == f"expression '0x{'f' * 55}...': a number is too large (limit about 1.8e308)"


def test_unexpected_failures_still_become_diagram_errors():
    assert rejection("min([])").message.startswith("expression 'min([])': cannot be evaluated (ValueError: ")
    assert rejection("s", {"s": "abc"}).message == (
        "expression 's': cannot be evaluated (ValueError: could not convert string to float: 'abc')")


@pytest.mark.parametrize("value, message, hint", [
    (True, "expected a number, got true", "true and false are not numbers; write 1 or 0"),
    ([1, False], "expected a number, got false", "true and false are not numbers; write 1 or 0"),
    (None, "expected a number, a list or an expression string, got null", None),
    ({"a": 1}, "expected a number, a list or an expression string, got dict", None),
    (float("inf"), "number inf is too large or not finite (limit about 1.8e308)", None),
    (float("nan"), "number nan is too large or not finite (limit about 1.8e308)", None),
    (10**400, "a number is too large (limit about 1.8e308)", None),
    ([[1, 2], [3]], "the items of the list have different shapes (2,) and (1,)",
     "every row of a matrix needs the same length"),
    (["q0", 1], "the items of the list have different shapes (3,) and ()",
     "every row of a matrix needs the same length"),
    ([[[1]]], "a list nested more than 2 deep; only vectors and matrices are allowed", None),
    ([1, "2*Gama"], "expression '2*Gama': unknown name 'Gama'", "did you mean 'Gamma'?"),
])
def test_yaml_value_rejections(value, message, hint):
    with pytest.raises(DiagramError) as info:
        evaluate_value(value, NAMES)
    assert (info.value.message, info.value.hint) == (message, hint)


@pytest.mark.parametrize("template", [
    "__import__('os').system('touch {path}')",
    "open('{path}', 'w')",
    "eval(\"open('{path}', 'w')\")",
    "exec(\"open('{path}', 'w')\")",
    "(lambda: __import__('os').system('touch {path}'))()",
    "[c for c in ().__class__.__base__.__subclasses__() if open('{path}', 'w')]",
    "getattr(__builtins__, 'open')('{path}', 'w')",
    "compile(\"open('{path}', 'w')\", 'x', 'eval')",
    "globals()['__builtins__'].open('{path}', 'w')",
])
def test_nothing_runs(template, tmp_path):
    path = tmp_path / "created"
    with pytest.raises(DiagramError):
        evaluate(template.format(path=path), {})
    assert not path.exists()


BOMBS = [
    "10**10**10",
    "9**9**9**9",
    "eye(10**9)",
    "zeros(10**6, 10**6)",
    "ones((10**6, 10**6))",
    "diag(ones(10**6))",
    "linspace(0, 1, 10**12)",
    "zeros(10**6, 1) + zeros(1, 10**6)",
    "ones(1000, 1000) @ ones(1000, 1000)",
    " * ".join(["ones(1000, 1000)"] * 300),
    " + ".join(["ones(1000, 1000)"] * 50),
    "[" + ", ".join(["ones(1000, 1000)"] * 50) + "]",
    "[" + ", ".join(["zeros(10**5)"] * 500) + "]",
    "exp(exp(exp(exp(10))))",
    "x" * 10**7,
    "1" * 9000,
    "0x" + "f" * 9000,
    "9" * 300 + "e9",
    "(" * 5000 + "1" + ")" * 5000,
    "[" * 5000 + "]" * 5000,
    "-" * 9000 + "1",
    "+".join(["1"] * 4000),
    "sin(" * 2000 + "1" + ")" * 2000,
]


@pytest.mark.parametrize("text", BOMBS, ids=lambda text: text[:30])
def test_work_bombs_are_rejected_fast(text):
    start = time.perf_counter()
    with pytest.raises(DiagramError):
        evaluate(text, NAMES)
    assert time.perf_counter() - start < 1.0


@settings(max_examples=300, deadline=1000)
@given(st.text(max_size=200))
def test_random_text_gives_a_finite_value_or_a_diagram_error(text):
    try:
        assert_finite(evaluate(text, NAMES))
    except DiagramError:
        pass


GOOD_LEAVES = ["0", "1", "2.5", "1e308", "1e-320", "10**6", "pi", "e", "q0", "M", "Gamma", "[]", "(1, 2)"]
BAD_LEAVES = ["t", "__x", "'s'", "1j", "True", "...", "q0.real", "not 1", "1 < 2", "open"]
LEAVES = st.one_of(
    st.sampled_from(GOOD_LEAVES * 4 + BAD_LEAVES),
    st.integers(-10**30, 10**30).map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
)
OPERATORS = ["+", "-", "*", "/", "//", "%", "**", "@"] * 3 + ["<", "and", "|", "^", "if 1 else"]
CALLEES = [*FUNCTIONS, "open", "__import__", "eval", "q0", "M.sum"]
EXPRESSIONS = st.recursive(LEAVES, lambda inner: st.one_of(
    st.tuples(inner, st.sampled_from(OPERATORS), inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(st.sampled_from(["-", "+"] * 3 + ["not ", "~"]), inner).map("".join),
    st.tuples(st.sampled_from(CALLEES), st.lists(inner, max_size=3)).map(
        lambda t: f"{t[0]}({', '.join(t[1])})"),
    st.lists(inner, max_size=4).map(lambda items: f"[{', '.join(items)}]"),
    st.tuples(inner, st.lists(st.integers(0, 3), min_size=1, max_size=2)).map(
        lambda t: f"{t[0]}[{', '.join(map(str, t[1]))}]"),
), max_leaves=30)


@settings(max_examples=500, deadline=1000)
@given(EXPRESSIONS)
def test_random_expressions_give_a_finite_value_or_a_diagram_error(text):
    try:
        assert_finite(evaluate(text, NAMES))
    except DiagramError:
        pass


YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20) | EXPRESSIONS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=2),
    max_leaves=20)


@settings(max_examples=300, deadline=1000)
@given(YAML_VALUES)
def test_random_yaml_values_give_a_finite_value_or_a_diagram_error(value):
    try:
        assert_finite(evaluate_value(value, NAMES))
    except DiagramError:
        pass


def test_a_parameter_may_be_named_like_a_python_keyword():
    assert evaluate("2*lambda + 1", {"lambda": 3.0}) == 7.0
    assert evaluate("[lambda, 1]", {"lambda": 3.0}).tolist() == [3.0, 1.0]
