"""Fused kinematics of URDF chains (Chain.fused_kinematics, position and pose) and of the pose
task (DH and Chain: theta r with its branches, rotations.fused_rotation_vector), with
JacobianInverse's 6 x 6 solve: read directly against the numpy model, and in fused runs and
sweeps (Chain.batched) against the numpy engine; a URDF arm's fused dynamics."""

import math
import shutil

import numpy as np
import pytest
import yaml
from conftest import ROOT
from test_batch_blocks import assert_one_batched_pass
from test_fused import assert_same_traces

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.robotics.entries import make_robot
from blocksim.robotics.presets import preset
from blocksim.robotics.serial import Chain
from blocksim.robotics.rotations import (
    fused_rotation_vector,
    rotation_matrix,
    rotation_vector,
    transform,
)

pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not

FOLDER = ROOT / "diagrams" / "dynamics"
RNG = np.random.default_rng(57)
URDF = {"puma560": {"model": "urdf", "file": "puma560.urdf", "base": "base_link", "tip": "flange"},
        "planar_2r": {"model": "urdf", "file": "planar_2r.urdf", "base": "base_link", "tip": "tip"}}


def run(e, values):
    """The values of the names `values` (rows of them), e's lines run as plain Python."""
    scope = {"math": math, **e.arrays()}
    exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code, as numba would run it)
    return [np.array([float(n) if n in ("0.0", "1.0") else scope[n] for n in row]) for row in values]


def fused_values(robot, q, task):
    """mu and J of robot.fused_kinematics at q."""
    e = Emitter(())
    e.lines = [f"q{i} = {float(x)!r}" for i, x in enumerate(q)]
    mu, rows = robot.fused_kinematics(e, [f"q{i}" for i in range(robot.n)], task)
    mu, *rows = run(e, [mu] + rows)
    return mu, np.array(rows)


def random_chain():
    """Joints about and along any axis, origins with turns, a base and a tool."""
    n = 5
    axes = RNG.normal(size=(n, 3))
    return Chain([transform(RNG.normal(size=3), RNG.normal(size=3)) for _ in range(n)],
                 axes / np.linalg.norm(axes, axis=-1, keepdims=True), "RPRRP",
                 base=transform(RNG.normal(size=3), RNG.normal(size=3)),
                 tool=transform(RNG.normal(size=3), RNG.normal(size=3)))


MODELS = {**{name: make_robot(spec, np.asarray, FOLDER) for name, spec in URDF.items()},
          "random-chain": random_chain(), "puma560-dh": preset("puma560"),
          "panda-dh": preset("panda"), "stanford-dh": preset("stanford")}


@pytest.mark.parametrize("task", ["position", "pose"])
@pytest.mark.parametrize("name", MODELS)
def test_fused_kinematics_are_the_models(name, task):
    robot = MODELS[name]
    for q in RNG.uniform(-3, 3, (20, robot.n)):
        mu, J = fused_values(robot, q, task)
        np.testing.assert_allclose(mu, robot.task_value(q, task), rtol=0, atol=1e-13)
        np.testing.assert_allclose(J, robot.jacobian(q, task), rtol=0, atol=1e-13)


def rotations():
    """R at theta = 0, near it, at pi and near it about several axes (every row of Shepperd's
    K chosen), and at random."""
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0.3, -0.5, 0.8], [-1, 0.2, 0.1]]
    angles = [0.0, 1e-200, 1e-12, 1e-6, np.pi / 2, np.pi - 1e-6, np.pi - 1e-12, np.pi]
    vectors = [a * np.asarray(r) / np.linalg.norm(r) for r in axes for a in angles]
    signed_zeros = np.array([[1.0, -0.0, 0.0], [0.0, -1.0, 0.0], [0.0, -0.0, -1.0]])  # pi about x
    return [np.eye(3), signed_zeros, -np.eye(3) + 2 * np.diag([0.0, 0.0, 1.0]),
            *rotation_matrix(np.array(vectors)), *rotation_matrix(RNG.normal(size=(30, 3)) * 2)]


def test_fused_rotation_vector_takes_the_branches_of_rotation_vector():
    for R in rotations():
        e = Emitter(())
        e.lines = [f"r{k} = {float(x)!r}" for k, x in enumerate(R.ravel())]
        names = [[f"r{3 * i + k}" for k in range(3)] for i in range(3)]
        value = run(e, [fused_rotation_vector(e, names)])[0]
        np.testing.assert_allclose(value, rotation_vector(R), rtol=0, atol=1e-15, err_msg=str(R))
        assert np.array_equal(np.signbit(value), np.signbit(rotation_vector(R)))  # -0.0 as numpy


