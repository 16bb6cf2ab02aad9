"""Sweeps of each block's numeric parameters in one batched pass (block rule 11): no block
runs variant by variant, and every variant equals its own single run to 1e-12, in the numpy
engine and, where the blocks on the way have fused forms, in the fused one."""

import json

import numpy as np
import pytest

import blocksim
from blocksim.errors import SimulationError
from blocksim.files.batch import Variants
from blocksim.robotics.trajectory import make_profile
from conftest import LECTURE, ROOT

ENGINES = ["numpy", "fused"]

LAG = """\
simulation: {{t_final: 1.0, dt: 0.01, solver: rk4}}
blocks:
  src:   {source}
  error: {{type: Sum, signs: "+-"}}
  gain:  {{type: Gain, gain: 3.0}}
  x:     {{type: Integrator, x0: {x0}}}
wires:
  - src{port} -> error.in1
  - x -> error.in2
  - error -> gain
  - gain -> x
"""  # x follows the source with a lag: x' = 3 (src - x)


def lag(write_diagram, source: str, x0="0.0", port=""):
    return blocksim.load(write_diagram(LAG.format(source=source, x0=x0, port=port)))


def assert_one_batched_pass(diagram, grid, engine, signals, **settings):
    """The sweep `grid` (name -> one value per variant) runs with no Variants block, and each
    variant equals its own single run (numpy engine) to 1e-12."""
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    swept = diagram.run(set=grid, engine=engine, signals=signals, **settings)
    assert swept.engine == engine
    looped = [name for name, block in swept.diagram.blocks.items() if isinstance(block, Variants)]
    assert looped == []
    variants = len(next(iter(grid.values())))
    for j in range(variants):
        single = diagram.run(set={name: values[j] for name, values in grid.items()},
                             engine="numpy", signals=signals, **settings)
        for name in signals:
            np.testing.assert_allclose(swept[name][:, j], single[name], rtol=0, atol=1e-12,
                                       err_msg=f"{name}, variant {j}")
    return swept


@pytest.mark.parametrize("engine", ENGINES)
def test_constant_value_sweep_in_one_batched_pass(engine, write_diagram):
    diagram = lag(write_diagram, "{type: Constant, value: [1.0, 2.0]}", x0="[0.0, 0.0]")
    grid = {"src.value": np.array([[1.0, 2.0], [-0.5, 3.0], [4.0, 0.0]])}
    swept = assert_one_batched_pass(diagram, grid, engine, ["src.out", "x.out"])
    np.testing.assert_array_equal(swept["src.out"][-1], grid["src.value"])


@pytest.mark.parametrize("engine", ENGINES)
def test_step_time_before_and_after_sweep_in_one_batched_pass(engine, write_diagram):
    diagram = lag(write_diagram, "{type: Step, time: 0.5, before: 0.0, after: 1.0}")
    grid = {"src.time": np.array([0.2, 0.5, 0.73]), "src.before": np.array([0.0, -1.0, 2.0]),
            "src.after": np.array([1.0, 4.0, -3.0])}
    swept = assert_one_batched_pass(diagram, grid, engine, ["src.out", "x.out"])
    assert swept["src.out"][30].tolist() == [1.0, -1.0, 2.0]  # t = 0.3: only the first has stepped


