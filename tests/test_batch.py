"""Batched runs (blocksim.sweep): a swept value's leading axes run every variant in one pass,
and each variant equals its own single run to 1e-12."""

import numpy as np
import pytest

import blocksim
from blocksim.errors import DiagramError
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"
SHORT = {"t_final": 0.5}


def assert_variants_equal_single_runs(diagram, batched, singles, **settings):
    """batched: {name: array with batch axes}; singles: one {name: value} per flat variant."""
    result = diagram.run(set=batched, **settings)
    batch = result["robot.q"].shape[1:-1] if "robot.q" in result else None
    for index, values in singles:
        single = diagram.run(set=values, **settings)
        for name in single.names:
            trace = result[name][(slice(None),) + index]
            assert trace.shape == single[name].shape, name
            np.testing.assert_allclose(trace, single[name], rtol=0, atol=1e-12, err_msg=name)
    return result, batch


def test_a_scalar_gain_swept_over_one_axis():
    diagram = blocksim.load(TASK)
    gains = np.linspace(1.0, 20.0, 7)
    result, batch = assert_variants_equal_single_runs(
        diagram, {"gamma.gain": gains}, [((i,), {"gamma.gain": g}) for i, g in enumerate(gains)],
        **SHORT)
    assert batch == (7,)
    assert result["planner.pos"].shape == (501, 7, 2)  # a source's trace carries the batch too


def test_a_diagram_parameter_flows_through_its_expression():
    diagram = blocksim.load(TASK)
    gammas = np.array([2.0, 5.0, 9.0])
    result, _ = assert_variants_equal_single_runs(
        diagram, {"Gamma": gammas}, [((i,), {"Gamma": g}) for i, g in enumerate(gammas)], **SHORT)
    t = result.t
    for i, gamma in enumerate(gammas):  # the lecture's law, variant by variant
        expected = result["error.out"][0, i] * np.exp(-gamma * t)[:, None]
        assert np.abs(result["error.out"][:, i] - expected).max() < 1e-6


def test_initial_joint_positions_swept():
    diagram = blocksim.load(TASK)
    q0 = np.array([[0.3, 1.2], [0.5, 1.0], [-0.2, 1.6]])
    assert_variants_equal_single_runs(
        diagram, {"robot.q0": q0},
        [((i,), {"robot.q0": str(q.tolist())}) for i, q in enumerate(q0)], **SHORT)


def test_a_grid_of_gain_and_initial_state_by_broadcasting():
    diagram = blocksim.load(TASK)
    gains, q0 = np.array([2.0, 8.0]), np.array([[0.3, 1.2], [0.5, 1.0], [-0.2, 1.6]])
    singles = [((i, j), {"gamma.gain": g, "robot.q0": str(q.tolist())})
               for i, g in enumerate(gains) for j, q in enumerate(q0)]
    _, batch = assert_variants_equal_single_runs(
        diagram, {"gamma.gain": gains[:, None], "robot.q0": q0[None]}, singles, **SHORT)
    assert batch == (2, 3)


MATRIX = """
simulation: {t_final: 0.5, dt: 0.001, solver: rk4}
blocks:
  x: {type: Integrator, x0: [1.0, -0.5]}
  k: {type: Gain, gain: [[-1.0, 0.5], [-0.5, -2.0]]}
wires:
  - x -> k
  - k -> x
"""


def test_a_matrix_gain_and_an_integrators_initial_value_swept(write_diagram):
    diagram = blocksim.load(write_diagram(MATRIX))
    gains = np.array([[[-1.0, 0.5], [-0.5, -2.0]], [[-3.0, 1.0], [0.0, -0.5]]])
    x0 = np.array([[1.0, -0.5], [0.2, 0.4], [2.0, 0.0]])
    singles = [((i, j), {"k.gain": str(g.tolist()), "x.x0": str(x.tolist())})
               for i, g in enumerate(gains) for j, x in enumerate(x0)]
    result, _ = assert_variants_equal_single_runs(
        diagram, {"k.gain": gains[:, None], "x.x0": x0[None]}, singles)
    from scipy.linalg import expm  # x(t) = e^(K t) x0, independently of blocksim
    for i, g in enumerate(gains):
        for j, x in enumerate(x0):
            np.testing.assert_allclose(result["x.out"][-1, i, j], expm(g * 0.5) @ x, atol=1e-10)


