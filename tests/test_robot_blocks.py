"""The toolbox blocks one by one, against closed forms and computations written out here:
OrientationError, PoseError, JacobianInverse (dls, variable damping, null space, singular_tol),
Manipulability, JointLimits, InverseKinematics, and the pose profiles of the planner."""

from __future__ import annotations

import numpy as np
import pytest

from blocksim.framework.block import Signature, bound
from blocksim.library import (ForwardKinematics, InverseKinematics, Jacobian, JacobianInverse, JointLimits,
                             Manipulability, OrientationError, PoseError, TrajectoryPlanner)
from blocksim.library import ik as ik_module
from blocksim.errors import ParameterError, ShapeError, SimulationError
from blocksim.robotics.presets import PRESETS
from blocksim.robotics.entries import make_robot
from conftest import rodrigues

RNG = np.random.default_rng(3)


def robot(spec):
    return make_robot(spec, lambda value: np.asarray(value, dtype=float))


def angle_axis(R):
    """(theta, r) of a rotation matrix, theta in (0, pi), from its trace and skew part."""
    skew = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    theta = np.arctan2(np.linalg.norm(skew), (np.trace(R) - 1) / 2)
    return theta, skew / np.linalg.norm(skew)


def quaternion(R):
    """(eta, eps) of R with eta >= 0, via its angle and axis."""
    theta, r = angle_axis(R)
    return np.concatenate(([np.cos(theta / 2)], np.sin(theta / 2) * r))


def random_rotations(count):
    """Rotation vectors with angles in (0.1, 3.0): away from 0 and pi, where the axis is defined."""
    axes = RNG.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * RNG.uniform(0.1, 3.0, (count, 1))


def shaped(block, shapes, **inputs):
    """The block's outputs for inputs of `shapes`, its Signature passed in (block rule 4)."""
    output = bound(block.output, Signature(shapes, block.shapes(shapes)))
    return output(0.0, None, {name: np.asarray(value, float) for name, value in inputs.items()})


# OrientationError, PoseError

@pytest.mark.parametrize("form", ["angle_axis", "sine", "quaternion"])
def test_orientation_error_forms_are_siciliano_3_7_3(form):
    block = OrientationError(form)
    for v_d, v in zip(random_rotations(50), random_rotations(50)):
        R_d, R = rodrigues(v_d), rodrigues(v)
        theta, r = angle_axis(R_d @ R.T)
        Q_d, Q = quaternion(R_d), quaternion(R)
        if Q_d @ Q < 0:                                  # Siciliano eq. 3.91 with the shorter way round
            Q = -Q
        siciliano = Q[0] * Q_d[1:] - Q_d[0] * Q[1:] - np.cross(Q_d[1:], Q[1:])
        expected = {"angle_axis": theta * r, "sine": np.sin(theta) * r, "quaternion": siciliano}[form]
        out = shaped(block, {"desired": (3, 3), "actual": (3, 3)}, desired=R_d, actual=R)["out"]
        np.testing.assert_allclose(out, expected, atol=1e-12)
        if form == "angle_axis":
            np.testing.assert_allclose(rodrigues(out) @ R, R_d, atol=1e-12)
        if form == "quaternion":
            np.testing.assert_allclose(out, np.sin(theta / 2) * r, atol=1e-12)


def test_orientation_error_takes_vectors_quaternions_and_matrices_alike():
    v_d, v = random_rotations(2)
    kinds = {(3,): lambda x: x, (4,): lambda x: quaternion(rodrigues(x)), (3, 3): rodrigues}
    expected = angle_axis(rodrigues(v_d) @ rodrigues(v).T)
    for desired_shape, to_desired in kinds.items():
        for actual_shape, to_actual in kinds.items():
            out = shaped(OrientationError(), {"desired": desired_shape, "actual": actual_shape},
                         desired=to_desired(v_d), actual=to_actual(v))["out"]
            np.testing.assert_allclose(out, expected[0] * expected[1], atol=1e-12)


