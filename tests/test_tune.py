"""Tuning: metrics against closed forms, objectives and constraints, and `tune` finding the
optimum of the lecture's laws (SPEC 9)."""

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import blocksim
from blocksim.analysis import metrics
from blocksim.analysis.metrics import Constraint, Objective
from blocksim.cli import main
from blocksim.errors import DiagramError
from conftest import LECTURE, ROOT

JOINT = LECTURE / "joint_space_control.yaml"
TASK = LECTURE / "task_space_control.yaml"
RHO = 1 / 16
OBJECTIVE = f"ise(error.out) + {RHO} * ise(gain.out)"


def test_the_integral_metrics_of_a_decaying_exponential():
    t = np.linspace(0, 10, 100001)
    trace = np.exp(-2 * t)[:, None] * np.array([1.0, -3.0])  # (samples, 2)
    end = np.exp(-20)  # at t = 10; the trapezoids' error is (2 k dt)^2 / 12 for e^-kt
    assert metrics.ise(t, trace) == pytest.approx(10 * (1 - end ** 2) / 4, rel=2e-8)
    assert metrics.iae(t, trace) == pytest.approx(4 * (1 - end) / 2, rel=1e-8)
    assert metrics.itae(t, trace) == pytest.approx(4 * (1 / 4 - end * (10 / 2 + 1 / 4)),
                                                   rel=1e-8)
    assert metrics.max_abs(t, trace) == 3.0
    assert metrics.final_abs(t, trace) == pytest.approx(3 * np.exp(-20))


def test_overshoot_and_settling_time_of_a_damped_step():
    t = np.linspace(0, 20, 200001)
    y = 1 - np.exp(-t) * np.cos(np.pi * t)  # its first peak where tan(pi t) = -1/pi
    phase = np.arctan(1 / np.pi)
    peak = np.exp(-(1 - phase / np.pi)) * np.cos(phase)
    assert metrics.overshoot(t, y, 0, 1.0) == pytest.approx(peak, rel=1e-6)  # sampled peak
    assert metrics.overshoot(t, 1 - np.exp(-t), 0, 1.0) == 0.0
    tol = 0.01  # |e^-t cos(pi t)| <= tol from the last extremum above it on
    settled = metrics.settling_time(t, y - 1, 0, tol)
    assert np.all(np.abs(y[t >= settled] - 1) <= tol)
    assert np.abs(y[t < settled][-1] - 1) > tol
    assert metrics.settling_time(t, y, 0, tol) == np.inf  # y ends at 1, outside +-0.01


def test_metrics_keep_the_batch_axes():
    t = np.linspace(0, 5, 5001)
    rates = np.array([1.0, 2.0, 4.0])
    trace = np.exp(-np.outer(t, rates))[..., None]  # (samples, 3 variants, 1)
    batched = metrics.ise(t, trace, 1)
    np.testing.assert_allclose(batched, (1 - np.exp(-10 * rates)) / (2 * rates), rtol=1e-5)
    np.testing.assert_allclose(batched, [metrics.ise(t, trace[:, j]) for j in range(3)],
                               rtol=1e-14)


def test_an_objective_is_evaluated_per_variant():
    t = np.linspace(0, 5, 5001)
    e = np.exp(-4 * t)[:, None, None] * np.ones((1, 2, 2))
    value = Objective("sqrt(ise(e.out)) + 2 * max_abs(g.out)", ["e.out", "g.out"])(
        t, {"e.out": e, "g.out": 3 * e}, 1)
    np.testing.assert_allclose(value, np.sqrt(2 / 8) + 6, rtol=1e-6)


@pytest.mark.parametrize("text, message", [
    ("ise(error)", "--minimize 'ise(error)': the first argument of ise() must be a signal "
                   "BLOCK.PORT, not 'error'"),
    ("ise(eror.out)", "--minimize 'ise(eror.out)': the diagram has no signal 'eror.out'"),
    ("2 + 1", "--minimize '2 + 1': it measures no signal"),
    ("ise(error.out) + gain.out", "--minimize 'ise(error.out) + gain.out': the signal "
                                  "'gain.out' must be inside a metric, e.g. ise(gain.out)"),
    ("ise(error.out, 2)", "--minimize 'ise(error.out, 2)': ise() takes a signal"),
    ("ise(error.out) < 1", "--minimize 'ise(error.out) < 1': a comparison is allowed only in a "
                           "constraint"),
    ("__import__('os')", "--minimize '__import__('os')': name '__import__' is not allowed"),
])
def test_a_wrong_objective_is_one_clear_error(text, message):
    with pytest.raises(DiagramError) as error:
        Objective(text, ["error.out", "gain.out"])
    assert error.value.message.startswith(message)


