"""Atomic outputs: every file a run writes is written under a temporary name in its folder and
renamed into place, so a failed or interrupted write leaves the file that was there."""

import hashlib
import os
import stat

import numpy as np
import pytest
from click.testing import CliRunner

from blocksim import atomic as files
from blocksim.simulation import result as result_module
from blocksim.cli import main
from conftest import LECTURE

TASK = LECTURE / "task_space_control.yaml"
ARM = """
robots:
  arm: {model: planar, links: [1.0, 0.8]}
simulation: {t_final: 0.2, dt: 0.01}
blocks:
  speed: {type: Constant, value: [0.5, -0.5]}
  robot: {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
wires:
  - speed -> robot
"""


def digest(folder):
    return {p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run(out, *args, diagram=TASK):
    return CliRunner().invoke(main, ["run", str(diagram), "-o", str(out), "--t-final", "0.2", *args])


def test_every_output_file_of_a_run_is_renamed_into_place(write_diagram, tmp_path, monkeypatch):
    renamed, replace = [], os.replace

    def recording(source, target):
        renamed.append((os.fspath(source), os.fspath(target)))
        replace(source, target)
    monkeypatch.setattr(os, "replace", recording)
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # the plots drawn here, where it records
    out = tmp_path / "out"
    result = run(out, "--report", "--animate", diagram=write_diagram(ARM))
    assert result.exit_code == 0, result.output
    written = sorted(str(p) for p in out.rglob("*") if p.is_file())
    assert {"traces.csv", "traces.npz", "run.json", "report.html"} <= {os.path.basename(p) for p in written}
    assert any(p.endswith(".png") for p in written) and any(p.endswith(".gif") for p in written)
    targets = {target: source for source, target in renamed}
    for path in written:
        source = targets[path]
        assert os.path.dirname(source) == os.path.dirname(path)
        assert os.path.basename(source).startswith(f".{os.path.basename(path)}.")


def test_a_writer_failing_midway_leaves_the_old_files(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert run(out, "--no-plots").exit_code == 0
    before = digest(out)
    savez = np.savez

    def half_then_full_disk(handle, **arrays):
        savez(handle, **arrays)
        handle.truncate(handle.tell() // 2)
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(np, "savez", half_then_full_disk)
    result = run(out, "--no-plots", "--set", "Gamma=7")
    assert result.exit_code == 1
    assert result.stderr == "error: No space left on device\n"
    assert digest(out) == before                 # traces.csv was written, but not put in place
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "traces.csv", "traces.npz"]


def test_an_interrupt_while_writing_leaves_the_old_files(tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert run(out, "--no-plots").exit_code == 0
    before = digest(out)
    write_csv = result_module.write_csv

    def interrupted(handle, names, table, count):
        write_csv(handle, names, table, count // 2)
        raise KeyboardInterrupt
    monkeypatch.setattr(result_module, "write_csv", interrupted)
    result = run(out, "--no-plots", "--set", "Gamma=7")
    assert result.exit_code == 130 and result.stderr == "error: interrupted\n"
    assert digest(out) == before
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "traces.csv", "traces.npz"]


def test_a_failed_plot_leaves_the_old_picture(write_diagram, tmp_path, monkeypatch):
    out, arm = tmp_path / "out", write_diagram(ARM)
    assert run(out, diagram=arm).exit_code == 0
    picture = out / "plots" / "overview.png"
    before = picture.read_bytes()
    from blocksim.present import plotting
    png = plotting._png

    def failing(fig, target):
        png(fig, target)
        if os.path.basename(os.fspath(target)).startswith(".overview.png."):
            with open(target, "r+b") as handle:
                handle.truncate(100)
            raise OSError(5, "Input/output error")
    monkeypatch.setattr(plotting, "_png", failing)
    assert run(out, "--set", "robot.q0=[0, 1]", diagram=arm).exit_code == 1
    assert picture.read_bytes() == before
    assert not [p for p in out.rglob(".*") if p.is_file()]


def test_an_atomic_file_gets_the_mode_a_plain_one_would(tmp_path):
    umask = os.umask(0o027)
    try:
        fresh = tmp_path / "fresh.txt"
        files.write_text(fresh, "new")
        assert stat.S_IMODE(fresh.stat().st_mode) == 0o640
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o604)
        files.write_text(kept, "new")
        assert stat.S_IMODE(kept.stat().st_mode) == 0o604 and kept.read_text() == "new"
    finally:
        os.umask(umask)


def test_files_written_together_are_renamed_only_when_all_are_written(tmp_path):
    first, second = tmp_path / "first.txt", tmp_path / "second.txt"
    first.write_text("old first")
    with pytest.raises(RuntimeError):
        with files.atomic_paths(first, second) as (a, b):
            a.write_text("new first")
            raise RuntimeError("the second could not be written")
    assert first.read_text() == "old first" and not second.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["first.txt"]
