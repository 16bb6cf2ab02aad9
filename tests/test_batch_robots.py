"""Sweeps of a robot entry's numbers in one batched pass (block rule 11): DH chains' rows,
theta, offsets, base, tool and qlim, and arms' dynamics (planar links, masses, inertias,
centres of mass, gravity; a DH chain's dynamics: entries), each variant its own single run
to 1e-12, in the numpy engine and, where the blocks have fused forms, in the fused one."""

import numpy as np
import pytest

import blocksim
from blocksim.errors import DiagramError
from blocksim.files.batch import Variants
from blocksim.robotics.entries import robot
from blocksim.robotics.robots import batched_robot
from test_batch_blocks import assert_one_batched_pass

ENGINES = ["numpy", "fused"]
ROWS = [[0.4, 0.0, 1.5707963267948966], [0.0, 0.5, 0.0], [0.0, 0.4, 0.0]]  # an elbow arm
SWEPT_ROWS = np.array([ROWS, np.multiply(ROWS, [1.1, 1.0, 1.0]), np.multiply(ROWS, [0.9, 1.2, 0.95])])

DH_TASK_SPACE = """\
parameters: {{Gamma: 5.0}}
robots:
  arm: {{model: dh, rows: {rows}{more}}}
simulation: {{t_final: 0.3, dt: 0.01, solver: rk4}}
blocks:
  planner: {{type: TrajectoryPlanner, profile: circle, center: {center}, radius: 0.05, period: 2}}
  fk:      {{type: ForwardKinematics, robot: arm}}
  jac:     {{type: Jacobian, robot: arm}}
  error:   {{type: Sum, signs: "+-"}}
  gamma:   {{type: Gain, gain: Gamma}}
  command: {{type: Sum, signs: "++"}}
  jinv:    {{type: JacobianInverse, robot: arm, method: inverse}}
  robot:   {{type: RobotKinematics, robot: arm, q0: {q0}}}
wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
  - robot -> jac
"""  # the task-space scheme on a 3R DH arm: the position error decays as e(0) e^(-Gamma t)

KINEMATICS = ("fk.mu", "jac.J", "jinv.qdot", "robot.q", "error.out")


@pytest.mark.parametrize("engine", ENGINES)
def test_dh_rows_sweep_batches_the_kinematics_blocks(engine, write_diagram):
    diagram = blocksim.load(write_diagram(DH_TASK_SPACE.format(rows=ROWS, more="", center=[0.6, 0.2, 0.5],
                                                                q0=[0.3, 0.4, 0.9])))
    swept = assert_one_batched_pass(diagram, {"arm.rows": SWEPT_ROWS}, engine, KINEMATICS)
    assert swept.diagram.blocks["fk"].robot.d.shape == (3, 3)
    norm = np.linalg.norm(swept["error.out"], axis=-1)
    np.testing.assert_allclose(norm, norm[0] * np.exp(-5.0 * swept.t)[:, None], rtol=1e-6)  # rk4, dt 0.01


@pytest.mark.parametrize("engine", ENGINES)
def test_dh_theta_offsets_base_and_tool_sweep_in_one_batched_pass(engine, write_diagram):
    """Modified convention, a prismatic joint, and every other number of the entry swept."""
    more = (", joints: RPR, convention: modified, theta: [0.0, 0.3, 0.0], offsets: [0.1, 0.2, 0.0]"
            ", base: {xyz: [0.0, 0.0, h]}, tool: [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.1],"
            " [0, 0, 0, 1]]")
    text = DH_TASK_SPACE.format(rows=[[0.3, 0.0, 0.0], [0.2, 0.1, -1.2], [0.0, 0.4, 0.5]], more=more,
                                center=[0.45, 0.8, 0.65], q0=[0.0, 0.3, -1.0])
    diagram = blocksim.load(write_diagram(text.replace("{Gamma: 5.0}", "{Gamma: 5.0, h: 0.1}")))
    tool = np.tile(np.eye(4), (3, 1, 1))
    tool[:, :3, 3] = [[0.05, 0.0, 0.1], [0.03, 0.02, 0.1], [0.06, 0.0, 0.08]]
    grid = {"arm.theta": np.array([[0.0, 0.3, 0.0], [0.05, 0.25, -0.05], [-0.05, 0.35, 0.05]]),
            "arm.offsets": np.array([[0.1, 0.2, 0.0], [0.05, 0.22, 0.05], [0.15, 0.18, -0.05]]),
            "arm.tool": tool, "h": np.array([0.1, 0.05, 0.15])}
    assert_one_batched_pass(diagram, grid, engine, KINEMATICS)


