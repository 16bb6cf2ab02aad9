"""Long runs: `log_every` decimates the traces, memory stays bounded, and a run whose traces
would not fit in memory is refused before it starts (exit 2, with a hint) unless forced."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.simulation import traces as result_module
from blocksim.cli import main
from blocksim.errors import DiagramError
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"
CHEAP = """
simulation: {t_final: 10, dt: 0.001, solver: rk4}
blocks:
  c: {type: Constant, value: [1.0, 2.0]}
  x: {type: Integrator, x0: [0.0, 0.0]}
wires:
  - c -> x
"""
HUGE = """
simulation: {t_final: 1000, dt: 0.001}
blocks:
  big: {type: Constant, value: "zeros(1000, 1000)"}
wires: []
"""


def cli(*args):
    return CliRunner().invoke(main, list(map(str, args)))


def test_log_every_keeps_every_nth_sample_of_the_same_run():
    diagram = blocksim.load(TASK)
    full = diagram.run(t_final=1.0)
    every = diagram.run(t_final=1.0, log_every=7)
    np.testing.assert_array_equal(every.t, full.t[::7])
    assert every.names == full.names
    for name in full.names:
        np.testing.assert_allclose(every[name], full[name][::7], rtol=1e-13, atol=1e-15)


def test_log_every_as_a_setting_and_as_a_flag(write_diagram, tmp_path):
    setting = write_diagram(TASK.read_text().replace("solver: rk4}", "solver: rk4, log_every: 50}"))
    for args, out in [([setting], tmp_path / "setting"), ([TASK, "--log-every", "50"], tmp_path / "flag")]:
        result = cli("run", *args, "-o", out, "--t-final", "1", "--no-plots")
        assert result.exit_code == 0, result.output
        info = json.loads((out / "run.json").read_text())
        assert (info["log_every"], info["steps"], info["samples"]) == (50, 1000, 21)
        np.testing.assert_allclose(np.load(out / "traces.npz")["t"], np.arange(21) * 0.05, atol=1e-12)
        assert len((out / "traces.csv").read_text().splitlines()) == 1 + 21


@pytest.mark.parametrize("value,message", [
    ("0", "simulation: log_every must be a finite number > 0, not 0"),
    ("-3", "simulation: log_every must be a finite number > 0, not -3"),
])
def test_a_log_every_that_is_not_a_count_is_refused(value, message, tmp_path):
    result = cli("run", TASK, "-o", tmp_path, "--log-every", value)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [f"error: {TASK}: {message}"]


def test_traces_that_cannot_fit_in_memory_are_refused_before_the_run(write_diagram, tmp_path):
    path = write_diagram(HUGE)
    started = time.process_time()
    result = cli("run", path, "-o", tmp_path / "out")
    assert time.process_time() - started < 1.0     # refused before anything is allocated
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    # 10^6 steps + 1, 10^6 + 1 samples of 10^6 values: (10^6 + 1 + (10^6 + 1) 10^6) 8 bytes
    match = re.fullmatch(
        rf"error: {re.escape(str(path))}: the run would keep 8 TB: 1000001 samples of 1000000 "
        r"values, 8 bytes each; only (.+) of memory is available; keep every (\d+)-th sample with "
        r"--log-every (\d+) \(log_every: (\d+) under simulation:\), shorten t_final, or run it "
        r"anyway with --force", line)
    assert match, line
    every = int(match[2])
    assert match[2] == match[3] == match[4]
    assert every > 1 and 8 * 1000001 * 10**6 / every < result_module.available_memory()  # fits
    assert not (tmp_path / "out").exists()


@pytest.fixture
def one_megabyte(monkeypatch):
    """A machine with 1 MB of memory available."""
    monkeypatch.setattr(result_module, "available_memory", lambda: 1_000_000)


def test_the_estimate_counts_the_grid_the_states_and_every_signal(one_megabyte):
    diagram = blocksim.load(TASK)
    values = 9 * 2 + 2                       # nine 2-vector signals, two states
    with pytest.raises(DiagramError) as caught:
        diagram.run(t_final=10)
    assert str(caught.value).startswith(f"{TASK}: the run would keep 1.68 MB: 10001 samples of "
                                        f"{values} values, 8 bytes each; only 1 MB of memory")
    assert 8 * (10_001 + 10_001 * values) == 1_680_168
    run = diagram.run(t_final=1)             # (1001 + 1001 * 20) 8 bytes = 168 kB
    assert sum(trace.nbytes for trace in run.traces.values()) == 8 * 1001 * 18


def test_forced_or_decimated_the_refused_run_runs(one_megabyte, tmp_path):
    diagram = blocksim.load(TASK)
    assert len(diagram.run(t_final=10, force=True).t) == 10_001
    assert len(diagram.run(t_final=10, log_every=4).t) == 2501
    refused = cli("run", TASK, "-o", tmp_path / "refused", "--t-final", "10", "--no-plots")
    assert refused.exit_code == 2 and "--log-every 4 " in refused.stderr
    forced = cli("run", TASK, "-o", tmp_path / "forced", "--t-final", "10", "--no-plots", "--force")
    assert forced.exit_code == 0, forced.output
    assert json.loads((tmp_path / "forced" / "run.json").read_text())["samples"] == 10_001


def test_too_many_steps_are_refused_even_when_forced():
    diagram = blocksim.load(TASK)
    with pytest.raises(DiagramError, match=r"simulation: t_final / dt = 1e\+18 steps are too many"):
        diagram.run(t_final=1e15, dt=1e-3, force=True)


PEAK = """
import atexit, sys
from blocksim.cli import main
def peak():
    with open("/proc/self/status") as status:
        print(next(line for line in status if line.startswith("VmHWM:")), file=sys.stderr)
