"""report.html: self-contained (no network), every wire's plot present; opened in headless
Chromium through its DevTools protocol (tests/chromium.py): no console errors,
every wire's plot drawn, and a screenshot that is not blank."""

import base64
import io
import json
import re
import time

import numpy as np
import pytest
from chromium import CHROMIUM, SKIP, DevTools, console_errors
from conftest import LECTURE
from PIL import Image

import blocksim
from blocksim.present.report import render, write_report


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    result = blocksim.load(LECTURE / "task_space_control.yaml").run(t_final=2.0, dt=1e-3)
    path = tmp_path_factory.mktemp("report") / "report.html"
    write_report(result, path)
    return result, path


def test_report_is_self_contained(report):
    _, path = report
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=\"(?!data:)", text)
    assert not re.search(r"url\(\s*['\"]?https?:", text)
    assert "Plotly" in text and "<svg" in text


def test_report_has_a_plot_for_every_wire_and_the_tables(report):
    result, path = report
    text = path.read_text(encoding="utf-8")
    plotted = dict(re.findall(r'class="card wire-plot" data-signal="([^"]+)" data-wires="([^"]+)"', text))
    for wire in result.diagram.wires:
        assert wire.target_signal in json.loads(plotted[wire.source_signal].replace("&quot;", '"'))
    assert set(plotted) == set(result.names)
    assert 'data-scope="scope"' in text
    assert "largest difference from its law" in text and "Gamma" in text


def test_report_shows_the_arm_moving(report):
    result, path = report
    found = re.findall(r'<img alt="([^"]+)" src="data:image/gif;base64,([^"]+)">',
                       path.read_text(encoding="utf-8"))
    assert [alt for alt, _ in found] == ["robot moving"]
    gif = Image.open(io.BytesIO(base64.b64decode(found[0][1])))
    assert gif.format == "GIF" and gif.n_frames == 120


def test_a_report_without_an_arm_has_no_animation(write_diagram):
    path = write_diagram("""
simulation: {t_final: 0.5, dt: 0.01}
blocks:
  c: {type: Constant, value: 1.0}
  i: {type: Integrator}
wires:
  - c -> i
""")
    text = render(blocksim.load(path).run())
    assert "<h2>The arm moving</h2>" not in text and "data:image/gif" not in text


def test_a_failed_run_still_reports_what_it_computed(write_diagram):
    path = write_diagram("""
blocks:
  c: {type: Constant, value: 10.0}
  i: {type: Integrator}
  g: {type: Gain, gain: 1e308}
wires:
  - c -> i
  - i -> g
""")
    diagram = blocksim.load(path)
    try:
        result = diagram.run(t_final=5.0, dt=0.5)
    except blocksim.SimulationError as error:
        result = error.partial
    assert result.error is not None
    assert "The run failed" in render(result)


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP)
def test_report_opens_in_headless_chromium(report, tmp_path):
    result, path = report
    chrome = DevTools(tmp_path / "profile")
    try:
        chrome.open(path.as_uri(), 1280, 1600)
        drawn, deadline = None, time.monotonic() + 60
        while time.monotonic() < deadline:
            drawn = chrome.evaluate("""document.readyState === "complete" && JSON.stringify(
                Array.from(document.querySelectorAll('.wire-plot')).map(card => [
                card.dataset.signal,
                card.querySelectorAll('.js-plotly-plot .scatterlayer .trace').length]))""")
            if drawn and all(n for _, n in json.loads(drawn)):
                break
            time.sleep(0.2)
        traces = dict(json.loads(drawn))
        for wire in result.diagram.wires:
            shape = result.shapes[wire.source_signal]
            assert traces[wire.source_signal] == int(np.prod(shape)), wire
        shot = chrome.call("Page.captureScreenshot", format="png")["data"]
    finally:
        chrome.close()
    assert console_errors(chrome) == []
    image = np.asarray(Image.open(io.BytesIO(base64.b64decode(shot))).convert("RGB"), dtype=float)
    assert image.shape[:2] == (1600, 1280)
    assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 50
