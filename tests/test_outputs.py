"""The output files of `blocksim run` (SPEC section 3) and the Python API (section 4)."""

import csv
import hashlib
import json

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    result = CliRunner().invoke(main, ["run", str(TASK), "-o", str(out), "--t-final", "0.5"])
    assert result.exit_code == 0, result.output
    return out


def test_csv_has_t_then_every_component_named_by_its_signal(outputs):
    with open(outputs / "traces.csv") as handle:
        rows = list(csv.reader(handle))
    expected = ["t"]
    for name, size in [("planner.pos", 2), ("planner.vel", 2), ("planner.acc", 2),
                       ("robot.q", 2), ("fk.mu", 2), ("error.out", 2), ("gamma.out", 2),
                       ("command.out", 2), ("jinv.qdot", 2)]:
        expected += [f"{name}[{i}]" for i in range(size)]
    assert rows[0] == expected
    assert len(rows) == 1 + 501
    t = np.array([float(r[0]) for r in rows[1:]])
    np.testing.assert_allclose(t, np.arange(501) * 1e-3, atol=1e-15)
    assert float(rows[1][expected.index("robot.q[1]")]) == 1.2


def test_npz_has_t_and_one_key_per_signal_with_samples_first(outputs):
    data = np.load(outputs / "traces.npz")
    assert set(data.files) == {"t", "planner.pos", "planner.vel", "planner.acc", "robot.q",
                               "fk.mu", "error.out", "gamma.out", "command.out", "jinv.qdot"}
    assert data["t"].shape == (501,)
    assert all(data[key].shape == (501, 2) for key in data.files if key != "t")
    np.testing.assert_allclose(data["error.out"], data["planner.pos"] - data["fk.mu"], atol=1e-15)


def test_run_json_records_the_diagram_and_how_it_ran(outputs):
    info = json.loads((outputs / "run.json").read_text())
    assert info["diagram"] == str(TASK)
    assert info["sha256"] == hashlib.sha256(TASK.read_bytes()).hexdigest()
    assert info["parameters"] == {"Gamma": 5.0, "period": 5.0}
    assert (info["solver"], info["dt"], info["t_final"], info["steps"]) == ("rk4", 0.001, 0.5, 500)
    assert info["status"] == "done" and info["error"] is None
    assert info["wall_time"] > 0
    assert info["blocksim_version"] == blocksim.__version__