OPEN_LOOP = """\
robots:
  arm: {{model: dh, rows: {rows}, qlim: [[-2, 2], [-1, 2], [-2.5, 0.5]], task: pose}}
simulation: {{t_final: 0.5, dt: 0.01, solver: rk4}}
blocks:
  rate:   {{type: Constant, value: [0.4, -0.3, 0.6]}}
  q:      {{type: Integrator, x0: [0.3, 0.4, -0.9]}}
  fk:     {{type: ForwardKinematics, robot: arm}}
  jac:    {{type: Jacobian, robot: arm}}
  w:      {{type: Manipulability, robot: arm, task: position}}
  limits: {{type: JointLimits, robot: arm}}
wires:
  - rate -> q
  - q -> fk
  - q -> jac
  - q -> w
  - q -> limits
"""  # the joints move at a constant rate; the pose, its Jacobian, w and its gradient along


def test_dh_rows_and_qlim_sweep_the_pose_manipulability_and_limits(write_diagram):
    diagram = blocksim.load(write_diagram(OPEN_LOOP.format(rows=ROWS)))
    grid = {"arm.rows": SWEPT_ROWS,
            "arm.qlim": np.array([[[-2, 2], [-1, 2], [-2.5, 0.5]], [[-1, 1], [-1, 1], [-1, 1]],
                                  [[0, 3], [-2, 2], [-3, 0]]], dtype=float)}
    assert_one_batched_pass(diagram, grid, "numpy",
                            ["fk.mu", "jac.J", "w.w", "w.grad", "limits.w", "limits.grad"])


PRESET = """\
parameters: {{Gamma: 5.0, h: 0.0}}
robots:
  arm: {{model: ur5, base: {{xyz: [0.0, 0.0, h]}}}}
simulation: {{t_final: 0.2, dt: 0.01, solver: rk4}}
blocks:
  planner: {{type: TrajectoryPlanner, profile: circle, center: [-0.55, -0.25, 0.25], radius: 0.1,
             period: 4}}
  fk:      {{type: ForwardKinematics, robot: arm}}
  error:   {{type: Sum, signs: "+-"}}
  gamma:   {{type: Gain, gain: Gamma}}
  command: {{type: Sum, signs: "++"}}
  jinv:    {{type: JacobianInverse, robot: arm, method: pinv}}
  robot:   {{type: RobotKinematics, robot: arm, q0: [0.3, -1.0, 1.4, -1.9, -1.57, 0.0]}}
wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
"""  # ur5_position_control.yaml on a base raised by h


def test_a_preset_s_base_sweeps_through_a_parameter(write_diagram):
    diagram = blocksim.load(write_diagram(PRESET.format()))
    assert_one_batched_pass(diagram, {"h": np.array([0.0, 0.05, -0.1, 0.2])}, "numpy",
                            ["fk.mu", "jinv.qdot", "robot.q"])


DH_IK = """\
robots:
  arm: {{model: dh, rows: {rows}}}
simulation: {{t_final: 0.3, dt: 0.01, solver: rk4}}
blocks:
  planner: {{type: TrajectoryPlanner, profile: circle, center: [0.6, 0.2, 0.5], radius: 0.05, period: 2}}
  ik:      {{type: InverseKinematics, robot: arm, q0: [0.3, 0.4, 0.9]}}
  error:   {{type: Sum, signs: "+-"}}
  gain:    {{type: Gain, gain: 5.0}}
  robot:   {{type: RobotKinematics, robot: arm, q0: [0.3, 0.4, 0.9]}}
wires:
  - planner.pos -> ik
  - ik -> error.in1
  - robot -> error.in2
  - error -> gain
  - gain -> robot
"""  # the joints follow q_d = k^-1(mu_d), found by Levenberg-Marquardt on each variant's arm


def test_dh_rows_sweep_batches_the_numerical_inverse_kinematics(write_diagram):
    diagram = blocksim.load(write_diagram(DH_IK.format(rows=ROWS)))
    assert_one_batched_pass(diagram, {"arm.rows": SWEPT_ROWS}, "numpy", ["ik.q", "robot.q"])


def test_dh_chains_of_other_joints_or_limits_do_not_batch():
    """A batch is of one structure: variants that differ in more than numbers run one by one."""
    arms = [robot({"model": "dh", "rows": ROWS, "joints": joints}) for joints in ("RRR", "RPR")]
    assert batched_robot(arms, (2,)) is None
    arms = [robot({"model": "dh", "rows": ROWS}), robot({"model": "dh", "rows": ROWS, "qlim": [[-1, 1]] * 3})]
    assert batched_robot(arms, (2,)) is None
    arms = [robot({"model": "dh", "rows": rows}) for rows in SWEPT_ROWS]
    np.testing.assert_array_equal(batched_robot(arms, (3,)).a, SWEPT_ROWS[..., 1])