PROFILES = {  # profile -> (its values, its size, two values of each swept one)
    "setpoint": ({"value": [1.0, 0.5]}, 2, {"value": [[1.0, 0.5], [0.2, -0.4]]}),
    "sine": ({"amplitude": [0.3, 0.1], "omega": 2.0, "offset": 1.0, "phase": 0.0}, 2,
             {"amplitude": [[0.3, 0.1], [0.5, 0.2]], "omega": [2.0, 5.0], "offset": [1.0, -1.0],
              "phase": [0.0, 0.7]}),
    "circle": ({"center": [1.0, 0.5], "radius": 0.3, "period": 2.0, "phase": 0.0}, 2,
               {"center": [[1.0, 0.5], [0.0, 0.2]], "radius": [0.3, 0.6], "period": [2.0, 0.7],
                "phase": [0.0, -1.0]}),
    "line": ({"start": [0.0, 1.0], "goal": [1.0, 2.0], "duration": 0.5}, 2,
             {"start": [[0.0, 1.0], [2.0, 0.0]], "goal": [[1.0, 2.0], [0.0, 0.0]],
              "duration": [0.5, 0.8]}),
    "cubic": ({"start": 0.0, "goal": [1.0, 2.0], "duration": 0.5}, 2,
              {"start": [0.0, -1.0], "duration": [0.5, 0.3]}),
    "quintic": ({"start": [0.0, 1.0], "goal": [1.0, 2.0], "duration": 0.5}, 2,
                {"goal": [[1.0, 2.0], [3.0, -2.0]], "duration": [0.5, 0.9]}),
    "trapezoid": ({"start": [0.0, 1.0], "goal": [1.0, 2.0], "duration": 0.8, "vmax": 1.5}, 2,
                  {"vmax": [1.5, 2.2], "duration": [0.8, 0.9]}),
    "via": ({"points": [[0, 0], [1, 0.5], [0.5, 1]], "times": [0, 0.4, 0.9]}, 2,
            {"points": [[[0, 0], [1, 0.5], [0.5, 1]], [[1, 1], [0, 0.2], [2, 1]]],
             "times": [[0, 0.4, 0.9], [0.1, 0.3, 0.5]]}),
    "pose_line": ({"start": [0.5, 0, 0.3, 0, 0, 0], "goal": [0.4, 0.2, 0.5, 0.3, -0.2, 1.0],
                   "duration": 0.6}, 6,
                  {"goal": [[0.4, 0.2, 0.5, 0.3, -0.2, 1.0], [0.1, 0.1, 0.1, 0.0, 2.0, 0.5]],
                   "duration": [0.6, 0.9]}),
    "pose_quintic": ({"start": [0.5, 0, 0.3, 0, 0, 0], "goal": [0.4, 0.2, 0.5, 0.3, -0.2, 1.0],
                      "vmax": [0.5, 2.0]}, 6,
                     {"start": [[0.5, 0, 0.3, 0, 0, 0], [0.5, 0, 0.3, 0.2, 0.1, 0.0]],
                      "vmax": [[0.5, 2.0], [1.0, 1.0]]}),
}


def planner_lag(write_diagram, profile, **changed):
    values, size, _ = PROFILES[profile]
    source = json.dumps({"type": "TrajectoryPlanner", "profile": profile, **values, **changed})
    return lag(write_diagram, source, x0=str([0.0] * size), port=".pos")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("profile", PROFILES)
def test_planner_profile_values_sweep_in_one_batched_pass(profile, engine, write_diagram):
    grid = {f"src.{name}": np.array(two, dtype=float)
            for name, two in PROFILES[profile][2].items()}
    assert_one_batched_pass(planner_lag(write_diagram, profile), grid, engine,
                            ["src.pos", "src.vel", "src.acc", "x.out"])


def test_via_points_alone_swept_share_their_times(write_diagram):
    """The variants' spline rows one after another, looked up in the one shared time table."""
    grid = {"src.points": np.array([[[0, 0], [1, 0.5], [0.5, 1]], [[1, 1], [0, 0.2], [2, 1]],
                                    [[0, 1], [1, 1], [0, 1]]], dtype=float)}
    swept = assert_one_batched_pass(planner_lag(write_diagram, "via"), grid, "numpy",
                                    ["src.pos", "src.vel", "x.out"])
    assert swept.diagram.blocks["src"].trajectory.times.shape == (3,)


@pytest.mark.parametrize("profile", PROFILES)
def test_a_batched_profile_is_each_of_its_profiles(profile):
    """Profile.batched over a 2 x 3 batch, at times of shape (4, 2, 1, 1) and at a float:
    variant (a, b) gives what its own profile does (the first swept value a's, the rest b's)."""
    values, size, two = PROFILES[profile]
    first, *rest = two
    singles = [make_profile(profile, **{name: np.array(v, dtype=float) for name, v in {
        **values, first: two[first][a], **{name: two[name][b % 2] for name in rest}}.items()})
        for a in range(2) for b in range(3)]
    batched = singles[0].batched(singles, (2, 3))
    t = np.linspace(-0.2, 1.2, 8).reshape(4, 2)
    for time, spread in ((t, t[..., None, None]), (0.35, 0.35)):
        results = [np.broadcast_to(r, np.shape(time) + (2, 3, size)) for r in batched(spread)]
        for j, single in enumerate(singles):
            for result, want in zip(results, single(time)):
                np.testing.assert_allclose(result[..., j // 3, j % 3, :], want, rtol=0, atol=1e-15)


@pytest.mark.parametrize("engine", ENGINES)
def test_planner_radius_sweep_in_the_task_space_scheme(engine):
    """The lecture's task-space scheme over circles of three radii: all in one pass."""
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    grid = {"planner.radius": np.array([0.1, 0.3, 0.45])}
    assert_one_batched_pass(diagram, grid, engine, ["planner.pos", "robot.q", "error.out"],
                            t_final=1.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_arms_links_sweep_in_the_task_space_scheme(engine):
    """The lecture's task-space scheme on arms of three shapes: FK, J^-1 and the robot itself
    batch the links, and the error still obeys e(0) e^(-Gamma t) in each."""
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    grid = {"arm.links": np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.6]])}
    swept = assert_one_batched_pass(diagram, grid, engine, ["fk.mu", "robot.q", "error.out"],
                                    t_final=1.0)
    norm = np.linalg.norm(swept["error.out"], axis=-1)
    law = norm[0] * np.exp(-5.0 * swept.t)[:, None]
    assert np.abs(norm - law).max() < 1e-9


