"""The explorer as an editor, in headless Chromium driven by real pointer drags and keys
(tests/chromium.py): from `blocksim serve --new`, the lecture's task-space scheme is dragged
in from the palette, wired port to port, its parameters typed in the panel, and saved; the
file validates and runs to the lecture file's traces exactly. A second driver into error.in1
is refused with validate's message; three gestures undone give the file back byte for byte.

BLOCKSIM_SCREENSHOTS=FOLDER also writes the empty canvas, the drawn scheme, a refused gesture
and the grouped subsystem open there as PNGs (docs/topics/editor-*.png are made so)."""

import base64
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from chromium import CHROMIUM, SKIP, DevTools, console_errors
from conftest import LECTURE
from serve_helpers import BLOCKSIM, Server, count_aheads
from test_serve_moves import whole

import blocksim
from blocksim.serve.edits import add_wire

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=SKIP)
ED = "window.blocksimEditor"
SECTIONS = ("parameters:\n  Gamma: 5.0     # the task error decays as e^(-Gamma t)\n  period: 5\n\n"
            "robots:\n  arm: {model: planar, links: [1.0, 0.8]}\n")
# (type, cell, its parameters as typed in the panel (the last one makes it whole), its name)
BLOCKS = [
    ("TrajectoryPlanner", (0, 0), [("center", "[1.0, 0.5]"), ("radius", "0.3"),
                                   ("period", "period"), ("profile", "circle")], "planner"),
    ("Sum", (1, 0), [("signs", '"+-"')], "error"),
    ("Gain", (2, 0), [("gain", "Gamma")], "gamma"),
    ("Sum", (3, 0), [("signs", '"++"')], "command"),
    ("JacobianInverse", (4, 0), [("robot", "arm")], "jinv"),
    ("RobotKinematics", (5, 0), [("q0", "[0.3, 1.2]"), ("robot", "arm")], "robot"),
    ("Scope", (6, 0), [("n", "2")], "scope"),
    ("ForwardKinematics", (5, 1), [("robot", "arm")], "fk"),
]
WIRES = [("planner.pos", "error.in1"), ("fk.mu", "error.in2"), ("error.out", "gamma.in"),
         ("planner.vel", "command.in1"), ("gamma.out", "command.in2"), ("command.out", "jinv.v"),
         ("robot.q", "jinv.q"), ("jinv.qdot", "robot.qdot"), ("robot.q", "fk.q"),
         ("planner.pos", "scope.in1"), ("fk.mu", "scope.in2")]


def shoot(chrome, name: str) -> None:
    folder = os.environ.get("BLOCKSIM_SCREENSHOTS")
    if folder:
        data = chrome.call("Page.captureScreenshot", format="png")["data"]
        Path(folder, f"editor-{name}.png").write_bytes(base64.b64decode(data))


@pytest.fixture(scope="module")
def editor(tmp_path_factory):
    folder = tmp_path_factory.mktemp("editor")
    server = Server(folder / "scheme.yaml", new=True)
    chrome = DevTools(folder / "profile")
    try:
        chrome.open(server.url, 1400, 1000)
        chrome.wait(f"{ED}.palette.length > 0 && document.querySelector('#diagram svg.empty-canvas')"
                    " && window.blocksim.diagram")
        yield server, chrome
    finally:
        chrome.close()
        server.stop()


def text(chrome) -> str:
    return chrome.evaluate("document.querySelector('#editor').value")


def edited(chrome) -> int:
    return chrome.evaluate(f"{ED}.lastEdited ? {ED}.lastEdited.seq : 0")


def made(chrome, before: int) -> None:
    """Wait for the gesture after `before` to be made and its canvas drawn."""
    try:
        chrome.wait(f"{ED}.lastEdited && {ED}.lastEdited.seq > {before} && "
                    f"{ED}.drawnSeq >= {ED}.lastEdited.seq")
    except TimeoutError:
        shoot(chrome, "failure")
        refused = chrome.evaluate(f"JSON.stringify({ED}.refusals)")
        status = chrome.evaluate("document.querySelector('#status').title")
        raise AssertionError(f"no gesture made; refused: {refused}; status: {status}") from None


