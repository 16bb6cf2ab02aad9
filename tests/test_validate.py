"""`validate` makes every check `run` makes before its first step: over every shipped diagram
and every bad diagram the error tests write, the two agree on exit 2."""

import importlib
import itertools
import inspect
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from blocksim.cli import main
from conftest import LECTURE

SHIPPED = sorted(LECTURE.parent.rglob("*.yaml"))
# the modules whose tests write bad diagrams through the write_diagram fixture
WRITERS = ("test_errors", "test_robot_errors", "test_messages", "test_custom_blocks",
           "test_subsystems", "test_discrete")
RUN_AT_MOST = 0.05  # s of simulated time for a file that validates: exit 2 comes before a step


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _calls(function):
    """The keyword arguments of each case of a test, from its parametrize marks."""
    axes = []
    for mark in getattr(function, "pytestmark", []):
        if mark.name != "parametrize":
            continue
        names, values = mark.args[0], mark.args[1]
        names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
        cases = [value.values if hasattr(value, "values") else value for value in values]
        axes.append([dict(zip(names, case if len(names) > 1 else (case,))) for case in cases])
    return [dict(item for part in combo for item in part.items())
            for combo in itertools.product(*axes)] if axes else [{}]


def bad_files(folder: Path) -> list[Path]:
    """Every diagram the error tests write: each test called with a writer that keeps them."""
    written = []
    for module_name in WRITERS:
        module = importlib.import_module(module_name)
        for name, function in vars(module).items():
            if not name.startswith("test_") or not callable(function):
                continue
            parameters = inspect.signature(function).parameters
            if "write_diagram" not in parameters or set(parameters) - {
                    "write_diagram", "tmp_path", *(k for c in _calls(function) for k in c)}:
                continue
            for n, call in enumerate(_calls(function)):
                where = folder / f"{module_name}.{name}.{n}"
                where.mkdir(parents=True)

                def write(text, name="diagram.yaml", where=where):
                    path = where / name
                    path.write_text(text, encoding="utf-8")
                    written.append(path)
                    return path
                extra = {"tmp_path": where} if "tmp_path" in parameters else {}
                try:
                    function(write_diagram=write, **extra, **call)
                except BaseException:  # the test's own verdict is not what is asked here
                    pass
    return written


def _short(path: Path) -> list[str]:
    """--t-final for a run of a file that validates: RUN_AT_MOST s, or its own if shorter."""
    try:
        simulation = yaml.safe_load(path.read_text()).get("simulation") or {}
        t_final, dt = float(simulation.get("t_final", 10.0)), float(simulation.get("dt", 1e-3))
    except Exception:
        return []
    return ["--t-final", max(min(t_final, RUN_AT_MOST), dt)]


def agree(path: Path, out: Path) -> None:
    checked = cli("validate", path)
    ran = cli("run", path, "--no-plots", "-o", out,
              *(_short(path) if checked.exit_code == 0 else []))
    assert "Traceback" not in checked.output + ran.output
    assert (checked.exit_code == 2) == (ran.exit_code == 2), (path, checked.output, ran.output)
    if checked.exit_code == 2:
        assert checked.stderr == ran.stderr, path


def test_validate_refuses_a_sample_time_run_refuses(write_diagram, tmp_path):
    path = write_diagram("simulation: {t_final: 1.0, dt: 0.001}\nblocks:\n"
                         "  c: {type: Constant, value: 1.0}\n"
                         "  z: {type: ZeroOrderHold, sample_time: 0.0155}\nwires:\n  - c -> z\n")
    result = cli("validate", path)
    assert result.exit_code == 2
    assert result.stderr == (
        f"error: {path}:4: block 'z' (ZeroOrderHold): sample_time = 0.0155 is not a whole "
        "multiple of dt = 0.001; a fixed-step solver steps onto every sample hit: use dt = "
        "0.00096875, which divides every sample time and offset, or an adaptive solver (rk45), "
        "which stops at each hit\n")
    agree(path, tmp_path / "out")


def test_validate_and_run_agree_on_every_bad_file_the_tests_write(tmp_path):
    files = bad_files(tmp_path / "written")
    assert len(files) > 100  # the error tests' files were found
    refused = 0
    for n, path in enumerate(files):
        if path.suffix == ".yaml":
            agree(path, tmp_path / "out" / str(n))
            refused += cli("validate", path).exit_code == 2
    assert refused > 80


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_validate_and_run_agree_on_every_shipped_diagram(path, tmp_path):
    agree(path, tmp_path / "out")
