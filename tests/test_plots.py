"""Plots after a run: a PNG for every signal and Scope, the x-y path, the error norm and its
law (checked against the simulation), the laws recognised from the wiring, the animation."""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import blocksim
from blocksim.present.animate import animate, arms
from blocksim.cli import main
from blocksim.errors import DiagramError
from blocksim.analysis.laws import Law, comparisons, recognise
from conftest import LECTURE


def short_run(name, t_final=1.0):
    return blocksim.load(LECTURE / name).run(t_final=t_final, dt=2e-3)


def picture(path):
    """The PNG at path, decoded; it must not be one flat colour."""
    image = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert image.std() > 5, path
    return image


def test_every_signal_scope_path_and_error_norm_is_plotted(tmp_path):
    result = short_run("task_space_control.yaml")
    result.plot(out=tmp_path)
    expected = {f"{name}.png" for name in result.names} | {
        "scope.png", "fk.xy.png", "error.norm.png", "overview.png"}
    assert {p.name for p in tmp_path.iterdir()} == expected
    for name in expected:
        picture(tmp_path / name)


@pytest.mark.parametrize("name", [p.name for p in sorted(LECTURE.glob("*.yaml"))])
def test_each_lecture_diagram_gets_a_plot_per_signal_and_scope(tmp_path, name):
    result = short_run(name, t_final=0.4)
    result.plot(out=tmp_path)
    written = {p.name for p in tmp_path.iterdir()}
    assert {f"{s}.png" for s in result.names} <= written
    assert {f"{s}.png" for s in result.scopes} <= written
    assert "error.norm.png" in written


def test_plot_without_out_returns_one_figure_of_the_named_signals():
    result = short_run("joint_space_control.yaml", t_final=0.2)
    figure = result.plot(["planner.pos", "robot.q"])
    assert len(figure.axes) == 2
    assert figure.axes[1].get_title().startswith("robot.q")


def test_comparisons_are_the_error_sums_and_scopes():
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    assert comparisons(diagram) == [("error", "planner.pos", "fk.mu"),
                                    ("scope", "planner.pos", "fk.mu")]


@pytest.mark.parametrize("name,gain,space", [
    ("joint_space_control.yaml", 4.0, "joint"),
    ("task_space_control.yaml", 5.0, "task"),
    ("task_space_redundant_3r.yaml", 3.0, "task"),
    ("inverse_differential_kinematics.yaml", 0.0, "task"),
])
def test_laws_are_recognised_from_the_wiring(name, gain, space):
    (law,) = recognise(blocksim.load(LECTURE / name))
    assert (law.error, float(law.gain), law.space) == ("error.out", gain, space)


@pytest.mark.parametrize("name", ["joint_space_p.yaml", "joint_space_pi.yaml"])
def test_no_exponential_law_for_p_and_pi_on_a_ramp(name):
    assert recognise(blocksim.load(LECTURE / name)) == []


@pytest.mark.parametrize("name", ["joint_space_control.yaml", "task_space_control.yaml"])
def test_the_recognised_law_predicts_the_simulated_error(name):
    result = blocksim.load(LECTURE / name).run(t_final=2.0, dt=1e-3)
    (law,) = recognise(result.diagram)
    error = result["error.out"]
    assert np.abs(law.expected(result.t, error[0]) - error).max() < 1e-6


def test_a_matrix_gain_law_matches_its_diagonal():
    t, e0 = np.linspace(0, 2, 50), np.array([0.3, -0.2])
    diagonal = Law("e.out", np.array([2.0, 3.0]), "k", "joint").expected(t, e0)
    matrix = Law("e.out", np.diag([2.0, 3.0]), "k", "joint").expected(t, e0)
    np.testing.assert_allclose(matrix, diagonal, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(diagonal[:, 1], -0.2 * np.exp(-3 * t))


def test_a_law_is_not_claimed_when_the_gain_output_skips_the_feed_forward(write_diagram):
    path = write_diagram("""
robots: {arm: {model: planar, links: [1.0, 0.8]}}
blocks:
  planner: {type: TrajectoryPlanner, profile: setpoint, value: [0.5, 1.0]}
  error:   {type: Sum, signs: "+-"}
  gain:    {type: Gain, gain: 2}
  robot:   {type: RobotKinematics, robot: arm}
wires:
  - planner.pos -> error.in1
  - robot -> error.in2
  - error -> gain
  - gain -> robot
""")
    assert recognise(blocksim.load(path)) == []


def test_animation_shows_the_arm_frame_by_frame(tmp_path):
    result = short_run("task_space_control.yaml", t_final=1.0)
    (path,) = animate(result, tmp_path)
    assert path == tmp_path / "robot.gif"
    movie = Image.open(path)
    assert movie.n_frames == 120
    first = np.asarray(movie.convert("L"), dtype=float)
    movie.seek(movie.n_frames - 1)
    last = np.asarray(movie.convert("L"), dtype=float)
    assert first.std() > 5 and np.abs(first - last).mean() > 0.1


def test_animate_needs_a_planar_arm(write_diagram):
    path = write_diagram("""
blocks:
  clock: {type: Clock}
  scope: {type: Scope, n: 1}
wires:
  - clock -> scope.in1
""")
    with pytest.raises(DiagramError, match="--animate: the diagram has no planar arm to animate"):
        arms(blocksim.load(path))
    done = CliRunner().invoke(main, ["run", str(path), "--animate", "-o", str(path.parent / "out")])
    assert done.exit_code == 2
    assert not (path.parent / "out").exists()


def test_cli_run_writes_plots_animation_and_report(tmp_path):
    out = tmp_path / "run"
    done = CliRunner().invoke(main, ["run", str(LECTURE / "joint_space_control.yaml"), "-o", str(out),
                                     "--t-final", "0.5", "--animate", "--report"])
    assert done.exit_code == 0, done.output
    assert (out / "plots" / "robot.gif").exists() and (out / "report.html").exists()
    assert (out / "plots" / "scope.png").exists()
