"""Tests of blocksim.robots and blocksim.rotations: Jacobians against finite differences, batch shapes,
published poses, rotation errors, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blocksim.errors import ParameterError
from blocksim.robotics.presets import PRESETS
from blocksim.robotics.robots import Planar
from blocksim.robotics.serial import DH
from blocksim.robotics.entries import make_robot
from blocksim.robotics.rotations import (cross, quaternion_error, quaternion_from_rotation, quaternion_from_vector,
                                quaternion_multiply, rotation_error, rotation_matrix, rotation_vector,
                                sine_error, transform, vector_from_quaternion)

PI = np.pi
INCH = 0.0254
PARAMETERS = {"L1": 1.0, "half_pi": PI / 2}


def evaluate(value):
    """A stand-in for the diagram's evaluator: numbers, nested lists, and parameter names."""
    if isinstance(value, str):
        return np.asarray(PARAMETERS[value], dtype=float)
    if isinstance(value, list):
        return np.asarray([evaluate(item) for item in value], dtype=float)
    return np.asarray(value, dtype=float)


def robot(spec: dict):
    return make_robot(spec, evaluate)


CUSTOM_ROWS = [[0.3, 0.1, PI / 2], [0.0, 0.5, 0.0], [0.2, 0.05, -PI / 2], [0.4, 0.0, PI / 2]]
CUSTOM = dict(model="dh", rows=CUSTOM_ROWS, joints="rrPr", offsets=[0.1, -0.2, 0.3, 0.0],
              theta=[0.0, 0.0, 0.4, 0.0], base={"xyz": [0.1, -0.2, 0.3], "rpy": [0.1, 0.2, 0.3]},
              tool={"xyz": [0.0, 0.05, 0.1], "rpy": [0.3, -0.2, 0.1]})

MODELS = {
    "planar2": {"model": "planar", "links": [1.0, 0.8]},
    "planar3": {"model": "planar", "links": ["L1", 0.7, 0.4]},
    "dh_standard": {**CUSTOM, "convention": "standard"},
    "dh_modified": {**CUSTOM, "convention": "modified"},
    **{name: {"model": name} for name in PRESETS},
}


def random_q(model, shape=(100,), seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-PI, PI, shape + (model.n,))
    prismatic = np.array([kind == "P" for kind in model.joint_types])
    return np.where(prismatic, rng.uniform(-0.5, 0.5, q.shape), q)


def skew_vee(S):
    """(S32, S13, S21) of a (nearly) skew-symmetric S, averaged with its antisymmetric part."""
    A = 0.5 * (S - np.swapaxes(S, -1, -2))
    return np.stack((A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]), axis=-1)


def central_difference(f, q, h=1e-6):
    """[(f(q + h e_i) - f(q - h e_i)) / 2h for each i], stacked on a last axis."""
    steps = np.eye(q.shape[-1]) * h
    return np.stack([(f(q + e) - f(q - e)) / (2 * h) for e in steps], axis=-1)


def rodrigues(v):
    """exp([v]x) for one rotation vector v (independent of robots.py)."""
    angle = np.linalg.norm(v)
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.mark.parametrize("name", MODELS)
def test_linear_jacobian_is_finite_difference_of_position(name):
    model = robot(MODELS[name])
    q = random_q(model)
    position = lambda q: model.fkine(q)[..., :3, 3]  # noqa: E731
    expected = central_difference(position, q)
    np.testing.assert_allclose(model.geometric_jacobian(q)[..., :3, :], expected, atol=1e-7)


@pytest.mark.parametrize("name", MODELS)
def test_angular_jacobian_is_finite_difference_of_rotation(name):
    model = robot(MODELS[name])
    q = random_q(model)
    R = model.fkine(q)[..., :3, :3]
    dR = central_difference(lambda q: model.fkine(q)[..., :3, :3], q)          # (..., 3, 3, n)
    omega = skew_vee(np.einsum("...ijn,...kj->...nik", dR, R))                 # vee(dR/dq_i R^T)
    np.testing.assert_allclose(model.geometric_jacobian(q)[..., 3:, :], np.swapaxes(omega, -1, -2), atol=1e-7)


