"""Fused forms of the inverses: JacobianInverse pinv with more task rows than joints (the
normal equations), dls with a threshold (sigma_min from the closed-form smallest eigenvalue of
the Gram matrix) and InverseKinematics' closed form for the planar 2R; each against its numpy
form at random inputs, in whole diagrams, in sweeps, and where it fails (singular,
unreachable) with the numpy engine's error."""

import math

import numpy as np
import pytest
from conftest import ROOT
from test_engines import ROBOTS, assert_close, made, named
from test_fused_blocks import assert_fused_as_numpy

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.errors import SimulationError
from blocksim.framework.block import bound
from blocksim.library.robot import _smallest_eigenvalue
from blocksim.robotics.entries import make_robot

RNG = np.random.default_rng(29)


def model(name):
    return make_robot(ROBOTS[name], lambda value: np.asarray(value, dtype=float))


def sizes(name, task):
    """(n, m): the joints of robot `name` and the components of its `task`."""
    return model(name).n, model(name).task_size(task)


def fused_values(block, sig, inputs):
    """The block's fused outputs at `inputs`, its lines run as plain Python, and whether its
    checks pass (None for the outputs where the block has no fused form)."""
    given = {port: named(f"u_{port}_", np.asarray(value, dtype=float))
             for port, value in inputs.items()}
    e = Emitter(())
    result = bound(block.fused, sig)(e, None, {port: names for port, (names, _) in given.items()})
    if result is None:
        return None, True
    scope = {"math": math, "ok": True, "j": 0, "t": 0.0, **e.arrays()}
    for _, values in given.values():
        scope.update(values)
    exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code, as numba would run it)
    return {port: [float(eval(r, scope)) for r in names]
            for port, names in result.items()}, bool(scope["ok"])


def compare(type_name, params, inputs):
    """The fused form at `inputs` gives the numpy outputs to 1e-12, or fails its checks where
    the numpy form raises; returns whether the numpy form raised."""
    block, sig = made(type_name, params, {port: np.shape(v) for port, v in inputs.items()})
    fused, ok = fused_values(block, sig, inputs)
    assert fused is not None, f"{type_name} {params} has no fused form"
    try:
        expected = bound(block.output, sig)(0.0, None, inputs)
    except SimulationError:
        assert not ok, f"{type_name} {params} at {inputs}: the numpy form raises, fused passes"
        return True
    assert ok, f"{type_name} {params} at {inputs}: a fused check fails where numpy does not"
    for port in sig.outputs:
        assert_close(fused[port], expected[port], f"{type_name} {params} at {inputs}: {port}")
    return False


def sweep_equals_single_runs(diagram, key, values, names, **options):
    """The fused sweep over `key` runs fused, and each variant is its own fused single run."""
    swept = assert_fused_as_numpy(diagram, set={key: values}, **options)
    for i, value in enumerate(values):
        single = diagram.run(engine="fused", set={key: value}, **options)
        assert single.engine == "fused"
        for name in names:
            scale = max(1.0, float(np.abs(single[name]).max()))
            np.testing.assert_allclose(swept[name][:, i], single[name], rtol=0,
                                       atol=1e-12 * scale, err_msg=f"{name}, variant {i}")


def same_error(diagram, **options):
    """The fused engine's error is the numpy engine's, word for word; returns its text."""
    with pytest.raises(SimulationError) as numpy:
        diagram.run(engine="numpy", **options)
    with pytest.raises(SimulationError) as fused:
        diagram.run(engine="fused", **options)
    assert str(fused.value) == str(numpy.value)
    return str(numpy.value)


# --- JacobianInverse pinv, more task rows than joints -------------------------------------

PINV_CASES = [("one", "position"), ("one", "pose"), ("arm", "pose"), ("scara", "pose")]


@pytest.mark.parametrize("robot, task", PINV_CASES)
def test_pinv_with_more_rows_than_joints_is_the_numpy_form(robot, task):
    n, m = sizes(robot, task)
    assert m > n
    for _ in range(20):
        q, v = RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-1.0, 1.0, m)
        assert not compare("JacobianInverse", {"robot": robot, "method": "pinv", "task": task},
                           {"q": q, "v": v})


