"""Linear systems (blocksim/library/linear.py): StateSpace and TransferFunction against
scipy.signal.lsim, DiscreteStateSpace and DiscreteTransferFunction against dlsim, their
sweeps against their single runs, the fused mode against numpy, and their errors."""

import importlib.util

import numpy as np
import pytest
import scipy.signal as sg

import blocksim
from blocksim.errors import AlgebraicLoopError, DiagramError, ParameterError, SimulationError
from blocksim.files.batch import prepare
from blocksim.library import DiscreteStateSpace, StateSpace, TransferFunction
from blocksim.present.catalogue import describe

RK4 = {"t_final": 2.0, "dt": 0.001, "solver": "rk4"}
INPUTS = {"step": {"type": "Step", "time": 0.0}, "ramp": {"type": "Ramp", "slope": 0.5}}
FRACTIONS = [([1.0], [0.5, 1.0]), ([2.0, 1.0], [1.0, 3.0, 2.0]), ([1.0, 2.0, 3.0], [1.0, 3.0, 2.0]),
             ([1.0, 0.5], [1.0, 0.4, 2.0, 0.3])]
MIMO = dict(A=[[-1.0, 2.0, 0.0], [-2.0, -1.0, 0.5], [0.0, 0.3, -3.0]],
            B=[[1.0, 0.0], [0.0, 1.0], [0.5, 0.2]], C=[[1.0, 0.0, 1.0], [0.0, 2.0, 0.0]],
            D=[[0.0, 0.1], [0.3, 0.0]], x0=[0.2, -0.1, 0.4])


def one_block(block, source="step", simulation=RK4):
    return blocksim.load({"simulation": simulation, "blocks": {"u": INPUTS[source], "g": block},
                          "wires": ["u -> g"]})


def lsim(system, u, t, x0=None):
    return sg.lsim(tuple(np.asarray(m, dtype=float) for m in system), u, t, X0=x0)[1]


def input_of(source, t):
    return np.ones_like(t) if source == "step" else 0.5 * t


