"""Ctrl-C (SIGINT) or SIGTERM during `blocksim run`: the traces up to that instant are written,
run.json says "interrupted", the exit status is 130. A real process gets a real signal."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from blocksim.cli import _interruptible, main
from conftest import LECTURE

BLOCKSIM = Path(sys.executable).with_name("blocksim")
TASK = LECTURE / "task_space_control.yaml"
GAMMA = 5.0


def handles_sigterm(pid: int) -> bool:
    """Whether process `pid` catches SIGTERM (Linux /proc): `blocksim run` starts to right before
    it simulates."""
    with open(f"/proc/{pid}/status") as status:
        caught = next(line for line in status if line.startswith("SigCgt:")).split()[1]
    return bool(int(caught, 16) >> (signal.SIGTERM - 1) & 1)


def cpu_time(pid: int) -> float:
    """Seconds of CPU process `pid` has used (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start(out: Path, *options: str, new_group: bool = False) -> subprocess.Popen:
    """`blocksim run` of the task-space diagram for 100 s by the numpy engine (about 15 s of
    work; `options`: others, plots instead of none), after half a second of CPU spent
    simulating; in a process group of its own, as a terminal's job, with `new_group`."""
    process = subprocess.Popen(
        [BLOCKSIM, "run", TASK, "-o", out, "--engine", "numpy",
         *(options or ("--t-final", "100", "--no-plots"))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=new_group,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # not ignored, as in a shell
    deadline = time.monotonic() + 60
    while not handles_sigterm(process.pid):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "blocksim run did not start simulating within 60 s"
        time.sleep(0.01)
    started = cpu_time(process.pid)
    while cpu_time(process.pid) < started + 0.5:
        assert time.monotonic() < deadline, "blocksim run did not simulate for 0.5 s within 60 s"
        time.sleep(0.01)
    return process


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_run_writes_the_traces_up_to_that_instant(signum, tmp_path):
    out = tmp_path / "out"
    process = start(out)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    with open(out / "traces.csv") as handle:
        rows = list(csv.reader(handle))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    t = values[:, 0]
    assert 0 < len(t) < 100_001
    np.testing.assert_allclose(t, np.arange(len(t)) * 1e-3, atol=1e-12)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and info["samples"] == len(t)
    assert info["error"] == f"interrupted at t = {t[-1]:.6g} s"
    assert stderr.splitlines() == [f"error: interrupted at t = {t[-1]:.6g} s",
                                   f"the traces up to t = {t[-1]:g} s are in {out}/"]
    # what was kept is the run itself: mu_tilde(t) = mu_tilde(0) e^(-Gamma t), every sample
    error = values[:, [header.index("error.out[0]"), header.index("error.out[1]")]]
    np.testing.assert_allclose(error, error[0] * np.exp(-GAMMA * t)[:, None], rtol=1e-6, atol=1e-12)
    npz = np.load(out / "traces.npz")
    np.testing.assert_array_equal(npz["t"], t)
    np.testing.assert_array_equal(npz["error.out"], error)
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "traces.csv", "traces.npz"]


def test_sigterm_raises_keyboard_interrupt_inside_and_is_restored_after():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with _interruptible():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    assert signal.getsignal(signal.SIGTERM) is before


def test_run_restores_the_sigterm_handler(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    result = CliRunner().invoke(main, ["run", str(TASK), "-o", str(tmp_path), "--t-final", "0.01",
                                       "--no-plots"])
    assert result.exit_code == 0, result.output
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_ctrl_c_during_a_run_with_plots_draws_the_traces_up_to_that_instant(tmp_path):
    """Ctrl-C reaches every process of the terminal's group, the plots' one (forked before
    the run) too: it draws what the run kept, and nothing but the two lines is said."""
    out = tmp_path / "out"
    process = start(out, "--t-final", "20", new_group=True)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    t = np.load(out / "traces.npz")["t"]
    assert 0 < len(t) < 20_001
    assert stderr.splitlines() == [f"error: interrupted at t = {t[-1]:.6g} s",
                                   f"the traces up to t = {t[-1]:g} s are in {out}/"]
    assert len(list((out / "plots").glob("*.png"))) == 13
