"""Wrong robot input through the command line: exit 2, one precise `error: FILE:LINE: ...` line each.

No cascade: a robot entry that cannot be made is reported once, not again by every block that
names it.
"""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from blocksim.cli import main

BASE = """\
title: a robot entry to break
robots:
  arm:
    model: dh
    rows: [[0.3, 0, pi/2], [0, 0.5, 0], [0, 0.4, 0]]
    joints: RRR
simulation: {t_final: 0.1}
blocks:
  fk:    {type: ForwardKinematics, robot: arm}
  jinv:  {type: JacobianInverse, robot: arm}
  robot: {type: RobotKinematics, robot: arm, q0: [0.1, 0.5, 0.5]}
wires:
  - robot -> fk
  - fk -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
"""


def line_of(text, fragment):
    """1-based line of the first line containing `fragment`."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if fragment in line)


def validate(write_diagram, text):
    path = write_diagram(text)
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert "Traceback" not in result.output
    return path, result


def test_the_base_diagram_is_valid(write_diagram):
    _, result = validate(write_diagram, BASE)
    assert result.exit_code == 0, result.output


CASES = [
    ("unknown preset", "    model: dh\n    rows: [[0.3, 0, pi/2], [0, 0.5, 0], [0, 0.4, 0]]\n    joints: RRR",
     "    model: puma650", "model: puma650",
     "robot 'arm': unknown robot model 'puma650'; did you mean 'puma560'?"),
    ("DH row of the wrong length", "[0, 0.5, 0], [0, 0.4, 0]]", "[0, 0.5, 0, 1], [0, 0.4, 0]]", "rows:",
     "robot 'arm': rows[1] must be [d, a, alpha], got 4 values; the joint variable is theta (R) or "
     "d (P); give fixed angles in 'theta'"),
    ("wrong joint letter", "joints: RRR", "joints: RXR", "joints:",
     "robot 'arm': joints[1] is 'X'; a joint is R (revolute) or P (prismatic)"),
    ("too few joint letters", "joints: RRR", "joints: RR", "joints:",
     "robot 'arm': joints has 2 letters but rows has 3 rows; one letter R or P per row"),
    ("q0 of the wrong length", "q0: [0.1, 0.5, 0.5]", "q0: [0.1, 0.5]", "q0:",
     "block 'robot' (RobotKinematics): q0 has 2 values; the robot has 3 joints; give q0 as a list "
     "of 3 numbers"),
    ("a task the model cannot do", "    joints: RRR", "    joints: RRR\n    task: pose", "jinv:",
     "block 'jinv' (JacobianInverse): robot 'arm' has 3 joints: it cannot do the 6-component task "
     "'pose' with method 'inverse': J is 6x3; use task: position (3 components)"),
    ("an unknown task", "    joints: RRR", "    joints: RRR\n    task: orientation", "task:",
     "robot 'arm': unknown task 'orientation'; use one of: position, pose"),
    ("a block task the model cannot do", "{type: JacobianInverse, robot: arm}",
     "{type: JacobianInverse, robot: arm, method: dls, nullspace: true}", "jinv:",
     "block 'jinv' (JacobianInverse): nullspace needs a redundant robot: robot 'arm' has 3 joints "
     "for the 3-component task 'position', so J has no null space; the null space is where joints "
     "move without moving mu: it needs more joints than task components"),
    ("a flag that is not true or false", "{type: JacobianInverse, robot: arm}",
     "{type: JacobianInverse, robot: arm, method: dls, nullspace: maybe}", "jinv:",
     "block 'jinv': 'nullspace' must be true or false, not 'maybe'"),
]


@pytest.mark.parametrize("what, old, new, where, message", CASES, ids=[case[0] for case in CASES])
def test_bad_robot_input_exits_2_with_one_precise_line(write_diagram, what, old, new, where, message):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    path, result = validate(write_diagram, text)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [f"error: {path}:{line_of(text, where)}: {message}"]


def test_inverse_kinematics_of_a_task_with_more_components_than_joints(write_diagram):
    text = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
blocks:
  target: {type: Constant, value: [1.0, 0.5, 0.3]}
  ik:     {type: InverseKinematics, robot: arm, task: pose}
wires:
  - target -> ik
"""
    path, result = validate(write_diagram, text)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"error: {path}:5: block 'ik' (InverseKinematics): robot 'arm' has 2 joints: it cannot do "
        f"the 3-component task 'pose' by inverse kinematics; use task: position (2 components)"]


def test_an_orientation_error_fed_a_planar_pose(write_diagram):
    text = """\
robots:
  arm: {model: planar, links: [1.0, 0.8], task: pose}
blocks:
  target: {type: Constant, value: [1.0, 0.5, 0.3]}
  still:  {type: Constant, value: [0.0, 0.0]}
  robot:  {type: RobotKinematics, robot: arm}
  fk:     {type: ForwardKinematics, robot: arm}
  error:  {type: PoseError}
wires:
  - still -> robot
  - target -> error.desired
  - robot -> fk
  - fk -> error.actual
"""
    path, result = validate(write_diagram, text)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"error: {path}:11: block 'error' (PoseError), input 'desired' (from target.out): a spatial "
        f"pose is [x, y, z, rx, ry, rz] (6,), got (3,); a planar pose [x, y, phi] is a plain vector: "
        f"use a Sum with signs \"+-\""]


def test_a_robot_without_dynamics_is_named_as_the_file_names_it(write_diagram):
    text = """\
robots:
  arm: {model: planar, links: [1.0, 0.8]}
blocks:
  tau:   {type: Constant, value: [0.0, 0.0]}
  robot: {type: RobotDynamics, robot: arm, q0: [0.0, 0.0]}
wires:
  - tau -> robot
"""
    path, result = validate(write_diagram, text)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"error: {path}:5: block 'robot' (RobotDynamics): robot 'arm' has no dynamic parameters; "
        "give planar masses, dh dynamics (one entry per link), or a preset or URDF file that has "
        "them"]