MID_RANGE = """\
robots:
  arm: {model: planar, links: [1.0, 0.8, 0.6]}
simulation: {t_final: 1.0, dt: 0.01, solver: rk4}
blocks:
  robot:  {type: RobotKinematics, robot: arm, q0: [0.3, 0.9, -0.4]}
  limits: {type: JointLimits, robot: arm, qlim: [[-1, 1], [-0.5, 1.5], [-2, 0.5]]}
  climb:  {type: Gain, gain: 4.0}
wires:
  - robot -> limits
  - limits.grad -> climb
  - climb -> robot
"""  # q climbs w(q): q' = -4 (q - mid) / (n span²), q - mid decays to 0 at a rate per joint


def test_joint_limits_qlim_sweep_in_one_batched_pass(write_diagram):
    diagram = blocksim.load(write_diagram(MID_RANGE))
    grid = {"limits.qlim": np.array([[[-1, 1], [-0.5, 1.5], [-2, 0.5]],
                                     [[0, 2], [-1, 1], [-1, 1]],
                                     [[-3, 3], [0.5, 0.7], [-0.2, 0.1]]], dtype=float)}
    swept = assert_one_batched_pass(diagram, grid, "numpy", ["limits.w", "limits.grad", "robot.q"])
    middle, span = grid["limits.qlim"].mean(axis=-1), np.diff(grid["limits.qlim"])[..., 0]
    decayed = middle + (np.array([0.3, 0.9, -0.4]) - middle) * np.exp(-4.0 / (3 * span ** 2))
    np.testing.assert_allclose(swept["robot.q"][-1], decayed, rtol=0, atol=1e-8)  # at t = 1


IK = """\
robots:
  arm: {model: planar, links: [1.0, 0.8, 0.6], task: pose}
simulation: {t_final: 0.5, dt: 0.01, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: line, start: [1.5, 0.5, 0.3],
            goal: [1.2, 0.9, 0.6], duration: 0.5}
  ik:      {type: InverseKinematics, robot: arm, q0: [0.2, 0.5, -0.3]}
  error:   {type: Sum, signs: "+-"}
  gain:    {type: Gain, gain: 5.0}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.2, 0.5, -0.3]}
wires:
  - planner.pos -> ik
  - ik -> error.in1
  - robot -> error.in2
  - error -> gain
  - gain -> robot
"""  # the joints follow q_d = k^-1(mu_d), found by Levenberg-Marquardt from q0


def test_inverse_kinematics_q0_tol_and_iterations_sweep_in_one_batched_pass(write_diagram):
    """Each variant iterates to its own tol from its own guess: exactly its single run."""
    diagram = blocksim.load(write_diagram(IK))
    grid = {"ik.q0": np.array([[0.2, 0.5, -0.3], [0.0, 0.0, 0.0], [0.4, 0.2, 0.1]]),
            "ik.tol": np.array([1e-12, 1e-6, 1e-9]), "ik.iterations": np.array([100, 50, 30.0])}
    swept = assert_one_batched_pass(diagram, grid, "numpy", ["ik.q", "robot.q"])
    assert np.abs(swept["ik.q"][:, 0] - swept["ik.q"][:, 1]).max() > 1e-9  # tol 1e-6 is looser


TASK_SPACE = """\
parameters: {{Gamma: 5.0}}
robots:
  arm: {{model: planar, links: {links}}}
simulation: {{t_final: 1.0, dt: 0.01, solver: rk4}}
blocks:
  planner: {{type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 2}}
  fk:      {{type: ForwardKinematics, robot: arm}}
  jac:     {{type: Jacobian, robot: arm}}
  error:   {{type: Sum, signs: "+-"}}
  gamma:   {{type: Gain, gain: Gamma}}
  command: {{type: Sum, signs: "++"}}
  jinv:    {{type: JacobianInverse, robot: arm, method: {method}}}
  q:       {{type: Integrator, x0: {q0}}}
{extra}wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - q -> jinv.q
  - jinv -> q
  - q -> fk
  - q -> jac
{more}"""  # the lecture's task-space scheme, with J drawn out, q integrated by an Integrator


