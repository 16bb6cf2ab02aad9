"""DH.fused_kinematics: the position task of DH chains (every preset, standard and modified,
revolute and prismatic, offsets, theta, base and tool) as the numpy model computes it, read
directly and in the loop of a fused position-control run."""

import math

import numpy as np
import pytest

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.backends.fused import Program
from blocksim.robotics.presets import PRESETS, preset
from blocksim.robotics.serial import DH
from blocksim.robotics.entries import make_robot
from blocksim.robotics.rotations import transform

pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not

CASES = np.random.default_rng(38)
BASE = {"xyz": [0.1, -0.2, 0.3], "rpy": [0.2, -0.1, 0.7]}
TOOL = {"xyz": [0.01, 0.02, 0.1], "rpy": [0.3, 0.0, -0.5]}
CUSTOM = {"model": "dh", "convention": "modified", "joints": "RPRRP",  # values found nowhere else
          "rows": [[0.3123457, 0.0, 0.0], [0.2, 0.1, -1.5707963], [0.0, 0.4234567, 0.0],
                   [0.15, 0.05, 1.5707963], [0.1, 0.0, -1.2345678]],
          "offsets": [0.1, 0.05, -0.2, 0.3, 0.02], "theta": [0.0, 0.4, 0.0, -0.3, 0.25],
          "base": BASE, "tool": TOOL}
ROBOTS = {  # a robot entry and q0 away from singular arms; the other presets' structures are
            # checked above without compiling (tens of seconds each)
    "puma560": ({"model": "puma560"}, [0.1, 0.6, -2.6, 0.2, 0.7, 0.1]),
    "ur5": ({"model": "ur5", "base": BASE}, [0.3, -1.0, 1.4, -1.9, -1.57, 0.0]),
    "panda": ({"model": "panda"}, [0.1, -0.3, 0.2, -2.2, 0.1, 2.0, 0.8]),
    "custom": (CUSTOM, [0.2, 0.1, 0.5, -0.4, 0.05]),
}


def fused_values(robot, q):
    """mu and J of robot.fused_kinematics at q, its lines run as plain Python."""
    e = Emitter(())
    names = [f"q{i}" for i in range(robot.n)]
    mu, rows = robot.fused_kinematics(e, names, "position")
    scope = {"math": math, **e.arrays(), **dict(zip(names, q))}
    exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code, as numba would run it)
    return np.array([scope[m] for m in mu]), np.array([[scope[a] for a in row] for row in rows])


def random_model(convention):
    n = 5
    return DH(CASES.normal(size=(n, 3)), "".join(CASES.choice(["R", "P"], n)),
              offsets=CASES.normal(size=n), theta=CASES.normal(size=n), convention=convention,
              base=transform(CASES.normal(size=3), CASES.normal(size=3)),
              tool=transform(CASES.normal(size=3), CASES.normal(size=3)))


@pytest.mark.parametrize("robot", [*(preset(name) for name in PRESETS),
                                   *(random_model(c) for c in ["standard", "modified"] * 4)],
                         ids=lambda robot: f"{robot.name}-{robot.convention}-{robot.joint_types}")
def test_fused_position_and_jacobian_are_the_models(robot):
    for q in CASES.uniform(-3, 3, (20, robot.n)):
        mu, J = fused_values(robot, q)
        np.testing.assert_allclose(mu, robot.task_value(q, "position"), rtol=0, atol=1e-14)
        np.testing.assert_allclose(J, robot.jacobian(q, "position"), rtol=0, atol=1e-14)


def position_control(entry, q0):
    """ur5_position_control.yaml with another robot, circling near its start p(q0)."""
    center = make_robot(entry, lambda value: value).task_value(np.array(q0), "position")
    return {
        "parameters": {"Gamma": 5.0},
        "robots": {"arm": entry},
        "simulation": {"t_final": 0.2, "dt": 0.001, "solver": "rk4"},
        "blocks": {
            "planner": {"type": "TrajectoryPlanner", "profile": "circle",
                        "center": center.tolist(), "radius": 0.05, "period": 4},
            "fk": {"type": "ForwardKinematics", "robot": "arm"},
            "error": {"type": "Sum", "signs": "+-"},
            "gamma": {"type": "Gain", "gain": "Gamma"},
            "command": {"type": "Sum", "signs": "++"},
            "jinv": {"type": "JacobianInverse", "robot": "arm", "method": "pinv"},
            "robot": {"type": "RobotKinematics", "robot": "arm", "q0": q0},
        },
        "wires": ["planner.pos -> error.in1", "fk -> error.in2", "error -> gamma",
                  "planner.vel -> command.in1", "gamma -> command.in2", "command -> jinv.v",
                  "robot -> jinv.q", "jinv -> robot", "robot -> fk"],
    }


@pytest.mark.parametrize("name", ROBOTS)
def test_fused_position_control_runs_as_the_numpy_loop(name):
    diagram = blocksim.load(position_control(*ROBOTS[name]))
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused  # a fused step that failed would rerun in numpy and prove nothing
    assert fused.names == numpy.names
    for signal in numpy.names:
        scale = float(np.abs(numpy[signal]).max())
        np.testing.assert_allclose(fused[signal], numpy[signal], rtol=0, atol=1e-12 * scale,
                                   err_msg=signal)
    if name == "custom":  # the DH numbers are read from arrays, never written into the code
        source = Program(diagram, "rk4", diagram.signals).source
        for word in ("3123457", "4234567", "2345678", "1.5707963"):
            assert word not in source