@pytest.mark.parametrize("source", ["step", "ramp"])
@pytest.mark.parametrize("num, den", FRACTIONS)
def test_a_transfer_function_equals_lsim(num, den, source):
    result = one_block({"type": "TransferFunction", "num": num, "den": den}, source).run()
    want = lsim((num, den), input_of(source, result.t), result.t)
    np.testing.assert_allclose(result["g.out"], want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("source", ["step", "ramp"])
def test_a_state_space_equals_lsim(source):
    system = {"type": "StateSpace", **MIMO}
    blocks = {"u": INPUTS[source], "m": {"type": "Mux", "n": 2}, "g": system,
              "c": {"type": "Constant", "value": -0.5}}
    result = blocksim.load({"simulation": RK4, "blocks": blocks,
                            "wires": ["u -> m.in1", "c -> m.in2", "m -> g"]}).run()
    u = np.stack([input_of(source, result.t), -0.5 * np.ones_like(result.t)], axis=-1)
    want = lsim((MIMO["A"], MIMO["B"], MIMO["C"], MIMO["D"]), u, result.t, MIMO["x0"])
    np.testing.assert_allclose(result["g.out"], want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau"])
def test_adaptive_solvers_meet_their_tolerance(solver):
    num, den = FRACTIONS[3]
    result = one_block({"type": "TransferFunction", "num": num, "den": den}, "ramp").run(
        solver=solver, rtol=1e-9, atol=1e-12)
    want = lsim((num, den), 0.5 * result.t, result.t)
    np.testing.assert_allclose(result["g.out"], want, rtol=1e-6, atol=1e-9)


def test_a_vector_input_is_filtered_per_component():
    blocks = {"a": INPUTS["step"], "b": INPUTS["ramp"], "m": {"type": "Mux", "n": 2},
              "g": {"type": "TransferFunction", "num": [2.0, 1.0], "den": [1.0, 3.0, 2.0],
                    "shape": [2]}}
    result = blocksim.load({"simulation": RK4, "blocks": blocks,
                            "wires": ["a -> m.in1", "b -> m.in2", "m -> g"]}).run()
    for i, source in enumerate(("step", "ramp")):
        want = lsim(([2.0, 1.0], [1.0, 3.0, 2.0]), input_of(source, result.t), result.t)
        np.testing.assert_allclose(result["g.out"][:, i], want, rtol=0, atol=1e-9)


def test_a_loop_closes_through_a_strictly_proper_transfer_function():
    """Unity feedback around 1/(s (s + 1)): the closed loop is 1/(s^2 + s + 1)."""
    blocks = {"r": INPUTS["step"], "e": {"type": "Sum", "signs": "+-"},
              "g": {"type": "TransferFunction", "num": [1.0], "den": [1.0, 1.0, 0.0]}}
    result = blocksim.load({"simulation": RK4, "blocks": blocks,
                            "wires": ["r -> e.in1", "g -> e.in2", "e -> g"]}).run()
    want = lsim(([1.0], [1.0, 1.0, 1.0]), np.ones_like(result.t), result.t)
    np.testing.assert_allclose(result["g.out"], want, rtol=0, atol=1e-9)


def test_a_loop_through_direct_feedthrough_is_algebraic():
    blocks = {"r": INPUTS["step"], "e": {"type": "Sum", "signs": "+-"},
              "g": {"type": "TransferFunction", "num": [1.0, 0.0], "den": [1.0, 1.0]}}
    with pytest.raises(AlgebraicLoopError):
        blocksim.load({"blocks": blocks, "wires": ["r -> e.in1", "g -> e.in2", "e -> g"]})


def test_the_realisation_is_scipys():
    block = TransferFunction([2.0, 1.0], [1.0, 3.0, 2.0], shape=[2])
    A, B, C, D = sg.tf2ss([2.0, 1.0], [1.0, 3.0, 2.0])
    np.testing.assert_array_equal(block.A, np.kron(np.eye(2), A))
    np.testing.assert_array_equal(block.C, np.kron(np.eye(2), C))
    assert not block.feedthrough and block.shapes({"in": (2,)}) == {"out": (2,)}


@pytest.mark.parametrize("kwargs, param, message", [
    (dict(num=[1.0, 0.0, 0.0], den=[1.0, 1.0]), "num",
     "the transfer function is improper: num has degree 2, den degree 1"),
    (dict(num=[1.0], den=[0.0, 1.0, 2.0]), "den",
     "den must not start with 0 (its highest power of s), got [0.0, 1.0, 2.0]"),
    (dict(num=[1.0], den=[2.0]), "den", "den has degree 0: num/den is a constant"),
    (dict(num=[[1.0]], den=[1.0, 1.0]), "num",
     "num must be a list of coefficients, highest power of s first, got shape (1, 1)"),
    (dict(num=[1.0], den=[1.0, 1.0], shape=[0]), "shape",
     "shape must be a list of whole numbers >= 1, not [0.0]"),
    (dict(num=[1.0], den=[1.0, 1.0], shape=[2000]), "den",
     ("the transfer function would have 2000 states (order 1 for each of 2000 components); "
      "at most 1000")),
    (dict(num=[1e300], den=[1e-300, 1.0]), "den",
     "num and den divided by den's first coefficient (1e-300) overflow"),
])
def test_transfer_function_errors(kwargs, param, message):
    with pytest.raises(ParameterError) as info:
        TransferFunction(**kwargs)
    assert (info.value.param, info.value.message) == (param, message)


@pytest.mark.parametrize("kwargs, param, message", [
    (dict(A=[[1.0, 2.0, 3.0]], B=[1.0], C=[1.0]), "A",
     "A must be a square matrix, got shape (1, 3)"),
    (dict(A=[[0.0, 1.0], [-1.0, 0.0]], B=[1.0, 2.0, 3.0], C=[1.0, 0.0]), "B",
     "B has 3 rows but A has 2: one row per state"),
    (dict(A=[[0.0, 1.0], [-1.0, 0.0]], B=[0.0, 1.0], C=[1.0, 0.0, 0.0]), "C",
     "C has 3 columns but A has 2: one column per state"),
    (dict(A=[[0.0, 1.0], [-1.0, 0.0]], B=[0.0, 1.0], C=[1.0, 0.0], D=[1.0, 2.0]), "D",
     "D must be 1 x 1 (a row per output of C, a column per input of B), got shape (2,)"),
    (dict(A=[[0.0, 1.0], [-1.0, 0.0]], B=[0.0, 1.0], C=[1.0, 0.0], x0=[1.0, 2.0, 3.0]), "x0",
     "x0 has 3 values but A has 2 states"),
])
def test_state_space_errors(kwargs, param, message):
    with pytest.raises(ParameterError) as info:
        StateSpace(**kwargs)
    assert (info.value.param, info.value.message) == (param, message)


def test_a_wrong_input_shape_is_named_with_what_to_do():
    blocks = {"u": {"type": "Constant", "value": [1.0, 2.0]},
              "g": {"type": "TransferFunction", "num": [1.0], "den": [1.0, 1.0]}}
    with pytest.raises(DiagramError) as info:
        blocksim.load({"blocks": blocks, "wires": ["u -> g"]})
    assert str(info.value) == (
        "<diagram>: block 'g' (TransferFunction), input 'in' (from u.out): TransferFunction "
        "takes an input of shape (), got (2,); give shape: [2] to filter each component of "
        "the input")


def test_a_swept_coefficient_equals_each_single_run():
    diagram = one_block({"type": "TransferFunction", "num": [2.0, 1.0], "den": [1.0, 3.0, 2.0]})
    dens = np.array([[1.0, 3.0, 2.0], [1.0, 1.0, 4.0], [1.0, 0.2, 9.0]])
    batched = prepare(diagram.spec, {"g.den": dens})
    assert not getattr(batched.blocks["g"], "per_variant", False)  # one block computes all
    result = diagram.run(set={"g.den": dens})
    for i, den in enumerate(dens):
        single = diagram.run(set={"g.den": den})
        np.testing.assert_allclose(result["g.out"][:, i], single["g.out"], rtol=0, atol=1e-12)


def test_a_sweep_that_adds_a_feedthrough_is_refused():
    diagram = one_block({"type": "TransferFunction", "num": [0.0, 1.0], "den": [1.0, 1.0]})
    with pytest.raises(ParameterError, match="makes its direct feedthrough nonzero"):
        diagram.run(set={"g.num": np.array([[0.0, 1.0], [1.0, 1.0]])})


FUSED_BLOCKS = [{"type": "TransferFunction", "num": [1.0, 2.0, 3.0], "den": [1.0, 3.0, 2.0]},
                {"type": "TransferFunction", "num": [1.0, 0.5], "den": [1.0, 0.4, 2.0, 0.3]},
                {"type": "StateSpace", **{k: MIMO[k] for k in ("A", "C", "x0")},
                 "B": [[1.0], [0.0], [0.5]], "D": [[0.0], [0.3]]}]


@pytest.mark.parametrize("block", FUSED_BLOCKS, ids=["proper", "strictly-proper", "state-space"])
def test_fused_equals_numpy(block):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = one_block(block, "ramp")
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    np.testing.assert_allclose(fused["g.out"], numpy["g.out"], rtol=0, atol=1e-12)


def test_a_fused_sweep_equals_numpy():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = one_block(FUSED_BLOCKS[1], "ramp")
    nums = np.array([[1.0, 0.5], [2.0, -1.0], [0.0, 3.0]])
    fused, numpy = diagram.run(set={"g.num": nums}, fused=True), diagram.run(set={"g.num": nums})
    assert fused.fused
    np.testing.assert_allclose(fused["g.out"], numpy["g.out"], rtol=0, atol=1e-12)


def test_a_transfer_function_box_shows_its_fraction():
    assert TransferFunction([2.0, -1.0], [1.0, 3.0, 0.0]).label() == \
        "$\\dfrac{2s - 1}{s^{2} + 3s}$"
    assert TransferFunction([1.0], [1.0, 1.0], shape=[3]).label() == "$\\dfrac{1}{s + 1}$"


@pytest.mark.parametrize("name", ["StateSpace", "TransferFunction", "DiscreteStateSpace",
                                  "DiscreteTransferFunction"])
def test_each_type_documents_its_ports_and_equation(name):
    text = describe(name)
    assert "inputs:   in" in text and "outputs:  out" in text and "equation: " in text


# Discrete: exact at the hits against scipy.signal.dlsim.

DISCRETE = {"simulation": {"t_final": 1.0, "dt": 0.001, "solver": "rk4"}}


def hits(result, period, offset=0.0):
    """The samples at the hits, and the hit times."""
    times = np.arange(offset, result.t[-1] + 1e-12, period)
    return np.round(times / 0.001).astype(int), times


@pytest.mark.parametrize("offset, solver", [(0.0, "rk4"), (0.004, "rk4"), (0.004, "rk45")])
def test_a_discrete_transfer_function_equals_dlsim(offset, solver):
    num, den = [0.5, 0.2], [1.0, -1.2, 0.5]
    blocks = {"u": {"type": "Sine", "omega": 3.0},
              "g": {"type": "DiscreteTransferFunction", "num": num, "den": den,
                    "sample_time": 0.01, "offset": offset}}
    result = blocksim.load({**DISCRETE, "blocks": blocks, "wires": ["u -> g"]}).run(solver=solver)
    index, times = hits(result, 0.01, offset)
    want = sg.dlsim((np.array(num), np.array(den), 0.01), np.sin(3.0 * times))[1][:, 0]
    np.testing.assert_allclose(result["g.out"][index], want, rtol=0, atol=1e-12)
    between = index[:-1] + 5  # held between hits
    np.testing.assert_array_equal(result["g.out"][between], result["g.out"][index[:-1]])


def test_a_discrete_state_space_equals_dlsim():
    A, B, C, D = (np.array(MIMO[name]) for name in ("A", "B", "C", "D"))
    A = 0.3 * A  # stable in discrete time: eigenvalues inside the unit circle
    blocks = {"a": {"type": "Sine", "omega": 3.0}, "b": {"type": "Ramp"},
              "m": {"type": "Mux", "n": 2},
              "g": {"type": "DiscreteStateSpace", "A": A.tolist(), "B": B.tolist(),
                    "C": C.tolist(), "D": D.tolist(), "x0": MIMO["x0"], "sample_time": 0.02}}
    result = blocksim.load({**DISCRETE, "blocks": blocks,
                            "wires": ["a -> m.in1", "b -> m.in2", "m -> g"]}).run()
    index, times = hits(result, 0.02)
    u = np.stack([np.sin(3.0 * times), times], axis=-1)
    want = sg.dlsim((A, B, C, D, 0.02), u, x0=MIMO["x0"])[1]
    np.testing.assert_allclose(result["g.out"][index], want, rtol=0, atol=1e-12)


def test_a_discrete_loop_closes_through_a_strictly_proper_one():
    """Unity feedback around 0.5/(z - 1): y_(k+1) = y_k + 0.5 (r - y_k)."""
    blocks = {"r": INPUTS["step"], "e": {"type": "Sum", "signs": "+-"},
              "g": {"type": "DiscreteTransferFunction", "num": [0.5], "den": [1.0, -1.0],
                    "sample_time": 0.1}}
    result = blocksim.load({**DISCRETE, "blocks": blocks,
                            "wires": ["r -> e.in1", "g -> e.in2", "e -> g"]}).run()
    index, times = hits(result, 0.1)
    np.testing.assert_allclose(result["g.out"][index], 1.0 - 0.5 ** np.arange(len(times)),
                               rtol=0, atol=1e-12)


def test_a_swept_discrete_coefficient_equals_each_single_run():
    blocks = {"u": {"type": "Sine", "omega": 3.0},
              "g": {"type": "DiscreteTransferFunction", "num": [0.5, 0.2], "den": [1.0, -1.2, 0.5],
                    "sample_time": 0.01}}
    diagram = blocksim.load({**DISCRETE, "blocks": blocks, "wires": ["u -> g"]})
    dens = np.array([[1.0, -1.2, 0.5], [1.0, -0.5, 0.1]])
    result = diagram.run(set={"g.den": dens})
    for i, den in enumerate(dens):
        np.testing.assert_allclose(result["g.out"][:, i], diagram.run(set={"g.den": den})["g.out"],
                                   rtol=0, atol=1e-12)


def test_a_discrete_block_runs_fused_as_numpy():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    blocks = {"u": {"type": "Sine", "omega": 3.0},
              "g": {"type": "DiscreteStateSpace", "A": [[0.5, 0.1], [0.0, 0.8]], "B": [1.0, 0.5],
                    "C": [1.0, 1.0], "D": 0.2, "sample_time": 0.01},
              "i": {"type": "Integrator"}}
    diagram = blocksim.load({**DISCRETE, "blocks": blocks, "wires": ["u -> g", "g -> i"]})
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    for name in ("g.out", "i.out"):
        np.testing.assert_allclose(fused[name], numpy[name], rtol=0, atol=1e-12)


def test_a_discrete_state_space_needs_a_sample_time():
    with pytest.raises(TypeError):
        DiscreteStateSpace([[1.0]], [1.0], [1.0])
    with pytest.raises(ParameterError, match="sample_time must be a number > 0, not -1"):
        DiscreteStateSpace([[1.0]], [1.0], [1.0], sample_time=-1.0)


# Product, the block that multiplies signals (a bilinear, not a linear, one).

def product_diagram(ops, matrix, values, simulation=None, slope=0.1):
    """Each input an Integrator from its value at `slope` (so the Product is computed in the
    solver's loop), the product integrated."""
    blocks, wires = {}, []
    for i, value in enumerate(values, 1):
        value = np.array(value, dtype=float)
        blocks[f"slope{i}"] = {"type": "Constant", "value": np.full(value.shape, slope).tolist()}
        blocks[f"x{i}"] = {"type": "Integrator", "x0": value.tolist()}
        wires += [f"slope{i} -> x{i}", f"x{i} -> p.in{i}"]
    shape = np.shape(_numpy_product(ops, matrix, values))
    blocks.update(p={"type": "Product", "ops": ops, "matrix": matrix},
                  i={"type": "Integrator", "x0": np.zeros(shape).tolist()})
    simulation = simulation or {"t_final": 0.1, "dt": 0.01}
    return blocksim.load({"simulation": simulation, "blocks": blocks, "wires": wires + ["p -> i"]})


def _numpy_product(ops, matrix, values, t=0.0):
    arrays = [np.array(v, dtype=float) + 0.1 * t for v in values]
    if matrix:
        total = arrays[0]
        for a in arrays[1:]:
            total = total @ a
        return total
    total = arrays[0] if ops[0] == "*" else 1.0 / arrays[0]
    for op, a in zip(ops[1:], arrays[1:]):
        total = total * a if op == "*" else total / a
    return total


PRODUCTS = [("**/", False, ((1.0, 2.0), 3.0, (4.0, -5.0))),
            ("/*", False, (2.0, (1.0, 3.0))),
            ("**", True, (((1.0, 2.0, 0.5), (0.0, -1.0, 2.0)), (3.0, 1.0, -2.0))),
            ("**", True, ((1.0, -1.0), ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))),
            ("***", True, (((1.0, 2.0), (3.0, 4.0)), ((0.0, 1.0), (1.0, 0.0)), (2.0, -1.0))),
            ("**", True, ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))]


