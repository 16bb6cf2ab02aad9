"""A file subsystem opened from the editor's canvas, in headless Chromium (tests/chromium.py):
double-clicking `plant: {type: Subsystem, file: arm_with_fk.yaml}` opens a page on that file,
whose gestures edit it and whose Save writes it (with its .bak), in the served folder only;
its breadcrumb goes back to the top, which then runs as the flat diagram."""

import shutil
import time

import numpy as np
import pytest
from chromium import CHROMIUM, SKIP, DevTools, console_errors
from conftest import LECTURE, ROOT
from serve_helpers import Server
from test_serve_editor import ED, double_click, edited, made, select, text, type_into

import blocksim

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=SKIP)


def test_a_file_subsystem_opens_on_its_own_page_edits_its_file_and_goes_back(tmp_path):
    folder = tmp_path / "served"
    shutil.copytree(ROOT / "diagrams" / "subsystems", folder)
    arm = (folder / "arm_with_fk.yaml").read_text()
    server = Server(folder / "task_space_control.yaml")
    chrome = DevTools(tmp_path / "profile")
    try:
        chrome.open(server.url, 1400, 1000)
        chrome.wait("!!document.querySelector('#diagram g.block[data-block=\"plant\"]') && "
                    "document.querySelector('#status').dataset.state === 'ok'", timeout=120)
        double_click(chrome, chrome.center('#diagram g.block[data-block="plant"]'))
        chrome.wait("location.search.includes('file=arm_with_fk.yaml') && "
                    f"!!window.blocksimEditor && !!{ED}.geometry && "
                    "!!document.querySelector('#diagram g.block[data-block=\"fk\"]')", timeout=120)
        assert chrome.evaluate("document.querySelector('#breadcrumb').textContent") == "top / plant"
        assert text(chrome) == arm
        select(chrome, "fk")
        before = edited(chrome)
        type_into(chrome, '#block-info input[data-key="(name)"]', "kin", enter=True)
        made(chrome, before)
        renamed = text(chrome)
        assert renamed == arm.replace("  fk:    {", "  kin:   {").replace("robot -> fk\n", "robot -> kin\n") \
            .replace("- fk -> mu", "- kin -> mu")
        chrome.wait("document.querySelector('#status').dataset.state === 'ok'", timeout=120)
        chrome.click(chrome.center("#save"))
        saved = folder / "arm_with_fk.yaml"
        deadline = time.monotonic() + 60
        while saved.read_text() != renamed and time.monotonic() < deadline:
            time.sleep(0.05)
        assert saved.read_text() == renamed
        assert (folder / "arm_with_fk.yaml.bak").read_text() == arm
        assert console_errors(chrome) == []
        chrome.click(chrome.center("#breadcrumb button.crumb"))
        chrome.wait("!location.search.includes('file=') && !!window.blocksimEditor && "
                    "!!document.querySelector('#diagram g.block[data-block=\"jinv\"]') && "
                    "document.querySelector('#status').dataset.state === 'ok'", timeout=120)
        assert chrome.evaluate("document.querySelector('#breadcrumb').hidden") is True
    finally:
        chrome.close()
        server.stop()
    flat = blocksim.load(str(LECTURE / "task_space_control.yaml")).run(engine="numpy")
    grouped = blocksim.load(str(folder / "task_space_control.yaml")).run(engine="numpy")
    assert np.array_equal(grouped["plant.kin.mu"], flat["fk.mu"])
    assert np.array_equal(grouped["plant.robot.q"], flat["robot.q"])