atexit.register(peak)
main(sys.argv[1:])
"""
LINUX = pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")


def peak_rss(*args) -> float:
    """Peak resident memory, MiB, of `blocksim ARGS...` in a process of its own (its VmHWM:
    getrusage's ru_maxrss would count the pages of the pytest process it was forked from)."""
    done = subprocess.run([sys.executable, "-c", PEAK, *map(str, args)], capture_output=True,
                          text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    return int(done.stderr.split("VmHWM:")[1].split()[0]) / 1024


@LINUX
def test_memory_does_not_grow_with_the_steps_of_a_decimated_run(write_diagram, tmp_path):
    """The numpy engine's (the fused engine makes its tables a chunk of up to 10^6 steps at
    a time, blocksim.backends.fused.WORK)."""
    path = write_diagram(CHEAP)
    short = peak_rss("run", path, "-o", tmp_path / "short", "--t-final", "10", "--log-every",
                     "1000", "--no-plots", "--engine", "numpy")
    long = peak_rss("run", path, "-o", tmp_path / "long", "--t-final", "100", "--log-every",
                    "1000", "--no-plots", "--engine", "numpy")
    assert long - short < 10, f"{short:.1f} MiB for 10^4 steps, {long:.1f} MiB for 10^5"


@LINUX
@pytest.mark.skipif(not os.environ.get("BLOCKSIM_LONG_RUNS"),
                    reason="10^6 steps take minutes: set BLOCKSIM_LONG_RUNS=1")
@pytest.mark.parametrize("every", [1, 1000])
def test_a_million_steps_of_the_task_space_diagram(every, tmp_path):
    rss = peak_rss("run", TASK, "-o", tmp_path, "--t-final", "1000", "--log-every", every,
                   "--no-plots")
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["steps"] == 10**6 and info["samples"] == 10**6 // every + 1
    print(f"\n10^6 steps, --log-every {every}: peak RSS {rss:.0f} MiB, {info['wall_time']:.0f} s")
    traces = 8 * info["samples"] * 20 / 2**20
    assert rss < 150 + 2 * traces