def position_control(robot, q0, center, task="position", method="transpose"):
    """The task-space scheme around robot `robot` (a robots: entry): pinv on a circle for the
    position, or for the pose qdot = J# Gamma (mu_d - mu) towards a fixed pose, J# of
    `method` (6 x 6: JacobianInverse's pivoted elimination)."""
    if task == "position":
        blocks = {"planner": {"type": "TrajectoryPlanner", "profile": "circle", "center": center,
                              "radius": 0.05, "period": 4},
                  "command": {"type": "Sum", "signs": "++"},
                  "jinv": {"type": "JacobianInverse", "robot": "arm", "method": "pinv"}}
        wires = ["planner.pos -> error.in1", "planner.vel -> command.in1", "gamma -> command.in2",
                 "command -> jinv.v"]
    else:
        blocks = {"planner": {"type": "Constant", "value": center},
                  "jinv": {"type": "JacobianInverse", "robot": "arm", "method": method}}
        wires = ["planner -> error.in1", "gamma -> jinv.v"]
    return {
        "parameters": {"Gamma": 5.0},
        "robots": {"arm": {**robot, "task": task}},
        "simulation": {"t_final": 0.3, "dt": 0.001, "solver": "rk4"},
        "blocks": {**blocks,
                   "fk": {"type": "ForwardKinematics", "robot": "arm"},
                   "jac": {"type": "Jacobian", "robot": "arm"},
                   "error": {"type": "Sum", "signs": "+-"},
                   "gamma": {"type": "Gain", "gain": "Gamma"},
                   "robot": {"type": "RobotKinematics", "robot": "arm", "q0": q0}},
        "wires": wires + ["fk -> error.in2", "error -> gamma", "robot -> jinv.q", "jinv -> robot",
                          "robot -> fk", "robot -> jac"],
    }


PUMA_Q0 = [0.1, 0.6, -2.6, 0.2, 0.7, 0.1]


def target(robot, q0, task, shift):
    """mu(q0) of the model of `robot`, shifted."""
    model = make_robot(robot, np.asarray, FOLDER)
    return (model.task_value(np.array(q0), task) + shift).tolist()


def load(tmp_path, diagram):
    """The diagram written next to a copy of the shipped URDF files (a urdf robot's file is
    read from its diagram's folder)."""
    for spec in URDF.values():
        shutil.copy(FOLDER / spec["file"], tmp_path)
    path = tmp_path / "diagram.yaml"
    path.write_text(yaml.safe_dump(diagram), encoding="utf-8")
    return blocksim.load(path)


SHIFT = [0.03, -0.02, 0.05, 0.1, -0.05, 0.08]
CASES = {  # robot entry, q0, task, the target's shift from mu(q0), method
    "urdf-puma560-position": (URDF["puma560"], PUMA_Q0, "position", [0.0, 0.0, 0.0], "pinv"),
    "urdf-puma560-pose": (URDF["puma560"], PUMA_Q0, "pose", SHIFT, "transpose"),
    "urdf-puma560-pose-inverse": (URDF["puma560"], PUMA_Q0, "pose", SHIFT, "inverse"),
    "dh-puma560-pose": ({"model": "puma560"}, PUMA_Q0, "pose", SHIFT, "transpose"),
    "dh-puma560-pose-inverse": ({"model": "puma560"}, PUMA_Q0, "pose", SHIFT, "inverse"),
    "dh-puma560-pose-dls": ({"model": "puma560"}, PUMA_Q0, "pose", SHIFT, "dls"),
}


def case_diagram(tmp_path, name, **more):
    robot, q0, task, shift, method = CASES[name]
    robot = {**robot, **more}
    return load(tmp_path, position_control(robot, q0, target(robot, q0, task, shift), task, method))


@pytest.mark.parametrize("name", CASES)
def test_fused_runs_are_the_numpy_loops(name, tmp_path):
    diagram = case_diagram(tmp_path, name)
    fused, numpy = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert fused.engine == "fused" and numpy.engine == "numpy"
    assert_same_traces(fused, numpy)


def test_a_singular_six_by_six_jacobian_stops_the_fused_run_as_numpy(tmp_path):
    """The Puma's wrist at q5 = 0: the fused step fails its check, and the numpy loop reruns
    the run to say where and why."""
    diagram = case_diagram(tmp_path, "dh-puma560-pose-inverse")
    errors = []
    for engine in ("fused", "numpy"):
        with pytest.raises(blocksim.SimulationError) as caught:
            diagram.run(engine=engine, set={"robot.q0": [0.1, 0.6, -2.6, 0.2, 0.0, 0.1]})
        errors.append(str(caught.value))
    assert errors[0] == errors[1] and "J(q) is singular" in errors[0]


