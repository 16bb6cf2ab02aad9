"""The command line: validate, blocks, run's options."""

import json
import re
import threading

import numpy as np
from click.testing import CliRunner

from blocksim.library import CATALOGUE
from blocksim.cli import main
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_every_shipped_diagram_validates():
    for path in sorted(LECTURE.parent.rglob("*.yaml")):
        result = cli("validate", path)
        assert result.exit_code == 0, result.output
        assert result.output.startswith(f"{path}: ok: ")


def test_the_catalogue_lists_every_block_with_ports_and_equation():
    rows = {line.split()[0]: line for line in cli("blocks").output.splitlines()[1:] if line.strip()}
    for name, cls in CATALOGUE.items():
        assert name in rows and cls.equation in rows[name]
        described = cli("blocks", name)
        assert described.exit_code == 0
        assert all(f"    {param.name} " in described.output for param in cls.params)
        assert "inputs:" in described.output and "outputs:" in described.output


def test_an_unknown_block_type_in_the_catalogue_suggests_one():
    result = cli("blocks", "Gian")
    assert result.exit_code == 2
    assert result.stderr == "error: unknown block type 'Gian'; did you mean 'Gain'?\n"


def test_run_options_override_the_file(tmp_path):
    out = tmp_path / "out"
    result = cli("run", TASK, "-o", out, "--t-final", "0.3", "--dt", "0.01", "--solver", "euler",
                 "--set", "Gamma=2", "--set", "gamma.gain=7", "--no-plots")
    assert result.exit_code == 0, result.output
    info = json.loads((out / "run.json").read_text())
    assert (info["solver"], info["dt"], info["t_final"], info["samples"]) == ("euler", 0.01, 0.3, 31)
    assert info["parameters"]["Gamma"] == 2.0 and info["parameters"]["gamma.gain"] == 7.0
    data = np.load(out / "traces.npz")
    np.testing.assert_allclose(data["gamma.out"], 7 * data["error.out"], rtol=1e-15)
    assert not (out / "plots").exists()


def test_a_set_without_equals_sign_is_a_command_line_error():
    result = cli("run", TASK, "--set", "Gamma", "--no-plots")
    assert result.exit_code == 2
    assert result.stderr == ("error: --set 'Gamma': expected NAME=VALUE; e.g. --set Gamma=10 or "
                             "--set gamma.gain=10\n")


def test_default_output_folder_is_runs_slash_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli("run", TASK, "--t-final", "0.01", "--no-plots").exit_code == 0
    assert (tmp_path / "runs" / "task_space_control" / "traces.csv").exists()


def test_progress_where_stderr_is_no_terminal_is_lines_with_the_time_left(tmp_path, monkeypatch):
    """A log (CI, a file) gets whole lines, with the samples done, the rate and the time left."""
    from blocksim import progress
    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "LOG_INTERVAL", 0.0)
    result = CliRunner().invoke(main, ["run", str(LECTURE / "joint_space_control.yaml"), "-o",
                                       str(tmp_path / "out"), "--no-plots", "--engine", "numpy"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stderr.splitlines() if "sample/s" in line]
    assert "\r" not in result.stderr and lines[-1].startswith("100%")
    assert "tqdm_monitor" not in {t.name for t in threading.enumerate()}  # the plots may fork
    timed = [line for line in lines if "?" not in line]  # an estimate once a rate is known
    assert len(timed) >= 2 and all(
        re.search(r"\| [\d.]+k/5\.00k \[\d\d:\d\d<\d\d:\d\d, [\d.]+ksample/s\]$", line)
        for line in timed)