def test_plots_one_png_per_signal_each_scope_and_an_overview(outputs):
    names = {p.name for p in (outputs / "plots").iterdir()}
    data = np.load(outputs / "traces.npz")
    assert {f"{key}.png" for key in data.files if key != "t"} <= names
    assert {"scope.png", "overview.png"} <= names
    assert all((outputs / "plots" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names)


def test_a_matrix_signal_is_named_by_row_and_column(write_diagram, tmp_path):
    path = write_diagram("""
robots:
  arm: {model: planar, links: [1.0, 0.5]}
simulation: {t_final: 0.01, dt: 0.005}
blocks:
  q:   {type: Constant, value: [0.1, 0.2]}
  jac: {type: Jacobian, robot: arm}
  scalar: {type: Clock}
wires:
  - q -> jac
""")
    out = tmp_path / "out"
    assert CliRunner().invoke(main, ["run", str(path), "-o", str(out), "--no-plots"]).exit_code == 0
    with open(out / "traces.csv") as handle:
        header = next(csv.reader(handle))
    assert header == ["t", "q.out[0]", "q.out[1]", "jac.J[0,0]", "jac.J[0,1]", "jac.J[1,0]",
                      "jac.J[1,1]", "scalar.out"]
    data = np.load(out / "traces.npz")
    assert data["jac.J"].shape == (3, 2, 2) and data["scalar.out"].shape == (3,)
    np.testing.assert_allclose(data["scalar.out"], [0, 0.005, 0.01])
    s1, s12 = np.sin(0.1), np.sin(0.3)
    assert data["jac.J"][0, 0, 0] == pytest.approx(-(1.0 * s1 + 0.5 * s12))


def test_python_api_as_in_the_spec(tmp_path):
    diagram = blocksim.load(TASK)
    result = diagram.run(t_final=1, dt=1e-3, solver="rk4", set={"Gamma": 10})
    assert result.t.shape == (1001,)
    assert result["fk.mu"].shape == (1001, 2)
    mu_tilde0 = result["error.out"][0]
    np.testing.assert_allclose(result["error.out"][-1], mu_tilde0 * np.exp(-10.0), atol=1e-9)
    saved = result.save(tmp_path / "out")
    assert {p.name for p in saved.iterdir()} == {"traces.csv", "traces.npz", "run.json"}
    figure = result.plot(["planner.pos", "fk.mu"])
    assert len(figure.axes) == 2
    with pytest.raises(KeyError, match="no signal 'fk.nu'; did you mean 'fk.mu'"):
        result["fk.nu"]


def test_load_takes_a_mapping_too():
    diagram = blocksim.load({
        "blocks": {"c": {"type": "Constant", "value": 2.0},
                   "i": {"type": "Integrator", "x0": 1.0}},
        "wires": ["c -> i"],
        "simulation": {"t_final": 1.0, "dt": 0.1}})
    result = diagram.run()
    np.testing.assert_allclose(result["i.out"], 1.0 + 2.0 * result.t, atol=1e-12)


OVERFLOW = """
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  x:    {type: Integrator, x0: 1.0}
  gain: {type: Gain, gain: 1000}
wires:
  - x -> gain
  - gain -> x
"""


def test_a_state_that_overflows_stops_the_run_naming_block_and_time(write_diagram, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(write_diagram(OVERFLOW)), "-o", str(out),
                                       "--no-plots"])
    assert result.exit_code == 1
    message = result.stderr.splitlines()[0]
    # RK4 on x' = 1000 x with h = 1 ms multiplies x by R = 1 + 1 + 1/2 + 1/6 + 1/24 each step:
    # the run stops as the state passes 1e6 times its scale, R^14 (blocksim.simulation.divergence),
    # long before R^k passes the largest float (k = 712)
    growth = 1 + 1 + 1 / 2 + 1 / 6 + 1 / 24
    k = int(np.ceil(6 * np.log(10) / np.log(growth)))
    assert message == (f"error: block 'x' (Integrator): its state x.out diverges (|x.out| = "
                       f"{growth ** k:.3g}, over 1e6 times its scale 1, at least doubling at each "
                       f"of the last 3 steps) at t = {k * 1e-3:g} s; the solver's step is too long "
                       "for this loop: give a smaller dt (--dt), or a stiff solver (solver: bdf or "
                       "radau)")
    data = np.load(out / "traces.npz")
    assert data["t"][-1] == pytest.approx(k * 1e-3)
    np.testing.assert_allclose(data["x.out"], growth ** np.arange(len(data["t"])), rtol=1e-12)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and "diverges" in info["error"]


def test_a_block_that_makes_a_non_finite_signal_is_named(write_diagram, tmp_path):
    text = """
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  big:  {type: Constant, value: 1e300}
  step: {type: Step, time: 0.25, before: 1, after: 1e10}
  mux:  {type: Mux, n: 2}
  gain: {type: Gain, gain: [[1, 0], [0, 1e300]]}
  x:    {type: Integrator, x0: [0, 0]}
wires:
  - step -> mux.in1
  - big -> mux.in2
  - mux -> gain
  - gain -> x
"""
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(write_diagram(text)), "-o", str(out), "--no-plots"])
    assert result.exit_code == 1
    assert result.stderr.splitlines()[0] == (
        "error: block 'gain' (Gain): signal 'gain.out' is not finite at t = 0 s; check the "
        "block's parameters and the size of its inputs at that time")
    assert len(np.load(out / "traces.npz")["t"]) == 1


def test_a_singular_jacobian_under_inverse_stops_the_run(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(TASK), "-o", str(out), "--no-plots",
                                       "--set", "robot.q0=[0.3, 0.0]"])
    assert result.exit_code == 1
    assert result.stderr.splitlines()[0] == (
        "error: block 'jinv' (JacobianInverse): J(q) is singular at t = 0 s; near singular "
        "configurations use method: dls (damped) or pinv")
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
