"""Fused forms of JointLimits, OrientationError and PoseError: the branches of the orientation
errors (Shepperd's four rows, theta = 0 and pi, eta_e < 0) as the numpy form takes them, and
diagrams with each block run fused, alone and in a sweep, as the numpy engine runs them."""

import numpy as np
import pytest
from test_engines import assert_close, made, named, run_lines

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.framework.block import bound
from blocksim.robotics.rotations import quaternion_from_vector, rotation_matrix

FORMS = ("angle_axis", "sine", "quaternion")
X, Y, Z = np.eye(3)
ORIENTATIONS = [  # (desired, actual) rotation vectors: each of Shepperd's rows, theta = 0, pi
    (np.zeros(3), np.zeros(3)),                     # R_d = R = I
    (0.4 * X + 0.2 * Y, 0.4 * X + 0.2 * Y),         # theta = 0, R_d = R
    (np.pi * X, np.zeros(3)), (np.pi * Y, np.zeros(3)), (np.pi * Z, np.zeros(3)),  # theta = pi
    (2.9 * X, -0.1 * Y), (0.2 * Z, -2.8 * Y), (1.5 * Z, -1.6 * Z),  # near pi, rows 1 to 3
    (1e-9 * X, np.zeros(3)),                        # theta tiny
    (2.0 * (X + Y), -1.5 * (Y + Z)),                # eta_e < 0 before the flip
]


def as_shape(v, shape):
    return {(3,): lambda: v, (4,): lambda: -quaternion_from_vector(v),  # w < 0: the same rotation
            (3, 3): lambda: rotation_matrix(v)}[shape]()


def fused_equals_numpy(type_name, params, inputs):
    """The block's fused lines, run as Python, give its numpy outputs to 1e-12 on `inputs`."""
    block, sig = made(type_name, params, {port: np.shape(value) for port, value in inputs.items()})
    given = {port: named(f"u_{port}_", np.asarray(value, dtype=float))
             for port, value in inputs.items()}
    values = {name: value for _, each in given.values() for name, value in each.items()}
    e = Emitter(())
    result = bound(block.fused, sig)(e, None, {port: names for port, (names, _) in given.items()})
    expected = bound(block.output, sig)(0.0, None, inputs)
    for port in sig.outputs:
        assert_close(run_lines(e, values, 0.0, result[port]), expected[port],
                     f"{type_name} {params} at {inputs}: {port}")


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("shapes", [((3,), (3,)), ((3, 3), (3, 3)), ((4,), (3, 3)),
                                    ((3, 3), (4,))])
def test_orientation_error_fused_at_theta_0_and_pi_and_every_shepperd_row(form, shapes):
    for desired, actual in ORIENTATIONS:
        fused_equals_numpy("OrientationError", {"form": form},
                           {"desired": as_shape(desired, shapes[0]),
                            "actual": as_shape(actual, shapes[1])})


@pytest.mark.parametrize("form", FORMS)
def test_orientation_error_fused_where_eta_e_sums_to_minus_zero(form):
    """theta = pi with eta_e's products all -0.0: numpy's sum is +0.0, so is the fused one."""
    fused_equals_numpy("OrientationError", {"form": form},
                       {"desired": np.array([-0.0, 1.0, 0.0, 0.0]),
                        "actual": np.array([1.0, -0.0, -0.0, -0.0])})


@pytest.mark.parametrize("form", FORMS)
def test_pose_error_fused_at_theta_0_and_pi(form):
    for desired, actual in ORIENTATIONS:
        fused_equals_numpy("PoseError", {"form": form},
                           {"desired": np.concatenate(([0.5, -0.2, 0.3], desired)),
                            "actual": np.concatenate(([0.1, 0.4, -0.6], actual))})


# --- diagrams ----------------------------------------------------------------------------

def assert_fused_as_numpy(diagram, **options):
    """The diagram runs in the fused engine (no fallback) as in the numpy one, every signal
    to 1e-12 relative to its largest value."""
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    fused, numpy = diagram.run(engine="fused", **options), diagram.run(engine="numpy", **options)
    assert fused.engine == "fused" and numpy.engine == "numpy"
    assert fused.names == numpy.names
    for name in numpy.names:
        scale = max(1.0, float(np.abs(numpy[name]).max()))
        np.testing.assert_allclose(fused[name], numpy[name], rtol=0, atol=1e-12 * scale,
                                   err_msg=name)
    return fused