def test_a_constraint_measures_how_far_each_variant_is_outside():
    t = np.linspace(0, 1, 11)
    trace = np.stack([np.full(11, 1.0), np.full(11, 3.0)], axis=1)  # two variants
    below = Constraint("max_abs(x.out) <= 2", ["x.out"])
    above = Constraint("max_abs(x.out) >= 2", ["x.out"])
    np.testing.assert_array_equal(below.violation(t, {"x.out": trace}, 1), [0.0, 1.0])
    np.testing.assert_array_equal(above.violation(t, {"x.out": trace}, 1), [1.0, 0.0])
    with pytest.raises(DiagramError, match="expected METRIC <= VALUE or METRIC >= VALUE"):
        Constraint("max_abs(x.out) == 2", ["x.out"])


def _closed_form(lam, t_final):
    """ise(q_tilde) + rho ise(lambda q_tilde) of q_tilde = q_tilde(0) e^(-lambda t)."""
    return (1 + RHO * lam ** 2) * (1 - np.exp(-2 * lam * t_final)) / (2 * lam)


def test_the_population_method_finds_the_joint_space_optimum_in_15_generations():
    diagram = blocksim.load(JOINT)
    tuned = diagram.tune({"lambda": (0.5, 20)}, OBJECTIVE, method="population", max_evals=15)
    assert tuned["method"] == "population" and tuned["runs"] <= 15
    assert tuned["best"]["lambda"] == pytest.approx(1 / np.sqrt(RHO), rel=1e-4)
    q0 = diagram.run(t_final=0.01)["error.out"][0]  # q_tilde(0) = q_d(0) - q0
    assert tuned["objective"] == pytest.approx(q0 @ q0 * _closed_form(4.0, 5.0), rel=1e-5)
    assert len(tuned["history"]) == tuned["variants"]


def test_the_task_space_law_has_the_same_optimum_in_gamma():
    tuned = blocksim.load(TASK).tune(["Gamma=0.5:20"], "ise(error.out) + 0.0625 * ise(gamma.out)",
                                     method="population", max_evals=15, t_final=3.0)
    assert tuned["best"]["Gamma"] == pytest.approx(4.0, rel=1e-4)


def test_a_constraint_keeps_the_tuned_point_feasible():
    """Minimising ise(error) alone wants lambda at its bound; max_abs(gain.out) <= 2 caps it
    where lambda |q_tilde(0)|_max = 2."""
    diagram = blocksim.load(JOINT)
    largest = np.abs(diagram.run(t_final=0.01)["error.out"][0]).max()
    tuned = diagram.tune(["lambda=0.5:20"], "ise(error.out)", ["max_abs(gain.out) <= 2"],
                         method="population", max_evals=15)
    assert tuned["violation"] == 0
    assert tuned["best"]["lambda"] == pytest.approx(2 / largest, rel=1e-3)
    assert tuned["best"]["lambda"] <= 2 / largest


def test_the_gradient_method_finds_the_joint_space_optimum_in_30_runs():
    tuned = blocksim.load(JOINT).tune({"lambda": (0.5, 20)}, OBJECTIVE, method="gradient")
    assert tuned["method"] == "gradient" and tuned["runs"] <= 30
    assert tuned["best"]["lambda"] == pytest.approx(1 / np.sqrt(RHO), rel=1e-4)
    assert tuned["variants"] == tuned["runs"] == len(tuned["history"])


def test_the_gradient_method_under_a_constraint():
    diagram = blocksim.load(JOINT)
    largest = np.abs(diagram.run(t_final=0.01)["error.out"][0]).max()
    tuned = diagram.tune(["lambda=0.5:20"], "ise(error.out)", ["max_abs(gain.out) <= 2"],
                         method="gradient")
    assert tuned["violation"] == 0 and tuned["runs"] <= 30
    assert tuned["best"]["lambda"] == pytest.approx(2 / largest, rel=1e-6)