def test_pinv_with_more_rows_fails_its_check_where_numpy_says_singular():
    """A singular_tol above sigma_min: |qdot| > |v| / singular_tol in both forms."""
    params = {"robot": "arm", "method": "pinv", "task": "pose", "singular_tol": 3.0}
    raised = [compare("JacobianInverse", params, {"q": RNG.uniform(-np.pi, np.pi, 2),
                                                  "v": RNG.uniform(-1.0, 1.0, 3)})
              for _ in range(40)]
    assert any(raised) and not all(raised)


POSE_PINV = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 2.0, dt: 0.001, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 4}
  phi:     {type: Constant, value: [0.8]}
  still:   {type: Constant, value: [0.0]}
  pose:    {type: Mux, n: 2}
  rate:    {type: Mux, n: 2}
  fk:      {type: ForwardKinematics, robot: arm, task: pose}
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: 5.0}
  command: {type: Sum, signs: "++"}
  jinv:    {type: JacobianInverse, robot: arm, method: pinv, task: pose, singular_tol: 0.01}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
wires:
  - planner.pos -> pose.in1
  - phi -> pose.in2
  - planner.vel -> rate.in1
  - still -> rate.in2
  - pose -> error.in1
  - fk -> error.in2
  - error -> gamma
  - rate -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
"""  # a planar 2R asked for a pose (x, y, phi): 3 rows, 2 joints, J+ the least squares


def test_a_pose_task_on_a_2r_with_pinv_runs_fused(write_diagram):
    result = assert_fused_as_numpy(blocksim.load(write_diagram(POSE_PINV)))
    assert result["jinv.qdot"].shape[1:] == (2,)


def test_a_links_sweep_of_the_pose_pinv_is_each_variant_s_single_run(write_diagram):
    links = np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]])
    sweep_equals_single_runs(blocksim.load(write_diagram(POSE_PINV)), "arm.links", links,
                             ["jinv.qdot", "robot.q", "fk.mu"], t_final=0.5)


def test_the_pose_pinv_stopped_by_singular_tol_says_what_numpy_says(write_diagram):
    message = same_error(blocksim.load(write_diagram(POSE_PINV)), set={"jinv.singular_tol": 5.0})
    assert "J(q) is singular (sigma_min = 0.587 < singular_tol = 5," in message


# --- InverseKinematics, the planar 2R's closed form ---------------------------------------

@pytest.mark.parametrize("branch", ["down", "up"])
def test_the_closed_form_inverse_kinematics_is_the_numpy_form(branch):
    """mu anywhere in the annulus (q1 wrapped into [-pi, pi)), just past its rims (within the
    1e-12 the numpy form allows), and out of reach (both fail)."""
    params = {"robot": "arm", "branch": branch}
    for _ in range(40):
        radius, angle = RNG.uniform(0.2 + 1e-9, 1.8 - 1e-9), RNG.uniform(-np.pi, np.pi)
        assert not compare("InverseKinematics", params,
                           {"mu": radius * np.array([np.cos(angle), np.sin(angle)])})
    for mu in ([1.8, 0.0], [0.0, -0.2], [-1.8, 0.0], [-1.8 * (1 + 1e-13), 0.0], [0.1, 0.0],
               [1.3, 1.3], [0.0, 0.0]):
        raised = compare("InverseKinematics", params, {"mu": np.array(mu)})
        assert raised == (np.hypot(*mu) > 1.8 * (1 + 1e-9) or np.hypot(*mu) < 0.2 * (1 - 1e-9))


def test_the_numerical_inverse_kinematics_has_no_fused_form():
    block, sig = made("InverseKinematics", {"robot": "arm3"}, {"mu": (2,)})
    assert fused_values(block, sig, {"mu": np.array([1.0, 0.5])})[0] is None


IN_THE_LOOP = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 3.0, dt: 0.001, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 2.5}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}
  half:    {type: Gain, gain: 0.5}
  target:  {type: Sum, signs: "++"}
  ik:      {type: InverseKinematics, robot: arm, branch: BRANCH}
  qerror:  {type: Sum, signs: "+-"}
  gain:    {type: Gain, gain: 10.0}
  robot:   {type: RobotKinematics, robot: arm, q0: Q0}
wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> half
  - fk -> target.in1
  - half -> target.in2
  - target -> ik
  - ik -> qerror.in1
  - robot -> qerror.in2
  - qerror -> gain
  - gain -> robot
  - robot -> fk
"""  # q_d = k^-1(mu + (mu_d - mu) / 2), qdot = 10 (q_d - q): inverse kinematics on the path


