"""Plots after a run: a PNG for every signal and Scope, the x-y path, the error norm and its
law (checked against the simulation), the laws recognised from the wiring, the animation."""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import blocksim
from blocksim.present import painting, plotting
from blocksim.present.animate import animate, arms
from blocksim.present.notation import Notation
from blocksim import cli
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


def png_rms(first, second) -> float:
    """The root mean square of two PNGs' pixel differences, 0 to 255, as matplotlib's
    image comparison reckons it."""
    from matplotlib.testing.compare import calculate_rms
    a, b = (np.asarray(Image.open(path).convert("RGB"), dtype=np.int16) for path in (first, second))
    assert a.shape == b.shape
    return calculate_rms(a, b)


class Plain(plotting.Canvas):
    """The PNGs drawn the plain way, as before any of the speed work: a new figure for each,
    written by matplotlib's savefig."""

    def reused(self, figsize):
        fig, axes = self.figure(figsize)
        plotting._fit(fig)
        return fig, axes

    def save(self, fig, path):
        fig.savefig(path, format="png", dpi=plotting.DPI)


def test_every_png_is_the_plain_drawing_of_every_sample(tmp_path, monkeypatch):
    result = blocksim.load(LECTURE / "task_space_control.yaml").run()  # 10,001 samples
    result.plot(out=tmp_path / "fast")  # warmed, forked where it can be, one figure reused
    monkeypatch.setattr(plotting, "_thinned", lambda t, y, columns: (t, y))
    (tmp_path / "plain").mkdir()
    with plotting._style():
        for draw, args in plotting._work(result, None, tmp_path / "plain"):
            draw(Plain(), *args)
    names = sorted(p.name for p in (tmp_path / "plain").iterdir())
    assert len(names) == 13 and names == sorted(p.name for p in (tmp_path / "fast").iterdir())
    differences = {name: png_rms(tmp_path / "plain" / name, tmp_path / "fast" / name)
                   for name in names}
    assert max(differences.values()) < 1.0, differences  # the thinned lines' antialiasing
    assert differences["fk.xy.png"] == 0.0  # not thinned: the same pixels
    assert Image.open(tmp_path / "fast" / "overview.png").mode == "RGB"  # no alpha to encode


def legend_boxes(result, monkeypatch=None) -> list:
    """Where each signal's legend stands, drawn at the size of a signal's PNG and of an
    overview's panel."""
    boxes = []
    with plotting._style():
        for name in result.names:
            for size in ((7, 3.2), (4.5, 2.6)):
                fig, axes = plotting.Canvas().figure(size)
                plotting._fit(fig)
                plotting._draw(axes, result, name)
                fig.canvas.draw()
                boxes.append(axes.get_legend().get_window_extent().bounds)
    return boxes


def test_the_legend_stands_where_every_sample_s_line_puts_it(monkeypatch):
    result = blocksim.load(LECTURE / "task_space_control.yaml").run()
    thinned = legend_boxes(result)
    monkeypatch.setattr(plotting, "_thinned", lambda t, y, columns: (t, y))
    assert thinned == legend_boxes(result)


def test_a_trace_is_thinned_to_each_column_s_extremes_in_order():
    t = np.linspace(0.0, 1.0, 10_001)
    y = np.sin(40 * t) + np.where(np.arange(t.size) == 4321, 5.0, 0.0)  # one spike
    kept_t, kept_y = plotting._thinned(t, y, 100)
    assert len(kept_t) <= 2 * 100 + 2 and np.all(np.diff(kept_t) > 0)
    assert kept_t[0] == t[0] and kept_t[-1] == t[-1]
    size = int(np.ceil(t.size / 100))
    for start in range(0, t.size - size + 1, size):
        run = slice(start, start + size)
        inside = (kept_t >= t[run][0]) & (kept_t <= t[run][-1])
        assert kept_y[inside].min() == y[run].min() and kept_y[inside].max() == y[run].max()
    short = t[:400]
    assert plotting._thinned(short, y[:400], 100)[0] is short  # short: every sample


