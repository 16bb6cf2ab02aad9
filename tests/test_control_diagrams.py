"""The shipped diagrams/control/ against the laws their comments state (closed forms and
scipy), run fused as in numpy; and their results as a DataFrame and in a notebook."""

import itertools
import sys

import numpy as np
import pytest
import scipy.signal as sg

import blocksim
from blocksim.framework.diagram import Diagram
from blocksim.present.notebook import diagram_svg, result_html
from blocksim.simulation.frames import to_pandas
from blocksim.simulation.result import Result
from conftest import ROOT
from test_draw import CHECKED, bbox, groups, overlap

CONTROL = ROOT / "diagrams" / "control"
DIAGRAMS = sorted(p.stem for p in CONTROL.glob("*.yaml"))


def hits(result, period):
    return np.arange(0, len(result.t), int(round(period / result.settings.dt)))


@pytest.mark.parametrize("name", DIAGRAMS)
def test_each_diagram_states_its_law_in_its_header(name):
    text = (CONTROL / f"{name}.yaml").read_text()
    header = text[:text.index("\ntitle:")].splitlines()
    assert len(header) >= 4 and all(line.startswith("#") for line in header)


def test_the_digital_pi_follows_its_recurrence_at_the_hits():
    """e_(k+1) = (1 - Kp T) e_k - Ki T I_k + v T, I_(k+1) = I_k + T e_k, e_0 = I_0 = 0."""
    result = blocksim.load(CONTROL / "joint_space_pi_digital.yaml").run()
    Kp, Ki, T, v = 4.0, 3.0, 0.05, np.array([0.2, -0.1])
    index = hits(result, T)
    e, integral, want = np.zeros(2), np.zeros(2), []
    for _ in index:
        want.append(e)
        e, integral = (1 - Kp * T) * e - Ki * T * integral + v * T, integral + T * e
    np.testing.assert_allclose(result["error.out"][index], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result["command.out"][index[:-1] + 20],
                                  result["command.out"][index[:-1]])  # held between hits
    assert np.abs(result["error.out"][-1]).max() < 1e-4  # the ramp's lag is gone


