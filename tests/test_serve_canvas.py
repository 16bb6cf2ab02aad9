"""The editor's canvas (blocksim/present/vector.py) is `blocksim draw`'s picture: written from
the same marks without matplotlib drawing the figure, it has every element of draw's SVG
with the same id, class, data- attributes (boxes to the hundredth of a point) and title, the
same wire paths and the same glyphs in each text; each text is typeset once a process."""

import re
import xml.etree.ElementTree as ET

import pytest
from conftest import LECTURE, ROOT

import blocksim
from blocksim.present import vector
from blocksim.present.draw import SVG_NS, Picture, _style, svg

DIAGRAMS = sorted(LECTURE.glob("*.yaml")) + sorted((ROOT / "diagrams" / "subsystems").glob("*.yaml"))
G = f"{{{SVG_NS}}}g"


def elements(text: str) -> dict:
    """Each tagged group: its attributes, title, path data (numbers to 3 decimals), glyphs."""
    found = {}
    for group in ET.fromstring(text).iter(G):
        if group.get("class") is None:
            continue
        paths = [[round(float(v), 3) for v in re.findall(r"-?\d+\.?\d*(?:e-?\d+)?", p.get("d"))]
                 for p in group.iter(f"{{{SVG_NS}}}path") if p.get("id") is None]
        glyphs = [u.get("{http://www.w3.org/1999/xlink}href") for u in group.iter(f"{{{SVG_NS}}}use")]
        found[group.get("id")] = ({k: v for k, v in group.attrib.items() if k != "id"},
                                  group.find(f"{{{SVG_NS}}}title").text, paths, glyphs)
    return found


@pytest.mark.parametrize("path", DIAGRAMS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_canvas_has_every_element_of_blocksim_draws_svg(path):
    diagram = blocksim.load(str(path))
    with _style():
        canvas, _ = vector.svg(Picture(diagram))
    drawn, written = elements(svg(diagram)), elements(canvas)
    assert list(written) == list(drawn)  # drawn in the same order
    for gid, (attributes, title, paths, glyphs) in drawn.items():
        assert written[gid][:2] == (attributes, title), gid
        assert written[gid][3] == glyphs, gid
        if attributes["class"] == "wire":  # the line, then its head
            assert written[gid][2] == paths, gid
    assert re.search(r'viewBox="([^"]+)"', canvas).group(1).split() == [
        f"{float(v):.6g}" for v in re.search(r'viewBox="([^"]+)"', svg(diagram)).group(1).split()]


def test_each_text_is_typeset_once_and_a_renamed_block_only_its_new_name(tmp_path):
    snippets = vector.Snippets()
    text = (LECTURE / "task_space_control.yaml").read_text()
    diagram = blocksim.load(str(LECTURE / "task_space_control.yaml"))
    with _style():
        vector.svg(Picture(diagram), snippets)
        known = dict(snippets.texts)
        vector.svg(Picture(diagram), snippets)
        assert snippets.texts == known
        renamed = tmp_path / "renamed.yaml"
        renamed.write_text(text.replace("scope:", "display:").replace("-> scope.", "-> display."))
        vector.svg(Picture(blocksim.load(str(renamed))), snippets)
    assert [key[0] for key in snippets.texts if key not in known] == ["display"]
