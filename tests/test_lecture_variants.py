"""The lecture's schemes written afresh with other numbers than the shipped diagrams: other
arms, gains (scalar and per-component), paths and starts, against the same closed forms."""

import numpy as np
import pytest

import blocksim

CASES = np.random.default_rng(38)


def planar_fk(q, links):
    angles = np.cumsum(q, axis=-1)
    return np.stack([(links * np.cos(angles)).sum(-1), (links * np.sin(angles)).sum(-1)], -1)


def task_space(links, gamma, q0, center, radius, period, method="inverse"):
    return {
        "robots": {"arm": {"model": "planar", "links": list(links)}},
        "simulation": {"t_final": 3.0, "dt": 1e-3, "solver": "rk4"},
        "blocks": {
            "planner": {"type": "TrajectoryPlanner", "profile": "circle", "center": center,
                        "radius": radius, "period": period, "phase": 0.7},
            "fk": {"type": "ForwardKinematics", "robot": "arm"},
            "error": {"type": "Sum", "signs": "+-"},
            "gamma": {"type": "Gain", "gain": gamma},
            "command": {"type": "Sum", "signs": "++"},
            "jinv": {"type": "JacobianInverse", "robot": "arm", "method": method},
            "robot": {"type": "RobotKinematics", "robot": "arm", "q0": list(q0)},
        },
        "wires": ["planner.pos -> error.in1", "fk -> error.in2", "error -> gamma",
                  "planner.vel -> command.in1", "gamma -> command.in2", "command -> jinv.v",
                  "robot -> jinv.q", "jinv -> robot", "robot -> fk"],
    }


@pytest.mark.parametrize("case", range(3))
@pytest.mark.parametrize("solver,tol", [("rk4", 1e-6), ("rk45", 1e-5)])
def test_task_space_with_a_diagonal_gamma_decays_per_component(case, solver, tol):
    links = CASES.uniform(0.5, 1.2, 2)
    gamma = CASES.uniform(1.0, 8.0, 2)
    q0 = [CASES.uniform(-1, 1), CASES.uniform(0.6, 2.2)]  # elbow bent: far from singular
    reach = links.sum()
    center = [0.45 * reach, 0.25 * reach]
    radius = 0.1 * reach
    spec = task_space(links, gamma.tolist(), q0, center, radius, CASES.uniform(2, 6))
    result = blocksim.load(spec).run(solver=solver)
    w = 2 * np.pi / spec["blocks"]["planner"]["period"]
    angle = w * result.t + 0.7
    mu_d = np.stack([center[0] + radius * np.cos(angle), center[1] + radius * np.sin(angle)], -1)
    expected = (mu_d[0] - planar_fk(np.array(q0), links)) * np.exp(-np.outer(result.t, gamma))
    assert np.abs(mu_d - planar_fk(result["robot.q"], links) - expected).max() < tol


@pytest.mark.parametrize("links,method", [([0.5, 0.5, 0.5, 0.3], "pinv"), ([1.0, 0.4, 0.3], "pinv")])
def test_redundant_arms_with_pinv(links, method):
    links = np.array(links)
    q0 = np.full(len(links), 0.5)
    spec = task_space(links, 2.5, q0, [0.5 * links.sum(), 0.2], 0.1, 3.0, method)
    result = blocksim.load(spec).run()
    mu_d = result["planner.pos"]
    expected = (mu_d[0] - planar_fk(q0, links)) * np.exp(-2.5 * result.t)[:, None]
    assert np.abs(mu_d - planar_fk(result["robot.q"], links) - expected).max() < 1e-6


def joint_space(blocks, wires, n=3, t_final=4.0):
    return {"robots": {"arm": {"model": "planar", "links": [1.0] * n}},
            "simulation": {"t_final": t_final, "dt": 1e-3, "solver": "rk4"},
            "blocks": blocks, "wires": wires}