def cell_point(chrome, column: int, row: int) -> tuple[float, float]:
    """The page point of a cell of the canvas's grid, from the drawing's columns and rows
    (spaced as they are, or as an empty canvas's) as the editor snaps to them."""
    return tuple(chrome.evaluate(f"""(() => {{
        const g = {ED}.geometry, svg = document.querySelector('#diagram svg');
        const at = (cells, k, start, spacing) => {{
            const known = Object.entries(cells).map(([i, v]) => [+i, +v]).sort((a, b) => a[0] - b[0]);
            if (!known.length) return start + k * spacing;
            const gaps = known.slice(1).map(([i, v], j) => (v - known[j][1]) / (i - known[j][0]));
            const each = gaps.length ? gaps.reduce((a, b) => a + b) / gaps.length : spacing;
            const near = known.find(([i]) => i === k);
            return near ? near[1] : known.at(-1)[1] + (k - known.at(-1)[0]) * each;
        }};
        const p = svg.createSVGPoint();
        p.x = at(g.columns, {column}, 60, 130);
        p.y = at(g.rows, {row}, 70, 90);
        const s = p.matrixTransform(svg.getScreenCTM());
        return [s.x, s.y];
    }})()"""))


def palette_item(chrome, type_name: str) -> tuple[float, float]:
    chrome.evaluate(f"(() => {{ const s = document.querySelector('#palette-search'); s.value = "
                    f"{json.dumps(type_name)}; s.dispatchEvent(new Event('input')); "
                    f"document.querySelector('.palette-item[data-type=\"{type_name}\"]')"
                    ".scrollIntoView({block: 'center'}); })()")
    return chrome.center(f'.palette-item[data-type="{type_name}"]')


def type_into(chrome, selector: str, value: str, enter: bool = False) -> None:
    """Click the field, select what it holds, type `value` over it: typed once the field
    holds the focus, which a late answer redrawing the panel may have moved from under
    the click's point."""
    chrome.click(chrome.center(selector))
    chrome.wait(f"(() => {{ const e = document.querySelector({json.dumps(selector)}); "
                "e.select(); return document.activeElement === e; })()")
    chrome.call("Input.insertText", text=value)
    if enter:
        chrome.key("Enter", "Enter", keycode=13)


def select(chrome, block: str) -> None:
    chrome.evaluate("document.querySelector('#palette-search').blur()")
    chrome.click(chrome.center(f'#diagram g.block[data-block="{block}"]'))
    chrome.wait(f"document.querySelector('#block-info').dataset.block === '{block}'")


def port(chrome, signal: str, io: str) -> tuple[float, float]:
    block, name = signal.split(".")
    return chrome.center(f'circle.port-handle.{io}[data-block="{block}"][data-port="{name}"]')


def validate(folder: Path, name: str, text: str) -> subprocess.CompletedProcess:
    path = folder / name
    path.write_text(text)
    return subprocess.run([BLOCKSIM, "validate", name], capture_output=True, text=True, cwd=folder)