@pytest.mark.parametrize("ops, matrix, values", PRODUCTS,
                         ids=["elementwise", "reciprocal", "matvec", "vecmat", "chain", "dot"])
def test_a_product_equals_numpys(ops, matrix, values):
    result = product_diagram(ops, matrix, values).run()
    for k in (0, -1):
        want = _numpy_product(ops, matrix, values, result.t[k])
        np.testing.assert_allclose(result["p.out"][k], want, rtol=0, atol=1e-14)


@pytest.mark.parametrize("ops, matrix, values", PRODUCTS,
                         ids=["elementwise", "reciprocal", "matvec", "vecmat", "chain", "dot"])
def test_a_product_runs_fused_as_numpy(ops, matrix, values):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = product_diagram(ops, matrix, values)
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    np.testing.assert_allclose(fused["i.out"], numpy["i.out"], rtol=0, atol=1e-12)


def test_a_division_by_zero_stops_the_run_fused_or_not():
    """in2 = [1, -0.25] + 0.5 t is 0 at t = 0.5 s, exactly in binary at dt = 0.125."""
    diagram = product_diagram("*/", False, ((1.0, 2.0), (1.0, -0.25)),
                              {"t_final": 1.0, "dt": 0.125}, slope=0.5)
    for fused in (False, True) if importlib.util.find_spec("llvmlite") else (False,):
        with pytest.raises(SimulationError) as info:
            diagram.run(fused=fused)
        assert str(info.value).startswith("block 'p' (Product): signal 'p.out' is not finite "
                                          "at t = 0.5 s")


