"""The diagrams of diagrams/toolbox/ against the laws their comments state, computed here.

Each diagram is run once (module fixtures); the robot's own joint trace is turned back into
poses with the robot model (itself checked against roboticstoolbox-python in
test_robots_reference.py) and compared with the closed form of the scheme.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import cumulative_simpson

import blocksim
from blocksim.cli import main
from blocksim.robotics.entries import make_robot
from conftest import LECTURE, ROOT, rodrigues

TOOLBOX = ROOT / "diagrams" / "toolbox"


def model(spec):
    return make_robot(spec, lambda value: np.asarray(value, dtype=float))


def run(name, **kw):
    return blocksim.load(TOOLBOX / name).run(**kw)


def angle(R):
    """The rotation angle of R, from its skew part and trace (accurate near 0)."""
    skew = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    return np.arctan2(np.linalg.norm(skew), (np.trace(R) - 1) / 2)


def planar_jacobian(q, links):
    angles = np.cumsum(q, axis=-1)
    tails = lambda f: np.flip(np.cumsum(np.flip(links * f(angles), -1), -1), -1)  # noqa: E731
    return np.stack([-tails(np.sin), tails(np.cos)], axis=-2)


def test_every_toolbox_diagram_validates_and_states_its_law():
    files = sorted(TOOLBOX.glob("*.yaml"))
    assert len(files) == 9
    for path in files:
        result = CliRunner().invoke(main, ["validate", str(path)])
        assert result.exit_code == 0, result.output
        header = path.read_text().splitlines()[:3]
        assert header[0].startswith("# ") and any("=" in line for line in header), path.name


@pytest.fixture(scope="module")
def pose_run():
    return run("puma560_pose_control.yaml")


def test_pose_control_position_error_decays_exponentially(pose_run):
    t, gamma = pose_run.t, 5.0
    puma = model({"model": "puma560"})
    T = puma.fkine(pose_run["robot.q"])
    start, goal = np.array([0.55, -0.10, 0.60]), np.array([0.45, 0.20, 0.50])
    s = np.clip(t / 3.0, 0, 1)
    p_d = start + (goal - start) * (s ** 3 * (10 - 15 * s + 6 * s ** 2))[:, None]
    error = p_d - T[:, :3, 3]
    expected = error[0] * np.exp(-gamma * t)[:, None]
    assert np.linalg.norm(error[0]) > 0.05
    assert np.abs(error - expected).max() < 1e-6
    assert np.abs(pose_run["error.out"][:, :3] - expected).max() < 1e-6
    assert np.abs(error[-1]).max() < 1e-6


def test_pose_control_orientation_error_decreases_monotonically(pose_run):
    t, gamma = pose_run.t, 5.0
    puma = model({"model": "puma560"})
    R = puma.fkine(pose_run["robot.q"])[:, :3, :3]
    theta = np.array([angle(rodrigues(pos[3:]) @ R_k.T) for pos, R_k in zip(pose_run["planner.pos"], R)])
    assert theta[0] > 0.2
    assert np.all(np.diff(theta) < 0)
    assert theta[-1] < 1e-8
    np.testing.assert_allclose(theta, theta[0] * np.exp(-gamma * t), atol=1e-6)  # theta_dot = -Gamma theta
    np.testing.assert_allclose(np.linalg.norm(pose_run["error.out"][:, 3:], axis=1), theta, atol=1e-12)


def test_the_difference_of_rotation_vectors_is_not_the_error(pose_run):
    """The diagram's point: mu_d - mu on the rotation-vector part differs from e_O."""
    naive = pose_run["planner.pos"][0, 3:] - pose_run["fk.mu"][0, 3:]
    assert np.linalg.norm(naive - pose_run["error.out"][0, 3:]) > 0.05


def test_panda_pose_with_joint_limit_gain_keeps_the_pose_laws_and_raises_w():
    runs = [run("panda_pose_joint_limits.yaml", t_final=2.0, set={"k0": k0}) for k0 in (50.0, 0.0)]
    panda = model({"model": "panda"})
    low, high = panda.qlim.T
    for result in runs:
        t, error = result.t, result["error.out"]
        np.testing.assert_allclose(error[:, :3], error[0, :3] * np.exp(-5.0 * t)[:, None], atol=1e-6)
        R = panda.fkine(result["robot.q"])[:, :3, :3]
        theta = np.array([angle(rodrigues(pos[3:]) @ R_k.T)
                          for pos, R_k in zip(result["planner.pos"], R)])
        np.testing.assert_allclose(theta, theta[0] * np.exp(-5.0 * t), atol=1e-6)
    distance = [-np.sum(((r["robot.q"][-1] - (low + high) / 2) / (high - low)) ** 2) / 14 for r in runs]
    np.testing.assert_allclose([r["limits.w"][-1] for r in runs], distance, atol=1e-15)
    assert distance[0] > distance[1]


@pytest.mark.parametrize("name, spec", [("ur5_position_control.yaml", {"model": "ur5"}),
                                        ("panda_position_control.yaml", {"model": "panda"})])
def test_position_control_of_ur5_and_panda_decays_exponentially(name, spec):
    result = run(name)
    t, arm = result.t, model(spec)
    center = {"ur5": [-0.55, -0.25, 0.25], "panda": [0.45, 0.0, 0.45]}[spec["model"]]
    w = 2 * np.pi / 4
    p_d = np.array(center) + 0.1 * np.c_[np.cos(w * t), np.sin(w * t), np.zeros_like(t)]
    error = p_d - arm.task_value(result["robot.q"], "position")
    expected = error[0] * np.exp(-5.0 * t)[:, None]
    assert np.linalg.norm(error[0]) > 0.05
    assert np.abs(error - expected).max() < 1e-6