def test_the_digital_task_space_law_moves_the_arm_one_held_step_at_a_time():
    """q_(k+1) = q_k + T J^-1(q_k) (mu_d_dot(t_k) + Gamma (mu_d(t_k) - k(q_k))), exactly, and
    mu_tilde_(k+1) = (1 - Gamma T) mu_tilde_k + O(T^2)."""
    diagram = blocksim.load(CONTROL / "task_space_digital.yaml")
    result = diagram.run()
    Gamma, T, arm = 5.0, 0.01, diagram.robots["arm"]
    index = hits(result, T)
    q = result["robot.q"][index]
    pos, vel, _ = diagram.blocks["planner"].trajectory(result.t[index])
    error = pos - arm.task_value(q)
    np.testing.assert_allclose(result["error.out"][index], error, rtol=0, atol=1e-12)
    command = np.linalg.solve(arm.jacobian(q), (vel + Gamma * error)[..., None])[..., 0]
    np.testing.assert_allclose(q[1:], q[:-1] + T * command[:-1], rtol=0, atol=1e-12)
    assert np.abs(error[1:] - (1 - Gamma * T) * error[:-1]).max() < 4 * T ** 2
    assert np.abs(error[len(error) // 2:]).max() < 0.1 * T  # a lag of order T on the circle


def test_the_joint_with_actuator_lag_equals_its_closed_loop():
    """q = C G/(1 + C G) q_d, C the PID, G = 1/(s (tau s + 1))."""
    result = blocksim.load(CONTROL / "joint_lag_pid.yaml").run()
    tau, Kp, Ki, Kd, N = 0.2, 5.0, 4.0, 0.5, 20.0
    num_c = np.polyadd(np.polyadd(Kp * np.array([1.0, N, 0.0]), Ki * np.array([1.0, N])),
                       Kd * N * np.array([1.0, 0.0, 0.0]))
    den = np.polyadd(np.polymul([1.0, N, 0.0], [tau, 1.0, 0.0]), num_c)
    np.testing.assert_allclose(np.roots(den), [-15.99292156, -3.93522952 + 2.55318492j,
                                               -3.93522952 - 2.55318492j, -1.13661939], atol=1e-7)
    want = sg.lsim((num_c, den), np.ones_like(result.t), result.t)[1]
    np.testing.assert_allclose(result["joint.out"], want, rtol=0, atol=1e-9)
    assert abs(result["error.out"][-1]) < 1e-4


@pytest.mark.parametrize("name", DIAGRAMS)
def test_each_runs_fused_as_numpy(name):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(CONTROL / f"{name}.yaml")
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    for signal in numpy.names:
        np.testing.assert_allclose(fused[signal], numpy[signal], rtol=0, atol=1e-12, err_msg=signal)


# The results as a DataFrame, and in a notebook.

def test_to_pandas_has_the_csv_columns_indexed_by_t(tmp_path):
    pandas = pytest.importorskip("pandas")
    result = blocksim.load(CONTROL / "joint_lag_pid.yaml").run(t_final=0.5)
    frame = to_pandas(result)
    saved = pandas.read_csv(result.save(tmp_path) / "traces.csv", index_col="t")
    assert list(frame.columns) == list(saved.columns) and frame.index.name == "t"
    np.testing.assert_array_equal(frame.index, result.t)
    np.testing.assert_array_equal(frame.to_numpy(), saved.to_numpy())
    np.testing.assert_array_equal(frame["joint.out"], result["joint.out"])


def test_to_pandas_refuses_a_sweep_and_says_what_to_do():
    pytest.importorskip("pandas")
    result = blocksim.load(CONTROL / "joint_lag_pid.yaml").run(
        t_final=0.1, set={"Kp": np.array([1.0, 2.0])})
    with pytest.raises(ValueError, match="not of a sweep of 2 variants"):
        to_pandas(result)


def test_to_pandas_without_pandas_says_what_to_install(monkeypatch):
    result = blocksim.load(CONTROL / "joint_lag_pid.yaml").run(t_final=0.1)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"needs pandas: pip install 'blocksim\[pandas\]'"):
        to_pandas(result)


def test_a_notebook_shows_the_drawing_and_a_summary():
    diagram = blocksim.load(CONTROL / "joint_lag_pid.yaml")
    picture = diagram_svg(diagram)
    assert picture.startswith("<svg") and 'data-block="actuator"' in picture
    html = result_html(diagram.run(t_final=0.5))
    assert html.startswith("<p><b>A joint with actuator lag under PID control</b>: done, 501 "
                           "samples to t = 0.5 s (rk4, dt = 0.001 s)")
    assert html.count("<tr>") == 1 + 5 and "<code>pid.out</code>" in html


def test_the_methods():
    diagram = blocksim.load(CONTROL / "joint_lag_pid.yaml")
    result = diagram.run(t_final=0.1)
    assert diagram._repr_svg_() == diagram_svg(diagram)
    assert result._repr_html_() == result_html(result)
    pytest.importorskip("pandas")
    assert list(result.to_pandas().columns) == list(to_pandas(result).columns)


@pytest.mark.parametrize("name", DIAGRAMS)
def test_each_is_drawn_with_nothing_overlapping(name):
    found = groups(diagram_svg(blocksim.load(CONTROL / f"{name}.yaml")))
    checked = [g for g in found if g.get("class") in CHECKED]
    for a, b in itertools.combinations(checked, 2):
        assert not overlap(bbox(a), bbox(b)), (a.get("id"), b.get("id"))
    boxes = {g.get("data-block"): bbox(g) for g in found if g.get("class") == "block"}
    for text in (g for g in found if g.get("class") == "block-text"):
        inner, outer = bbox(text), boxes[text.get("data-block")]
        assert outer[0] <= inner[0] <= inner[2] <= outer[2], text.get("id")


def test_the_actuators_box_shows_its_transfer_function():
    found = groups(diagram_svg(blocksim.load(CONTROL / "joint_lag_pid.yaml")))
    texts = {g.get("data-block"): g.get("data-text") for g in found
             if g.get("class") == "block-text"}
    assert texts["actuator"] == "$\\dfrac{1}{0.2s + 1}$" and texts["pid"] == "PID"