@pytest.mark.parametrize("ops, matrix, inputs, message", [
    ("**", False, {"in1": (2,), "in2": (3,)},
     "Product inputs must have one shape or be scalars: 'in1' is (2,), 'in2' is (3,)"),
    ("**", True, {"in1": (2, 3), "in2": (2,)},
     "Product (matrix) cannot multiply shape (2, 3) by (2,) ('in2'): 3 columns against 2 rows"),
    ("**", True, {"in1": (2, 2), "in2": ()},
     "Product (matrix) takes vectors and matrices, got shape () at 'in2'"),
])
def test_product_shape_errors(ops, matrix, inputs, message):
    from blocksim.errors import ShapeError
    from blocksim.library import Product
    with pytest.raises(ShapeError) as info:
        Product(ops, matrix).shapes(inputs)
    assert info.value.message == message


@pytest.mark.parametrize("ops, matrix, message", [
    ("*x", False, "ops must be a string of '*' and '/', not '*x'"),
    ("*/", True, "a matrix product multiplies only: ops must be all '*', not '*/'"),
])
def test_product_parameter_errors(ops, matrix, message):
    from blocksim.library import Product
    with pytest.raises(ParameterError) as info:
        Product(ops, matrix)
    assert (info.value.param, info.value.message) == ("ops", message)