def test_a_block_without_batched_math_runs_variant_by_variant():
    diagram = blocksim.load(TASK)  # the planner's radius: TrajectoryPlanner has no batched()
    radii = np.array([0.1, 0.2, 0.3])
    result, _ = assert_variants_equal_single_runs(
        diagram, {"planner.radius": radii}, [((i,), {"planner.radius": r})
                                             for i, r in enumerate(radii)], **SHORT)
    np.testing.assert_allclose(result["planner.pos"][0, :, 0], 1.0 + radii, atol=1e-15)


def test_a_damping_swept_in_a_dls_inverse():
    diagram = blocksim.load(TASK, {"jinv.method": "dls"})
    damping = np.array([0.01, 0.1, 0.5])
    assert_variants_equal_single_runs(
        diagram, {"jinv.damping": damping}, [((i,), {"jinv.damping": d})
                                             for i, d in enumerate(damping)], **SHORT)


def test_an_adaptive_solver_runs_the_batch_too():
    diagram = blocksim.load(TASK)
    gains = np.array([3.0, 6.0])
    assert_variants_equal_single_runs(diagram, {"gamma.gain": gains},
                                      [((i,), {"gamma.gain": g}) for i, g in enumerate(gains)],
                                      solver="rk45", t_final=0.5)


def test_keeping_some_signals_only():
    result = blocksim.load(TASK).run(set={"Gamma": np.array([1.0, 2.0])}, signals=["error.out"],
                                     **SHORT)
    assert result.names == ["error.out"] and result["error.out"].shape == (501, 2, 2)
    with pytest.raises(DiagramError, match=r"no signal 'eror.out'; did you mean 'error.out'\?"):
        blocksim.load(TASK).run(signals=["eror.out"])


@pytest.mark.parametrize("sweep,message", [
    ({"Gama": np.array([1.0, 2.0])},
     "sweep 'Gama': the diagram has no parameter 'Gama'; did you mean 'Gamma'?"),
    ({"gamma.gian": np.array([1.0, 2.0])},
     "sweep 'gamma.gian': block 'gamma' (Gain) has no parameter 'gian'; did you mean 'gain'?"),
    ({"robot.q0": np.zeros((4, 3))},
     "sweep 'robot.q0': values of shape (4, 3) do not end in the shape of 'robot.q0', (2,); "
     "give an array of shape (variants, 2)"),
    ({"Gamma": np.ones(3), "robot.q0": np.zeros((4, 2))},
     "the sweeps' batch shapes do not broadcast: 'Gamma' (3,), 'robot.q0' (4,); give each swept "
     "value the same leading shape, or its own axis (values[:, None]) for a grid"),
    ({"jinv.method": np.ones(2)},
     "sweep 'jinv.method': parameter 'method' of block 'jinv' is not a number; only numbers can "
     "be swept"),
])
def test_a_wrong_sweep_is_a_diagram_error_naming_it(sweep, message):
    with pytest.raises(DiagramError) as error:
        blocksim.load(TASK).run(set=sweep, **SHORT)
    assert str(error.value).split(": ", 1)[1] == message


def test_a_variant_that_cannot_be_built_is_named():
    with pytest.raises(DiagramError) as error:
        blocksim.load(TASK, {"jinv.method": "dls"}).run(set={"jinv.damping": np.array([0.1, -1.0])})
    assert "sweep variant 1 (jinv.damping = -1): block 'jinv' (JacobianInverse): damping must " \
           "be > 0, not -1" in str(error.value)