def written(server, page: str, timeout: float = 60.0) -> str:
    """The diagram file once it holds the page's text (saved), polled: the status line that
    says "saved" may be overwritten at once by the run that follows."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.diagram.read_text() == page:
            return page
        time.sleep(0.05)
    raise TimeoutError(f"{server.diagram} never held the page's text")


def test_the_lecture_scheme_drawn_from_new_runs_as_the_lecture_file(editor, tmp_path):
    server, chrome = editor
    shoot(chrome, "empty")
    start = text(chrome)
    at, end = start.index("parameters:\n"), start.index("parameters:\n") + len("parameters:\n")
    chrome.evaluate(f"(() => {{ const e = document.querySelector('#editor'); e.focus(); "
                    f"e.setSelectionRange({at}, {end}); }})()")
    chrome.call("Input.insertText", text=SECTIONS)
    chrome.wait("window.blocksim.diagram.text.includes('robots:')")

    for type_name, cell, _, _ in BLOCKS:
        before = edited(chrome)
        chrome.drag(palette_item(chrome, type_name), cell_point(chrome, *cell))
        made(chrome, before)
    names = {}
    for (type_name, cell, params, name), auto in zip(BLOCKS, json.loads(chrome.evaluate(
            "JSON.stringify(Object.keys(window.blocksim.diagram.blocks))"))):
        names[auto] = name
        assert json.loads(chrome.evaluate(f"JSON.stringify({ED}.geometry.blocks['{auto}'])"))[
            "column"] == cell[0]
        select(chrome, auto)
        for key, value in params:
            before = edited(chrome)
            type_into(chrome, f'#block-info input[data-key="{key}"]', value)
            made(chrome, before)
        if auto != name:
            before = edited(chrome)
            type_into(chrome, '#block-info input[data-key="(name)"]', name, enter=True)
            made(chrome, before)
    count_aheads(chrome)
    for k, (source, target) in enumerate(WIRES):  # the first wire's end rests on its input
        before = edited(chrome)
        chrome.drag(port(chrome, source, "out"), port(chrome, target, "in"), rest=0.3 * (k == 0))
        made(chrome, before)
    assert chrome.evaluate("window.aheads") >= 1  # it was drawn ahead
    chrome.wait("document.querySelector('#status').dataset.state === 'ok'", timeout=120)
    chrome.evaluate("(() => { const s = document.querySelector('#palette-search'); s.value = ''; "
                    "s.dispatchEvent(new Event('input')); })()")
    shoot(chrome, "scheme")
    whole(chrome, "scheme.yaml")  # patched by 40 gestures, the drawing of the text

    chrome.click(chrome.center("#save"))
    saved = written(server, text(chrome))
    assert saved == text(chrome)
    assert "# the task error decays as e^(-Gamma t)" in saved
    assert "layout: {column: 5, row: 1}" in saved.split("fk:")[1].splitlines()[0]
    assert validate(tmp_path, "scheme.yaml", saved).returncode == 0
    drawn = blocksim.load(str(server.diagram)).run(engine="numpy")
    lecture = blocksim.load(str(LECTURE / "task_space_control.yaml")).run(engine="numpy")
    assert sorted(drawn.names) == sorted(lecture.names)
    for name in lecture.names:
        assert np.array_equal(drawn[name], lecture[name]), name
    assert console_errors(chrome) == []
    timings = json.loads(chrome.evaluate(f"JSON.stringify({ED}.timings)"))
    print("gesture to redrawn canvas [ms]:", {op: round(float(np.median(
        [t["ms"] for t in timings if t["op"] == op])), 1) for op in {t["op"] for t in timings}})


def test_a_second_driver_into_error_in1_is_refused_with_validates_message(editor, tmp_path):
    server, chrome = editor
    before, refusals = text(chrome), chrome.evaluate(f"{ED}.refusals.length")
    chrome.drag(port(chrome, "gamma.out", "out"), port(chrome, "error.in1", "in"))
    chrome.wait(f"{ED}.refusals.length > {refusals}")
    cli = validate(tmp_path, "scheme.yaml", add_wire(before, "gamma.out", "error.in1"))
    assert cli.returncode == 2 and "input 'error.in1' has two wires" in cli.stderr
    assert chrome.evaluate("document.querySelector('#refusal').textContent") == \
        cli.stderr.strip().removeprefix("error: ")
    shoot(chrome, "refused")
    assert text(chrome) == before == server.diagram.read_text()


def test_three_gestures_undone_give_the_file_back_byte_for_byte(editor):
    server, chrome = editor
    saved = server.diagram.read_text()
    before = edited(chrome)
    chrome.drag(chrome.center('#diagram g.block[data-block="scope"]'), cell_point(chrome, 7, 1))
    made(chrome, before)
    moved = text(chrome)
    assert [line.split(":", 1)[1].strip() for line in moved.splitlines() if line.startswith("  scope:")] \
        == ["{type: Scope, layout: {column: 7, row: 1}, n: 2}"]
    select(chrome, "gamma")
    before = edited(chrome)
    type_into(chrome, '#block-info input[data-key="gain"]', "7")
    made(chrome, before)
    select(chrome, "command")
    before = edited(chrome)
    type_into(chrome, '#block-info input[data-key="(name)"]', "cmd", enter=True)
    made(chrome, before)
    renamed = text(chrome)
    assert "command" not in renamed
    assert {"  - planner.vel -> cmd.in1", "  - gamma.out -> cmd.in2", "  - cmd.out -> jinv.v"} <= \
        set(renamed.splitlines())
    assert "# the task error decays as e^(-Gamma t)" in renamed
    chrome.evaluate("document.activeElement.blur()")
    for _ in range(3):
        chrome.key("z", "KeyZ", modifiers=2, keycode=90)
    chrome.wait(f"document.querySelector('#editor').value === {json.dumps(saved)}")
    chrome.key("Z", "KeyZ", modifiers=2 | 8, keycode=90)
    chrome.wait(f"document.querySelector('#editor').value === {json.dumps(moved)}")
    chrome.wait(f"window.blocksim.diagram.text === {json.dumps(moved)}")
    whole(chrome, "scheme.yaml")
    assert console_errors(chrome) == []


def test_the_robot_and_its_kinematics_grouped_on_the_canvas_run_as_the_flat_diagram(editor):
    server, chrome = editor
    flat = blocksim.load(str(LECTURE / "task_space_control.yaml")).run(engine="numpy")
    for block in ("robot", "fk"):
        point = chrome.center(f'#diagram g.block[data-block="{block}"]')
        chrome.call("Input.dispatchMouseEvent", type="mousePressed", x=point[0], y=point[1],
                    button="left", buttons=1, clickCount=1, modifiers=8)
        chrome.call("Input.dispatchMouseEvent", type="mouseReleased", x=point[0], y=point[1],
                    button="left", buttons=0, clickCount=1, modifiers=8)
    chrome.wait(f"{ED}.chosen.size === 2")
    before = edited(chrome)
    chrome.click(chrome.center("#group"))
    made(chrome, before)
    chrome.wait("document.querySelector('#status').dataset.state === 'ok'", timeout=120)
    assert chrome.evaluate("document.querySelectorAll('#diagram g.block[data-block=\"plant\"]').length") == 1
    chrome.click(chrome.center("#save"))
    saved = written(server, text(chrome))
    assert "  plant:\n    type: Subsystem\n    diagram:\n" in saved
    grouped = blocksim.load(str(server.diagram)).run(engine="numpy")
    for inner, outer in [("plant.fk.mu", "fk.mu"), ("plant.robot.q", "robot.q"), ("jinv.qdot", "jinv.qdot")]:
        assert np.array_equal(grouped[inner], flat[outer])
    assert console_errors(chrome) == []


def double_click(chrome, point) -> None:
    for count in (1, 2):
        for kind, buttons in (("mousePressed", 1), ("mouseReleased", 0)):
            chrome.call("Input.dispatchMouseEvent", type=kind, x=point[0], y=point[1],
                        button="left", buttons=buttons, clickCount=count)


def test_the_subsystem_opened_on_the_canvas_is_edited_inside_and_runs_as_the_flat_diagram(editor):
    server, chrome = editor
    flat = blocksim.load(str(LECTURE / "task_space_control.yaml")).run(engine="numpy")
    double_click(chrome, chrome.center('#diagram g.block[data-block="plant"]'))
    chrome.wait("!document.querySelector('#breadcrumb').hidden && "
                "!!document.querySelector('#diagram g.block[data-block=\"fk\"]')")
    assert chrome.evaluate("document.querySelector('#breadcrumb').textContent") == "top / plant"
    assert chrome.evaluate("document.querySelectorAll('#diagram g.block[data-block=\"jinv\"]').length") == 0
    shoot(chrome, "subsystem")
    outer = text(chrome)
    select(chrome, "fk")
    before = edited(chrome)
    type_into(chrome, '#block-info input[data-key="(name)"]', "kin", enter=True)
    made(chrome, before)
    renamed = text(chrome)
    changed = [(a, b) for a, b in zip(outer.splitlines(), renamed.splitlines()) if a != b]
    assert len(renamed.splitlines()) == len(outer.splitlines())
    assert len(changed) == 3 and all(" ".join(b.split()) == " ".join(a.replace("fk", "kin").split())
                                     for a, b in changed)  # its line and its two wires
    chrome.wait("!!document.querySelector('#diagram g.block[data-block=\"kin\"]')")
    whole(chrome, "scheme.yaml")  # the inner diagram's
    chrome.click(chrome.center("#breadcrumb button.crumb"))
    chrome.wait("document.querySelector('#breadcrumb').hidden && "
                "!!document.querySelector('#diagram g.block[data-block=\"jinv\"]')")
    chrome.wait("document.querySelector('#status').dataset.state === 'ok'", timeout=120)
    chrome.click(chrome.center("#save"))
    saved = written(server, text(chrome))
    grouped = blocksim.load(str(server.diagram)).run(engine="numpy")
    for inner, outer_name in [("plant.kin.mu", "fk.mu"), ("plant.robot.q", "robot.q")]:
        assert np.array_equal(grouped[inner], flat[outer_name])
    assert "kin" in saved and console_errors(chrome) == []