@pytest.mark.parametrize("name", MODELS)
def test_jacobian_of_each_task(name):
    model = robot(MODELS[name])
    q = random_q(model)
    m = model.task_size("position")
    position = lambda q: model.task_value(q, "position")  # noqa: E731
    np.testing.assert_allclose(model.jacobian(q, "position"), central_difference(position, q), atol=1e-7)
    np.testing.assert_allclose(model.task_value(q, "position"), model.fkine(q)[..., :m, 3], atol=1e-12)
    if isinstance(model, Planar):
        pose = lambda q: model.task_value(q, "pose")  # noqa: E731
        np.testing.assert_allclose(model.jacobian(q, "pose"), central_difference(pose, q), atol=1e-7)
    else:
        np.testing.assert_allclose(model.jacobian(q, "pose"), model.geometric_jacobian(q), atol=0)


@pytest.mark.parametrize("name", MODELS)
def test_hessian_is_finite_difference_of_the_jacobian(name):
    model = robot(MODELS[name])
    q = random_q(model)
    for task in ("position", "pose"):
        J, H = model.jacobian_hessian(q, task)
        expected = np.moveaxis(central_difference(lambda q: model.jacobian(q, task), q), -1, -3)
        np.testing.assert_allclose(J, model.jacobian(q, task), atol=0)
        np.testing.assert_allclose(H, expected, atol=1e-7)
        T, J_together = model.fkine_jacobian(q, task)
        np.testing.assert_allclose(T, model.fkine(q), atol=1e-15)
        np.testing.assert_allclose(J_together, J, atol=1e-15)


@pytest.mark.parametrize("name", MODELS)
def test_batch_shapes_equal_single_calls(name):
    model = robot(MODELS[name])
    q = random_q(model, (5, 7))
    n = model.n
    outputs = {
        "fkine": (model.fkine, (4, 4)),
        "position": (lambda q: model.task_value(q, "position"), (model.task_size("position"),)),
        "pose": (lambda q: model.task_value(q, "pose"), (model.task_size("pose"),)),
        "J position": (lambda q: model.jacobian(q, "position"), (model.task_size("position"), n)),
        "J pose": (lambda q: model.jacobian(q, "pose"), (model.task_size("pose"), n)),
        "geometric": (model.geometric_jacobian, (6, n)),
    }
    for label, (f, shape) in outputs.items():
        batch = f(q)
        assert batch.shape == (5, 7) + shape, label
        single = np.array([[f(q[i, j]) for j in range(7)] for i in range(5)])
        np.testing.assert_allclose(batch, single, atol=1e-12, err_msg=label)


@pytest.mark.parametrize("name", [name for name in MODELS if not name.startswith("planar")])
def test_pose_value_is_position_and_rotation_vector(name):
    model = robot(MODELS[name])
    q = random_q(model, (20,))
    T, mu = model.fkine(q), model.task_value(q, "pose")
    assert model.task_size("pose") == 6
    for T_k, mu_k in zip(T, mu):
        np.testing.assert_allclose(mu_k[:3], T_k[:3, 3])
        np.testing.assert_allclose(rodrigues(mu_k[3:]), T_k[:3, :3], atol=1e-10)
        assert np.linalg.norm(mu_k[3:]) <= PI + 1e-12


def test_task_from_the_spec_is_the_default():
    arm = robot({"model": "planar", "links": [1.0, 0.8], "task": "pose"})
    assert arm.task == "pose" and arm.task_value([0.0, PI / 2]).shape == (3,)
    assert arm.jacobian([0.0, PI / 2]).shape == (3, 2)
    assert robot({"model": "planar", "links": [1.0]}).task_value([0.0]).shape == (2,)


def naive_dh_fkine(rows, joints, q, modified=False, theta0=None, offsets=None):
    """Product of elementary transforms, one joint at a time (independent of robots.py)."""
    def rot(axis, angle):
        c, s = np.cos(angle), np.sin(angle)
        T = np.eye(4)
        i, j = {"x": (1, 2), "z": (0, 1)}[axis]
        T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
        return T

    def trans(axis, length):
        T = np.eye(4)
        T["xyz".index(axis), 3] = length
        return T

    T = np.eye(4)
    for i, ((d, a, alpha), kind) in enumerate(zip(rows, joints)):
        move = q[i] + (0 if offsets is None else offsets[i])
        theta = (0 if theta0 is None else theta0[i]) + (move if kind == "R" else 0)
        d = d + (move if kind == "P" else 0)
        if modified:
            T = T @ rot("x", alpha) @ trans("x", a) @ rot("z", theta) @ trans("z", d)
        else:
            T = T @ rot("z", theta) @ trans("z", d) @ trans("x", a) @ rot("x", alpha)
    return T


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_dh_matches_the_product_of_elementary_transforms(convention):
    model = robot({**CUSTOM, "convention": convention})
    base, tool = transform(*CUSTOM["base"].values()), transform(*CUSTOM["tool"].values())
    for q in random_q(model, (10,)):
        expected = base @ naive_dh_fkine(CUSTOM_ROWS, "RRPR", q, convention == "modified",
                                         CUSTOM["theta"], CUSTOM["offsets"]) @ tool
        np.testing.assert_allclose(model.fkine(q), expected, atol=1e-12)


