"""`blocksim sweep`: sweep.csv (one row per variant: parameters and metrics), traces.npz with
the variants' axis, and exit 2 with a precise message for a wrong grid."""

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"
T_FINAL = 1.0


def sweep(*args):
    return CliRunner().invoke(main, ["sweep", str(TASK), "--t-final", str(T_FINAL), *args])


def rows(out):
    with open(out / "sweep.csv") as handle:
        return list(csv.DictReader(handle))


def initial_error(q0):
    angles = np.cumsum(q0)
    mu0 = np.array([np.cos(angles) @ [1.0, 0.8], np.sin(angles) @ [1.0, 0.8]])
    return np.linalg.norm(np.array([1.3, 0.5]) - mu0)  # mu_d(0) on the circle


def test_metrics_follow_the_exponential_law_of_each_gamma(tmp_path):
    out = tmp_path / "sweep"
    result = sweep("--grid", "Gamma=2:8:4", "-o", str(out))
    assert result.exit_code == 0, result.output
    assert result.output.startswith("task_space_control.yaml: 4 variants (4) in ")
    table = rows(out)
    assert list(table[0]) == ["variant", "Gamma", "final_error", "rms_error", "max_error",
                              "settling_time", "peak_joint_speed"]
    t = np.arange(1001) * 1e-3
    e0 = initial_error([0.3, 1.2])
    for row, gamma in zip(table, [2.0, 4.0, 6.0, 8.0]):
        assert float(row["Gamma"]) == gamma
        law = e0 * np.exp(-gamma * t)  # |mu_tilde(t)| = |mu_tilde(0)| e^(-Gamma t)
        assert float(row["final_error"]) == pytest.approx(law[-1], abs=1e-6)
        assert float(row["rms_error"]) == pytest.approx(np.sqrt((law ** 2).mean()), abs=1e-6)
        assert float(row["max_error"]) == pytest.approx(e0, abs=1e-12)
        settled = np.ceil(np.log(50) / gamma / 1e-3) * 1e-3  # inside 2 % of the peak from then on
        if settled <= T_FINAL:
            assert float(row["settling_time"]) == pytest.approx(settled, abs=1.5e-3)
        else:
            assert row["settling_time"] == "nan"  # still outside the band at the end
        single = blocksim.load(TASK).run(t_final=T_FINAL, set={"Gamma": gamma})
        assert float(row["peak_joint_speed"]) == pytest.approx(
            np.abs(single["jinv.qdot"]).max(), abs=1e-12)
    info = json.loads((out / "sweep.json").read_text())
    assert (info["variants"], info["metric_signal"], info["speed_signal"]) == (4, "error.out",
                                                                               "jinv.qdot")
    assert info["settings"]["engine"] == "auto"  # asked for; and the one that ran:
    batched = blocksim.load(TASK).run(t_final=T_FINAL, set={"Gamma": np.array([2.0, 4, 6, 8])},
                                      signals=["error.out", "jinv.qdot"])
    assert info["engine"] == batched.engine


def test_two_grids_make_every_combination_the_first_varying_slowest(tmp_path):
    out = tmp_path / "sweep"
    result = sweep("--grid", "Gamma=[3, 6]", "--grid", "robot.q0=[[0.3, 1.2], [0.5, 1.0], "
                   "[0.1, 1.4]]", "-o", str(out))
    assert result.exit_code == 0, result.output
    table = rows(out)
    pairs = [(float(r["Gamma"]), float(r["robot.q0[0]"]), float(r["robot.q0[1]"])) for r in table]
    assert pairs == [(g, *q) for g in (3.0, 6.0) for q in ((0.3, 1.2), (0.5, 1.0), (0.1, 1.4))]
    for (gamma, *q0), row in zip(pairs, table):
        assert float(row["max_error"]) == pytest.approx(initial_error(q0), abs=1e-12)
        assert float(row["final_error"]) == pytest.approx(
            initial_error(q0) * np.exp(-gamma * T_FINAL), abs=1e-6)


