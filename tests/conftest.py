"""Shared test helpers: paths to the shipped diagrams, a writer for diagrams made in tests, and
rotations written out independently of blocksim."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

if os.environ.get("BLOCKSIM_HIDE_NUMBA"):  # the plain install, as the README's first command
    sys.modules["numba"] = None            # makes it (.ci/run runs the fused suites so)

ROOT = Path(__file__).resolve().parent.parent
LECTURE = ROOT / "diagrams" / "lecture38"


@pytest.fixture
def write_diagram(tmp_path):
    """Write YAML text to a file in tmp_path and return its path."""
    def write(text: str, name: str = "diagram.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path
    return write


def rodrigues(v):
    """exp(S(v)) for one rotation vector, written out here."""
    angle = np.linalg.norm(v)
    if angle == 0:
        return np.eye(3)
    k = v / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