TURNING = {  # a planar URDF arm whose angle q1 + q2 turns past pi/2 (Shepperd's row changes
             # from w to z) and past pi (theta r flips)
    "robots": {"arm": {**URDF["planar_2r"], "task": "pose"}},
    "simulation": {"t_final": 1.0, "dt": 0.01, "solver": "rk4"},
    "blocks": {"rate": {"type": "Constant", "value": [1.0, 1.0]},
               "q": {"type": "Integrator", "x0": [0.6, 0.7]},
               "fk": {"type": "ForwardKinematics", "robot": "arm"},
               "jac": {"type": "Jacobian", "robot": "arm"}},
    "wires": ["rate -> q", "q -> fk", "q -> jac"],
}


def test_a_pose_through_both_branches_runs_fused_as_numpy(tmp_path):
    diagram = load(tmp_path, TURNING)
    fused, numpy = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert fused.engine == "fused"
    assert_same_traces(fused, numpy)
    angle = np.linalg.norm(numpy["fk.mu"][:, 3:], axis=-1)
    assert angle.max() > 3.1 and numpy["fk.mu"][0, 5] > 0 > numpy["fk.mu"][-1, 5]


def tools():
    tool = np.tile(np.eye(4), (3, 1, 1))
    tool[:, :3, 3] = [[0.0, 0.0, 0.05], [0.02, 0.0, 0.1], [0.0, -0.03, 0.08]]
    return tool


SWEEPS = {  # the case and its grid
    "urdf-puma560-pose": ("urdf-puma560-pose-inverse", lambda: {"arm.tool": tools(),
                                                         "Gamma": np.array([5.0, 3.0, 8.0])}),
    "dh-puma560-pose": ("dh-puma560-pose", lambda: {"arm.tool": tools()}),
}
SIGNALS = ["fk.mu", "jac.J", "jinv.qdot", "robot.q", "error.out"]


@pytest.mark.parametrize("name", SWEEPS)
def test_fused_sweeps_are_the_numpy_sweeps(name, tmp_path):
    """A sweep of the tool (a URDF chain batched: Chain.batched) and of the gain: one fused
    pass, each variant its own numpy run, and the numpy sweep."""
    case, grid = SWEEPS[name]
    diagram = case_diagram(tmp_path, case, tool=np.eye(4).tolist())   # the tool to be swept
    grid = grid()
    fused = assert_one_batched_pass(diagram, grid, "fused", SIGNALS)
    numpy = diagram.run(set=grid, engine="numpy", signals=SIGNALS)
    for signal in SIGNALS:
        np.testing.assert_allclose(fused[signal], numpy[signal], rtol=0, atol=1e-12, err_msg=signal)


HELD = {  # a URDF arm's dynamics, held against a gravity a little off its own
    "parameters": {"k": 1.0},
    "robots": {"arm": {**URDF["puma560"], "gravity": [0.0, 0.0, -9.81], "tool": np.eye(4).tolist()}},
    "simulation": {"t_final": 0.2, "dt": 0.01, "solver": "rk4"},
    "blocks": {"hold": {"type": "Gravity", "robot": "arm"},
               "scale": {"type": "Gain", "gain": "k"},
               "robot": {"type": "RobotDynamics", "robot": "arm", "q0": PUMA_Q0},
               "fk": {"type": "ForwardKinematics", "robot": "arm", "task": "pose"}},
    "wires": ["robot.q -> hold", "hold -> scale", "scale -> robot", "robot.q -> fk"],
}


def test_a_swept_urdf_chain_runs_its_dynamics_in_one_batched_numpy_pass(tmp_path):
    """Chain.batched: gravity, tool and gain swept, each variant its own single run."""
    diagram = load(tmp_path, HELD)
    gravity = np.array([[0.0, 0.0, -9.81], [0.0, 0.5, -9.81], [0.3, 0.0, -9.0]])
    swept = assert_one_batched_pass(diagram, {"arm.gravity": gravity, "arm.tool": tools(),
                                              "k": np.array([1.0, 0.98, 1.02])},
                                    "numpy", ["robot.q", "fk.mu", "hold.tau"])
    assert swept.diagram.blocks["fk"].robot.tool.shape == (3, 4, 4)


def test_a_urdf_arms_dynamics_run_fused_as_numpy(tmp_path):
    """Chain.fused_geometry (Serial's): the planar URDF arm falling under half its gravity
    compensation, forward dynamics, gravity and the pose in the compiled loop."""
    held = {**HELD, "parameters": {"k": 0.5},
            "robots": {"arm": {**URDF["planar_2r"], "gravity": [0.0, -9.81, 0.0]}},
            "blocks": {**HELD["blocks"], "robot": {**HELD["blocks"]["robot"], "q0": [0.3, 0.5]}}}
    diagram = load(tmp_path, held)
    fused, numpy = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert fused.engine == "fused"
    assert_same_traces(fused, numpy)
    assert np.ptp(numpy["robot.q"][:, 0]) > 0.1                         # it moves