def in_the_loop(write_diagram, branch="down"):
    q0 = "[0.2, 1.0]" if branch == "down" else "[1.0, -1.0]"
    return blocksim.load(write_diagram(IN_THE_LOOP.replace("BRANCH", branch).replace("Q0", q0)))


@pytest.mark.parametrize("branch", ["down", "up"])
def test_inverse_kinematics_in_the_loop_runs_fused(write_diagram, branch):
    """(Without its fused form the fused engine refuses the diagram.)"""
    result = assert_fused_as_numpy(in_the_loop(write_diagram, branch))
    q2 = result["ik.q"][:, 1]
    assert np.all(q2 >= 0) if branch == "down" else np.all(q2 <= 0)


def test_a_links_sweep_of_the_inverse_kinematics_is_each_variant_s_single_run(write_diagram):
    links = np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]])
    sweep_equals_single_runs(in_the_loop(write_diagram, "up"), "arm.links", links,
                             ["ik.q", "robot.q", "fk.mu"], t_final=1.0)


def test_an_unreachable_mu_says_what_numpy_says(write_diagram):
    """With l2 = 0.4 the reach ends at 1.4: the target follows the circle out of it, not at
    t = 0."""
    message = same_error(in_the_loop(write_diagram), set={"arm.links": "[1.0, 0.4]"})
    assert "mu is out of reach: |mu| = " in message and "outside [0.6, 1.4]" in message
    assert " at t = 0 s" not in message


OPEN_LOOP = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 2.5}
  ik:      {type: InverseKinematics, robot: arm, branch: down}
  jinv:    {type: JacobianInverse, robot: arm}
  robot:   {type: RobotKinematics, robot: arm, q0: [-0.2, 1.5]}
wires:
  - planner.pos -> ik
  - ik -> jinv.q
  - planner.vel -> jinv.v
  - jinv -> robot
"""  # diagrams/toolbox/inverse_kinematics_open_loop.yaml, shorter: its q_d is of time alone


def test_a_links_sweep_of_the_open_loop_is_each_variant_s_single_run(write_diagram):
    """q_d = k^-1(mu_d) is of time alone, and swept: computed in the stage, by its fused form."""
    links = np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]])
    sweep_equals_single_runs(blocksim.load(write_diagram(OPEN_LOOP)), "arm.links", links,
                             ["ik.q", "robot.q"])


# --- JacobianInverse dls with a threshold (variable damping) ------------------------------

DLS_CASES = [("arm", "position"), ("arm3", "position"), ("arm3", "pose"), ("arm", "pose"),
             ("one", "position"), ("one", "pose"), ("ur5", "position"), ("scara", "position")]


@pytest.mark.parametrize("robot, task", DLS_CASES)
def test_dls_with_a_threshold_is_the_numpy_form(robot, task):
    """Gram matrices of 1, 2 and 3 rows (J Jᵀ, or Jᵀ J where it is the smaller), each with
    sigma_min above and below the threshold: eps = sigma_min times 0.5 to 1.5."""
    n, m = sizes(robot, task)
    damped = []
    for _ in range(16):
        q, v = RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-1.0, 1.0, m)
        sigma_min = np.linalg.svd(model(robot).jacobian(q, task), compute_uv=False)[-1]
        threshold = float(sigma_min * RNG.uniform(0.5, 1.5))
        damped.append(sigma_min < threshold)
        assert not compare("JacobianInverse", {"robot": robot, "task": task, "method": "dls",
                                               "damping": 0.3, "threshold": threshold},
                           {"q": q, "v": v})
    assert any(damped) and not all(damped)


def test_dls_with_a_threshold_and_a_null_space_is_the_numpy_form():
    params = {"robot": "arm3", "method": "dls", "damping": 0.2, "threshold": 0.8,
              "nullspace": True}
    for _ in range(16):
        assert not compare("JacobianInverse", params, {"q": RNG.uniform(-np.pi, np.pi, 3),
                                                       "v": RNG.uniform(-1.0, 1.0, 2),
                                                       "qdot0": RNG.uniform(-1.0, 1.0, 3)})


@pytest.mark.parametrize("gram", [np.diag([2.0, 2.0, 2.0]), np.diag([0.5, 3.0, 3.0]),
                                  np.zeros((3, 3)), np.diag([1.0, 1.0])])
def test_the_closed_form_smallest_eigenvalue_at_repeated_eigenvalues(gram):
    """Where p = 0 (a multiple of I) or r = -1 (the two smallest equal): no division by 0,
    acos's argument within [-1, 1]."""
    e, (names, values) = Emitter(()), named("g", gram)
    size = len(gram)
    smallest = _smallest_eigenvalue(e, [names[i * size:(i + 1) * size] for i in range(size)])
    scope = {"math": math, **values}
    exec("\n".join(e.lines), scope)  # noqa: S102
    assert abs(eval(smallest, scope) - np.linalg.eigvalsh(gram)[0]) < 1e-12