def test_the_reused_figure_draws_what_a_new_one_draws(tmp_path):
    result = short_run("task_space_control.yaml")
    notation = Notation(result.diagram)
    reused = plotting.Canvas()
    for name in ("planner.acc", "fk.mu", "robot.q"):  # a legend, other limits, then robot.q
        plotting._signal(reused, result, notation, name, tmp_path / "reused.png")
    plotting._signal(plotting.Canvas(), result, notation, "robot.q", tmp_path / "new.png")
    assert png_rms(tmp_path / "reused.png", tmp_path / "new.png") == 0.0


def test_the_forked_drawing_draws_what_one_process_draws(tmp_path, monkeypatch):
    result = short_run("task_space_control.yaml")
    result.plot(out=tmp_path / "forked")
    monkeypatch.setattr(painting.os, "cpu_count", lambda: 1)
    result.plot(out=tmp_path / "here")
    assert_same_pictures(tmp_path / "here", tmp_path / "forked")


def test_a_failure_in_the_drawing_process_is_raised_by_wait(tmp_path, monkeypatch):
    result = short_run("joint_space_control.yaml", t_final=0.2)

    def full(canvas, *args):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(plotting, "_norm", full)
    forked = painting._can_fork()  # not where the process has threads (an earlier test's)
    drawing = painting.start(result, tmp_path)
    assert (drawing.process is not None) == forked  # drawn apart: the error crosses from there
    with pytest.raises(OSError, match="No space left on device"):
        drawing.wait()


def test_the_painter_forked_before_the_run_draws_what_one_process_draws(tmp_path, monkeypatch):
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    painter = painting.Painter(diagram)  # forked here, before the run, as `blocksim run` does
    result = diagram.run(t_final=1.0, dt=2e-3)
    painter.draw(result, tmp_path / "early").wait()
    monkeypatch.setattr(painting.os, "cpu_count", lambda: 1)
    result.plot(out=tmp_path / "here")
    assert_same_pictures(tmp_path / "here", tmp_path / "early")


def test_a_painter_forked_before_the_file_is_read_draws_the_run_s_own_diagram(tmp_path,
                                                                              monkeypatch):
    painter = painting.Painter(builder=cli._builder)  # as `blocksim run` forks it: first
    diagram = blocksim.load(LECTURE / "task_space_control.yaml", {"Gamma": 2.0})
    result = diagram.run(t_final=1.0, dt=2e-3)
    painter.draw(result, tmp_path / "early").wait()  # built there from the spec, Gamma = 2
    monkeypatch.setattr(painting.os, "cpu_count", lambda: 1)
    result.plot(out=tmp_path / "here")
    assert_same_pictures(tmp_path / "here", tmp_path / "early")


def assert_same_pictures(one, other) -> None:
    """The same PNG files in both folders, pixel for pixel."""
    names = sorted(p.name for p in one.iterdir())
    assert names == sorted(p.name for p in other.iterdir())
    for name in names:
        assert png_rms(one / name, other / name) == 0.0, name


def test_a_painter_handed_nothing_ends_when_cancelled():
    painter = painting.Painter(blocksim.load(LECTURE / "task_space_control.yaml"))
    process = painter.process
    painter.cancel()
    assert painter.process is None and (process is None or process.exitcode is not None)
    painter.cancel()  # twice is once


def test_a_run_refused_after_the_painter_forked_leaves_no_process(tmp_path):
    import multiprocessing
    result = CliRunner().invoke(main, ["run", str(LECTURE / "task_space_control.yaml"), "-o",
                                       str(tmp_path), "--solver", "rk5"])
    assert result.exit_code == 2 and "rk5" in result.output
    assert not (tmp_path / "plots").exists()
    assert multiprocessing.active_children() == []


def test_a_diagram_refused_as_it_is_read_leaves_no_painter(tmp_path):
    import multiprocessing
    bad = tmp_path / "bad.yaml"
    bad.write_text("blocks:\n  a: {type: Nope}\n")
    result = CliRunner().invoke(main, ["run", str(bad), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert result.output == (f"error: {bad}:2: block 'a': unknown block type 'Nope'; "
                             "did you mean 'Scope'?\n")
    assert multiprocessing.active_children() == [] and not (tmp_path / "out").exists()
