"""Blocks of your own (SPEC 6.3): Function and ODE against closed forms, swept and fused as
single numpy runs are, their exact error messages, and blocksim.register."""

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim import Block, Port
from blocksim.backends import fused
from blocksim.cli import main
from blocksim.errors import AlgebraicLoopError, DiagramError, SimulationError
from blocksim.files.expr import evaluate
from blocksim.files.formula import Formula
from blocksim.library import CATALOGUE, ODE, Function
from conftest import LECTURE

JOINT = (LECTURE / "joint_space_control.yaml").read_text()
LAW = JOINT.replace('''  gain:    {type: Gain, gain: lambda}
  command: {type: Sum, signs: "++"}            # qdot = qdot_d + lambda q_tilde
''', '''  command: {type: Function, inputs: [qd_dot, e], expr: "qd_dot + lambda * e"}
''').replace('''  - error -> gain
  - planner.vel -> command.in1
  - gain -> command.in2
''', '''  - error -> command.e
  - planner.vel -> command.qd_dot
''')

LAG = '''
parameters: {tau: 0.5}
simulation: {t_final: 2.0, dt: 0.001, solver: rk4}
blocks:
  step: {type: Step, time: 0.0, before: [0.0, 0.0], after: [1.0, 2.0]}
  lag:  {type: ODE, inputs: [u], x0: [0.0, 0.0], dxdt: "(u - x) / tau"}
wires:
  - step -> lag.u
'''

# a double integrator under state feedback, k1 = k2 = 4: x'' + 4 x' + 4 x = 0, critically
# damped from x(0) = 1, x'(0) = 0: x = (1 + 2t) e^(-2t), x' = -4t e^(-2t)
FEEDBACK = '''
parameters: {k1: 4.0, k2: 4.0, K: [k1, k2]}
simulation: {t_final: 3.0, dt: 0.001, solver: rk4}
blocks:
  plant: {type: ODE, inputs: [u], x0: [1.0, 0.0], dxdt: "[x[1], u]"}
  ctrl:  {type: Function, inputs: [x], outputs: {u: "-K @ x", energy: "0.5 * (x @ x)"}}
wires:
  - ctrl.u -> plant.u
  - plant -> ctrl.x
'''

# most of the language on the loop's path, with names and values found nowhere else
EVERYTHING = '''
parameters: {zq_gain: 1.23456789, zq_matrix: [[0.0, 1.0], [-2.0, -0.5]], zq_row: [0.25, -0.75]}
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  zq_plant: {type: ODE, inputs: [u, m], x0: [1.0, -0.5], dxdt: "zq_matrix @ x + [0, u] - 0.1 * m"}
  zq_rot:   {type: ODE, x0: [[1, 0], [0, 1]], dxdt: "zq_matrix @ x", output: "x[0] + x[:, 1]"}
  zq_ctrl:  {type: Function, inputs: [x, r], outputs: {
      u: "-(zq_gain ** 2) * sin(x[0]) / (1 + x @ x) + min(x) - max(abs(x[1]), 0.1) + zq_row @ x",
      m: "diag(x) @ x + [[1, 2], [3, 4]] @ x[0:2] - sqrt(1 + x * x) % 2 + exp(-x) // 1 + r @ diag(r)",
      s: "hypot(x[0], r[1]) + atan2(x[1], 2) + x[1:][0] ** 2 + log(1 + x[0] ** 2) - tanh(r[0])"}}
wires:
  - zq_ctrl.u -> zq_plant.u
  - zq_ctrl.m -> zq_plant.m
  - zq_plant -> zq_ctrl.x
  - zq_rot -> zq_ctrl.r
'''


def same(a, b, tolerance=1e-12):
    """Every signal of two results equal to `tolerance` relative to its largest value."""
    assert a.names == b.names
    for name in a.names:
        scale = max(1.0, float(np.abs(b[name]).max()))
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=tolerance * scale, err_msg=name)