def test_dls_with_a_threshold_on_a_gram_matrix_of_more_than_3_rows_has_no_fused_form():
    block, sig = made("JacobianInverse", {"robot": "ur5", "task": "pose", "method": "dls",
                                          "threshold": 0.1}, {"q": (6,), "v": (6,)})
    assert fused_values(block, sig, {"q": np.full(6, 0.3), "v": np.ones(6)})[0] is None


def near_singularity(write_diagram, **changes):
    """diagrams/toolbox/near_singularity_dls.yaml with a threshold (and `changes`)."""
    text = (ROOT / "diagrams" / "toolbox" / "near_singularity_dls.yaml").read_text()
    text = text.replace("method: dls, damping: k}", "method: dls, damping: k, threshold: 0.1}")
    for old, new in changes.items():
        text = text.replace(old, new)
    return blocksim.load(write_diagram(text))


def test_the_variable_damping_through_a_singularity_runs_fused(write_diagram):
    result = assert_fused_as_numpy(near_singularity(write_diagram), t_final=4.0)
    assert np.abs(result["robot.q"][:, 1]).min() < 0.1  # it stretched out (sigma_min small)


def test_the_variable_damping_of_a_3r_pose_runs_fused(write_diagram):
    """J Jᵀ 3 x 3: Smith's formula in a whole run."""
    diagram = near_singularity(write_diagram, **{
        "links: [1.0, 0.8]": "links: [1.0, 0.8, 0.5], task: pose",
        "[[1.2, 0.3], [2.0, 0.3], [1.2, 0.3]]": "[[1.2, 0.3, 0.5], [2.4, 0.3, 0.2], "
                                                "[1.2, 0.3, 0.5]]",
        "q0: [0.0, 1.2]": "q0: [0.0, 1.2, -0.7]"})
    assert_fused_as_numpy(diagram, t_final=4.0)


def test_a_threshold_sweep_is_each_variant_s_single_run(write_diagram):
    sweep_equals_single_runs(near_singularity(write_diagram), "jinv.threshold",
                             np.array([0.05, 0.1, 0.3]), ["jinv.qdot", "robot.q"], t_final=3.0)


def test_the_variable_damping_with_more_rows_than_joints_is_j_plus_above_the_threshold():
    """Where sigma_min >= eps, k² = 0: (Jᵀ J)^-1 Jᵀ v, the least squares J+ v (J Jᵀ, of rank
    n < m, would be singular)."""
    block, sig = made("JacobianInverse", {"robot": "arm", "task": "pose", "method": "dls",
                                          "threshold": 1e-3}, {"q": (2,), "v": (3,)})
    q, v = np.array([0.4, 1.1]), np.array([0.3, -0.2, 0.5])
    J = model("arm").jacobian(q, "pose")
    np.testing.assert_allclose(bound(block.output, sig)(0.0, None, {"q": q, "v": v})["qdot"],
                               np.linalg.pinv(J) @ v, rtol=0, atol=1e-14)