JOINT_LIMITS = """\
robots:
  arm: {model: planar, links: [0.8, 0.6, 0.4]}
simulation: {t_final: 2.0, dt: 0.001, solver: rk4}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [0.9, 0.6], radius: 0.25, period: 4}
  fk:      {type: ForwardKinematics, robot: arm}
  error:   {type: Sum, signs: "+-"}
  gamma:   {type: Gain, gain: 3.0}
  command: {type: Sum, signs: "++"}
  limits:  {type: JointLimits, robot: arm, qlim: [[-1, 1], [-0.5, 1.5], [-2, 0.5]]}
  k0:      {type: Gain, gain: 20.0}
  jinv:    {type: JacobianInverse, robot: arm, method: pinv, nullspace: true}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.2, 0.9, 0.6]}
wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - robot -> limits
  - limits.grad -> k0
  - k0 -> jinv.qdot0
  - jinv -> robot
  - robot -> fk
"""  # a redundant 3R arm on a circle, its self-motion climbing w(q) toward mid-range


def test_joint_limits_in_a_null_space_diagram_runs_fused(write_diagram):
    result = assert_fused_as_numpy(blocksim.load(write_diagram(JOINT_LIMITS)))
    assert np.all(result["limits.w"] <= 0.0)


def test_a_qlim_sweep_runs_fused(write_diagram):
    qlim = np.array([[[-1, 1], [-0.5, 1.5], [-2, 0.5]], [[0, 2], [-1, 1], [-1, 1]],
                     [[-3, 3], [0.5, 0.7], [-0.2, 0.1]]], dtype=float)
    result = assert_fused_as_numpy(blocksim.load(write_diagram(JOINT_LIMITS)),
                                   set={"limits.qlim": qlim}, t_final=0.5)
    assert result["limits.grad"].shape[1] == 3


ORIENTATION = """\
simulation: {{t_final: 1.0, dt: 0.001, solver: rk4}}
blocks:
  desired: {{type: Constant, value: {desired}}}
  actual:  {{type: Integrator, x0: [2.5, -0.8, 0.6]}}
  error:   {{type: {block}, form: {form}}}
  gain:    {{type: Gain, gain: 2.0}}
wires:
  - desired -> error.desired
  - actual -> error.actual
  - error -> gain
  - gain -> actual
"""  # the rotation vector of the actual orientation driven by its error
DESIRED = {  # a rotation matrix (near theta = pi against x0) and a unit quaternion, w < 0
    "matrix": rotation_matrix([-2.0, 1.2, -0.9]).tolist(),
    "quaternion": (-quaternion_from_vector([0.3, -2.5, 1.0])).tolist(),
}


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("desired", sorted(DESIRED))
def test_orientation_error_diagram_runs_fused(write_diagram, form, desired):
    text = ORIENTATION.format(desired=DESIRED[desired], block="OrientationError", form=form)
    assert_fused_as_numpy(blocksim.load(write_diagram(text)))


def test_pose_error_diagram_runs_fused_and_its_sweep(write_diagram):
    text = ORIENTATION.format(desired=[0.3, -0.2, 0.5, 0.2, -2.9, 0.4], block="PoseError",
                              form="angle_axis").replace("[2.5, -0.8, 0.6]",
                                                         "[0.0, 0.1, 0.2, 2.5, -0.8, 0.6]")
    diagram = blocksim.load(write_diagram(text))
    assert_fused_as_numpy(diagram)
    result = assert_fused_as_numpy(diagram, set={"gain.gain": np.array([0.5, 2.0, 8.0])})
    assert result["error.out"].shape[1:] == (3, 6)


def test_an_orientation_error_sweep_runs_fused(write_diagram):
    text = ORIENTATION.format(desired=DESIRED["matrix"], block="OrientationError", form="sine")
    desired = np.array([rotation_matrix(v) for v in ([-2.0, 1.2, -0.9], [0.0, 0.0, 0.0],
                                                     [0.1, 3.1, 0.0])])
    assert_fused_as_numpy(blocksim.load(write_diagram(text)), set={"desired.value": desired})