def test_keep_traces_writes_every_signal_with_the_variants_axis(tmp_path):
    out = tmp_path / "sweep"
    result = sweep("--grid", "gamma.gain=1:9:3", "--keep-traces", "-o", str(out))
    assert result.exit_code == 0, result.output
    data = np.load(out / "traces.npz")
    assert data["t"].shape == (1001,) and data["fk.mu"].shape == (1001, 3, 2)
    for i, gain in enumerate([1.0, 5.0, 9.0]):
        single = blocksim.load(TASK).run(t_final=T_FINAL, set={"gamma.gain": gain})
        for name in single.names:
            np.testing.assert_allclose(data[name][:, i], single[name], rtol=0, atol=1e-12)


def test_the_metric_signal_may_be_named(tmp_path):
    out = tmp_path / "sweep"
    result = sweep("--grid", "Gamma=[5]", "--metric-signal", "gamma.out", "-o", str(out))
    assert result.exit_code == 0, result.output
    row = rows(out)[0]
    assert float(row["max_error"]) == pytest.approx(5 * initial_error([0.3, 1.2]), abs=1e-11)


@pytest.mark.parametrize("args,message", [
    (["--grid", "Gama=1:2:3"], f"error: {TASK}: sweep 'Gama': the diagram has no parameter 'Gama'; "
                               "did you mean 'Gamma'?"),
    (["--grid", "gamma.gian=1:2:3"], f"error: {TASK}:21: sweep 'gamma.gian': block 'gamma' "
                                     "(Gain) has no parameter 'gian'; did you mean 'gain'?"),
    (["--grid", "nothing.x=1:2:3"], f"error: {TASK}: sweep 'nothing.x': the diagram has no "
                                    "parameter, block or robot 'nothing'"),
    (["--grid", "robot.q0=[1, 2, 3]"], "error: --grid robot.q0: values of shape (3,) are not a "
                                       "list of a value of shape (2,) (the shape of 'robot.q0'); "
                                       "give one row per point, e.g. --grid "
                                       "'robot.q0=[[0.3, 1.2], [0.5, 1.0]]'"),
    (["--grid", "robot.q0=[[1, 2, 3]]"], "error: --grid robot.q0: values of shape (1, 3) are not "
                                         "a list of a value of shape (2,) (the shape of "
                                         "'robot.q0'); give one row per point, e.g. --grid "
                                         "'robot.q0=[[0.3, 1.2], [0.5, 1.0]]'"),
    (["--grid", "Gamma=[[1, 2], [3, 4]]"], "error: --grid Gamma: values of shape (2, 2) are not "
                                           "a list of a number (the shape of 'Gamma'); give one "
                                           "number per point, e.g. --grid 'Gamma=1:20:100'"),
    (["--grid", "robot.q0=0:1:5"], "error: --grid robot.q0=0:1:5: START has shape (), but "
                                   "'robot.q0' has shape (2,); e.g. --grid robot.q0=1:20:100 or "
                                   "--grid 'robot.q0=[[0.3, 1.2], [0.5, 1.0]]'"),
    (["--grid", "Gamma=1:20:2.5"], "error: --grid Gamma=1:20:2.5: COUNT must be a whole number "
                                   ">= 1, not 2.5; e.g. --grid Gamma=1:20:100 or --grid "
                                   "'Gamma=[1, 2, 5]'"),
    (["--grid", "Gamma"], "error: --grid 'Gamma': expected NAME=VALUES; e.g. --grid "
                          "Gamma=1:20:1000 or --grid 'robot.q0=[[0.3, 1.2], [0.5, 1.0]]'"),
    (["--grid", "Gamma=[1]", "--metric-signal", "eror.out"],
     f"error: {TASK}: --metric-signal eror.out: the diagram has no signal 'eror.out'; "
     "did you mean 'error.out'?"),
    (["--grid", "Gamma=[1]", "--dask", "tcp://127.0.0.1:1", "--workers", "2"],
     "error: --dask and --workers: give one; --dask ADDRESS uses a running cluster; "
     "--workers N starts one here"),
])
def test_a_wrong_grid_is_exit_2_with_a_precise_message(tmp_path, args, message):
    result = sweep(*args, "-o", str(tmp_path / "sweep"))
    assert result.exit_code == 2, result.output
    assert result.stderr.splitlines() == [message]
    assert not (tmp_path / "sweep").exists()
