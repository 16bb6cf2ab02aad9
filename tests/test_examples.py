"""The examples run and print laws that hold: each deviation they report is at solver precision."""

import subprocess
import sys

from conftest import ROOT


def run(script, *args):
    return subprocess.run([sys.executable, str(ROOT / "examples" / script), *args],
                          capture_output=True, text=True, check=True).stdout


def test_task_space_api_example_follows_the_exponential_law():
    last = run("task_space_api.py").splitlines()[-1]
    assert last.startswith("largest deviation from mu_tilde(0) e^(-Gamma t): ")
    assert float(last.split(": ")[1]) < 1e-9


def test_lecture_law_check_reports_every_diagram_within_tolerance():
    rows = run("check_lecture_laws.py").splitlines()[1:]
    assert len(rows) == 6
    assert all(float(row.split()[-1]) < 1e-9 for row in rows)
