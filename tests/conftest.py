"""Shared test helpers: paths to the shipped diagrams and a writer for diagrams made in tests."""

from pathlib import Path

import pytest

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