@pytest.mark.parametrize("engine", ENGINES)
def test_planar_links_sweep_batches_the_kinematics_blocks(engine, write_diagram):
    path = write_diagram(TASK_SPACE.format(links="[1.0, 0.8]", method="inverse",
                                           q0="[0.3, 1.2]", extra="", more=""))
    grid = {"arm.links": np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]])}
    swept = assert_one_batched_pass(blocksim.load(path), grid, engine,
                                    ["fk.mu", "jac.J", "jinv.qdot", "q.out", "error.out"])
    assert swept.diagram.blocks["fk"].robot.links.shape == (3, 2)


def test_planar_links_sweep_batches_manipulability_and_joint_limits(write_diagram):
    """A redundant 3R arm climbing its manipulability and its joint range in J's null space."""
    extra = ("  w:       {type: Manipulability, robot: arm}\n"
             "  limits:  {type: JointLimits, robot: arm, qlim: [[-2, 2], [-2, 2], [-2, 2]]}\n"
             "  climb:   {type: Sum, signs: \"++\"}\n")
    path = write_diagram(TASK_SPACE.format(
        links="[1.0, 0.8, 0.6]", method="pinv, nullspace: true", q0="[0.3, 0.9, -0.4]",
        extra=extra, more="  - q -> w\n  - q -> limits\n  - w.grad -> climb.in1\n"
                          "  - limits.grad -> climb.in2\n  - climb -> jinv.qdot0\n"))
    grid = {"arm.links": np.array([[1.0, 0.8, 0.6], [0.7, 0.7, 0.7], [1.1, 0.5, 0.9]])}
    assert_one_batched_pass(blocksim.load(path), grid, "numpy",
                            ["w.w", "w.grad", "limits.grad", "jinv.qdot", "q.out", "error.out"])


CLOSED_FORM_IK = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 1.0, dt: 0.01, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 2}
  ik:      {type: InverseKinematics, robot: arm, branch: up}
  error:   {type: Sum, signs: "+-"}
  gain:    {type: Gain, gain: 5.0}
  q:       {type: Integrator, x0: [0.3, 1.2]}
wires:
  - planner.pos -> ik
  - ik -> error.in1
  - q -> error.in2
  - error -> gain
  - gain -> q
"""


def test_planar_links_sweep_batches_the_closed_form_inverse_kinematics(write_diagram):
    diagram = blocksim.load(write_diagram(CLOSED_FORM_IK))
    grid = {"arm.links": np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]])}
    assert_one_batched_pass(diagram, grid, "numpy", ["ik.q", "q.out"])


def test_an_arm_that_cannot_reach_says_what_the_variant_s_single_run_says(write_diagram):
    diagram = blocksim.load(write_diagram(CLOSED_FORM_IK))
    with pytest.raises(SimulationError) as single:
        diagram.run(set={"arm.links": "[0.6, 0.5]"}, engine="numpy")
    with pytest.raises(SimulationError) as swept:
        diagram.run(set={"arm.links": np.array([[1.0, 0.8], [0.6, 0.5]])}, engine="numpy")
    assert str(swept.value) == str(single.value)
    assert "mu is out of reach: |mu| = 1.41803 is outside [0.1, 1.1]" in str(single.value)


def test_inverse_kinematics_out_of_iterations_says_what_its_single_run_says(write_diagram):
    diagram = blocksim.load(write_diagram(IK))
    with pytest.raises(SimulationError) as single:
        diagram.run(set={"ik.iterations": 2}, engine="numpy")
    with pytest.raises(SimulationError) as swept:
        diagram.run(set={"ik.iterations": np.array([100, 2.0])}, engine="numpy")
    assert str(swept.value) == str(single.value)
    assert " after 2 iterations from q0" in str(single.value)


NEAR_SINGULAR = ROOT / "diagrams" / "toolbox" / "near_singularity_inverse.yaml"


@pytest.mark.parametrize("engine", ENGINES)
def test_jacobian_inverse_singular_tol_sweep_in_one_batched_pass(engine):
    grid = {"jinv.singular_tol": np.array([1e-3, 1e-5, 0.0])}
    assert_one_batched_pass(blocksim.load(NEAR_SINGULAR), grid, engine, ["jinv.qdot", "robot.q"],
                            t_final=1.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_variant_s_singular_tol_stops_the_sweep_as_its_single_run(engine):
    diagram = blocksim.load(NEAR_SINGULAR)
    with pytest.raises(SimulationError) as single:
        diagram.run(set={"jinv.singular_tol": 0.05}, t_final=2.0, engine="numpy")
    with pytest.raises(SimulationError) as swept:
        diagram.run(set={"jinv.singular_tol": np.array([1e-3, 0.05])}, t_final=2.0, engine=engine)
    assert str(swept.value) == str(single.value)
    assert "(sigma_min = 0.0487 < singular_tol = 0.05, |qdot| = 11 for" in str(single.value)