@pytest.fixture(scope="module")
def redundant_runs():
    settings = dict(t_final=4.0)
    return (run("redundant_3r_manipulability.yaml", **settings),
            blocksim.load(LECTURE / "task_space_redundant_3r.yaml").run(**settings))


def test_null_space_gain_leaves_the_task_error_and_raises_manipulability(redundant_runs):
    with_null_space, pinv_only = redundant_runs
    links = np.array([0.8, 0.6, 0.4])
    np.testing.assert_allclose(with_null_space["error.out"], pinv_only["error.out"], rtol=0, atol=1e-9)

    def w(q):
        J = planar_jacobian(q, links)
        return np.sqrt(np.linalg.det(J @ np.swapaxes(J, -1, -2)))

    np.testing.assert_allclose(with_null_space["manip.w"], w(with_null_space["robot.q"]), atol=1e-12)
    assert w(with_null_space["robot.q"][-1]) > w(pinv_only["robot.q"][-1]) + 1e-3
    assert np.abs(with_null_space["robot.q"] - pinv_only["robot.q"]).max() > 0.05  # the self-motion


def test_jacobian_transpose_error_never_grows_and_balances_its_energy():
    result = run("jacobian_transpose.yaml")
    k = 8.0
    e = np.linalg.norm(result["error.out"], axis=1)
    assert np.all(np.diff(e) <= 0) and e[-1] < 1e-5 < 1.0 < e[0]
    dissipated = cumulative_simpson((result["jt.qdot"] ** 2).sum(axis=1), x=result.t, initial=0)
    np.testing.assert_allclose(0.5 * k * e ** 2, 0.5 * k * e[0] ** 2 - dissipated, atol=1e-6)


@pytest.fixture(scope="module")
def dls_run():
    return run("near_singularity_dls.yaml")


def test_dls_speeds_stay_under_v_over_2k_through_the_singularity(dls_run):
    k, links = 0.05, np.array([1.0, 0.8])
    speed = np.linalg.norm(dls_run["jinv.qdot"], axis=1)
    v = np.linalg.norm(dls_run["command.out"], axis=1)
    sigma = np.linalg.svd(planar_jacobian(dls_run["robot.q"], links), compute_uv=False)[:, -1]
    assert sigma.min() < 1e-6                                  # it does pass the singularity
    assert np.all(speed <= v / (2 * k) * (1 + 1e-12))
    assert speed.max() < 10.0
    assert np.linalg.norm(dls_run["error.out"][-1]) < 1e-6    # and tracks again once back inside


def test_variable_damping_bound_through_the_singularity():
    result = run("near_singularity_dls.yaml", set={"jinv.threshold": 0.1})
    k_max, eps = 0.05, 0.1
    speed = np.linalg.norm(result["jinv.qdot"], axis=1)
    v = np.linalg.norm(result["command.out"], axis=1)
    assert np.all(speed <= v / (2 * k_max * np.sqrt(1 - (k_max / eps) ** 2)) * (1 + 1e-12))
    assert np.linalg.norm(result["error.out"][-1]) < 1e-6


def test_inverse_near_the_singularity_stops_cleanly(tmp_path, dls_run):
    out = tmp_path / "out"
    # the numpy engine: through the near-singular configurations this path is chaotic, and
    # whether it comes close enough to stop depends on the rounding of the engine
    result = CliRunner().invoke(main, ["run", str(TOOLBOX / "near_singularity_inverse.yaml"),
                                       "-o", str(out), "--no-plots"])
    assert result.exit_code == 1
    first, written = result.stderr.splitlines()
    assert first.startswith("error: block 'jinv' (JacobianInverse): J(q) is singular (sigma_min = ")
    stopped = float(first.split(" at t = ")[1].split(" s;")[0])
    outside = dls_run.t[np.linalg.norm(dls_run["planner.pos"], axis=1) > 1.8]
    assert outside[0] - 0.1 < stopped < outside[-1]             # while the path is out of reach
    assert first.endswith("near singular configurations use method: dls (|qdot| <= |v| / 2k), "
                          "or lower singular_tol")
    traces = np.load(out / "traces.npz")
    assert traces["t"][-1] <= stopped and np.isfinite(traces["jinv.qdot"]).all()
    assert "traces" in written and str(out) in written
    assert json.loads((out / "run.json").read_text())["status"] == "failed"


def test_strict_open_loop_follows_inverse_kinematics_exactly():
    diagram = blocksim.load(TOOLBOX / "inverse_kinematics_open_loop.yaml")
    on_path = diagram.run(t_final=5.0)
    w, links = 2 * np.pi / 5, np.array([1.0, 0.8])
    mu_d = np.c_[1.0 + 0.3 * np.cos(w * on_path.t), 0.5 + 0.3 * np.sin(w * on_path.t)]
    angles = np.cumsum(on_path["robot.q"], axis=1)
    mu = np.c_[(links * np.cos(angles)).sum(1), (links * np.sin(angles)).sum(1)]
    assert np.abs(mu - mu_d).max() < 1e-9
    assert np.all(on_path["ik.q"][:, 1] >= 0)                  # elbow down
    off_path = diagram.run(t_final=5.0, set={"robot.q0": "[0.3, 1.2]"})
    joint_error = off_path["qerror.out"]
    np.testing.assert_allclose(joint_error, np.broadcast_to(joint_error[0], joint_error.shape), atol=1e-9)
    assert np.linalg.norm(joint_error[0]) > 0.3
