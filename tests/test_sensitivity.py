"""Sensitivities: the derivatives of traces with respect to parameters, against the lecture's
closed forms and against central differences of two runs (SPEC 9)."""

import copy

import numpy as np
import pytest

import blocksim
from blocksim.errors import DiagramError
from conftest import LECTURE, ROOT

TASK = LECTURE / "task_space_control.yaml"
JOINT = LECTURE / "joint_space_control.yaml"
TORQUE = ROOT / "diagrams" / "dynamics" / "computed_torque.yaml"


def central(diagram, name, value, step, signal, direction=1.0, **settings):
    """(run(value + step direction) - run(value - step direction)) / 2 step, of `signal`."""
    up, down = (diagram.run(set={name: value + s * direction}, engine="numpy",
                            **settings)[signal] for s in (step, -step))
    return (up - down) / (2 * step)


def test_the_task_space_error_to_gamma_is_minus_t_times_the_error():
    """mu_tilde = mu_tilde(0) e^(-Gamma t): d mu_tilde / d Gamma = -t mu_tilde(0) e^(-Gamma t)."""
    diagram = blocksim.load(TASK)
    result = diagram.run(sensitivities=["Gamma"], dt=1e-3, solver="rk4", t_final=4.0)
    error = result["error.out"]
    slope = result.sensitivity("error.out", "Gamma")
    assert slope.shape == error.shape
    t = result.t[:, None]
    np.testing.assert_allclose(slope, -t * error[0] * np.exp(-5.0 * t), rtol=0, atol=1e-8)
    plain = diagram.run(engine="numpy", t_final=4.0)
    np.testing.assert_allclose(error, plain["error.out"], rtol=0, atol=1e-14)
    assert result.engine == "numpy"