def test_orientation_error_is_zero_at_the_goal_and_batches():
    block = OrientationError()
    v = random_rotations(12).reshape(3, 4, 3)
    zero = shaped(block, {"desired": (3,), "actual": (3,)}, desired=v, actual=v)["out"]
    assert zero.shape == (3, 4, 3) and np.abs(zero).max() < 1e-15
    other = random_rotations(12).reshape(3, 4, 3)
    vectors = {"desired": (3,), "actual": (3,)}
    batch = shaped(block, vectors, desired=v, actual=other)["out"]
    single = [[shaped(block, vectors, desired=v[i, j], actual=other[i, j])["out"]
               for j in range(4)] for i in range(3)]
    np.testing.assert_allclose(batch, single, atol=1e-15)


def test_orientation_error_shape_message():
    with pytest.raises(ShapeError) as caught:
        OrientationError().shapes({"desired": (3,), "actual": (2,)})
    assert (caught.value.port, caught.value.message) == (
        "actual", "an orientation is a rotation vector (3,), a unit quaternion (4,) or a rotation "
                  "matrix (3, 3), got (2,)")


def test_pose_error_is_position_difference_and_rotation_error():
    (v_d, v), (p_d, p) = random_rotations(2), RNG.normal(size=(2, 3))
    out = shaped(PoseError(), {"desired": (6,), "actual": (6,)},
                 desired=np.r_[p_d, v_d], actual=np.r_[p, v])["out"]
    theta, r = angle_axis(rodrigues(v_d) @ rodrigues(v).T)
    np.testing.assert_allclose(out, np.r_[p_d - p, theta * r], atol=1e-12)
    with pytest.raises(ShapeError) as caught:
        PoseError().shapes({"desired": (3,), "actual": (3,)})
    assert (caught.value.message, caught.value.hint) == (
        "a spatial pose is [x, y, z, rx, ry, rz] (6,), got (3,)",
        'a planar pose [x, y, phi] is a plain vector: use a Sum with signs "+-"')


# JacobianInverse

PLANAR2 = robot({"model": "planar", "links": [1.0, 0.8]})
PLANAR3 = robot({"model": "planar", "links": [0.8, 0.6, 0.4]})


def qdot(block, q, v, qdot0=None):
    inputs = {"q": q, "v": v} if qdot0 is None else {"q": q, "v": v, "qdot0": qdot0}
    return block.output(0.0, None, {k: np.asarray(x, float) for k, x in inputs.items()})["qdot"]