def test_a_zoh_discretised_transfer_function_equals_the_continuous_one_at_the_hits():
    """G(s) = (s + 3) / (s^2 + 2 s + 5) behind a ZeroOrderHold, and scipy's zoh equivalent of it
    (cont2discrete) as a DiscreteTransferFunction behind the same hold: equal at every hit."""
    T = 0.05
    num, den = [1.0, 3.0], [1.0, 2.0, 5.0]
    numd, dend, _ = sg.cont2discrete((num, den), T, method="zoh")
    diagram = blocksim.load({
        "simulation": {"t_final": 3.0, "dt": 0.001, "solver": "rk4"},
        "blocks": {"u": {"type": "Sine", "amplitude": 1.0, "omega": 2.0},
                   "hold": {"type": "ZeroOrderHold", "sample_time": T},
                   "g": {"type": "TransferFunction", "num": num, "den": den},
                   "gd": {"type": "DiscreteTransferFunction", "num": np.ravel(numd).tolist(),
                          "den": np.ravel(dend).tolist(), "sample_time": T}},
        "wires": ["u -> hold", "hold -> g", "hold -> gd"]})
    result = diagram.run(engine="numpy")
    hits = np.arange(0, len(result.t), round(T / 0.001))
    assert np.abs(result["g.out"]).max() > 0.3  # a response, not zeros
    assert np.abs(result["g.out"][hits] - result["gd.out"][hits]).max() < 1e-9