def test_the_joint_space_error_to_q0_is_minus_the_decay_times_identity():
    result = blocksim.load(JOINT).run(sensitivities=["robot.q0"])
    slope = result.sensitivity("error.out", "robot.q0")
    assert slope.shape == (len(result.t), 2, 2)  # the trace's shape, then q0's
    expected = -np.exp(-4.0 * result.t)[:, None, None] * np.eye(2)
    np.testing.assert_allclose(slope, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(result.sensitivity("robot.q", "robot.q0")[0], np.eye(2))


def test_a_link_length_of_the_task_space_scheme_against_central_differences():
    diagram = blocksim.load(TASK)
    result = diagram.run(sensitivities=["arm.links"], t_final=2.0)
    slope = result.sensitivity("robot.q", "arm.links")
    links = np.array([1.0, 0.8])
    for i in range(2):
        expected = central(diagram, "arm.links", links, 1e-5, "robot.q", np.eye(2)[i],
                           t_final=2.0)
        np.testing.assert_allclose(slope[..., i], expected, rtol=0, atol=1e-6)
    assert np.abs(slope).max() > 0.1  # the links move the joints


def test_kd_of_the_computed_torque_diagram_against_central_differences():
    diagram = blocksim.load(TORQUE)
    result = diagram.run(sensitivities=["Kd"], t_final=1.0)
    slope = result.sensitivity("robot.q", "Kd")
    expected = central(diagram, "Kd", 10.0, 1e-5, "robot.q", t_final=1.0)
    np.testing.assert_allclose(slope, expected, rtol=0, atol=1e-6)
    assert np.abs(slope).max() > 1e-3
    assert result.approximate == ()  # Kd enters the gain kd as it is: exact


def test_a_parameter_through_an_expression_follows_it():
    """Kd: 2*sqrt(Kp) in the file, so d/dKp moves kd too (Richardson on that gain)."""
    diagram = blocksim.load(TORQUE)
    result = diagram.run(sensitivities=["Kp"], t_final=0.5)
    expected = central(diagram, "Kp", 25.0, 1e-5, "robot.q", t_final=0.5)
    np.testing.assert_allclose(result.sensitivity("robot.q", "Kp"), expected, rtol=0, atol=1e-6)
    assert result.approximate == ("kd.gain",)


def test_every_variant_of_a_sweep_gets_its_own_sensitivity():
    gammas = np.array([2.0, 5.0, 8.0])
    result = blocksim.load(TASK).run(set={"Gamma": gammas}, sensitivities=["Gamma"],
                                     t_final=2.0)
    slope = result.sensitivity("error.out", "Gamma")
    error = result["error.out"]
    assert slope.shape == error.shape == (len(result.t), 3, 2)
    t = result.t[:, None, None]
    expected = -t * error[0] * np.exp(-gammas[None, :, None] * t)
    np.testing.assert_allclose(slope, expected, rtol=0, atol=1e-8)


def test_several_parameters_in_one_run_are_partial_derivatives():
    result = blocksim.load(JOINT).run(sensitivities=["lambda", "robot.q0"], t_final=2.0)
    t = result.t[:, None]
    error = result["error.out"]
    np.testing.assert_allclose(result.sensitivity("error.out", "lambda"),
                               -t * error[0] * np.exp(-4.0 * t), rtol=0, atol=1e-10)
    assert result.sensitivity("error.out", "robot.q0").shape == error.shape + (2,)


@pytest.mark.parametrize("run, message", [
    (dict(sensitivities=["Gama"]), "sensitivities: the diagram has no parameter 'Gama'"),
    (dict(sensitivities=["gamma.gian"]), "sensitivities: block 'gamma' has no numeric "
                                         "parameter 'gian'"),
    (dict(sensitivities=["Gamma"], solver="rk45"), "sensitivities need a fixed-step solver, "
                                                    "not rk45"),
    (dict(sensitivities=["Gamma"], engine="fused"), "sensitivities run in the numpy engine"),
])
def test_a_wrong_sensitivity_request_is_one_clear_error(run, message):
    with pytest.raises(DiagramError) as error:
        blocksim.load(TASK).run(t_final=0.1, **run)
    assert error.value.message.startswith(message)


def test_a_block_whose_math_casts_to_real_is_named(write_diagram):
    path = write_diagram("""
parameters: {k: 2.0}
simulation: {t_final: 0.1, dt: 0.01, solver: rk4}
blocks:
  x:    {type: Integrator, x0: 1.0}
  gain: {type: Gain, gain: k}
  real: {type: Function, inputs: [u], expr: "floor(u) + u"}
wires: [x -> gain, gain -> real, real -> x]
""")
    with pytest.raises(DiagramError) as error:
        blocksim.load(path).run(sensitivities=["k"])
    assert error.value.message.startswith(
        "sensitivities: block 'real' (Function) does not support them: its math fails on "
        "complex numbers (TypeError: ufunc 'floor' not supported")


def test_asking_for_a_sensitivity_not_computed_names_the_ones_that_are():
    result = blocksim.load(JOINT).run(sensitivities=["lambda"], t_final=0.1)
    with pytest.raises(KeyError, match=r"no sensitivity to 'robot.q0' \(computed: lambda\)"):
        result.sensitivity("error.out", "robot.q0")
    with pytest.raises(KeyError, match="no signal 'eror.out'"):
        result.sensitivity("eror.out", "lambda")


def test_a_dh_chain_in_a_position_task_against_central_differences():
    diagram = blocksim.load(ROOT / "diagrams" / "toolbox" / "ur5_position_control.yaml")
    gamma = diagram.parameters["Gamma"]
    result = diagram.run(sensitivities=["Gamma"], t_final=0.3)
    expected = central(diagram, "Gamma", gamma, 1e-6, "error.out", t_final=0.3)
    np.testing.assert_allclose(result.sensitivity("error.out", "Gamma"), expected, rtol=0,
                               atol=1e-6)


class Decay(blocksim.Block):
    """out = -rate * in, a block of one's own; batched over its rate or not."""

    params = (blocksim.Param("rate", "the decay rate"),)

    def __init__(self, rate):
        self.rate = np.asarray(rate, dtype=float)
        self.inputs, self.outputs = (blocksim.Port("in"),), (blocksim.Port("out"),)

    def shapes(self, inputs):
        return {"out": inputs["in"]}

    def output(self, t, x, u):
        return {"out": -self.rate[..., None] * u["in"]}


class BatchedDecay(Decay):
    def batched(self, variants, batch):
        block = copy.copy(self)
        block.rate = np.stack([v.rate for v in variants]).reshape(batch)
        return block


DECAY = """
parameters: {a: 3.0}
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  x:     {type: Integrator, x0: [1.0, 2.0]}
  decay: {type: TYPE, rate: a}
wires: [x -> decay, decay -> x]
"""


@pytest.fixture
def registry(monkeypatch):
    from blocksim.library import CATALOGUE
    monkeypatch.setattr(CATALOGUE, "_types", dict(CATALOGUE._types))
    return CATALOGUE


def test_a_block_of_ones_own_carries_them_through_its_numpy_math(registry, write_diagram):
    """x' = -a x: dx/da = -t x(0) e^(-a t)."""
    blocksim.register(BatchedDecay)
    result = blocksim.load(write_diagram(DECAY.replace("TYPE", "BatchedDecay"))).run(
        sensitivities=["a"])
    t = result.t[:, None]
    np.testing.assert_allclose(result.sensitivity("x.out", "a"),
                               -t * np.array([1.0, 2.0]) * np.exp(-3.0 * t), rtol=0, atol=1e-10)


def test_a_block_of_ones_own_without_batched_says_it_cannot(registry, write_diagram):
    blocksim.register(Decay)
    with pytest.raises(DiagramError) as error:
        blocksim.load(write_diagram(DECAY.replace("TYPE", "Decay"))).run(sensitivities=["a"])
    assert error.value.message == ("sensitivities: block 'decay' (Decay) cannot batch its "
                                   "parameters (no `batched`, block rule 11), so it cannot "
                                   "carry them")


def test_a_planners_radius_and_a_period_through_omega_against_central_differences():
    """radius enters the planner as it is (exact); period through omega = 2 pi / period
    (Richardson, listed in result.approximate)."""
    diagram = blocksim.load(TASK)
    result = diagram.run(sensitivities=["planner.radius", "period"], t_final=1.0)
    for name, value, step in (("planner.radius", 0.3, 1e-6), ("period", 5.0, 1e-5)):
        expected = central(diagram, name, value, step, "robot.q", t_final=1.0)
        np.testing.assert_allclose(result.sensitivity("robot.q", name), expected, rtol=0,
                                   atol=1e-6)
    assert all(where.startswith("planner.") for where in result.approximate)
    assert result.approximate
