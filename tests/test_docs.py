"""The documentation site's generated parts, checked without running Sphinx (.ci/run builds the
site): a gallery page for every shipped diagram, a reference entry for every block type, and
a README whose links lead somewhere."""

import re
import sys
from pathlib import Path

import pytest

from blocksim import Block, Param, Port
from blocksim.library import CATALOGUE

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import blockref  # noqa: E402
import gallery  # noqa: E402


def test_the_gallery_lists_every_shipped_diagram_once():
    shipped = sorted((ROOT / "diagrams").glob("*/*.yaml"))
    listed = gallery.diagram_files()
    assert sorted(listed) == shipped
    assert len({gallery.page_name(f) for f in listed}) == len(shipped)
    index = gallery.index(listed)
    assert [line for line in index.splitlines() if line.startswith("/gallery/")] == [
        f"/{gallery.page_name(f)}" for f in listed]


@pytest.mark.parametrize("path", sorted((ROOT / "diagrams").glob("*/*.yaml")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_each_gallery_page_is_written_from_its_file(path):
    text = gallery.page(path, "OUTCOME")
    relative = path.relative_to(ROOT).as_posix()
    comment = [line[2:] for line in path.read_text().splitlines()
               if line.startswith("# ")][:2]
    assert comment and all(line.strip() in text for line in comment)  # the law, from the header
    assert f"blocksim run {relative}" in text
    assert f"/_generated/{path.parent.name}/{path.stem}.svg" in text
    assert "OUTCOME" in text
    include = re.search(r"\{literalinclude\} /\.\./(\S+)", text).group(1)
    assert (ROOT / include).resolve() == path.resolve()
    title = re.search(r"^title: (.+)$", path.read_text(), re.M)
    if title:
        assert text.startswith(f"# {title.group(1).strip().strip(chr(34))}\n")


def test_the_gallery_runs_a_file_no_longer_than_it_says_and_at_most_the_short_time():
    assert gallery.short_time(10.0) == gallery.SHORT
    assert gallery.short_time(2.0) == 2.0
    assert gallery.short_time(None) == gallery.SHORT


def test_every_block_type_has_its_reference_entry():
    shipped = {name: cls for name, cls in CATALOGUE.items() if cls.origin == "blocksim"}
    assert {name: lacks for name, lacks in blockref.incomplete().items() if name in shipped} == {}
    page = blockref.page()
    headings = re.findall(r"^### (\w+)$", page, re.M)
    assert sorted(headings) == sorted([*CATALOGUE, "Subsystem"])  # other tests may register more
    for name, cls in shipped.items():
        assert cls.equation in page.replace("\\|", "|")
        for param in cls.params:
            assert f"| `{param.name}` |" in page


def test_a_block_type_without_reference_text_is_named_with_what_it_lacks():
    class Bare(Block):
        params = (Param("k", ""),)

        def __init__(self, k=1.0):
            self.inputs, self.outputs = (Port("in"),), (Port("out"),)

    assert blockref.missing(Bare) == [
        "a docstring", "a 'Ports: inputs -> outputs' line in its docstring", "an equation",
        "a doc for parameter 'k'"]


def test_the_topics_page_lists_every_page_in_its_folder():
    text = (ROOT / "docs" / "topics" / "index.md").read_text()
    assert re.search(r"```\{toctree\}\n(:[\w-]+:.*\n)*:glob:\n(:[\w-]+:.*\n)*\n\*\n```", text)


README = (ROOT / "README.md").read_text()


def test_the_readme_is_a_front_page():
    assert len(README.splitlines()) <= 200
    assert ("python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/blocksim run "
            "diagrams/lecture38/task_space_control.yaml") in README
    assert ('python3 -m venv .venv && .venv/bin/pip install -e ".[test,distributed,fast,pandas,'
            'serve]" && .venv/bin/python -m pytest -q') in README
    start, end = README.index("<!-- speed-table:start -->"), README.index("<!-- speed-table:end -->")
    assert start < end and "|---|" in README[start:end]


@pytest.mark.parametrize("target", sorted(set(re.findall(r"\]\(([^)#\s]+)[^)]*\)", README))))
def test_the_readme_links_lead_to_files_in_the_repository(target):
    assert not re.match(r"\w+://", target)
    assert (ROOT / target).exists()
