"""What a command imports: `blocksim --help` needs click alone, and a run without plots
neither networkx nor matplotlib nor, when it is short, tqdm (each costs more than a short
run's simulation); and how the script ends its process."""

import os
import subprocess
import sys

import pytest
from conftest import LECTURE

HEAVY = ("numpy", "networkx", "matplotlib", "scipy", "yaml", "tqdm", "llvmlite")


def imported_by(code: str) -> set[str]:
    """The top-level packages a fresh Python has imported after running `code`."""
    done = subprocess.run([sys.executable, "-c", f"{code}\nimport sys\n"
                           "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))"],
                          check=True, capture_output=True, text=True)
    return set(done.stdout.splitlines()[-1].split())


def test_help_imports_none_of_the_heavy_packages():
    found = imported_by("from blocksim.cli import main\n"
                        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert "click" in found and not found & set(HEAVY)


def test_import_blocksim_imports_its_names_when_they_are_used():
    assert not imported_by("import blocksim") & set(HEAVY)
    found = imported_by("import blocksim\nassert blocksim.Diagram.__name__ == 'Diagram'")
    assert "numpy" in found


def test_a_run_without_plots_needs_neither_networkx_nor_matplotlib(tmp_path):
    found = imported_by("from blocksim.cli import main\ntry:\n"
                        f"    main(['run', {str(LECTURE / 'task_space_control.yaml')!r}, "
                        f"'--no-plots', '--t-final', '0.1', '-o', {str(tmp_path)!r}])\n"
                        "except SystemExit:\n    pass")
    assert "numpy" in found and "yaml" in found
    assert not found & {"networkx", "matplotlib", "tqdm"}  # tqdm: once a run lasts 2 s
    # the compiler's process, a pool of threads, sample times' arithmetic, a URDF's XML
    # parser: not this run's
    assert not found & {"subprocess", "concurrent", "fractions", "xml"}
    assert (tmp_path / "run.json").exists()


def test_the_progress_bar_is_made_once_the_run_has_lasted_and_shows_an_earlier_warning(
        monkeypatch):
    from blocksim import progress as shown
    monkeypatch.setattr(shown, "DELAY", 1e9)  # not yet
    progress = shown.Progress(5000)
    progress(0, 5000)
    progress.set_postfix_str("stiff: ~2,000 steps/sample, try radau")
    assert progress.bar is None
    monkeypatch.setattr(shown, "DELAY", 0.0)  # the run has lasted DELAY s
    progress(1000, 5000)
    assert (progress.bar.n, progress.bar.total) == (1000, 5000)
    assert progress.bar.postfix == "stiff: ~2,000 steps/sample, try radau"
    progress(5000, 5000)
    assert progress.bar.n == 5000
    progress.close()


def test_an_unknown_name_is_an_attribute_error():
    import blocksim
    with pytest.raises(AttributeError, match="^module 'blocksim' has no attribute 'Simulate'$"):
        blocksim.Simulate  # noqa: B018
    assert "Simulate" not in dir(blocksim) and "load" in dir(blocksim)


def test_a_run_of_blocksim_s_own_block_types_reads_no_plugin_metadata(tmp_path):
    done = subprocess.run([sys.executable, "-c", "import sys\nfrom blocksim.cli import main\ntry:\n"
                           f"    main(['run', {str(LECTURE / 'task_space_control.yaml')!r}, "
                           f"'--no-plots', '--t-final', '0.1', '-o', {str(tmp_path)!r}])\n"
                           "except SystemExit:\n    pass\n"
                           "print('importlib.metadata' in sys.modules)"],
                          check=True, capture_output=True, text=True)
    assert done.stdout.splitlines()[-1] == "False"  # it is read for a type not built in


def test_the_script_ends_once_its_output_is_flushed_and_its_exit_handlers_ran(tmp_path):
    """`blocksim` (cli.entry) ends its process without Python's teardown, after the command:
    its exit code, every exit handler run (here one that writes a file and prints, as the
    compiler's process is stopped and temporary folders removed) and the output whole; a
    command that leaves a thread running ends as Python ends it, its threads joined."""
    script = ("import atexit, sys, threading, time\n"
              "from pathlib import Path\n"
              "from blocksim.cli import entry\n"
              "mark = Path(sys.argv[1])\n"
              "atexit.register(lambda: print(mark.write_text('ran') and 'handler ran'))\n"
              "if sys.argv[2] == 'thread':\n"
              "    threading.Thread(target=lambda: (time.sleep(0.3), print('joined'))).start()\n"
              "sys.argv[:3] = ['blocksim']\n"
              "entry()\n")
    buffered = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # as a user's
    for case, argv, code, stream, said in (
            ("done", ["validate", str(LECTURE / "task_space_control.yaml")], 0, "stdout",
             "ok: 8 blocks"),
            ("wrong", ["validate", str(tmp_path / "missing.yaml")], 2, "stderr",
             "missing.yaml: no such file"),
            ("thread", ["validate", str(LECTURE / "task_space_control.yaml")], 0, "stdout",
             "joined")):
        mark = tmp_path / f"{case}.txt"
        done = subprocess.run([sys.executable, "-c", script, str(mark), case, *argv],
                              capture_output=True, text=True, env=buffered)
        assert done.returncode == code, done.stderr
        written = getattr(done, stream)
        assert said in written and written.endswith("\n")
        assert mark.read_text() == "ran" and done.stdout.endswith("handler ran\n")