@pytest.mark.parametrize("text", [
    "-K @ q + lam * [q[1], -q[0]] + t", "M @ q", "q @ M", "M @ M - M * s", "q @ q", "M[1]",
    "M[0, 1] * q", "diag(M) + diag(q)[0]", "min(M) + max(q) + min(q, s)", "[M[0], q]",
    "atan2(q, s) + hypot(q[0], s)", "sqrt(abs(M)) ** 2 / (1 + s * s) // 0.5 % 3", "K",
])
def test_a_batched_evaluation_is_each_variants_evaluation(text):
    """Signals with batch axes in front (some batched, some not): the language acts on their
    own axes, as the parameter evaluator does on one variant's values."""
    rng = np.random.default_rng(7)
    parameters = {"K": np.array([[1.0, 2.0], [3.0, 4.0]]), "lam": 0.5}
    values = {"q": rng.normal(size=(2, 3, 2)), "M": rng.normal(size=(3, 2, 2)),
              "s": rng.normal(size=(2, 1)), "t": 0.25}
    shapes = {"q": (2,), "M": (2, 2), "s": (), "t": ()}
    expression = Formula(text, parameters).compile(["q", "M", "s", "t"], "expr")
    out = expression(values, shapes)
    assert out.shape == (2, 3) + expression.shape(shapes)
    for i, j in np.ndindex(2, 3):
        one = {name: np.broadcast_to(v, (2, 3) + shapes[name])[i, j] for name, v in values.items()}
        np.testing.assert_allclose(out[i, j], evaluate(text, {**parameters, **one}), rtol=1e-14, atol=1e-14)


def test_an_ode_lag_of_a_step_is_one_minus_e_to_the_minus_t_over_tau(write_diagram):
    result = blocksim.load(write_diagram(LAG)).run()
    expected = np.array([1.0, 2.0]) * (1 - np.exp(-result.t / 0.5))[:, None]
    assert np.abs(result["lag.out"] - expected).max() < 1e-12


def test_a_function_of_the_lectures_law_gives_the_sum_and_gain_diagrams_traces(write_diagram):
    law = blocksim.load(write_diagram(LAW)).run()
    lecture = blocksim.load(LECTURE / "joint_space_control.yaml").run()
    for name in ("robot.q", "error.out", "planner.pos"):
        np.testing.assert_allclose(law[name], lecture[name], rtol=0, atol=1e-12)
    np.testing.assert_allclose(law["command.out"], lecture["command.out"], rtol=0, atol=1e-12)


def test_named_outputs_close_a_loop_through_an_ode(write_diagram):
    result = blocksim.load(write_diagram(FEEDBACK)).run()
    t = result.t
    x, v = (1 + 2 * t) * np.exp(-2 * t), -4 * t * np.exp(-2 * t)
    assert np.abs(result["plant.out"] - np.stack([x, v], axis=-1)).max() < 1e-10
    assert np.abs(result["ctrl.u"] - (-4 * x - 4 * v)).max() < 1e-9
    assert np.abs(result["ctrl.energy"] - 0.5 * (x * x + v * v)).max() < 1e-10
    assert result["ctrl.u"].shape == result["ctrl.energy"].shape == (len(t),)


def test_an_ode_with_a_matrix_state_is_the_matrix_exponential(write_diagram):
    from scipy.linalg import expm
    result = blocksim.load(write_diagram(EVERYTHING)).run()
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    expected = np.array([(E[0] + E[:, 1]) for E in (expm(A * t) for t in result.t)])
    assert np.abs(result["zq_rot.out"] - expected).max() < 1e-11


def test_expressions_of_time_a_source_and_a_forced_ode(write_diagram):
    text = """
parameters: {w: 3.0}
simulation: {t_final: 4.0, dt: 0.001, solver: rk4}
blocks:
  wave:   {type: Function, expr: "[sin(w * t), t ** 2]"}
  forced: {type: ODE, x0: 0.0, dxdt: "cos(t) - x", output: "2 * x + t"}
wires: []
"""
    result = blocksim.load(write_diagram(text)).run()
    t = result.t
    np.testing.assert_allclose(result["wave.out"], np.stack([np.sin(3 * t), t * t], axis=-1),
                               rtol=0, atol=1e-15)
    x = (np.cos(t) + np.sin(t) - np.exp(-t)) / 2  # x' + x = cos t, x(0) = 0
    assert np.abs(result["forced.out"] - (2 * x + t)).max() < 1e-11


