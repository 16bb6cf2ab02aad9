"""The README's Speed table is the one benchmarks/run.py made: the same columns and cases as
the table of the last benchmark output file (benchmarks/results/), whatever the numbers."""

import json
import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import speed_table  # noqa: E402


def readme_table() -> str:
    text = (ROOT / "README.md").read_text()
    start, end = speed_table.region(text)
    return text[start:end]


def test_the_readme_table_has_the_shape_of_the_last_benchmark_s():
    figures = json.loads(speed_table.latest().read_text())
    made = speed_table.shape(speed_table.table(figures))
    assert made[0] == speed_table.HEADER
    assert len(made) == 1 + len(speed_table.rows(figures))
    assert speed_table.shape(readme_table()) == made


def test_write_fills_the_region_and_keeps_the_rest(tmp_path):
    figures = json.loads(speed_table.latest().read_text())
    page = tmp_path / "speed.md"
    page.write_text(f"# Speed\n\nbefore\n{speed_table.START}\nold table\n{speed_table.END}\nafter\n")
    speed_table.write(page, speed_table.latest())
    text = page.read_text()
    assert text.startswith(f"# Speed\n\nbefore\n{speed_table.START}\n")
    assert text.endswith(f"{speed_table.END}\nafter\n") and "old table" not in text
    start, end = speed_table.region(text)
    assert text[start:end] == f"\n{speed_table.table(figures)}"
    speed_table.write(page, speed_table.latest())
    assert page.read_text() == text  # once more: the same page


def test_a_table_of_another_shape_is_told_apart():
    table = "| a | b |\n|---|---|\n| x | 1 |\n| y | 2 |\n"
    assert speed_table.shape(table) == [["a", "b"], ["x", "2"], ["y", "2"]]
    assert speed_table.shape(table.replace("| y | 2 |", "| y | 2 | 3 |")) != speed_table.shape(table)
    assert speed_table.shape(table.replace("| y | 2 |\n", "")) != speed_table.shape(table)
    assert speed_table.shape(table.replace("| 1 |", "| 9 |")) == speed_table.shape(table)


def test_a_page_without_the_markers_is_refused(tmp_path):
    page = tmp_path / "speed.md"
    page.write_text("# Speed\n")
    with pytest.raises(ValueError, match="no <!-- speed-table:start --> ... "
                                         "<!-- speed-table:end --> region"):
        speed_table.write(page, speed_table.latest())