def test_joint_space_ff_fb_with_a_per_joint_lambda_on_a_quintic_path():
    lam = np.array([1.5, 3.0, 6.0])
    start, goal, q0 = np.array([0.1, -0.4, 0.9]), np.array([1.2, 0.3, -0.5]), np.zeros(3)
    spec = joint_space({
        "planner": {"type": "TrajectoryPlanner", "profile": "quintic", "start": start.tolist(),
                    "goal": goal.tolist(), "duration": 2.5},
        "error": {"type": "Sum", "signs": "+-"},
        "gain": {"type": "Gain", "gain": lam.tolist()},
        "command": {"type": "Sum", "signs": "++"},
        "robot": {"type": "RobotKinematics", "robot": "arm", "q0": q0.tolist()},
    }, ["planner.pos -> error.in1", "robot -> error.in2", "error -> gain",
        "planner.vel -> command.in1", "gain -> command.in2", "command -> robot"])
    result = blocksim.load(spec).run()
    expected = (start - q0) * np.exp(-np.outer(result.t, lam))
    assert np.abs(result["error.out"] - expected).max() < 1e-6


@pytest.mark.parametrize("kp", [0.7, 5.0])
def test_p_control_with_a_matrix_gain_lags_a_ramp(kp):
    v = np.array([0.3, -0.2, 0.05])
    gains = np.diag([kp, 2 * kp, 3 * kp])
    spec = joint_space({
        "planner": {"type": "TrajectoryPlanner", "profile": "line", "start": [0, 0, 0],
                    "goal": (100 * v).tolist(), "duration": 100.0},
        "error": {"type": "Sum", "signs": "+-"},
        "kp": {"type": "Gain", "gain": gains.tolist()},
        "robot": {"type": "RobotKinematics", "robot": "arm", "q0": [0, 0, 0]},
    }, ["planner.pos -> error.in1", "robot -> error.in2", "error -> kp", "kp -> robot"])
    result = blocksim.load(spec).run()
    k = np.diag(gains)
    expected = v / k * (1 - np.exp(-np.outer(result.t, k)))
    assert np.abs(result["error.out"] - expected).max() < 1e-6


@pytest.mark.parametrize("kp,ki", [(1.0, 0.16), (0.8, 4.0), (2.0, 1.0)])
def test_pi_control_on_a_ramp_with_other_gains(kp, ki):
    v = np.array([0.25, -0.15])
    spec = joint_space({
        "planner": {"type": "TrajectoryPlanner", "profile": "line", "start": [0.3, 0.3],
                    "goal": (0.3 + 50 * v).tolist(), "duration": 50.0},
        "error": {"type": "Sum", "signs": "+-"},
        "kp": {"type": "Gain", "gain": kp},
        "integral": {"type": "Integrator", "x0": [0.0, 0.0]},
        "ki": {"type": "Gain", "gain": ki},
        "command": {"type": "Sum", "signs": "++"},
        "robot": {"type": "RobotKinematics", "robot": "arm", "q0": [0.3, 0.3]},
    }, ["planner.pos -> error.in1", "robot -> error.in2", "error -> kp", "error -> integral",
        "integral -> ki", "kp -> command.in1", "ki -> command.in2", "command -> robot"], n=2)
    result = blocksim.load(spec).run()
    t = result.t
    r1, r2 = np.roots([1.0, kp, ki]).astype(complex)
    shape = t * np.exp(r1.real * t) if abs(r1 - r2) < 1e-9 else \
        ((np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)).real
    assert np.abs(result["error.out"] - v * shape[:, None]).max() < 1e-6


def test_open_loop_on_another_arm_and_path_keeps_its_offset():
    links = np.array([0.7, 0.9])
    q0 = np.array([0.4, 1.1])
    spec = task_space(links, 1.0, q0, [0.6, 0.7], 0.2, 4.0)
    spec["blocks"].pop("gamma"), spec["blocks"].pop("command")
    spec["wires"] = ["planner.pos -> error.in1", "fk -> error.in2", "planner.vel -> jinv.v",
                     "robot -> jinv.q", "jinv -> robot", "robot -> fk"]
    result = blocksim.load(spec).run()
    offset = result["planner.pos"][0] - planar_fk(q0, links)
    assert np.abs(result["error.out"] - offset).max() < 1e-6
