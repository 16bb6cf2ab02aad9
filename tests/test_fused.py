"""The fused mode (blocksim.fused): the same traces as the numpy loop, to rounding, for every
lecture diagram and for sweeps; failures, interrupts and unfusable blocks as the numpy loop
reports them; and generated code that holds nothing of the diagram file."""

import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.backends import fused, modules
from blocksim.cli import main
from blocksim.errors import DiagramError, Interrupted, SimulationError
from blocksim.files.batch import prepare
from conftest import LECTURE, ROOT
from test_batch import MATRIX


TASK = LECTURE / "task_space_control.yaml"
SHORT = {"t_final": 0.5}


def assert_same_traces(a, b, tolerance=1e-12):
    """Every signal of a fused run and of a numpy run equal to `tolerance` relative to its
    largest value; the first came from the compiled loop (a failed fused step would have run
    in numpy, and the comparison would prove nothing)."""
    assert a.fused and not b.fused
    assert a.names == b.names
    np.testing.assert_array_equal(a.t, b.t)
    for name in a.names:
        assert a[name].shape == b[name].shape, name
        scale = max(1.0, float(np.abs(b[name]).max()))
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=tolerance * scale, err_msg=name)


@pytest.mark.parametrize("name", sorted(p.stem for p in LECTURE.glob("*.yaml")))
def test_every_lecture_diagram_runs_fused_as_the_numpy_loop_does(name):
    diagram = blocksim.load(LECTURE / f"{name}.yaml")
    assert_same_traces(diagram.run(fused=True), diagram.run(engine="numpy"))


def test_fused_task_space_control_follows_the_lectures_law():
    result = blocksim.load(TASK).run(fused=True)
    error = result["error.out"]  # mu_tilde(t) = mu_tilde(0) e^(-Gamma t), Gamma = 5
    assert np.abs(error - error[0] * np.exp(-5.0 * result.t)[:, None]).max() < 1e-9


@pytest.mark.parametrize("settings", [{"solver": "euler"}, {"log_every": 7},
                                      {"t_final": 0.2505, "dt": 0.001}])
def test_other_solver_sampling_and_a_short_last_step(settings):
    diagram = blocksim.load(TASK)
    assert_same_traces(diagram.run(fused=True, **settings), diagram.run(engine="numpy", **settings))


def test_some_signals_kept_only():
    diagram = blocksim.load(TASK)
    kept = ["planner.pos", "jinv.qdot"]
    assert_same_traces(diagram.run(fused=True, signals=kept, **SHORT),
                       diagram.run(signals=kept, engine="numpy", **SHORT))


@pytest.mark.parametrize("sweep", [
    {"gamma.gain": np.linspace(1.0, 20.0, 9)},
    {"robot.q0": np.array([[0.3, 1.2], [0.5, 1.0], [-0.2, 1.6]])},
    {"Gamma": np.array([2.0, 8.0])[:, None], "robot.q0": np.array([[0.3, 1.2], [0.5, 1.0]])[None]},
])
def test_a_fused_sweep_equals_the_numpy_sweep(sweep):
    diagram = blocksim.load(TASK)
    assert_same_traces(diagram.run(set=sweep, fused=True, **SHORT),
                       diagram.run(set=sweep, engine="numpy", **SHORT))


def test_a_swept_matrix_gain_fused(write_diagram):
    diagram = blocksim.load(write_diagram(MATRIX))  # dx/dt = K x
    gains = np.array([[[-1.0, 0.5], [-0.5, -2.0]], [[-3.0, 1.0], [0.0, -0.5]]])
    result = diagram.run(set={"k.gain": gains}, fused=True)
    from scipy.linalg import expm  # x(t) = e^(K t) x0, independently of blocksim
    for i, gain in enumerate(gains):
        np.testing.assert_allclose(result["x.out"][-1, i], expm(gain * 0.5) @ [1.0, -0.5],
                                   atol=1e-10)


SINGULAR = """
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 3.0, dt: 0.001, solver: rk4}
blocks:
  speed: {type: Constant, value: [0.0, -1.0]}
  robot: {type: RobotKinematics, robot: arm, q0: [0.3, 1.5]}
  push:  {type: Constant, value: [1.0, 0.0]}
  jinv:  {type: JacobianInverse, robot: arm}
  x:     {type: Integrator, x0: [0.0, 0.0]}
wires: [speed -> robot, robot -> jinv.q, push -> jinv.v, jinv -> x]
"""