def test_a_batched_result_saves_its_traces_with_the_batch_axes(tmp_path):
    result = blocksim.load(TASK).run(set={"Gamma": np.array([1.0, 2.0, 3.0])}, t_final=0.1)
    out = result.save(tmp_path / "out")
    assert {p.name for p in out.iterdir()} == {"traces.npz", "run.json"}
    assert np.load(out / "traces.npz")["fk.mu"].shape == (101, 3, 2)
    assert result.info()["batch"] == [3]


def test_a_robots_links_swept_run_variant_by_variant_with_their_states():
    diagram = blocksim.load(TASK)  # fk, jinv and robot all change with the robot: none batches
    links = np.array([[1.0, 0.8], [0.9, 0.9]])
    assert_variants_equal_single_runs(diagram, {"arm.links": links},
                                      [((i,), {"arm.links": str(l.tolist())})
                                       for i, l in enumerate(links)], t_final=0.2)


def test_a_sweep_that_changes_nothing_is_refused(write_diagram):
    path = write_diagram(MATRIX.replace("simulation:", "parameters: {unused: 1}\nsimulation:"))
    with pytest.raises(DiagramError, match="sweep 'unused': no block depends on it; sweep a "
                                           "parameter that a block or robot uses"):
        blocksim.load(path).run(set={"unused": np.array([1.0, 2.0])})


def test_states_of_different_sizes_side_by_side_single_and_batched():
    spec = {"robots": {"arm": {"model": "planar", "links": [1.0, 0.8]}},
            "simulation": {"t_final": 1.0, "dt": 0.01},
            "blocks": {"a": {"type": "Integrator", "x0": 1.5},
                       "b": {"type": "RobotKinematics", "robot": "arm", "q0": [0.1, 0.2]}},
            "wires": ["a -> a.in", "b -> b.qdot"]}  # x' = x for both: x(t) = x0 e^t
    result = blocksim.load(spec).run(set={"a.x0": np.array([1.5, -2.0])})
    np.testing.assert_allclose(result["a.out"][-1], np.array([1.5, -2.0]) * np.e, rtol=1e-8)
    np.testing.assert_allclose(result["b.q"][-1], np.array([[0.1, 0.2]] * 2) * np.e, rtol=1e-8)


def saturated_3r(folder):
    """The lecture's redundant 3R scheme (J+) with qdot clipped to [-qmax, qmax]."""
    text = (LECTURE / "task_space_redundant_3r.yaml").read_text()
    text = text.replace("parameters:\n", "parameters:\n  qmax: 0.8\n", 1)
    text = text.replace("  robot:   {type: RobotKinematics", "  clip:    {type: Saturation, lower: -qmax, "
                        "upper: qmax}\n  robot:   {type: RobotKinematics", 1)
    text = text.replace("  - jinv -> robot\n", "  - jinv -> clip\n  - clip -> robot\n", 1)
    path = folder / "saturated_3r.yaml"
    path.write_text(text)
    return blocksim.load(path)


@pytest.mark.parametrize("engine", ["numpy", "fused"])
def test_saturation_bounds_sweep_in_one_batched_pass(engine, tmp_path):
    """A grid of Gamma by qmax: Saturation batches its bounds (no variant-by-variant block), and
    each variant equals its own single run to 1e-12."""
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = saturated_3r(tmp_path)
    gammas, limits = np.array([2.0, 6.0]), np.array([0.3, 0.8, 1.5])
    grid = {"Gamma": np.repeat(gammas, 3), "qmax": np.tile(limits, 2)}
    swept = diagram.run(t_final=2.0, set=grid, engine=engine, signals=["clip.out", "robot.q"])
    assert type(swept.diagram.blocks["clip"]).__name__ == "Saturation"
    assert swept.engine == engine
    for j in range(6):
        single = diagram.run(t_final=2.0, set={"Gamma": grid["Gamma"][j], "qmax": grid["qmax"][j]},
                             engine="numpy", signals=["clip.out", "robot.q"])
        for name in ("clip.out", "robot.q"):
            np.testing.assert_allclose(swept[name][:, j], single[name], rtol=0, atol=1e-12)
    assert np.abs(swept["clip.out"][:, 0]).max() == pytest.approx(0.3)  # the bound binds
