"""The diagrams of diagrams/dynamics/ against the laws their header comments state.

Computed torque (joint and task space) makes the error obey e'' + Kd e' + Kp e = 0, which is
solved here in closed form, critically damped and underdamped; PD with gravity compensation
settles at its setpoint with V = 1/2 qdot' M qdot + 1/2 e' Kp e never growing; the kinematic
controller on a dynamic arm approaches the lecture's e' = -Gamma e as its velocity loop
quickens. Each sweep runs its variants in one batched pass.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from PIL import Image

import blocksim
from blocksim.cli import main
from blocksim.present.animate import animate

DYNAMICS = ROOT / "diagrams" / "dynamics"


def run(name, **kw):
    return blocksim.load(DYNAMICS / name).run(**kw)


def second_order(t, e0, de0, Kp, Kd):
    """e(t) of e'' + Kd e' + Kp e = 0 from e(0) = e0, e'(0) = de0 (per component)."""
    w, zeta = np.sqrt(Kp), Kd / (2 * np.sqrt(Kp))
    t = t[:, None]
    if np.isclose(zeta, 1.0, rtol=1e-12):
        return (e0 + (de0 + w * e0) * t) * np.exp(-w * t)
    wd = w * np.sqrt(1 - zeta ** 2)
    return np.exp(-zeta * w * t) * (e0 * np.cos(wd * t) + (de0 + zeta * w * e0) / wd * np.sin(wd * t))


def test_every_dynamics_diagram_validates_and_states_its_law():
    files = sorted(DYNAMICS.glob("*.yaml"))
    assert len(files) == 5
    for path in files:
        result = CliRunner().invoke(main, ["validate", str(path)])
        assert result.exit_code == 0, result.output
        header = path.read_text().splitlines()[:4]
        assert header[0].startswith("# ") and any("=" in line for line in header), path.name


GAINS = {"critically damped": 10.0, "underdamped": 3.0}   # Kd, with Kp = 25


@pytest.mark.parametrize("name, t_final", [("computed_torque.yaml", 3.0),
                                           ("computed_torque_puma560.yaml", 1.5)],
                         ids=["planar 2R", "puma560"])
def test_computed_torque_follows_its_closed_form(name, t_final):
    result = run(name, t_final=t_final, set={"Kd": np.array(list(GAINS.values()))})
    for k, (case, Kd) in enumerate(GAINS.items()):
        e = result["planner.pos"][:, k] - result["robot.q"][:, k]      # every signal has the
        de = result["planner.vel"][:, k] - result["robot.qdot"][:, k]  # sweep's batch axis
        assert np.abs(e[0]).max() > 0.2                                  # it starts off the path
        expected = second_order(result.t, e[0], de[0], 25.0, Kd)
        assert np.abs(e - expected).max() < 1e-8, case


@pytest.fixture(scope="module")
def task_space():
    return run("task_space_inverse_dynamics.yaml", t_final=2.0, set={"Kd": np.array([12.0, 5.0])})


def test_task_space_inverse_dynamics_follows_its_closed_form(task_space):
    for k, Kd in enumerate((12.0, 5.0)):
        e = task_space["planner.pos"][:, k] - task_space["fk.mu"][:, k]
        de = task_space["planner.vel"][:, k] - task_space["velocity.out"][:, k]
        expected = second_order(task_space.t, e[0], de[0], 36.0, Kd)
        assert np.abs(e[0]).max() > 0.2 and np.abs(e - expected).max() < 1e-8


def test_pd_with_gravity_compensation_settles_at_its_setpoint():
    result = run("pd_gravity.yaml", dt=0.004)
    arm = result.diagram.blocks["robot"].robot
    q, qd = result["robot.q"], result["robot.qdot"]
    e = result["target.pos"] - q
    assert np.abs(e[0]).max() > 1.0
    assert np.abs(e[-1]).max() < 1e-5 and np.abs(qd[-1]).max() < 1e-5
    V = arm.kinetic_energy(q, qd) + 0.5 * 60.0 * (e * e).sum(axis=1)  # Kp = 60
    assert np.diff(V).max() < 1e-9 * V[0]                               # V' = -qdot' Kd qdot <= 0


def test_kinematic_control_of_a_dynamic_arm_nears_the_lecture_law_as_its_loop_quickens():
    result = run("kinematic_control_dynamic_arm.yaml", t_final=3.0, dt=0.002,
                 set={"Kv": np.array([25.0, 100.0])})
    e = result["planner.pos"] - result["fk.mu"]                          # (samples, 2 loops, 2)
    law = e[0] * np.exp(-5.0 * result.t)[:, None, None]                  # e(0) e^(-Gamma t)
    off = np.abs(e - law).max(axis=(0, 2))
    assert off[1] < 0.4 * off[0] and off[1] < 0.03
    assert np.linalg.norm(e[-1], axis=-1).max() < 0.01                   # it tracks the circle


def test_the_animation_draws_a_spatial_arm_in_3d(tmp_path):
    result = run("computed_torque_puma560.yaml", t_final=0.5, dt=0.01)
    (path,) = animate(result, tmp_path)
    movie = Image.open(path)
    assert path.name == "robot.gif" and movie.n_frames == 51
    first = np.asarray(movie.convert("L"), dtype=float)
    movie.seek(movie.n_frames - 1)
    assert np.abs(first - np.asarray(movie.convert("L"), dtype=float)).mean() > 0.1