def test_shapes_store_nothing_on_the_blocks(write_diagram):
    diagram = blocksim.load(write_diagram(EVERYTHING))
    for name, block in diagram.blocks.items():
        before = {key: id(value) for key, value in vars(block).items()}
        block.shapes(diagram.signatures[name].inputs)
        assert {key: id(value) for key, value in vars(block).items()} == before, name


def test_a_swept_parameter_inside_an_expression_runs_in_one_pass(write_diagram):
    diagram = blocksim.load(write_diagram(LAW))
    values = np.array([1.0, 4.0, 8.0])
    sweep = diagram.run(set={"lambda": values})
    assert isinstance(sweep.diagram.blocks["command"], Function)  # batched, not variant by variant
    for j, value in enumerate(values):
        single = diagram.run(set={"lambda": value})
        for name in ("robot.q", "command.out"):
            np.testing.assert_allclose(sweep[name][:, j], single[name], rtol=0, atol=1e-12)


def test_a_swept_time_constant_and_initial_state_of_an_ode(write_diagram):
    diagram = blocksim.load(write_diagram(LAG))
    taus, starts = np.array([0.25, 0.5, 1.0]), np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0]])
    sweep = diagram.run(set={"tau": taus, "lag.x0": starts})
    assert isinstance(sweep.diagram.blocks["lag"], ODE)
    for j in range(3):
        single = diagram.run(set={"tau": taus[j], "lag.x0": starts[j]})
        np.testing.assert_allclose(sweep["lag.out"][:, j], single["lag.out"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("text", [LAW, FEEDBACK, EVERYTHING], ids=["law", "feedback", "everything"])
def test_fused_gives_the_numpy_traces(write_diagram, text):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(write_diagram(text))
    result = diagram.run(fused=True)
    assert result.fused is True
    same(result, diagram.run())


def test_a_fused_sweep_of_a_parameter_inside_an_expression(write_diagram):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(write_diagram(FEEDBACK))
    sweep = {"k1": np.array([1.0, 4.0, 9.0]), "plant.x0": np.array([[1.0, 0.0], [0.5, 1.0], [0.0, 2.0]])}
    result = diagram.run(set=sweep, fused=True, t_final=1.0)
    assert result.fused is True
    same(result, diagram.run(set=sweep, t_final=1.0))


def test_the_fused_code_holds_nothing_of_the_diagram(write_diagram):
    diagram = blocksim.load(write_diagram(EVERYTHING))
    source = fused.Program(diagram, "rk4", diagram.signals).source
    assert "zq_" not in source and "1.23456789" not in source and "0.75" not in source


def test_an_expression_without_a_scalar_form_leaves_the_fused_mode_to_say_so(write_diagram):
    text = FEEDBACK.replace('"-K @ x"', '"-K @ floor(x)"')
    with pytest.raises(DiagramError, match=r"block 'ctrl' \(Function\) has no fused form"):
        blocksim.load(write_diagram(text)).run(fused=True)


def test_an_ode_whose_output_reads_its_input_passes_it_through(write_diagram):
    text = FEEDBACK.replace('dxdt: "[x[1], u]"}', 'dxdt: "[x[1], u]", output: "x + u"}')
    loop = "algebraic loop through 'ctrl', 'plant': ctrl.u -> plant.u -> plant.out -> ctrl.x"
    with pytest.raises(AlgebraicLoopError, match=loop):
        blocksim.load(write_diagram(text))
    lag = ODE(x0=0.0, dxdt=Formula("u", {}), inputs=["u"], output=Formula("2 * x", {}))
    assert lag.feedthrough is False


SOURCE = "  src: {type: Constant, value: [1.0, 2.0]}\n"
FED = "  - src -> f.u\n"


def diagram(blocks, wires=FED):
    return ("parameters: {lam: 4.0, tau: 0.5, K: [[1.0, 2.0], [3.0, 4.0]]}\n"
            "simulation: {t_final: 0.1, dt: 0.01}\nblocks:\n" + SOURCE + blocks + "wires:\n" + wires)


MISFIT = ("dx/dt must have one entry per component of x0, e.g. [x[1], -wn**2 * x[0]], or give "
          "x0 the shape of dx/dt")
ALLOWED = ("an expression may use numbers, earlier parameters, pi, e, + - * / // % ** @, lists "
           "[a, b], indices q0[1] and the functions in blocksim.files.expr.FUNCTIONS")


@pytest.mark.parametrize("block, wires, message", [
    ('  f: {type: Function, inputs: [qd_dot, e], expr: "qd_dot + lam * err"}\n',
     "  - src -> f.qd_dot\n  - src -> f.e\n",
     ":5: block 'f' (Function): expr \"qd_dot + lam * err\": unknown name 'err'; did you mean 'e'?"),
    ('  f: {type: Function, inputs: [u], expr: "u +"}\n', FED,
     ":5: block 'f' (Function): expr \"u +\": syntax error at the end: invalid syntax"),
    ('  f: {type: Function, inputs: [u], expr: "open(u)"}\n', FED,
     ":5: block 'f' (Function): expr \"open(u)\": unknown function 'open'; the functions are sin, "
     "cos, tan, asin, acos, atan, sinh, cosh, tanh, exp, log, log10, log2, sqrt, abs, floor, ceil, "
     "round, radians, degrees, atan2, hypot, min, max, eye, zeros, ones, diag, linspace"),
    ('  f: {type: Function, inputs: [u], expr: "u.__class__"}\n', FED,
     f":5: block 'f' (Function): expr \"u.__class__\": attribute access '.__class__' is not "
     f"allowed; {ALLOWED}"),
    ('  f: {type: Function, inputs: [u], expr: "u if u else 0"}\n', FED,
     f":5: block 'f' (Function): expr \"u if u else 0\": if/else is not allowed; {ALLOWED}"),
    ('  f: {type: Function, inputs: [u], outputs: {a: "zeros(u[0])"}}\n', FED,
     ":5: block 'f' (Function): outputs.a \"zeros(u[0])\": the arguments of zeros() must be "
     "constants, not signals; they fix the shape of its result"),
    ('  f: {type: Function, inputs: [u], expr: "K @ u + [1, 2, 3]"}\n', FED,
     ":7: block 'f' (Function), input 'u' (from src.out): expr \"K @ u + [1, 2, 3]\": shapes (2,) "
     "and (3,) do not match in 'K @ u + [1, 2, 3]'"),
    ('  f: {type: Function, inputs: [u], expr: "u[2]"}\n', FED,
     ":7: block 'f' (Function), input 'u' (from src.out): expr \"u[2]\": index [2] is out of range "
     "for 'u' of shape (2,)"),
    ('  f: {type: Function, inputs: [u], expr: "lam / 0 + u"}\n', FED,
     ":5: block 'f' (Function): expr \"lam / 0 + u\": division by zero in 'lam / 0'"),
    ('  f: {type: Function, inputs: [t], expr: "t"}\n', FED,
     ":5: block 'f' (Function): inputs: 't' is taken: it names the time"),
    ('  f: {type: Function, inputs: [u], expr: "u", outputs: {a: "u"}}\n', FED,
     ":5: block 'f' (Function): give expr (one output 'out') or outputs (named outputs), one of "
     "the two; e.g. expr: \"qd_dot + lam * e\""),
    ('  f: {type: ODE, inputs: [u], x0: [0.0, 0.0], dxdt: "[x[0], x[1], 0]"}\n', FED,
     ":5: block 'f' (ODE): dxdt \"[x[0], x[1], 0]\" has shape (3,); the state (x0) has shape (2,); "
     f"{MISFIT}"),
    ('  f: {type: ODE, inputs: [u], x0: 0.0, dxdt: "u - x"}\n', FED,
     ":7: block 'f' (ODE), input 'u' (from src.out): dxdt \"u - x\" has shape (2,); the state (x0) "
     f"has shape (); {MISFIT}"),
    ('  f: {type: ODE, x0: [1.0, 0.0], dxdt: "x[0] * lam"}\n', "",
     ":5: block 'f' (ODE): dxdt \"x[0] * lam\" has shape (); the state (x0) has shape (2,); "
     f"{MISFIT}"),
    ('  f: {type: ODE, inputs: [u], x0: [1.0, 0.0], dxdt: "x[0] * u[0]"}\n', FED,
     ":7: block 'f' (ODE), input 'u' (from src.out): dxdt \"x[0] * u[0]\" has shape (); the state "
     f"(x0) has shape (2,); {MISFIT}"),
    ('  f: {type: Function, inputs: [u], expr: "u[0] * lam", shape: [2]}\n', FED,
     ":7: block 'f' (Function), input 'u' (from src.out): expr \"u[0] * lam\" has shape (); shape "
     "declares (2,); write the expression so that it has shape (2,), or declare shape: []"),
    ('  f: {type: Function, expr: "[t, t, t]", shape: [2]}\n', "",
     ":5: block 'f' (Function): expr \"[t, t, t]\" has shape (3,); shape declares (2,); write the "
     "expression so that it has shape (2,), or declare shape: [3]"),
    ('  f: {type: Function, inputs: [u], outputs: {a: "u", b: "u @ u"}, shape: {b: [2]}}\n', FED,
     ":7: block 'f' (Function), input 'u' (from src.out): outputs.b \"u @ u\" has shape (); "
     "shape.b declares (2,); write the expression so that it has shape (2,), or declare "
     "shape: {b: []}"),
    ('  f: {type: Function, inputs: [u], outputs: {a: "u"}, shape: {A: [2]}}\n', FED,
     ":5: block 'f' (Function): shape: 'A' is not one of the outputs; did you mean 'a'?"),
    ('  f: {type: ODE, inputs: [x], x0: 0.0, dxdt: "-x"}\n', "  - src -> f.x\n",
     ":5: block 'f' (ODE): inputs: 'x' is taken: it names the state"),
], ids=["unknown name", "syntax", "unknown function", "attribute", "if-else", "sized by a signal",
        "shapes", "index", "division by zero", "input t", "expr and outputs", "ode shape",
        "ode shape of an input", "ode scalar rate", "ode scalar rate of an input",
        "function shape", "function shape of a constant", "function named shape",
        "function shape of no output", "input x"])
def test_exact_errors(write_diagram, block, wires, message):
    path = write_diagram(diagram(block, wires))
    with pytest.raises(DiagramError) as caught:
        blocksim.load(path)
    assert str(caught.value) == f"{path}{message}"


@pytest.mark.parametrize("text", [
    "__import__('os').system('touch pwned')", "(lambda: u)()", "[c for c in u]", "u.__class__",
    "eval('u')", "getattr(u, 'real')", "u[u]", "u[::2]", "{}", "f'{u}'", "u and u", "u < 1",
    "x := u", "*u", "u[0](1)", "zeros(10**9) + u", "-" * 300 + "u", "u" + " + u" * 5000,
    "sum(u)", "t.real", "...", "None + u", "True * u", "b'1' + u", "1j * u",
])
def test_an_attack_in_an_expression_is_only_a_diagram_error(write_diagram, text):
    path = write_diagram(diagram(f"  f: {{type: Function, inputs: [u], expr: {text!r}}}\n"))
    with pytest.raises(DiagramError) as caught:
        blocksim.load(path)
    assert str(caught.value).startswith(f"{path}:5: block 'f' (Function): expr \"")
    assert not (path.parent / "pwned").exists()


def test_a_signal_that_is_not_finite_names_the_block_and_the_time(write_diagram):
    text = diagram('  i: {type: Integrator, x0: [1.0, 1.0]}\n'
                   '  f: {type: Function, inputs: [u], expr: "1 / (u - 1)"}\n',
                   "  - src -> i\n  - i -> f.u\n")
    with pytest.raises(SimulationError) as caught:
        blocksim.load(write_diagram(text)).run()
    assert str(caught.value) == ("block 'f': signal 'f.out' is not finite at t = 0 s; the traces "
                                 "up to that instant are kept")


def test_the_catalogue_lists_function_and_ode_with_their_origin():
    runner = CliRunner()
    rows = {line.split()[0]: line for line in runner.invoke(main, ["blocks"]).output.splitlines()[1:]
            if line.strip()}
    assert rows["Function"].split()[2] == "blocksim" and rows["ODE"].split()[2] == "blocksim"
    described = runner.invoke(main, ["blocks", "Function"]).output
    assert "  equation: out = expr(inputs, t), or out_k = outputs[k](inputs, t)" in described
    assert all(f"    {name} " in described for name in ("inputs", "expr", "outputs"))


class Doubler(Block):
    """out = 2 in.

    Ports: in -> out.
    """

    equation = "out = 2 in"

    def __init__(self):
        self.inputs, self.outputs = (Port("in"),), (Port("out"),)

    def shapes(self, inputs):
        return {"out": inputs["in"]}

    def output(self, t, x, u):
        return {"out": 2 * u["in"]}


@pytest.fixture
def registry(monkeypatch):
    """The catalogue as it is, restored after the test."""
    monkeypatch.setattr(CATALOGUE, "_types", dict(CATALOGUE._types))
    return CATALOGUE


def test_a_registered_python_block_runs_from_a_diagram(registry):
    assert blocksim.register(Doubler) is Doubler and blocksim.register(Doubler) is Doubler
    result = blocksim.load({"simulation": {"t_final": 1.0, "dt": 0.1},
                            "blocks": {"clock": {"type": "Clock"}, "twice": {"type": "Doubler"}},
                            "wires": ["clock -> twice"]}).run()
    np.testing.assert_allclose(result["twice.out"], 2 * result.t, rtol=0, atol=1e-15)
    row = next(line for line in CliRunner().invoke(main, ["blocks"]).output.splitlines()
               if line.startswith("Doubler "))
    assert row.split() == ["Doubler", "in", "out", "register", "out", "=", "2", "in"]


def test_register_takes_a_block_class_of_a_new_name(registry):
    with pytest.raises(TypeError) as caught:
        blocksim.register(Doubler())
    assert str(caught.value).startswith("blocksim.register takes a subclass of blocksim.Block, not <")

    class Gain(Doubler):
        """A second Gain."""

    with pytest.raises(ValueError) as caught:
        blocksim.register(Gain)
    assert str(caught.value) == ("block type 'Gain' is taken by blocksim.library.math.Gain (from "
                                 "blocksim); give your class another name")


@pytest.mark.parametrize("rate", [{}, {"sample_time": 0.01}], ids=["continuous", "sampled"])
def test_an_expression_of_t_runs_fused_as_in_numpy(rate):
    """x' = sin(3t) - x + cos(t) through a Function and an ODE, both reading t."""
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load({
        "simulation": {"t_final": 1.0, "dt": 0.001},
        "blocks": {"f": {"type": "Function", "inputs": ["x"], "expr": "sin(3*t) - x", **rate},
                   "x": {"type": "ODE", "inputs": ["u"], "x0": 0.0, "dxdt": "u + cos(t)"}},
        "wires": ["x -> f.x", "f -> x.u"]})
    numpy, fused = diagram.run(engine="numpy"), diagram.run(engine="fused")
    assert fused.engine == "fused"
    for name in ("x.out", "f.out"):
        np.testing.assert_allclose(fused[name], numpy[name], rtol=0, atol=1e-12)