@pytest.mark.parametrize("objective, constraints, method", [
    (OBJECTIVE, [], "gradient"),
    ("itae(error.out) + final_abs(gain.out)", ["iae(gain.out) <= 3"], "gradient"),
    ("max_abs(error.out)", [], "population"),                    # a maximum over time: kinks
    ("ise(error.out)", ["settling_time(error.out, 0.01) <= 1"], "population"),
])
def test_auto_picks_the_gradient_where_every_metric_is_smooth(objective, constraints, method):
    from blocksim.analysis.tune import Problem, choose, varied
    diagram = blocksim.load(JOINT)
    names = [s.name for s in diagram.signals]
    problem = Problem(diagram, varied(diagram, ["lambda=1:5"]), Objective(objective, names),
                      [Constraint(c, names) for c in constraints])
    assert choose("auto", problem) == method


def test_pid_under_an_overshoot_constraint_lands_on_the_best_of_a_dense_grid():
    """itae of the lagged joint's PID under 5 % overshoot, over Kp and Kd: the population's
    best is within 1 % of the best feasible point of a 60 x 60 grid run as one sweep."""
    diagram = blocksim.load(ROOT / "diagrams" / "control" / "joint_lag_pid.yaml")
    settings = {"t_final": 6.0, "dt": 2e-3}
    objective, constraint = "itae(error.out)", "overshoot(joint.out, 1) <= 0.05"
    tuned = diagram.tune({"Kp": (1, 20), "Kd": (0, 3)}, objective, [constraint],
                         method="population", **settings)
    kp, kd = (a.ravel() for a in np.meshgrid(np.linspace(1, 20, 60), np.linspace(0, 3, 60),
                                            indexing="ij"))
    names = ["error.out", "joint.out"]
    grid = diagram.run(set={"Kp": kp, "Kd": kd}, signals=names, **settings)
    traces = {name: grid[name] for name in names}
    values = Objective(objective, names)(grid.t, traces, 1)
    feasible = Constraint(constraint, names).violation(grid.t, traces, 1) == 0
    assert tuned["violation"] == 0
    assert tuned["objective"] <= 1.01 * values[feasible].min()


def test_blocksim_tune_writes_tune_json_the_plot_and_tuned_yaml(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["tune", str(JOINT), "--vary", "lambda=0.5:20",
                                       "--minimize", OBJECTIVE, "--method", "population",
                                       "--max-evals", "6", "-o", str(out)])
    assert result.exit_code == 0, result.output
    tuned = json.loads((out / "tune.json").read_text())
    assert set(tuned) >= {"best", "objective", "runs", "history"} and tuned["runs"] == 6
    lam = tuned["best"]["lambda"]
    assert f"lambda = {lam:.10g}" in result.output and "6 runs" in result.output
    assert (out / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = JOINT.read_text().splitlines()
    after = (out / "tuned.yaml").read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(before) == len(after) and changed == [("  lambda: 4.0", f"  lambda: {lam!r}")]
    assert blocksim.load(out / "tuned.yaml").parameters["lambda"] == lam


def test_tuned_yaml_writes_a_block_parameter_in_a_flow_mapping(tmp_path):
    from blocksim.files.rewrite import rewritten
    diagram = blocksim.load(JOINT, {"gain.gain": 3.0})
    text = rewritten(diagram.spec, {"gain.gain": 2.5})
    line = next(l for l in text.splitlines() if l.startswith("  gain:"))
    assert line == "  gain:    {type: Gain, gain: 2.5}"
    assert yaml.safe_load(text)["blocks"]["gain"]["gain"] == 2.5


@pytest.mark.parametrize("args, message", [
    (["--vary", "lambda=5"], "error: --vary 'lambda=5': expected NAME=LO:HI"),
    (["--vary", "lambda=5:1"], "error: --vary lambda=5:1: LO must be less than HI (5 >= 1)"),
    (["--vary", "lamda=1:5"], "error: " + str(JOINT) + ": sweep 'lamda': the diagram has no "
                              "parameter 'lamda'"),
    (["--vary", "robot.q0=0:1"], "error: --vary robot.q0: 'robot.q0' is not a number; only a "
                                 "number can be tuned"),
    (["--vary", "lambda=1:5", "--method", "gradient", "--subject-to",
      "settling_time(error.out, 0.01) <= 1"],
     "error: --method gradient: settling_time() has no derivative"),
])
def test_a_wrong_tune_command_is_exit_2_with_one_line(args, message, tmp_path):
    result = CliRunner().invoke(main, ["tune", str(JOINT), "--minimize", OBJECTIVE, *args,
                                       "-o", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert result.output.startswith(message), result.output