@pytest.mark.parametrize("name", PRESETS)
def test_presets_match_the_product_of_elementary_transforms(name):
    model = robot({"model": name})
    table = PRESETS[name]
    for q in [*model.configurations.values(), *random_q(model, (5,))]:
        expected = naive_dh_fkine(table["rows"], table["joints"], q, table.get("convention") == "modified",
                                  table.get("theta")) @ model.tool
        np.testing.assert_allclose(model.fkine(q), expected, atol=1e-12)


D1 = 26.45 * INCH  # Puma 560 shoulder height above the mounting surface, 0.67183 m
S2 = np.sqrt(0.5)

# FK at the configurations the sources list, multiplied out by hand from the published tables.
PUBLISHED = [
    ("puma560", "qz", [0.4521, -0.15005, D1 + 0.4318], np.eye(3)),
    ("puma560", "qr", [0.0203, -0.15005, D1 + 0.8636], np.eye(3)),
    ("puma560", "qs", [0.8636, -0.15005, D1 - 0.0203], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
    ("stanford", "qz", [0.0, 0.154 - 0.0203, 0.412], [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
    ("scara", "qz", [0.6, 0.0, 0.387], [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
    ("ur5", "qz", [-0.81725, -0.19145, 0.089459 - 0.09465], [[1, 0, 0], [0, 0, -1], [0, 1, 0]]),
    ("panda", "qz", [0.088, 0.0, 0.823], [[S2, S2, 0], [S2, -S2, 0], [0, 0, -1]]),
]


@pytest.mark.parametrize("name, config, position, rotation", PUBLISHED)
def test_presets_at_their_named_configurations(name, config, position, rotation):
    model = robot({"model": name})
    T = model.fkine(getattr(model, config))
    np.testing.assert_allclose(T[:3, 3], position, atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], rotation, atol=1e-12)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])


def test_prismatic_joints_move_along_their_axis():
    stanford = robot({"model": "stanford"})
    np.testing.assert_allclose(stanford.fkine([0, 0, 0.5, 0, 0, 0])[:3, 3], [0, 0.1337, 0.912], atol=1e-12)
    scara = robot({"model": "scara"})
    T = scara.fkine([PI / 2, 0, 0.1, PI / 2])
    np.testing.assert_allclose(T[:3, 3], [0, 0.6, 0.287], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.diag([1, -1, -1]), atol=1e-12)
    assert stanford.joint_types == "RRPRRR" and scara.joint_types == "RRPR"


def test_planar_closed_form_values():
    arm = robot({"model": "planar", "links": [1.0, 0.8]})
    np.testing.assert_allclose(arm.task_value([0.0, PI / 2]), [1.0, 0.8], atol=1e-15)
    np.testing.assert_allclose(arm.jacobian([0.0, PI / 2]), [[-0.8, -0.8], [1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(arm.task_value([PI / 2, 0.0], "pose"), [0.0, 1.8, PI / 2], atol=1e-15)
    np.testing.assert_allclose(arm.fkine([PI / 2, 0.0])[:3, :], [[0, -1, 0, 0], [1, 0, 0, 1.8], [0, 0, 1, 0]],
                               atol=1e-15)
    assert (arm.name, arm.n, arm.joint_types, arm.tasks) == ("planar", 2, "RR", ("position", "pose"))
    assert (arm.task_size("position"), arm.task_size("pose"), arm.qlim) == (2, 3, None)


def test_preset_attributes_and_configurations():
    puma = robot({"model": "puma560"})
    assert (puma.name, puma.n, puma.joint_types, puma.task_size("pose")) == ("puma560", 6, "RRRRRR", 6)
    np.testing.assert_allclose(puma.qr, [0, PI / 2, -PI / 2, 0, 0, 0])
    np.testing.assert_allclose(puma.qn, [0, PI / 4, -PI, 0, PI / 4, 0])
    assert set(puma.configurations) == {"qz", "qr", "qn", "qs"}
    np.testing.assert_allclose(puma.qlim[1], np.radians([-45, 225]))
    np.testing.assert_allclose(robot({"model": "panda"}).qr, [0, -0.3, 0, -2.2, 0, 2.0, PI / 4])
    assert robot({"model": "panda"}).convention == "modified"
    for name in PRESETS:
        assert PRESETS[name]["doc"] in make_robot.__globals__["_BUILDERS"][name].__doc__
    with pytest.raises(AttributeError):
        puma.qx


def test_preset_overrides():
    plain = robot({"model": "puma560"})
    moved = robot({"model": "puma560", "base": {"xyz": [1, 2, 3]}, "tool": {"xyz": [0, 0, 0.1]},
                   "qlim": [[-1, 1]] * 6, "task": "pose"})
    np.testing.assert_allclose(moved.fkine(plain.qz)[:3, 3], plain.fkine(plain.qz)[:3, 3] + [1, 2, 3.1])
    np.testing.assert_allclose(moved.qlim, [[-1, 1]] * 6)
    assert moved.task == "pose" and moved.task_value(plain.qz).shape == (6,)
    tool = np.eye(4)
    tool[:3, 3] = [0.1, 0, 0]
    tooled = robot({"model": "puma560", "tool": tool.tolist()})
    np.testing.assert_allclose(tooled.fkine(plain.qz)[0, 3], 0.5521)


def test_dh_defaults_and_expressions():
    arm = robot({"model": "dh", "rows": [[0, "L1", 0], [0, 1.0, "half_pi"]]})
    assert (arm.joint_types, arm.convention, arm.name) == ("RR", "standard", "dh")
    np.testing.assert_allclose(arm.fkine([0, 0])[:3, 3], [2, 0, 0])
    np.testing.assert_allclose(arm.alpha, [0, PI / 2])
    direct = DH([[0, 1, 0], [0, 1, PI / 2]])
    np.testing.assert_allclose(direct.fkine([0.3, 0.4]), arm.fkine([0.3, 0.4]))


def test_transform_is_translation_then_roll_pitch_yaw():
    T = transform([1, 2, 3], [0.1, 0.2, 0.3])
    Rx = rodrigues(np.array([0.1, 0, 0]))
    Ry = rodrigues(np.array([0, 0.2, 0]))
    Rz = rodrigues(np.array([0, 0, 0.3]))
    np.testing.assert_allclose(T[:3, :3], Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])


rotation_vectors = st.lists(st.floats(-4, 4), min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, deadline=None)
@given(rotation_vectors, rotation_vectors)
def test_rotation_error_is_the_angle_axis_of_rd_rt(v_desired, v):
    R_desired, R = rodrigues(v_desired), rodrigues(v)
    error = rotation_error(R_desired, R)
    assert np.linalg.norm(error) <= PI + 1e-9
    np.testing.assert_allclose(rodrigues(error) @ R, R_desired, atol=1e-9)
    np.testing.assert_allclose(rotation_error(R, R), 0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(rotation_vectors)
def test_quaternion_round_trip(v):
    R = rodrigues(v)
    w, x, y, z = Q = quaternion_from_rotation(R)
    assert w >= 0 and np.isclose(np.linalg.norm(Q), 1)
    expected = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(expected, R, atol=1e-12)
    np.testing.assert_allclose(rodrigues(rotation_vector(R)), R, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(rotation_vectors, rotation_vectors)
def test_quaternion_error_is_the_vector_part_of_qd_q_inverse(v_desired, v):
    R_desired, R = rodrigues(v_desired), rodrigues(v)
    Q_desired, Q = quaternion_from_rotation(R_desired), quaternion_from_rotation(R)
    relative = quaternion_from_rotation(R_desired @ R.T)
    sign = np.sign(Q_desired @ Q) or 1.0           # scalar part of Q_d * Q^-1
    np.testing.assert_allclose(quaternion_error(Q_desired, Q), sign * relative[1:], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(rotation_vectors, rotation_vectors)
def test_vectors_quaternions_and_products(v, u):
    np.testing.assert_allclose(rotation_matrix(v), rodrigues(v), atol=1e-12)  # rodrigues: I below 1e-12
    P, Q = quaternion_from_vector(v), quaternion_from_vector(u)
    np.testing.assert_allclose(np.linalg.norm(P), 1.0, atol=1e-15)
    np.testing.assert_allclose(rodrigues(vector_from_quaternion(P)), rodrigues(v), atol=1e-12)
    np.testing.assert_allclose(rotation_matrix(vector_from_quaternion(quaternion_multiply(P, Q))),
                               rodrigues(v) @ rodrigues(u), atol=1e-12)
    np.testing.assert_allclose(cross(v, u), np.cross(v, u), atol=1e-15)
    theta = np.linalg.norm(rotation_error(rodrigues(v), rodrigues(u)))
    direction = rotation_error(rodrigues(v), rodrigues(u)) / max(theta, 1e-300)
    np.testing.assert_allclose(sine_error(rodrigues(v), rodrigues(u)), np.sin(theta) * direction, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-300, 1e-12, 1e-8, 1e-4])
def test_small_rotations_are_exact(angle):
    v = angle * np.array([0.6, 0.0, 0.8])
    np.testing.assert_allclose(rotation_matrix(v), np.eye(3) + np.array(
        [[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]), atol=angle ** 2)
    np.testing.assert_allclose(vector_from_quaternion(quaternion_from_vector(v)), v, rtol=1e-15, atol=0)
    np.testing.assert_allclose(rotation_vector(rotation_matrix(v)), v, rtol=1e-9, atol=1e-300)


def test_rotation_functions_broadcast():
    rng = np.random.default_rng(1)
    vectors = rng.uniform(-3, 3, (4, 5, 3))
    R = np.array([[rodrigues(v) for v in row] for row in vectors])
    Q = quaternion_from_rotation(R)
    assert Q.shape == (4, 5, 4) and rotation_error(R, R[0]).shape == (4, 5, 3)
    assert quaternion_error(Q, Q[0]).shape == (4, 5, 3)
    np.testing.assert_allclose(rotation_vector(R), np.array([[rotation_vector(r) for r in row] for row in R]))
    np.testing.assert_allclose(rotation_vector(rodrigues(np.array([0, 0, PI]))), [0, 0, PI], atol=1e-12)


def error_of(spec: dict) -> ParameterError:
    with pytest.raises(ParameterError) as caught:
        robot(spec)
    return caught.value


ERRORS = [
    ({"model": "puma650"}, "model", "unknown robot model 'puma650'", "did you mean 'puma560'?"),
    ({"model": "kuka"}, "model", "unknown robot model 'kuka'",
     "use one of: dh, panda, planar, puma560, scara, stanford, ur5, urdf"),
    ({"links": [1.0]}, "model", "robot entry needs a 'model'",
     "use one of: dh, panda, planar, puma560, scara, stanford, ur5, urdf"),
    ({"model": "planar", "lnks": [1.0]}, "lnks", "unknown parameter 'lnks' for robot model 'planar'",
     "did you mean 'links'?"),
    ({"model": "planar", "links": [1.0], "color": "red"}, "color",
     "unknown parameter 'color' for robot model 'planar'",
     "robot model 'planar' takes: links, qlim, task, masses, com, inertias, gravity"),
    ({"model": "planar"}, "links", "robot model 'planar' needs 'links'",
     "give the link lengths, e.g. links: [1.0, 0.8]"),
    ({"model": "planar", "links": [1.0, -0.8]}, "links",
     "links[1] is -0.8; link lengths must be positive", None),
    ({"model": "planar", "links": [0.0]}, "links", "links[0] is 0; link lengths must be positive", None),
    ({"model": "planar", "links": []}, "links", "links must have at least one length", None),
    ({"model": "planar", "links": [[1.0, 2.0]]}, "links",
     "links must be a list of link lengths, got shape (1, 2)", None),
    ({"model": "planar", "links": [1.0, float("nan")]}, "links",
     "links must be finite, got [1.0, nan]", None),
    ({"model": "planar", "links": [[1.0], [2.0, 3.0]]}, "links",
     "links must be numbers, got [[1.0], [2.0, 3.0]]", None),
    ({"model": "planar", "links": [1.0, 1.0], "qlim": [-1, 1]}, "qlim",
     "qlim must be 2 rows of [lower, upper], got shape (2,)", None),
    ({"model": "planar", "links": [1.0, 1.0], "qlim": [[-1, 1], [1, -1]]}, "qlim",
     "qlim[1] has lower 1 > upper -1", None),
    ({"model": "planar", "links": [1.0], "task": "poses"}, "task",
     "unknown task 'poses'", "did you mean 'pose'?"),
    ({"model": "dh"}, "rows", "robot model 'dh' needs 'rows'",
     "one row [d, a, alpha] per joint, e.g. rows: [[0.3, 0, pi/2], [0, 0.5, 0]]"),
    ({"model": "dh", "rows": []}, "rows", "rows must have at least one row [d, a, alpha]", None),
    ({"model": "dh", "rows": [[0, 1, 0], [0, 0, 1, 0]]}, "rows",
     "rows[1] must be [d, a, alpha], got 4 values",
     "the joint variable is theta (R) or d (P); give fixed angles in 'theta'"),
    ({"model": "dh", "rows": [[0, 1, float("inf")]]}, "rows",
     "rows[0] must be finite, got [0.0, 1.0, inf]", None),
    ({"model": "dh", "rows": [[0, 1, 0], [0, 1, 0]], "joints": "RX"}, "joints",
     "joints[1] is 'X'; a joint is R (revolute) or P (prismatic)", None),
    ({"model": "dh", "rows": [[0, 1, 0], [0, 1, 0]], "joints": "RRP"}, "joints",
     "joints has 3 letters but rows has 2 rows", "one letter R or P per row"),
    ({"model": "dh", "rows": [[0, 1, 0]], "joints": ["R"]}, "joints",
     "joints must be a string of R and P, e.g. 'RRP', got ['R']", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "convention": "modifed"}, "convention",
     "unknown DH convention 'modifed'", "did you mean 'modified'?"),
    ({"model": "dh", "rows": [[0, 1, 0]], "offsets": [0, 1]}, "offsets",
     "offsets must be one value per joint (1), got shape (2,)", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "theta": [[0]]}, "theta",
     "theta must be one value per joint (1), got shape (1, 1)", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "tool": np.eye(3).tolist()}, "tool",
     "tool must be a 4x4 matrix or {xyz: [x, y, z], rpy: [roll, pitch, yaw]}, got shape (3, 3)", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "base": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]},
     "base", "base must have last row [0, 0, 0, 1], got [0.0, 0.0, 1.0, 1.0]", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "base": (2 * np.eye(4)).tolist()[:3] + [[0, 0, 0, 1]]}, "base",
     "base rotation (its top-left 3x3) is not a rotation matrix",
     "its columns must be orthonormal with determinant +1"),
    ({"model": "dh", "rows": [[0, 1, 0]], "tool": {"xyz": [0, 0]}}, "tool",
     "tool.xyz must be 3 values, got shape (2,)", None),
    ({"model": "dh", "rows": [[0, 1, 0]], "tool": {"rot": [0, 0, 1]}}, "tool", "tool has unknown key 'rot'",
     "use xyz and rpy (radians)"),
    ({"model": "puma560", "links": [1.0]}, "links", "unknown parameter 'links' for robot model 'puma560'",
     "robot model 'puma560' takes: base, tool, qlim, task, dynamics, gravity"),
    ({"model": "ur5", "qlim": [[0, 1]] * 5}, "qlim",
     "qlim must be 6 rows of [lower, upper], got shape (5, 2)", None),
]


@pytest.mark.parametrize("spec, param, message, hint", ERRORS, ids=[error[2] for error in ERRORS])
def test_bad_input_messages(spec, param, message, hint):
    error = error_of(spec)
    assert (error.param, error.message, error.hint) == (param, message, hint)


def test_evaluator_errors_name_the_key():
    def failing(value):
        raise ParameterError(None, "unknown name 'Lx'")

    with pytest.raises(ParameterError) as caught:
        make_robot({"model": "planar", "links": ["Lx"]}, failing)
    assert (caught.value.param, caught.value.message) == ("links", "unknown name 'Lx'")


def test_unknown_task_at_call_time():
    arm = robot({"model": "planar", "links": [1.0]})
    with pytest.raises(ParameterError) as caught:
        arm.jacobian([0.0], "orientation")
    assert (caught.value.param, caught.value.message, caught.value.hint) == (
        "task", "unknown task 'orientation' for robot 'planar'", "use one of: position, pose")
    with pytest.raises(ParameterError, match="unknown task 'posture' for robot 'ur5'"):
        robot({"model": "ur5"}).task_size("posture")
