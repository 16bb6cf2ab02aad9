"""The laws of the second-order schemes: computed torque's e'' + Kd e' + Kp e = 0 in closed
form, PD + gravity at rest; in the error-norm plots and the report, a Scope no error row."""

import re

import numpy as np
import pytest

import blocksim
from blocksim.analysis.laws import Law, recognise
from blocksim.present.figures import error_plots
from blocksim.present.report import _errors
from conftest import LECTURE

DYNAMICS = LECTURE.parent / "dynamics"


def test_the_second_order_closed_form_is_the_critically_damped_one():
    """Kd = 2 w, Kp = w^2: e = (e0 + (e0' + w e0) t) e^(-w t), per component."""
    w, e0, de0 = 5.0, np.array([0.4, -0.2]), np.array([1.0, 0.3])
    law = Law("error.out", np.array(w ** 2), "kp", "joint", 2, np.array(2 * w), "kd", "rate.out")
    t = np.linspace(0, 3, 31)
    closed = (e0 + np.multiply.outer(t, de0 + w * e0)) * np.exp(-w * t)[:, None]
    np.testing.assert_allclose(law.expected(t, e0, de0), closed, rtol=0, atol=1e-13)


def test_computed_torque_follows_its_law():
    diagram = blocksim.load(DYNAMICS / "computed_torque.yaml", {"Kd": 3.0})  # underdamped
    law, = recognise(diagram)
    assert (law.error, law.order, law.gain_block, law.damping_block, law.rate) == (
        "error.out", 2, "kp", "kd", "rate.out")
    assert law.formula == "e'' + Kd e' + Kp e = 0"
    result = diagram.run(t_final=2.0)
    np.testing.assert_allclose(law.predicted(result), result["error.out"], rtol=0, atol=1e-10)


def test_pd_gravity_comes_to_rest():
    diagram = blocksim.load(DYNAMICS / "pd_gravity.yaml")
    law, = recognise(diagram)
    assert (law.order, law.gain_block, law.damping_block, law.formula) == (
        0, "kp", "kd", "e -> 0 at rest (PD + gravity)")
    result = diagram.run()
    assert law.predicted(result) is None
    final = np.linalg.norm(result["error.out"][-1])
    assert final < 1e-3
    rows = re.findall(r"<tr><td[^>]*>(.*?)</td>.*?<td[^>]*>([^<]*)</td></tr>", _errors(result))
    assert rows == [("|target.pos - robot.q| (error)",
                     f"final |e| = {final:.3e} (e -&gt; 0 at rest (PD + gravity), Kp = 60, "
                     "Kd = 15)")]


def test_the_error_plot_and_the_report_give_computed_torques_law_and_no_scope_row():
    result = blocksim.load(DYNAMICS / "computed_torque.yaml").run(t_final=1.0)
    plot = next(p for p in error_plots(result, 1) if p.id == "error-error")
    assert plot.title == ("error: |planner.pos - robot.q|, law e'' + Kd e' + Kp e = 0, "
                          "Kp = 25, Kd = 10")
    expected = np.linalg.norm(recognise(result.diagram)[0].predicted(result), axis=1)
    np.testing.assert_allclose(plot.traces[1].y, expected, rtol=1e-12)
    table = _errors(result)
    assert "(scope)" not in table and "(error)" in table
    assert "e&#x27;&#x27; + Kd e&#x27; + Kp e = 0, Kp = 25, Kd = 10" in table


@pytest.mark.parametrize("name", ["kinematic_control_dynamic_arm", "task_space_inverse_dynamics"])
def test_schemes_that_are_neither_get_no_second_order_law(name):
    assert all(law.order == 1 for law in recognise(blocksim.load(DYNAMICS / f"{name}.yaml")))