def svd_gains(J, gain):
    """V diag(gain(sigma)) U^T, written from the SVD."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    return Vt.T @ np.diag(gain(s)) @ U.T


def test_dls_is_the_damped_svd_and_obeys_its_bound():
    k = 0.05
    block = JacobianInverse(PLANAR2, method="dls", damping=k)
    for q2 in [1.2, 0.3, 0.01, 1e-6, 0.0]:
        q = np.array([0.4, q2])
        J = PLANAR2.jacobian(q)
        for v in RNG.normal(size=(20, 2)):
            out = qdot(block, q, v)
            np.testing.assert_allclose(out, svd_gains(J, lambda s: s / (s * s + k * k)) @ v, atol=1e-12)
            assert np.linalg.norm(out) <= np.linalg.norm(v) / (2 * k) * (1 + 1e-12)


def test_variable_damping_follows_the_threshold_law():
    k_max, eps = 0.05, 0.1
    block = JacobianInverse(PLANAR2, method="dls", damping=k_max, threshold=eps)
    bound = 1 / (2 * k_max * np.sqrt(1 - (k_max / eps) ** 2))           # k_max < eps / sqrt 2
    for q2 in [1.2, 0.3, 0.08, 0.02, 1e-6, 0.0]:
        q = np.array([0.4, q2])
        J = PLANAR2.jacobian(q)
        sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
        k2 = (1 - (sigma_min / eps) ** 2) * k_max ** 2 if sigma_min < eps else 0.0
        for v in RNG.normal(size=(20, 2)):
            out = qdot(block, q, v)
            np.testing.assert_allclose(out, svd_gains(J, lambda s: s / (s * s + k2)) @ v, atol=1e-10)
            assert np.linalg.norm(out) <= bound * np.linalg.norm(v) * (1 + 1e-12)
        if sigma_min >= eps:                                           # undamped: exactly J^-1
            np.testing.assert_allclose(out, np.linalg.solve(J, v), atol=1e-12)


def test_null_space_term_leaves_the_task_and_adds_the_projection():
    block = JacobianInverse(PLANAR3, method="pinv", nullspace=True)
    assert [p.name for p in block.inputs] == ["q", "v", "qdot0"]
    for q, v, q0dot in zip(RNG.uniform(-2, 2, (20, 3)), RNG.normal(size=(20, 2)), RNG.normal(size=(20, 3))):
        J = PLANAR3.jacobian(q)
        J_plus = np.linalg.pinv(J)
        out = qdot(block, q, v, q0dot)
        np.testing.assert_allclose(J @ out, v, atol=1e-12)
        np.testing.assert_allclose(out, J_plus @ v + (np.eye(3) - J_plus @ J) @ q0dot, atol=1e-12)
    damped = JacobianInverse(PLANAR3, method="dls", damping=0.1, nullspace=True)
    q, v, q0dot = np.array([0.3, 0.5, 0.7]), np.array([0.2, -0.1]), np.array([1.0, -2.0, 0.5])
    J = PLANAR3.jacobian(q)
    J_dls = J.T @ np.linalg.inv(J @ J.T + 0.01 * np.eye(2))
    np.testing.assert_allclose(qdot(damped, q, v, q0dot), J_dls @ v + (np.eye(3) - J_dls @ J) @ q0dot,
                               atol=1e-12)


def test_batches_of_configurations_and_damping():
    q = RNG.uniform(-2, 2, (4, 5, 3))
    v, q0dot = RNG.normal(size=(4, 5, 2)), RNG.normal(size=(4, 5, 3))
    for block in [JacobianInverse(PLANAR3, method="pinv", nullspace=True),
                  JacobianInverse(PLANAR3, method="dls", damping=0.1, threshold=0.3, nullspace=True)]:
        batch = qdot(block, q, v, q0dot)
        single = [[qdot(block, q[i, j], v[i, j], q0dot[i, j]) for j in range(5)] for i in range(4)]
        np.testing.assert_allclose(batch, single, atol=1e-12)
    sweep = JacobianInverse(PLANAR2, method="dls", damping=np.array([[0.01], [0.1]]))   # (2, 1) batch
    q2 = RNG.uniform(-2, 2, (2, 3, 2))
    v2 = RNG.normal(size=(2, 3, 2))
    for i, k in enumerate([0.01, 0.1]):
        np.testing.assert_allclose(qdot(sweep, q2, v2)[i],
                                   qdot(JacobianInverse(PLANAR2, method="dls", damping=k), q2[i], v2[i]))


def test_singular_tol_stops_only_speeds_the_weak_direction_forces():
    block = JacobianInverse(PLANAR2)                      # singular_tol 1e-4
    q = np.array([0.0, 1e-5])                             # stretched out along x: sigma_min ~ 4.4e-6
    strong = qdot(block, q, [0.0, 1.0])                   # along y: the arm can move that way
    assert np.linalg.norm(strong) < 10
    with pytest.raises(SimulationError) as caught:
        qdot(block, q, [1.0, 0.0])                        # along x: it cannot
    sigma = np.linalg.svd(PLANAR2.jacobian(q), compute_uv=False)[-1]
    speed = np.linalg.norm(np.linalg.solve(PLANAR2.jacobian(q), [1.0, 0.0]))
    assert caught.value.message == (f"J(q) is singular (sigma_min = {sigma:.3g} < singular_tol = "
                                    f"0.0001, |qdot| = {speed:.3g} for |v| = 1)")
    assert caught.value.hint == ("near singular configurations use method: dls (|qdot| <= |v| / "
                                 "2k), or lower singular_tol")
    assert np.isfinite(qdot(JacobianInverse(PLANAR2, singular_tol=0), q, [1.0, 0.0])).all()
    with pytest.raises(SimulationError, match="J\\(q\\) is singular"):
        qdot(JacobianInverse(PLANAR3, method="pinv"), np.array([0.0, 1e-6, 1e-6]), [1.0, 0.0])


def test_task_default_is_the_robot_entrys():
    pose_arm = robot({"model": "puma560", "task": "pose"})
    block = JacobianInverse(pose_arm)
    assert (block.task, block.m) == ("pose", 6)
    assert JacobianInverse(pose_arm, task="position", method="pinv").m == 3
    q = RNG.uniform(-1, 1, (5, 6))
    fk, jacobian = ForwardKinematics(pose_arm), Jacobian(pose_arm)
    assert fk.shapes({"q": (6,)}) == {"mu": (6,)} and jacobian.shapes({"q": (6,)}) == {"J": (6, 6)}
    mu = fk.output(0.0, None, {"q": q})["mu"]
    for mu_k, T in zip(mu, pose_arm.fkine(q)):
        np.testing.assert_allclose(mu_k[:3], T[:3, 3], atol=1e-15)
        np.testing.assert_allclose(rodrigues(mu_k[3:]), T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(jacobian.output(0.0, None, {"q": q})["J"], pose_arm.geometric_jacobian(q))
    assert ForwardKinematics(pose_arm, task="position").shapes({"q": (6,)}) == {"mu": (3,)}


JINV_ERRORS = [
    (dict(robot=PLANAR3), "method", "method 'inverse' needs a square Jacobian; this one is 2x3",
     "use method: pinv (or dls) for a redundant robot"),
    (dict(robot=PLANAR2, task="pose"), "method",
     "robot 'planar' has 2 joints: it cannot do the 3-component task 'pose' with method 'inverse': "
     "J is 3x2", "use task: position (2 components)"),
    (dict(robot=PLANAR2, method="dls", damping=0.0), "damping", "damping must be > 0, not 0", None),
    (dict(robot=PLANAR2, method="pinv", threshold=0.1), "threshold",
     "threshold is for method dls, not 'pinv'", "use method: dls to damp near singularities"),
    (dict(robot=PLANAR2, method="dls", threshold=-1.0), "threshold", "threshold must be > 0, not -1",
     None),
    (dict(robot=PLANAR2, singular_tol=-1.0), "singular_tol", "singular_tol must be >= 0, not -1", None),
    (dict(robot=PLANAR2, method="pinv", nullspace=True), "nullspace",
     "nullspace needs a redundant robot: robot 'planar' has 2 joints for the 2-component task "
     "'position', so J has no null space",
     "the null space is where joints move without moving mu: it needs more joints than task components"),
    (dict(robot=PLANAR3, method="transpose", nullspace=True), "nullspace",
     "nullspace needs method pinv or dls, not 'transpose'",
     "(I - J# J) projects into the null space for J# = J+ or the damped inverse"),
]


@pytest.mark.parametrize("kwargs, param, message, hint", JINV_ERRORS, ids=[e[2][:40] for e in JINV_ERRORS])
def test_jacobian_inverse_parameter_errors(kwargs, param, message, hint):
    with pytest.raises(ParameterError) as caught:
        JacobianInverse(**kwargs)
    assert (caught.value.param, caught.value.message, caught.value.hint) == (param, message, hint)


# Manipulability and JointLimits

def central_difference(f, q, h=1e-6):
    return np.array([(f(q + e) - f(q - e)) / (2 * h) for e in np.eye(q.size) * h])


def yoshikawa(model, q, task):
    J = model.jacobian(q, task)
    return np.sqrt(np.linalg.det(J @ J.T))


@pytest.mark.parametrize("name, task", [("planar3", "position"), ("planar3", "pose"),
                                        ("puma560", "position"), ("puma560", "pose"),
                                        ("stanford", "pose"), ("scara", "position"),
                                        ("panda", "position"), ("panda", "pose")])
def test_manipulability_and_its_gradient(name, task):
    model = PLANAR3 if name == "planar3" else robot({"model": name})
    block = Manipulability(model, task=task)
    assert block.shapes({"q": (model.n,)}) == {"w": (), "grad": (model.n,)}
    for q in RNG.uniform(-1.5, 1.5, (10, model.n)):
        out = block.output(0.0, None, {"q": q})
        np.testing.assert_allclose(out["w"], yoshikawa(model, q, task), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(out["grad"], central_difference(lambda q: yoshikawa(model, q, task), q),
                                   atol=1e-7)


def test_manipulability_of_the_2r_arm_is_l1_l2_sin_q2():
    block = Manipulability(PLANAR2)
    q = RNG.uniform(0.1, 3.0, (30, 2))
    out = block.output(0.0, None, {"q": q})
    np.testing.assert_allclose(out["w"], 0.8 * np.sin(q[:, 1]), atol=1e-15)
    np.testing.assert_allclose(out["grad"], np.c_[np.zeros(30), 0.8 * np.cos(q[:, 1])], atol=1e-14)
    with pytest.raises(SimulationError) as caught:
        block.output(0.0, None, {"q": np.array([0.3, 0.0])})
    assert caught.value.message == ("the gradient of the manipulability does not exist where J(q) is "
                                    "singular (w = 0)")
    with pytest.raises(ParameterError, match="it cannot do the 6-component task 'pose' for manipulability"):
        Manipulability(robot({"model": "scara"}), task="pose")


def test_joint_limits_distance_and_gradient():
    puma = robot({"model": "puma560"})
    low, high = puma.qlim.T
    block = JointLimits(puma)
    mid = (low + high) / 2

    def distance(q):
        return -np.sum(((q - mid) / (high - low)) ** 2) / 12

    for q in RNG.uniform(low, high, (20, 6)):
        out = block.output(0.0, None, {"q": q})
        np.testing.assert_allclose(out["w"], distance(q), atol=1e-15)
        np.testing.assert_allclose(out["grad"], central_difference(distance, q), atol=1e-9)
    assert block.output(0.0, None, {"q": mid})["w"] == 0
    own = JointLimits(PLANAR2, qlim=[[-1, 1], [0, 2]])
    np.testing.assert_allclose(own.output(0.0, None, {"q": np.array([1.0, 0.0])})["grad"], [-0.125, 0.125])
    with pytest.raises(ParameterError) as caught:
        JointLimits(PLANAR2)
    assert (caught.value.message, caught.value.hint) == (
        "robot 'planar' has no joint limits", "give qlim: [[lower, upper], ...] here or in its robots: entry")
    with pytest.raises(ParameterError, match=r"qlim\[1\] = \[1.0, 1.0\]: lower must be below upper"):
        JointLimits(PLANAR2, qlim=[[-1, 1], [1, 1]])


# InverseKinematics

@pytest.mark.parametrize("branch, sign", [("down", 1), ("up", -1)])
def test_planar_2r_closed_form_branches(branch, sign):
    block = InverseKinematics(PLANAR2, branch=branch)
    assert block.closed_form
    q_true = np.c_[RNG.uniform(-3, 3, 50), sign * RNG.uniform(0.05, 3.0, 50)]
    mu = PLANAR2.task_value(q_true)
    q = shaped(block, {"mu": (2,)}, mu=mu)["q"]
    np.testing.assert_allclose(q, q_true, atol=1e-9)                   # the one solution of that branch
    assert np.all(sign * q[:, 1] >= 0)
    with pytest.raises(SimulationError) as caught:
        block.output(0.0, None, {"mu": np.array([1.5, 1.2])})
    assert caught.value.message == "mu is out of reach: |mu| = 1.92094 is outside [0.2, 1.8]"


def test_planar_2r_elbow_up_is_on_the_left_of_the_base_to_target_line():
    for branch, side in [("up", 1), ("down", -1)]:
        q = shaped(InverseKinematics(PLANAR2, branch=branch), {"mu": (2,)}, mu=[1.2, 0.4])["q"]
        elbow = np.array([np.cos(q[0]), np.sin(q[0])])
        assert np.sign(1.2 * elbow[1] - 0.4 * elbow[0]) == side          # z of target x elbow


CASES = [(name, task) for name in PRESETS for task in ("position", "pose") if
         not (name == "scara" and task == "pose")] + [("planar3", "pose")]


@pytest.mark.parametrize("name, task", CASES)
def test_numerical_inverse_kinematics_reaches_the_target(name, task, monkeypatch):
    model = PLANAR3 if name == "planar3" else robot({"model": name})
    calls = []
    original = ik_module.InverseKinematics._errors
    monkeypatch.setattr(ik_module.InverseKinematics, "_errors",
                        lambda self, *args: calls.append(1) or original(self, *args))
    iterations = []
    for q_true in RNG.uniform(-1, 1, (10, model.n)):
        if name == "stanford":
            q_true[2] = 0.3                                            # the prismatic joint, metres
        block = InverseKinematics(model, task=task, q0=q_true + RNG.uniform(-0.3, 0.3, model.n))
        mu = model.task_value(q_true, task)
        calls.clear()
        q = shaped(block, {"mu": (model.task_size(task),)}, mu=mu)["q"]
        iterations.append(len(calls) - 1)
        if task == "pose" and name != "planar3":
            T, T_true = model.fkine(q), model.fkine(q_true)
            np.testing.assert_allclose(T, T_true, atol=1e-11)
        else:
            np.testing.assert_allclose(model.task_value(q, task), mu, atol=1e-11)
    assert np.median(iterations) <= 8                                 # as its docstring states


def test_inverse_kinematics_batches_and_fails_cleanly():
    ur5 = robot({"model": "ur5"})
    guess = np.array([0.3, -1.0, 1.4, -1.9, -1.57, 0.0])
    q_true = guess + RNG.uniform(-0.3, 0.3, (3, 4, 6))
    block = InverseKinematics(ur5, task="pose", q0=guess)
    mu = ur5.task_value(q_true, "pose")
    batch = shaped(block, {"mu": (6,)}, mu=mu)["q"]
    assert batch.shape == (3, 4, 6)
    np.testing.assert_allclose(ur5.fkine(batch), ur5.fkine(q_true), atol=1e-11)
    single = [[block.output(0.0, None, {"mu": mu[i, j]})["q"] for j in range(4)] for i in range(3)]
    np.testing.assert_allclose(ur5.fkine(np.array(single)), ur5.fkine(q_true), atol=1e-11)
    far = InverseKinematics(ur5, task="position", iterations=30)
    with pytest.raises(SimulationError) as caught:
        shaped(far, {"mu": (3,)}, mu=[3.0, 0.0, 0.0])                 # 3 m away: out of reach
    assert caught.value.message.startswith("inverse kinematics did not converge: |mu - k(q)| = ")
    assert caught.value.message.endswith(" after 30 iterations from q0")


IK_ERRORS = [
    (dict(robot=PLANAR2, task="pose"), "task",
     "robot 'planar' has 2 joints: it cannot do the 3-component task 'pose' by inverse kinematics",
     "use task: position (2 components)"),
    (dict(robot=PLANAR3, branch="up"), "branch",
     "branch is for the planar 2R arm's closed form; robot 'planar' (3 joints, task 'position') is "
     "solved numerically", "give an initial guess q0 near the solution you want"),
    (dict(robot=PLANAR3, q0=[0.1, 0.2]), "q0", "q0 has 2 values; the robot has 3 joints",
     "give q0 as a list of 3 numbers"),
]


@pytest.mark.parametrize("kwargs, param, message, hint", IK_ERRORS, ids=[e[1] for e in IK_ERRORS])
def test_inverse_kinematics_parameter_errors(kwargs, param, message, hint):
    with pytest.raises(ParameterError) as caught:
        InverseKinematics(**kwargs)
    assert (caught.value.param, caught.value.message, caught.value.hint) == (param, message, hint)


# the pose profiles of TrajectoryPlanner

START = np.array([0.5, -0.1, 0.6, 0.2, 1.4, -0.1])
GOAL = np.array([0.4, 0.2, 0.5, 0.0, 1.9, 0.3])


def pose_planner(profile="pose_line", **values):
    values = {"start": START, "goal": GOAL, **values}
    return TrajectoryPlanner(profile, **{k: np.asarray(v, float) for k, v in values.items()})


def outputs(planner, t):
    out = planner.output(np.asarray(t, float), None, {})
    return out["pos"], out["vel"], out["acc"]


@pytest.mark.parametrize("profile", ["pose_line", "pose_quintic"])
def test_pose_profile_moves_on_a_line_and_slerps(profile):
    planner = pose_planner(profile, duration=2.0)
    assert planner.shapes({}) == {"pos": (6,), "vel": (6,), "acc": (6,)}
    for t, pose in [(-1.0, START), (0.0, START), (2.0, GOAL), (3.0, GOAL)]:
        pos = outputs(planner, t)[0]
        np.testing.assert_allclose(pos[:3], pose[:3], atol=1e-15)
        np.testing.assert_allclose(rodrigues(pos[3:]), rodrigues(pose[3:]), atol=1e-14)
    theta, k = angle_axis(rodrigues(GOAL[3:]) @ rodrigues(START[3:]).T)
    R0 = rodrigues(START[3:])
    t = np.linspace(0.05, 1.95, 39)
    pos, vel, acc = outputs(planner, t)
    s = (pos[:, 0] - START[0]) / (GOAL[0] - START[0])
    np.testing.assert_allclose(pos[:, :3], START[:3] + s[:, None] * (GOAL[:3] - START[:3]), atol=1e-14)
    for s_i, p in zip(s, pos):                                        # R(s) = exp(s theta S(k)) R0
        np.testing.assert_allclose(rodrigues(p[3:]), rodrigues(s_i * theta * k) @ R0, atol=1e-13)
    h = 1e-6
    before, after = outputs(planner, t - h), outputs(planner, t + h)
    np.testing.assert_allclose(vel[:, :3], (after[0][:, :3] - before[0][:, :3]) / (2 * h), atol=1e-7)
    for w, p0, p1, p in zip(vel[:, 3:], before[0], after[0], pos):    # omega = vee(dR/dt R^T)
        dR = (rodrigues(p1[3:]) - rodrigues(p0[3:])) / (2 * h)
        S = dR @ rodrigues(p[3:]).T
        np.testing.assert_allclose(w, [S[2, 1], S[0, 2], S[1, 0]], atol=1e-7)
    np.testing.assert_allclose(acc, (after[1] - before[1]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(outputs(planner, 2.5)[1], 0, atol=0)


def test_pose_profile_duration_from_speed_limits():
    theta = angle_axis(rodrigues(GOAL[3:]) @ rodrigues(START[3:]).T)[0]
    distance = np.linalg.norm(GOAL[:3] - START[:3])
    line = pose_planner(vmax=[0.1, 0.2]).trajectory
    assert line.duration == pytest.approx(max(distance / 0.1, theta / 0.2), rel=1e-12)
    quintic = pose_planner("pose_quintic", vmax=[0.1, 0.2])
    peak = np.abs(outputs(quintic, np.linspace(0, quintic.trajectory.duration, 2001))[1])
    assert max(np.linalg.norm(peak[:, :3], axis=1).max() / 0.1,
               np.linalg.norm(peak[:, 3:], axis=1).max() / 0.2) == pytest.approx(1.0, rel=1e-6)


POSE_PROFILE_ERRORS = [
    (dict(duration=1.0, start=START[:3], goal=GOAL[:3]), "start",
     "a pose profile moves a spatial pose [x, y, z, rx, ry, rz]: 'start' has 3 components, not 6"),
    (dict(), "duration", "a pose profile needs 'duration' or 'vmax'"),
    (dict(duration=1.0, vmax=1.0), "vmax", "a pose profile takes 'duration' or 'vmax', not both"),
    (dict(vmax=[1.0, 0.0]), "vmax", "'vmax' must be [v, omega], both positive, got [1.0, 0.0]"),
    (dict(vmax=1.0, goal=START), "goal", "'goal' is the same pose as 'start'"),
]


@pytest.mark.parametrize("values, param, message", POSE_PROFILE_ERRORS, ids=[e[2] for e in POSE_PROFILE_ERRORS])
def test_pose_profile_errors(values, param, message):
    with pytest.raises(ParameterError) as caught:
        pose_planner(**values)
    assert (caught.value.param, caught.value.message) == (param, message)
