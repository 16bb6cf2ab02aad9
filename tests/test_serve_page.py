"""The explorer's page in headless Chromium (tests/chromium.py): moving the Gamma slider of the
task-space diagram redraws the error plot with the new law e(0) e^(-Gamma t); an unknown block
type typed into the editor shows the CLI's error at its line; no console errors."""

import base64
import io
import json
import subprocess

import numpy as np
import pytest
from chromium import CHROMIUM, SKIP, DevTools, console_errors
from conftest import LECTURE
from PIL import Image
from serve_helpers import BLOCKSIM, Server, served_copy

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=SKIP)
ERROR_PLOT = 'document.querySelector(\'div.plot[data-plot-id="error-error"]\')'


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    folder = tmp_path_factory.mktemp("page")
    server = Server(served_copy(folder, LECTURE / "task_space_control.yaml"))
    chrome = DevTools(folder / "profile")
    try:
        chrome.open(server.url, 1400, 1000)
        chrome.wait("window.blocksim && window.blocksim.ready === true")
        yield server, chrome
    finally:
        chrome.close()
        server.stop()


def error_plot(chrome) -> tuple[np.ndarray, np.ndarray]:
    """t and |e| as the page's error plot holds them (plotly's own data of the graph div)."""
    data = json.loads(chrome.evaluate(
        f"JSON.stringify({{x: Array.from({ERROR_PLOT}.data[0].x), "
        f"y: Array.from({ERROR_PLOT}.data[0].y)}})"))
    return np.array(data["x"], dtype=float), np.array(data["y"], dtype=float)


def law_error(t, norm, gamma) -> float:
    law = norm[0] * np.exp(-gamma * t)
    kept = law > 1e-6 * norm[0]
    return float(np.max(np.abs(norm[kept] - law[kept]) / law[kept]))


def test_moving_the_gamma_slider_redraws_the_error_with_the_new_law(page):
    _, chrome = page
    assert law_error(*error_plot(chrome), 5.0) < 1e-5
    drawn = chrome.evaluate("window.blocksim.lastDrawn")
    chrome.evaluate("window.blocksim.setParam('Gamma', 12)")
    assert chrome.evaluate('document.querySelector(\'input.slider[data-param="Gamma"]\').value') == "12"
    chrome.wait(f"window.blocksim.lastDrawn > {drawn}")
    chrome.wait("document.querySelector('#status').dataset.state === 'ok'")
    t, norm = error_plot(chrome)
    assert law_error(t, norm, 12.0) < 1e-5 and law_error(t, norm, 5.0) > 0.5
    latency = chrome.evaluate("JSON.stringify(window.blocksim.latencies.at(-1))")
    assert json.loads(latency)["ms"] > 0
    assert console_errors(chrome) == []


def test_an_unknown_block_type_typed_in_the_editor_shows_its_error_at_its_line(page, tmp_path):
    server, chrome = page
    text = chrome.evaluate("document.querySelector('#editor').value")
    start = text.index("type: Gain") + len("type: ")
    chrome.evaluate(f"(() => {{ const e = document.querySelector('#editor'); e.focus(); "
                    f"e.setSelectionRange({start}, {start + 4}); }})()")
    chrome.call("Input.insertText", text="Gian")
    line = text[:start].count("\n") + 1
    marked = chrome.wait(f"document.querySelector('#gutter .line.error-line[data-line=\"{line}\"]')"
                          " && document.querySelector('#errors li').textContent")
    wrong = tmp_path / server.diagram.name
    wrong.write_text(chrome.evaluate("document.querySelector('#editor').value"))
    cli = subprocess.run([BLOCKSIM, "validate", wrong.name], capture_output=True, text=True,
                         cwd=tmp_path)
    assert marked == cli.stderr.strip().removeprefix("error: ")
    assert "unknown block type 'Gian'; did you mean 'Gain'?" in marked
    assert chrome.evaluate("document.querySelector('#status').dataset.state") == "invalid"
    assert console_errors(chrome) == []


def test_the_page_is_drawn(page, tmp_path):
    _, chrome = page
    assert chrome.evaluate("document.querySelectorAll('#diagram svg g.block').length") == 8
    shot = chrome.call("Page.captureScreenshot", format="png")["data"]
    image = np.asarray(Image.open(io.BytesIO(base64.b64decode(shot))).convert("RGB"), dtype=float)
    assert image.shape[:2] == (1000, 1400)
    assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 50
    assert console_errors(chrome) == []