COMPUTED_TORQUE = """\
parameters: {{Kp: 25.0, Kd: 10.0}}
robots:
  arm: {{model: planar, links: [1.0, 0.8], masses: [2.0, 1.2]{more}}}
simulation: {{t_final: 0.3, dt: 0.01, solver: rk4}}
blocks:
  planner:  {{type: TrajectoryPlanner, profile: sine, offset: [0.4, 1.0], amplitude: [0.6, 0.4],
              omega: 1.5}}
  error:    {{type: Sum, signs: "+-"}}
  rate:     {{type: Sum, signs: "+-"}}
  kp:       {{type: Gain, gain: Kp}}
  kd:       {{type: Gain, gain: Kd}}
  command:  {{type: Sum, signs: "+++"}}
  dynamics: {{type: InverseDynamics, robot: arm}}
  robot:    {{type: RobotDynamics, robot: arm, q0: [0.0, 0.5]}}
  fk:       {{type: ForwardKinematics, robot: arm}}
  jdot:     {{type: JacobianDot, robot: arm}}
wires:
  - planner.pos -> error.in1
  - robot.q -> error.in2
  - planner.vel -> rate.in1
  - robot.qdot -> rate.in2
  - error -> kp
  - rate -> kd
  - planner.acc -> command.in1
  - kd -> command.in2
  - kp -> command.in3
  - robot.q -> dynamics.q
  - robot.qdot -> dynamics.qdot
  - command -> dynamics.qddot
  - dynamics -> robot
  - robot.q -> fk
  - robot.q -> jdot.q
  - robot.qdot -> jdot.qdot
"""  # computed torque (diagrams/dynamics/computed_torque.yaml): e'' + Kd e' + Kp e = 0

DYNAMICS = ("dynamics.tau", "robot.q", "robot.qdot", "fk.mu", "jdot.out")


@pytest.mark.parametrize("engine", ENGINES)
def test_planar_links_and_masses_sweep_batches_the_dynamics_blocks(engine, write_diagram):
    diagram = blocksim.load(write_diagram(COMPUTED_TORQUE.format(more="")))
    grid = {"arm.links": np.array([[1.0, 0.8], [0.9, 0.9], [1.2, 0.5]]),
            "arm.masses": np.array([[2.0, 1.2], [1.0, 1.0], [3.0, 0.5]])}
    swept = assert_one_batched_pass(diagram, grid, engine, DYNAMICS)
    assert swept.diagram.blocks["robot"].robot.inertials.m.shape == (3, 2)


PD_GRAVITY = """\
robots:
  arm: {model: planar, links: [1.0, 0.8], masses: [2.0, 1.2], com: [0.5, 0.4],
        inertias: [0.2, 0.1], gravity: [0.0, -9.81]}
simulation: {t_final: 0.2, dt: 0.002, solver: rk4}
blocks:
  target:   {type: TrajectoryPlanner, profile: setpoint, value: [0.8, 0.6]}
  error:    {type: Sum, signs: "+-"}
  kp:       {type: Gain, gain: 60.0}
  kd:       {type: Gain, gain: 15.0}
  gravity:  {type: Gravity, robot: arm}
  torque:   {type: Sum, signs: "+-+"}
  robot:    {type: RobotDynamics, robot: arm, q0: [-1.2, 0.3], qdot0: [0.5, 0.0]}
  inertia:  {type: Inertia, robot: arm}
  coriolis: {type: Coriolis, robot: arm}
wires:
  - target.pos -> error.in1
  - robot.q -> error.in2
  - error -> kp
  - robot.qdot -> kd
  - kp -> torque.in1
  - kd -> torque.in2
  - robot.q -> gravity
  - gravity -> torque.in3
  - torque -> robot
  - robot.q -> inertia
  - robot.q -> coriolis.q
  - robot.qdot -> coriolis.qdot
"""  # PD control with gravity compensation (diagrams/dynamics/pd_gravity.yaml), M and C qdot read


