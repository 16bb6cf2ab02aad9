"""Linearisation (blocksim/analysis/linearize.py): the lecture's laws as eigenvalues, a
StateSpace block's own matrices recovered, the table and JSON, and the errors."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.analysis.linearize import linearize, write
from blocksim.cli import main
from blocksim.errors import DiagramError
from blocksim.framework.diagram import Diagram
from conftest import LECTURE

TASK = {"title": "Task-space control at a setpoint",
        "parameters": {"Gamma": 5.0}, "robots": {"arm": {"model": "planar", "links": [1.0, 0.8]}},
        "blocks": {"planner": {"type": "TrajectoryPlanner", "profile": "setpoint",
                               "value": [1.2, 0.6]},
                   "fk": {"type": "ForwardKinematics", "robot": "arm"},
                   "error": {"type": "Sum", "signs": "+-"},
                   "gamma": {"type": "Gain", "gain": "Gamma"},
                   "command": {"type": "Sum", "signs": "++"},
                   "jinv": {"type": "JacobianInverse", "robot": "arm"},
                   "robot": {"type": "RobotKinematics", "robot": "arm", "q0": [0.3, 1.2]}},
        "wires": ["planner.pos -> error.in1", "fk -> error.in2", "error -> gamma",
                  "planner.vel -> command.in1", "gamma -> command.in2", "command -> jinv.v",
                  "robot -> jinv.q", "jinv -> robot", "robot -> fk"]}


@pytest.mark.parametrize("t", [0.0, 1.3, 4.0])
def test_joint_space_control_has_eigenvalues_minus_lambda(t):
    """qdot = q_d_dot + lambda (q_d - q): A = -lambda I along any trajectory."""
    diagram = blocksim.load(LECTURE / "joint_space_control.yaml")
    result = linearize(diagram, t, inputs=["error.out"], outputs=["robot.q"])
    np.testing.assert_allclose(result.A, -4.0 * np.eye(2), rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.eigenvalues, [-4.0, -4.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.B, 4.0 * np.eye(2), rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.C, np.eye(2), rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.D, np.zeros((2, 2)), rtol=0, atol=1e-9)
    run = diagram.run(t_final=t) if t else None
    if run is not None:
        np.testing.assert_allclose(result.x, run["robot.q"][-1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("gain, want", [(5.0, [-5.0, -5.0]),
                                        ([[5.0, 0.0], [0.0, 8.0]], [-8.0, -5.0])])
def test_task_space_control_at_rest_has_eigenvalues_minus_gamma(gain, want):
    """At rest on the setpoint, qdot = J^-1 Gamma (mu_d - k(q)) gives A = -J^-1 Gamma J."""
    diagram = blocksim.load(TASK, {"Gamma": np.array(gain)})
    result = linearize(diagram, 6.0)
    np.testing.assert_allclose(result.eigenvalues, want, rtol=0, atol=1e-10)


def test_task_space_control_on_the_lectures_circle_is_minus_gamma_in_task_coordinates():
    """Along the moving trajectory, in task coordinates z = k(q): A_z = J A J^-1 + J' J^-1,
    J' = dJ/dt along the motion, equals -Gamma I: the error law of the lecture."""
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    t = 2.0
    result = linearize(diagram, t, outputs=["jinv.qdot"])
    arm, q = diagram.robots["arm"], result.x
    qdot = diagram.run(t_final=t, solver="dop853", rtol=1e-12, atol=1e-12)["jinv.qdot"][-1]
    h = 1e-6
    Jdot = (arm.jacobian(q + h * qdot) - arm.jacobian(q - h * qdot)) / (2 * h)
    J = arm.jacobian(q)
    A_task = (J @ result.A + Jdot) @ np.linalg.inv(J)
    np.testing.assert_allclose(A_task, -5.0 * np.eye(2), rtol=0, atol=1e-9)