def test_a_failing_run_reports_as_the_numpy_loop_does(write_diagram):
    # q2 = 1.5 - t reaches 0 at t = 1.5 s, where J^-1 on the loop's path is singular. (Not a
    # feedback through J^-1 near a singularity, as near_singularity_inverse.yaml: that path is
    # chaotic, and where it trips depends on the rounding of either engine.)
    diagram = blocksim.load(write_diagram(SINGULAR))
    errors = []
    for mode in (True, False):
        with pytest.raises(SimulationError) as caught:
            diagram.run(engine="fused" if mode else "numpy")
        errors.append(caught.value)
    assert str(errors[0]) == str(errors[1])
    assert "block 'jinv' (JacobianInverse): J(q) is singular" in str(errors[0])
    first, second = errors[0].partial, errors[1].partial  # both from the numpy loop
    assert not first.fused and first.names == second.names and len(first.t) > 1000
    for name in first.names:
        np.testing.assert_array_equal(first[name], second[name])


def disturbed(write_diagram, block: str, *wires: str):
    """TASK with `block` (a YAML mapping) as a third term of the command, named dist."""
    text = TASK.read_text().replace('signs: "++"}', 'signs: "+++"}').replace(
        "  scope:", f"  dist:    {block}\n  scope:")
    return blocksim.load(write_diagram(text + "".join(f"  - {wire}\n" for wire in (
        "dist -> command.in3", *wires))))


def test_a_block_without_a_fused_form_is_named_with_its_line(write_diagram):
    diagram = disturbed(write_diagram, '{type: Function, inputs: [e], expr: "0.0 * floor(e)"}',
                        "error -> dist.e")  # floor: no scalar form
    line = next(i for i, text in enumerate(diagram.spec.text.splitlines(), 1)
                if text.strip().startswith("dist:"))
    with pytest.raises(DiagramError) as caught:
        diagram.run(fused=True)
    assert str(caught.value) == (
        f"{diagram.file}:{line}: block 'dist' (Function) has no fused form; run it "
        "with --engine numpy (engine=\"numpy\"), which runs every block")


@pytest.mark.parametrize("block", [
    "{type: Noise, std: 0.01, shape: [2], sample_time: 0.01}",
    "{type: Sine, amplitude: [0.01, 0.02], omega: 3.0, sample_time: 0.05}",
    "{type: Pulse, amplitude: [0.01, 0.0], period: 0.3, sample_time: 0.05, delay: 0.02}"])
def test_a_source_with_a_sample_time_runs_fused_from_numpy_s_values(write_diagram, block):
    """Its output at each hit comes from the tables numpy fills (a Noise's draws are numpy's
    generator's), held in between as the numpy engine holds it."""
    diagram = disturbed(write_diagram, block)
    fused, numpy = diagram.run(fused=True, t_final=1.0), diagram.run(engine="numpy", t_final=1.0)
    assert fused.engine == "fused"
    for name in numpy.names:
        np.testing.assert_allclose(fused[name], numpy[name], rtol=0, atol=1e-12, err_msg=name)


def test_a_sweep_of_noise_seeds_runs_fused_each_variant_its_single_run(write_diagram):
    diagram = disturbed(write_diagram, "{type: Noise, std: 0.05, shape: [2], sample_time: 0.01}")
    seeds = np.arange(6.0)
    swept = diagram.run(fused=True, t_final=0.5, set={"dist.seed": seeds})
    assert swept.engine == "fused"
    for i, seed in enumerate(seeds):
        alone = diagram.run(engine="numpy", t_final=0.5, set={"dist.seed": seed})
        for name in alone.names:
            np.testing.assert_allclose(swept[name][:, i], alone[name], rtol=0, atol=1e-12,
                                       err_msg=f"seed {seed}: {name}")
    assert np.abs(swept["dist.out"][-1, 0] - swept["dist.out"][-1, 1]).max() > 0


def test_an_adaptive_solver_is_refused():
    with pytest.raises(DiagramError, match="the fused mode runs the fixed-step solvers euler and "
                                           "rk4, not 'rk45'; use solver: rk4"):
        blocksim.load(TASK).run(fused=True, solver="rk45")


def test_without_llvmlite_and_numba_the_error_says_what_to_install(monkeypatch):
    for name in ("numba", "llvmlite", "blocksim.backends.native"):
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setattr(modules, "_MODULES", {})
    with pytest.raises(DiagramError, match=r"the fused mode needs llvmlite or numba; pip "
                                           r"install 'blocksim\[fast\]'"):
        blocksim.load(TASK).run(fused=True, **SHORT)


def test_an_interrupt_between_compiled_calls_keeps_the_samples_so_far(monkeypatch):
    monkeypatch.setattr(fused, "WORK", 100)  # 100 steps per compiled call

    def progress(k, total):
        if k >= 300:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as caught:
        blocksim.load(TASK).run(fused=True, progress=progress)
    partial = caught.value.partial
    assert len(partial.t) == 300 and partial.t[-1] == pytest.approx(0.299)
    error = partial["error.out"]
    assert np.abs(error - error[0] * np.exp(-5.0 * partial.t)[:, None]).max() < 1e-9