@pytest.mark.parametrize("engine", ENGINES)
def test_planar_inertias_com_and_gravity_sweep_batches_gravity_inertia_and_coriolis(engine, write_diagram):
    diagram = blocksim.load(write_diagram(PD_GRAVITY))
    grid = {"arm.com": np.array([[0.5, 0.4], [0.3, 0.6], [0.7, 0.3]]),
            "arm.inertias": np.array([[0.2, 0.1], [0.1, 0.3], [0.4, 0.08]]),
            "arm.gravity": np.array([[0.0, -9.81], [1.0, -9.0], [0.0, -1.62]])}
    assert_one_batched_pass(diagram, grid, engine, ["gravity.tau", "inertia.M", "coriolis.out",
                                                    "robot.q", "robot.qdot"])


DH_DYNAMICS = """\
parameters: {m2: 2.0}
robots:
  arm: {model: dh, rows: [[0.4, 0.0, 1.5707963267948966], [0.0, 0.5, 0.0], [0.0, 0.4, 0.0]],
        dynamics: [{m: 1.0, I: [0.01, 0.01, 0.01], Jm: 0.001, G: 10.0, B: 0.001, Tc: 0.02},
                   {m: m2, r: [-0.25, 0, 0], I: [0.01, 0.05, 0.05]},
                   {m: 1.0, r: [-0.2, 0, 0], I: [0.005, 0.03, 0.03]}],
        gravity: [0.0, 0.0, -9.81]}
simulation: {t_final: 0.2, dt: 0.002, solver: rk4}
blocks:
  target:   {type: TrajectoryPlanner, profile: setpoint, value: [0.2, 0.6, -0.8]}
  error:    {type: Sum, signs: "+-"}
  kp:       {type: Gain, gain: 40.0}
  kd:       {type: Gain, gain: 12.0}
  gravity:  {type: Gravity, robot: arm}
  torque:   {type: Sum, signs: "+-+"}
  robot:    {type: RobotDynamics, robot: arm, q0: [0.0, 0.3, -0.5]}
  fk:       {type: ForwardKinematics, robot: arm}
wires:
  - target.pos -> error.in1
  - robot.q -> error.in2
  - error -> kp
  - robot.qdot -> kd
  - kp -> torque.in1
  - kd -> torque.in2
  - robot.q -> gravity
  - gravity -> torque.in3
  - torque -> robot
  - robot.q -> fk
"""  # PD with gravity compensation of a 3R DH arm with motors and friction on its first joint


@pytest.mark.parametrize("engine", ENGINES)
def test_dh_rows_gravity_and_a_link_mass_sweep_batches_the_dynamics(engine, write_diagram):
    diagram = blocksim.load(write_diagram(DH_DYNAMICS))
    grid = {"arm.rows": SWEPT_ROWS, "m2": np.array([2.0, 1.0, 4.0]),
            "arm.gravity": np.array([[0.0, 0.0, -9.81], [0.0, 0.0, -1.62], [1.0, 0.0, -9.81]])}
    assert_one_batched_pass(diagram, grid, engine, ["gravity.tau", "robot.q", "robot.qdot", "fk.mu"])


def test_a_grid_of_rows_and_a_link_mass_is_one_pass_of_its_variants(write_diagram):
    """Two swept names on their own axes: a (3, 2) batch, each element its own single run."""
    diagram = blocksim.load(write_diagram(DH_DYNAMICS))
    masses = np.array([2.0, 4.0])
    swept = diagram.run(set={"arm.rows": SWEPT_ROWS[:, None], "m2": masses}, engine="numpy")
    assert not any(isinstance(block, Variants) for block in swept.diagram.blocks.values())
    assert swept["robot.q"].shape[1:] == (3, 2, 3)
    for i, rows in enumerate(SWEPT_ROWS):
        for k, m2 in enumerate(masses):
            single = diagram.run(set={"arm.rows": rows, "m2": m2}, engine="numpy")
            np.testing.assert_allclose(swept["robot.q"][:, i, k], single["robot.q"], rtol=0, atol=1e-12)


def test_a_base_written_as_a_mapping_cannot_be_swept_by_name(write_diagram):
    path = write_diagram("""
robots:
  arm: {model: dh, rows: [[0, 1, 0], [0, 0.8, 0]], base: {xyz: [0, 0, 0.1], rpy: [0, 0, 0]}}
simulation: {t_final: 0.1, dt: 0.01}
blocks:
  c: {type: Constant, value: [0.1, 0.2]}
  fk: {type: ForwardKinematics, robot: arm}
wires:
  - c -> fk
""")
    with pytest.raises(DiagramError) as error:
        blocksim.load(path).run(set={"arm.base": np.zeros((2, 4, 4))})
    assert str(error.value) == (f"{path}:3: sweep 'arm.base': 'base' of robot 'arm' is a "
                                "mapping, not a number; sweep a parameter it uses, or give it "
                                "as a 4x4 matrix")