def test_a_state_space_blocks_own_matrices_come_back():
    A = [[-1.0, 2.0, 0.0], [-2.0, -1.0, 0.5], [0.0, 0.3, -3.0]]
    B, C, D = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.2]], [[1.0, 0.0, 1.0], [0.0, 2.0, 0.0]], \
        [[0.0, 0.1], [0.3, 0.0]]
    system = {"type": "StateSpace", "A": A, "B": B, "C": C, "D": D}
    diagram = blocksim.load({"blocks": {"u": {"type": "Constant", "value": [1.0, -2.0]},
                                        "g": system}, "wires": ["u -> g"]})
    result = linearize(diagram, 0.7, inputs=["u.out"], outputs=["g.out"])
    for got, want in ((result.A, A), (result.B, B), (result.C, C), (result.D, D)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    assert result.states == ["g.x[0]", "g.x[1]", "g.x[2]"]  # y = C x + D u shows none of them
    assert result.inputs == ["u.out[0]", "u.out[1]"] and result.outputs == ["g.out[0]", "g.out[1]"]


def test_a_nonlinear_block_is_linearised_where_the_run_is():
    """x' = -x^3 through a Product: A = -3 x(T)^2, with x(T) = 1/sqrt(2 T + 1) from x0 = 1."""
    diagram = blocksim.load({"blocks": {"x": {"type": "Integrator", "x0": 1.0},
                                        "cube": {"type": "Product", "ops": "***"},
                                        "minus": {"type": "Gain", "gain": -1.0}},
                             "wires": ["x -> cube.in1", "x -> cube.in2", "x -> cube.in3",
                                       "cube -> minus", "minus -> x"]})
    result = linearize(diagram, 1.5)
    x = 1 / np.sqrt(2 * 1.5 + 1)
    np.testing.assert_allclose(result.x, [x], rtol=1e-10)
    np.testing.assert_allclose(result.A, [[-3 * x ** 2]], rtol=1e-10)


def test_the_table_and_the_json(tmp_path):
    diagram = blocksim.load(LECTURE / "joint_space_control.yaml")
    result = linearize(diagram, 1.0, inputs=["error.out"], outputs=["robot.q"])
    text = result.table()
    assert text.splitlines()[0].startswith("linearised about t = 1 s, x = [")
    assert "A:\n            robot.q[0]  robot.q[1]\nrobot.q[0]          -4           0" in text
    assert text.endswith("eigenvalues of A: -4, -4")
    saved = json.loads(write(result, tmp_path / "out" / "linearize.json").read_text())
    assert saved["states"] == ["robot.q[0]", "robot.q[1]"] and saved["inputs"] == [
        "error.out[0]", "error.out[1]"]
    np.testing.assert_allclose(saved["A"], result.A)
    assert saved["eigenvalues"] == {"real": result.eigenvalues.real.tolist(), "imag": [0.0, 0.0]}


def test_complex_eigenvalues_are_shown_as_such():
    diagram = blocksim.load({"blocks": {"u": {"type": "Constant", "value": 0.0},
                                        "g": {"type": "TransferFunction", "num": [1.0],
                                              "den": [1.0, 2.0, 5.0]}}, "wires": ["u -> g"]})
    result = linearize(diagram, 0.0)
    np.testing.assert_allclose(result.eigenvalues, [-1 - 2j, -1 + 2j], rtol=0, atol=1e-9)
    assert result.table().endswith("eigenvalues of A: -1-2j, -1+2j")


@pytest.mark.parametrize("kwargs, message", [
    (dict(t=-1.0), "linearize at t = -1.0: the time must be a number >= 0"),
    (dict(t=1.0, inputs=["error.outt"]), "linearize: no signal 'error.outt'"),
])
def test_errors(kwargs, message):
    diagram = blocksim.load(LECTURE / "joint_space_control.yaml")
    with pytest.raises(DiagramError) as info:
        linearize(diagram, **kwargs)
    assert info.value.message == message


def test_states_are_named_by_the_signals_that_show_them():
    diagram = blocksim.load(LECTURE.parent / "dynamics" / "computed_torque.yaml")
    assert linearize(diagram, 1.0).states == ["robot.q[0]", "robot.q[1]", "robot.qdot[0]",
                                               "robot.qdot[1]"]
    lone = blocksim.load({"blocks": {"u": {"type": "Constant", "value": 1.0},
                                     "i": {"type": "Integrator"}}, "wires": ["u -> i"]})
    assert linearize(lone, 0.5).states == ["i.out"]


ZOH = LECTURE.parent / "discrete" / "joint_space_zoh.yaml"


@pytest.mark.parametrize("lam, T", [(4.0, 0.1), (15.0, 0.1), (4.0, 0.02)])
def test_the_zoh_scheme_linearises_to_1_minus_lambda_T_per_joint(lam, T):
    """e_(k+1) = (1 - lambda T) e_k (the diagram's comment): A_d = (1 - lambda T) I."""
    diagram = blocksim.load(ZOH, {"lambda": lam, "T": T})
    result = linearize(diagram, 1.0, inputs=["error.out"], outputs=["hold.out"])
    assert result.period == pytest.approx(T, rel=1e-15)
    np.testing.assert_allclose(result.A, (1 - lam * T) * np.eye(2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.eigenvalues.real, [1 - lam * T] * 2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.B, lam * T * np.eye(2), rtol=0, atol=1e-9)  # held e
    np.testing.assert_allclose(result.C, -lam * np.eye(2), rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.D, lam * np.eye(2), rtol=0, atol=1e-9)
    assert result.states == ["robot.q[0]", "robot.q[1]"]
    text = result.table()
    assert text.startswith("discrete-time, linearised about the hit at t = 1 s, one step T = ")
    assert text.endswith(f"largest |z| = {abs(1 - lam * T):.6g}")


def test_the_digital_pi_has_the_eigenvalues_of_its_recurrence():
    """[[1 - Kp T, -Ki T], [T, 1]] per joint: 0.95 and 0.85 (the diagram's comment)."""
    diagram = blocksim.load(LECTURE.parent / "control" / "joint_space_pi_digital.yaml")
    result = linearize(diagram, 1.0)
    np.testing.assert_allclose(np.sort(result.eigenvalues.real), [0.85, 0.85, 0.95, 0.95],
                               rtol=0, atol=1e-9)
    assert result.states == ["robot.q[0]", "robot.q[1]", "integral.out[0]", "integral.out[1]"]


def test_a_sampled_diagram_is_linearised_at_a_hit_of_every_rate():
    diagram = blocksim.load(ZOH)
    with pytest.raises(DiagramError) as caught:
        linearize(diagram, 1.05)
    assert str(caught.value) == (f"{ZOH}: linearize a sampled diagram at a hit of every rate: "
                                 "t = 1.05 s is no hit of sample time 0.1 (offset 0); e.g. --at 1")


def test_the_method_and_the_command(tmp_path):
    path = LECTURE / "joint_space_control.yaml"
    result = blocksim.load(path).linearize(t=2.0, inputs=["error.out"], outputs=["robot.q"])
    np.testing.assert_allclose(result.eigenvalues, [-4.0, -4.0], rtol=0, atol=1e-9)
    out = tmp_path / "lin.json"
    run = CliRunner().invoke(main, ["linearize", str(path), "--at", "2",
                                   "--inputs", "error.out", "--outputs", "robot.q", "-o", str(out)])
    assert run.exit_code == 0, run.output
    assert "eigenvalues of A: -4, -4" in run.output
    assert json.loads(out.read_text())["outputs"] == ["robot.q[0]", "robot.q[1]"]


def test_the_task_space_scheme_on_its_moving_path_is_a_frozen_time_linearisation():
    """qdot = J^-1(q) (mu_d_dot + Gamma (mu_d - k(q))): d/dq gives
    A = -Gamma I - J^-1 [dJ/dq_1 qdot, dJ/dq_2 qdot], -Gamma only where the arm is at rest."""
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    result = linearize(diagram, 2.0)
    arm, q = diagram.robots["arm"], result.x
    qdot = _qdot_at(diagram, 2.0)
    h = 1e-6
    dJ = [(arm.jacobian(q + h * e) - arm.jacobian(q - h * e)) / (2 * h) for e in np.eye(2)]
    A = -5.0 * np.eye(2) - np.linalg.solve(arm.jacobian(q), np.column_stack([d @ qdot for d in dJ]))
    np.testing.assert_allclose(result.A, A, rtol=0, atol=1e-7)
    np.testing.assert_allclose(result.eigenvalues.real, [-5.1691979, -4.62261245], atol=1e-6)


def _qdot_at(diagram, t):
    return diagram.run(t_final=t, solver="dop853", rtol=1e-12, atol=1e-12)["jinv.qdot"][-1]