def test_the_generated_code_holds_nothing_of_the_diagram(write_diagram):
    text = TASK.read_text().replace("Gamma: 5.0", "Gamma: 5.123456789").replace("gamma", "zz_gain")
    diagram = blocksim.load(write_diagram(text))
    source = fused.Program(diagram, "rk4", diagram.signals).source
    for word in ("5.123456789", "zz_gain", "planner", "Gamma", "arm", "0.8", "1.2"):
        assert word not in source
    assert_same_traces(diagram.run(fused=True, **SHORT), diagram.run(engine="numpy", **SHORT))


def test_cli_run_and_sweep_with_fused(tmp_path):
    runner = CliRunner()
    for mode in ("fused", "numpy"):
        flag = ["--fused"] if mode == "fused" else ["--engine", "numpy"]
        result = runner.invoke(main, ["run", str(TASK), "-o", str(tmp_path / mode), "--no-plots",
                                      "--t-final", "0.5", *flag])
        assert result.exit_code == 0, result.output
        info = json.loads((tmp_path / mode / "run.json").read_text())
        assert info["engine"] == mode
        result = runner.invoke(main, ["sweep", str(TASK), "-o", str(tmp_path / f"{mode}-sweep"),
                                      "--grid", "Gamma=1:20:5", "--t-final", "0.5", *flag])
        assert result.exit_code == 0, result.output
    a, b = (np.load(tmp_path / mode / "traces.npz") for mode in ("fused", "numpy"))
    for name in b.files:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12)
    a, b = (np.genfromtxt(tmp_path / f"{mode}-sweep" / "sweep.csv", delimiter=",", names=True)
            for mode in ("fused", "numpy"))
    for name in b.dtype.names:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-10, atol=1e-12, equal_nan=True)


def test_a_swept_planner_runs_fused_its_tables_per_variant():
    diagram = blocksim.load(TASK)
    sweep = {"planner.radius": np.array([0.1, 0.2, 0.3])}  # the planner runs variant by variant
    assert_same_traces(diagram.run(set=sweep, fused=True, **SHORT),
                       diagram.run(set=sweep, engine="numpy", **SHORT))


def test_a_block_that_runs_variant_by_variant_in_the_loop_is_refused(monkeypatch):
    """A block that cannot batch what is swept (a DH arm's rows, say; here a Gain made so)
    runs its variants one after another, which the compiled loop cannot."""
    from blocksim.library.math import Gain
    monkeypatch.setattr(Gain, "batched", lambda self, variants, batch, sig: None)
    with pytest.raises(DiagramError, match=r"task_space_control.yaml:21: block 'gamma' "
                                           r"\(Gain\) runs variant by variant in this "
                                           r"sweep .*; sweep it without fused"):
        blocksim.load(TASK).run(set={"gamma.gain": np.array([1.0, 2.0])}, fused=True, **SHORT)


MIXED = """
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  x:     {type: Integrator, x0: [0.3, 1.2]}
  split: {type: Demux, sizes: [1, 1]}
  join:  {type: Mux, n: 2}
  sat:   {type: Saturation, lower: -0.5, upper: [0.5, 0.8]}
  k:     {type: Gain, gain: [-2.0, -1.0]}
  jac:   {type: Jacobian, robot: arm, task: pose}
  fk:    {type: ForwardKinematics, robot: arm, task: pose}
wires:
  - x -> split
  - split.out1 -> join.in1
  - split.out2 -> join.in2
  - join -> sat
  - sat -> k
  - k -> x
  - x -> jac
  - x -> fk
"""


def test_demux_mux_saturation_a_diagonal_gain_and_the_pose_kinematics(write_diagram):
    diagram = blocksim.load(write_diagram(MIXED))
    fused_run = diagram.run(fused=True)
    assert_same_traces(fused_run, diagram.run(engine="numpy"))
    t, x2 = fused_run.t, fused_run["x.out"][:, 1]  # saturated at 0.8 until x2 falls to 0.8
    assert np.abs(x2[t <= 0.4] - (1.2 - 0.8 * t[t <= 0.4])).max() < 1e-12
    assert fused_run["jac.J"].shape == (len(t), 3, 2)


def test_a_batched_copy_of_a_diagram_that_ran_fused_makes_its_own_plan():
    diagram = blocksim.load(TASK)
    diagram.run(fused=True, **SHORT)
    sweep = {"gamma.gain": np.array([1.0, 9.0])}
    batched = prepare(diagram.spec, sweep)
    copy = diagram.batched({"gamma": batched.blocks["gamma"]}, batched.batch, batched._variants)
    assert_same_traces(copy.run(fused=True, **SHORT),
                       diagram.run(set=sweep, engine="numpy", **SHORT))
