"""The lecture's diagrams against their closed-form error laws (whole-system tests).

Each law is derived by hand from the scheme's equation (see the diagram files' comments) and
computed here independently of blocksim: the simulated error must follow it to solver
precision, at RK4 dt = 1 ms within 1e-6 and with the adaptive rk45 within 1e-5.
"""

import numpy as np
import pytest

import blocksim
from conftest import LECTURE

SOLVERS = [("rk4", 1e-6), ("rk45", 1e-5)]


def run(name, solver, **kw):
    return blocksim.load(LECTURE / name).run(solver=solver, dt=1e-3, **kw)


def planar_fk(q, links):
    """End-effector position of a planar arm, written out independently of blocksim.robots."""
    angles = np.cumsum(q, axis=-1)
    return np.stack([(links * np.cos(angles)).sum(-1), (links * np.sin(angles)).sum(-1)], -1)


def circle(t, center, radius, period):
    w = 2 * np.pi / period
    return np.stack([center[0] + radius * np.cos(w * t), center[1] + radius * np.sin(w * t)], -1)


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_joint_space_feedforward_feedback_error_decays_exponentially(solver, tol):
    result = run("joint_space_control.yaml", solver)
    t, lam = result.t, 4.0
    q_d = np.array([0.5, 1.0]) + np.array([0.4, 0.3]) * np.sin(2 * np.pi / 5 * t)[:, None]
    q_tilde0 = np.array([0.5, 1.0])  # q_d(0) - q0, q0 = 0
    np.testing.assert_allclose(result["planner.pos"], q_d, atol=1e-12)
    expected = q_tilde0 * np.exp(-lam * t)[:, None]
    assert np.abs(result["error.out"] - expected).max() < tol
    assert np.abs(q_d - result["robot.q"] - expected).max() < tol


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_proportional_control_lags_a_ramp_by_v_over_kp(solver, tol):
    result = run("joint_space_p.yaml", solver)
    t, kp, v = result.t, 2.0, np.array([0.2, -0.1])
    expected = v / kp * (1 - np.exp(-kp * t))[:, None]
    assert np.abs(result["error.out"] - expected).max() < tol
    assert np.abs(result["error.out"][-1] - v / kp).max() < 1e-3  # the steady-state lag


def pi_ramp_error(t, kp, ki, v):
    """e(t) = v (e^(r1 t) - e^(r2 t)) / (r1 - r2), r1,2 the roots of r^2 + Kp r + Ki."""
    r1, r2 = np.roots([1.0, kp, ki]).astype(complex)
    if abs(r1 - r2) < 1e-12:
        shape = t * np.exp(r1.real * t)
    else:
        shape = ((np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)).real
    return np.asarray(v) * shape[:, None]


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_pi_control_on_a_ramp_follows_its_second_order_law(solver, tol):
    result = run("joint_space_pi.yaml", solver)
    expected = pi_ramp_error(result.t, 4.0, 3.0, [0.2, -0.1])
    assert np.abs(result["error.out"] - expected).max() < tol
    assert np.abs(result["error.out"][-1]).max() < 2e-3  # no lag left


@pytest.mark.parametrize("kp,ki", [(2.0, 1.0), (1.0, 2.0), (3.0, 2.25)])
def test_pi_law_holds_for_real_complex_and_repeated_roots(kp, ki):
    result = run("joint_space_pi.yaml", "rk4", set={"Kp": kp, "Ki": ki})
    expected = pi_ramp_error(result.t, kp, ki, [0.2, -0.1])
    assert np.abs(result["error.out"] - expected).max() < 1e-6


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_task_space_error_decays_exponentially(solver, tol):
    result = run("task_space_control.yaml", solver)
    t, gamma = result.t, 5.0
    mu0 = planar_fk(np.array([0.3, 1.2]), np.array([1.0, 0.8]))
    mu_d = circle(t, [1.0, 0.5], 0.3, 5.0)
    expected = (mu_d[0] - mu0) * np.exp(-gamma * t)[:, None]
    assert np.abs(mu_d - planar_fk(result["robot.q"], np.array([1.0, 0.8])) - expected).max() < tol
    assert np.abs(result["error.out"] - expected).max() < tol


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_redundant_3r_with_pinv_keeps_the_exponential_law(solver, tol):
    result = run("task_space_redundant_3r.yaml", solver)
    t, links = result.t, np.array([0.8, 0.6, 0.4])
    mu0 = planar_fk(np.array([0.2, 0.9, 0.6]), links)
    mu_d = circle(t, [0.9, 0.6], 0.25, 4.0)
    expected = (mu_d[0] - mu0) * np.exp(-3.0 * t)[:, None]
    assert np.abs(mu_d - planar_fk(result["robot.q"], links) - expected).max() < tol


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_open_loop_tracks_exactly_when_it_starts_on_the_path(solver, tol):
    result = run("inverse_differential_kinematics.yaml", solver)
    mu_d = circle(result.t, [1.0, 0.5], 0.3, 5.0)
    assert np.abs(planar_fk(result["robot.q"], np.array([1.0, 0.8])) - mu_d).max() < tol


@pytest.mark.parametrize("solver,tol", SOLVERS)
def test_open_loop_keeps_its_initial_error_for_ever(solver, tol):
    result = run("inverse_differential_kinematics.yaml", solver, set={"robot.q0": "[0.3, 1.2]"})
    mu_d = circle(result.t, [1.0, 0.5], 0.3, 5.0)
    error = mu_d - planar_fk(result["robot.q"], np.array([1.0, 0.8]))
    initial = mu_d[0] - planar_fk(np.array([0.3, 1.2]), np.array([1.0, 0.8]))
    assert np.linalg.norm(initial) > 0.1
    assert np.abs(error - initial).max() < tol
