"""A gesture on a large diagram, fast: a move is known without validating the text again
(blocksim/serve/draft.py `moved`: it changes only a `layout:` hint, which nothing validate
checks reads), the page's canvas gets a patch of the drawing it shows
(blocksim/serve/canvas.py), which rebuilds the whole drawing exactly, in Python here and in
the page (headless Chromium), and a file is read by libyaml's parser where PyYAML has it, as
PyYAML's own parser reads it (blocksim/files/yamltext.py)."""

import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from chromium import CHROMIUM, SKIP, DevTools, console_errors
from conftest import LECTURE, ROOT
from serve_helpers import Server, count_aheads

pytest.importorskip("ruamel.yaml", reason="blocksim[serve] is not installed")
from blocksim.files import yamltext  # noqa: E402
from blocksim.present.draw import Picture, _style  # noqa: E402
from blocksim.present.vector import Drawing, Piece, Snippets, draw  # noqa: E402
from blocksim.serve import canvas, edits  # noqa: E402
from blocksim.serve.draft import drawing, examine, moved  # noqa: E402
from blocksim.serve.folder import Folder  # noqa: E402
from blocksim.serve.session import Session, Worker  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from serve_latency import chains  # noqa: E402

TASK = (LECTURE / "task_space_control.yaml").read_text()
CHAINS = chains(3, 6)
BLOCK_STYLE = TASK.replace("  fk:      {type: ForwardKinematics, robot: arm}\n",
                           "  fk:\n    type: ForwardKinematics\n    robot: arm\n")


def lines(mapping) -> tuple:
    """A mapping as read, with the line of it, of each key, and of each value's keys."""
    return (dict(mapping), mapping.line, mapping.lines,
            {k: (v.line, v.lines) for k, v in mapping.items() if hasattr(v, "lines")})


@pytest.mark.parametrize("text, block, cells", [
    (TASK, "fk", [(5, 1), (6, 2)]), (TASK, "scope", [(7, 1), (7, 0)]),
    (CHAINS, "g1_2", [(2, 5), (9, 0)]), (CHAINS, "c0", [(0, 3), (0, 0)]),
], ids=["task-fk", "task-scope", "chains-gain", "chains-source"])
def test_a_move_is_known_without_validating_again_as_validation_reads_it(text, block, cells):
    before = examine(text, "d.yaml")
    for cell in cells:  # a hint added, then changed
        new = edits.move_block(text, block, *cell)
        fast, full = moved(before, new, block, *cell), examine(new, "d.yaml")
        assert full.diagram is not None and full.errors == []
        assert fast.spec == full.spec
        assert lines(fast.spec.blocks[block].params) == lines(full.spec.blocks[block].params)
        assert lines(fast.spec.top["blocks"][block]) == lines(full.spec.top["blocks"][block])
        assert fast.errors == [] and fast.diagram.spec is fast.spec
        assert fast.runs_as == (before.runs_as or before.text)  # the traces of the text first read
        before, text = fast, new


def test_a_move_that_adds_a_line_is_validated_again():
    assert "  fk:\n    type:" in BLOCK_STYLE
    new = edits.move_block(BLOCK_STYLE, "fk", 5, 1)
    assert new.count("\n") == BLOCK_STYLE.count("\n") + 1
    assert moved(examine(BLOCK_STYLE, "d.yaml"), new, "fk", 5, 1) is None


def replayed(shown, patch: dict) -> str:
    """The SVG of the Drawing `shown` once `patch` is applied as the page applies it: each
    "set" puts its values at their slots, each "put" replaces the pieces with its texts,
    the glyphs are added and dropped, the size is the new one."""
    pieces = [Piece(list(p.static), list(p.values), list(p.slots)) for p in shown.pieces]
    for op in reversed(patch["ops"]):  # from the end: each op's indices are the shown ones
        if op[0] == "set":
            for element, name, value in op[2]:
                pieces[op[1]].values[pieces[op[1]].slots.index((element, name))] = value
        else:
            pieces[op[1]:op[2]] = [Piece([text], [], []) for text in op[3]]
    glyphs = {glyph: text for glyph, text in shown.glyphs.items() if glyph not in patch["drop"]}
    glyphs.update((text.split('id="')[1].split('"')[0], text) for text in patch["glyphs"])
    return Drawing(*patch["size"], [], pieces, dict(sorted(glyphs.items())), {}).text()


@pytest.mark.parametrize("op, args, moves", [
    ("move_block", {"block": "g0_2", "column": 2, "row": 4}, True),
    ("move_block", {"block": "g2_4", "column": 8, "row": 0}, False),  # two wires go round
    ("rename_block", {"old": "g1_3", "new": "renamed"}, False),
    ("add_wire", {"source": "g0_1", "target": "s2.in2"}, False),
    ("delete_block", {"name": "g1_2"}, False),
    ("set_param", {"block": "g2_1", "key": "label", "value": "$\\alpha$"}, False),
], ids=["move", "move-right", "rename", "wire", "delete", "label"])
def test_a_patch_of_the_drawing_shown_rebuilds_the_whole_drawing_exactly(op, args, moves):
    text = CHAINS.replace("s2: {type: Scope, n: 1}", "s2: {type: Scope, n: 2}")
    new = edits.GESTURES[op](text, **args)
    with _style():
        shown = drawing(examine(text, "d.yaml"))[0]
        drawn = drawing(examine(new, "d.yaml"))[0]
    fields = canvas.update(shown, drawn)
    assert list(fields) == ["patch"]
    assert replayed(shown, fields["patch"]) == drawn.text()
    if moves:  # every piece kept, its values set
        assert {o[0] for o in fields["patch"]["ops"]} == {"set"}
    assert canvas.update(drawn, drawn) == {}  # the page has it: nothing
    assert canvas.update(None, drawn) == {"svg": drawn.text()}


def test_a_move_is_sent_as_a_patch_and_not_run_again(tmp_path):
    path = tmp_path / "chains.yaml"
    path.write_text(CHAINS)
    sent, worker = [], Worker()
    worker.stop()  # each refresh made here, in order
    session = Session(Folder(str(path)), path.name, "c", worker, sent.append, 30.0)
    try:
        session.want()
        session.refresh()
        assert [m["type"] for m in sent] == ["diagram", "running", "result"] and "svg" in sent[0]
        del sent[:]
        session.want(seq=1, gesture=("move_block", {"block": "g1_3", "column": 3, "row": 7}))
        session.refresh()
        assert [m["type"] for m in sent] == ["edited", "diagram"]  # no run: the traces are its own
        edited, diagram = sent
        assert "svg" not in edited and {op[0] for op in edited["patch"]["ops"]} == {"set"}
        assert "svg" not in diagram and "patch" not in diagram  # the page has it
        session.want(seq=2, save=2)
        session.refresh()
        assert [m["type"] for m in sent[2:]] == ["saved", "result"]  # checked whole first
        session.want(seq=3, redraw=True)  # a page that could not apply a patch
        session.refresh()
        assert sent[4]["type"] == "diagram" and sent[4]["svg"] == session._drawn[2].text()
    finally:
        worker.stop()
    assert examine(path.read_text(), path.name).diagram is not None
    assert "g1_3: {type: Gain, gain: 1.01, label: g1_3, layout: {column: 3, row: 7}}" in path.read_text()


def whole(chrome, file: str) -> None:
    """The page's canvas is the drawing of its text drawn whole (as `drawDiagram` makes it of
    the server's SVG), element for element: the editor's port handles and selection marks
    aside, its viewBox widened by the room for new columns and rows; and its port handles
    are those of the text's geometry, each once, where the geometry puts it."""
    page = chrome.evaluate("document.querySelector('#editor').value")
    scope = json.loads(chrome.evaluate("JSON.stringify(window.blocksimEditor.scope)"))
    with _style():
        drawn, geometry, _ = drawing(examine(page, file), tuple(scope))
    svg = drawn.text()
    fed = {info["data-target"] for info in drawn.meta.values() if info["class"] == "wire"}

    def handle(name: str, port: dict) -> list:
        """A port handle as the page draws it: its coordinates as JavaScript writes them,
        an input no wire feeds marked free, no transform of its own."""
        free = port["io"] == "in" and f"{name}.{port['port']}" not in fed
        return [name, port["port"], port["io"], *(str(port[c]).removesuffix(".0") for c in "xy"),
                f"port-handle {port['io']}" + " free" * free, False]
    want = sorted(handle(name, port) for name, block in geometry["blocks"].items()
                  for port in block["ports"])
    handles = json.loads(chrome.evaluate("""JSON.stringify(Array.from(
        document.querySelectorAll('#diagram g.editor-ports > circle.port-handle'), (h) => [
        h.dataset.block, h.dataset.port, h.dataset.io, h.getAttribute('cx'), h.getAttribute('cy'),
        h.getAttribute('class'), h.hasAttribute('transform')]))"""))
    assert sorted(handles) == want  # moved where they were, made where new, none left over
    found = chrome.evaluate(f"""(() => {{
        const live = document.querySelector('#diagram svg').cloneNode(true);
        live.querySelectorAll('g.editor-ports, line.wire-draft').forEach((n) => n.remove());
        live.querySelectorAll('.selected, .chosen, .wire-selected').forEach(
            (n) => n.classList.remove('selected', 'chosen', 'wire-selected'));
        const drawn = window.blocksim.canvasOf({json.dumps(svg)});
        const box = drawn.getAttribute('viewBox').split(' ').map(Number);
        const a = Array.from(live.querySelector('#axes_1').children, (n) => n.outerHTML);
        const b = Array.from(drawn.querySelector('#axes_1').children, (n) => n.outerHTML);
        const k = a.findIndex((piece, i) => piece !== b[i]);
        return {{pieces: [a.length, b.length], first: k < 0 ? null : [k, a[k], b[k]],
                 figure: live.querySelector('#figure_1').outerHTML === drawn.querySelector('#figure_1').outerHTML,
                 defs: live.querySelector('defs').outerHTML === drawn.querySelector('defs').outerHTML,
                 box: live.getAttribute('viewBox') === `0 0 ${{box[2] + 150}} ${{box[3] + 110}}`,
                 width: live.style.maxWidth}};
    }})()""")
    assert found["first"] is None and found["pieces"][0] == found["pieces"][1], found
    assert found["figure"] and found["defs"] and found["box"], found


@contextmanager
def chains_page(tmp_path):
    """CHAINS served and open in Chromium, its canvas drawn with its port handles: (the
    served file, the browser)."""
    (tmp_path / "served").mkdir()
    path = tmp_path / "served" / "chains.yaml"
    path.write_text(CHAINS)
    server, chrome = Server(path), DevTools(tmp_path / "profile")
    try:
        chrome.open(server.url, 1400, 1000)
        chrome.wait("window.blocksimEditor && window.blocksimEditor.geometry && "
                    "!!document.querySelector('#diagram circle.port-handle')")
        yield path, chrome
    finally:
        chrome.close()
        server.stop()


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP)
def test_the_page_patched_by_moves_and_a_rename_shows_the_whole_drawing(tmp_path):
    ed = "window.blocksimEditor"
    with chains_page(tmp_path) as (path, chrome):
        bottom = chrome.evaluate("document.querySelector('#diagram svg').getBoundingClientRect().bottom")
        home = chrome.center('#diagram g.block[data-block="g0_2"]')
        count_aheads(chrome)
        for block, down, rest in (("g0_2", True, 0), ("g2_3", True, 0.3), ("g0_2", False, 0)):
            before, aheads = chrome.evaluate(f"{ed}.lastEdited ? {ed}.lastEdited.seq : 0"), \
                chrome.evaluate("window.aheads")
            start = chrome.center(f'#diagram g.block[data-block="{block}"]')
            chrome.drag(start, (start[0], bottom - 15) if down else home, rest=rest)
            chrome.wait(f"{ed}.lastEdited && {ed}.lastEdited.seq > {before} && "
                        f"{ed}.drawnSeq >= {ed}.lastEdited.seq")
            assert chrome.evaluate(f"!!{ed}.lastEdited.patch && !('svg' in {ed}.lastEdited)")
            whole(chrome, path.name)  # drawn ahead where the pointer rested: the same
            if rest:  # the cell it rested on was asked for ahead
                assert chrome.evaluate("window.aheads") > aheads
        chrome.click(chrome.center('#diagram g.block[data-block="g1_1"]'))  # on its text
        chrome.wait("document.querySelector('#block-info').dataset.block === 'g1_1'")
        before = chrome.evaluate(f"{ed}.lastEdited.seq")
        field = '#block-info input[data-key="(name)"]'
        chrome.click(chrome.center(field))
        chrome.evaluate(f"document.querySelector({json.dumps(field)}).select()")
        chrome.call("Input.insertText", text="first")
        chrome.key("Enter", "Enter", keycode=13)
        chrome.wait(f"{ed}.lastEdited.seq > {before} && {ed}.drawnSeq >= {ed}.lastEdited.seq")
        assert chrome.evaluate("document.querySelectorAll('#diagram g.block[data-block=\"first\"]').length") == 1
        whole(chrome, path.name)
        time.sleep(0.2)
        assert console_errors(chrome) == []
    assert Path(path).read_text() == CHAINS  # nothing saved


def read(value):
    """A value as read, with the line of each mapping, sequence, key and item."""
    if isinstance(value, yamltext.Marked):
        return ("mapping", value.line, dict(value.lines), {k: read(v) for k, v in value.items()})
    if isinstance(value, yamltext.MarkedList):
        return ("list", value.line, list(value.lines), [read(v) for v in value])
    return type(value).__name__, value


@pytest.mark.skipif(yamltext._FastLoader is None, reason="PyYAML without libyaml")
@pytest.mark.parametrize("path", sorted((ROOT / "diagrams").rglob("*.yaml")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_libyaml_reads_each_diagram_as_pyyamls_parser_does(path):
    text = path.read_text()
    slow = yamltext._Loader(text)
    try:
        assert read(yamltext._fast(text)) == read(slow.get_single_data())
    finally:
        slow.dispose()


def test_a_file_libyaml_cannot_read_gets_pyyamls_message(monkeypatch):
    bad = "blocks:\n  a: {type: Gain\nwires: []\n"
    assert yamltext._fast(bad) is None
    with pytest.raises(yamltext.DiagramError) as caught:
        yamltext.parse_yaml(bad, "bad.yaml")
    monkeypatch.setattr(yamltext, "_FastLoader", None)  # PyYAML's parser alone
    with pytest.raises(yamltext.DiagramError) as alone:
        yamltext.parse_yaml(bad, "bad.yaml")
    assert str(caught.value) == str(alone.value) == (
        "bad.yaml:3: YAML syntax error at column 6: expected ',' or '}', but got ':'; while "
        "parsing a flow mapping")


def test_a_drawing_of_kept_pieces_is_the_drawing_made_afresh():
    """vector.draw keeps each item's marks and each mark's piece, since a gesture changes few
    items: each drawing of a run of gestures, with the marks and pieces of those before, is
    the drawing made afresh (text and metadata); and where a move keeps the frame (the last
    Scope to a free row), every piece it did not change is the one drawn before."""
    text, kept = CHAINS, Snippets()
    with _style():
        before = draw(Picture(examine(text, "d.yaml").diagram), kept)
        for op, args, framed in (("move_block", ("s2", 5, 4), True),
                                 ("move_block", ("s2", 5, 2), True),
                                 ("move_block", ("g0_2", 2, 4), False),
                                 ("rename_block", ("g1_3", "renamed"), False)):
            text = edits.GESTURES[op](text, *args)
            picture = Picture(examine(text, "d.yaml").diagram)
            drawn, fresh = draw(picture, kept), draw(picture, Snippets())
            assert drawn.text() == fresh.text() and drawn.meta == fresh.meta
            if framed:
                same = [k for k, piece in enumerate(fresh.pieces)
                        if piece.text() == before.pieces[k].text()]
                assert len(same) > len(fresh.pieces) / 2
                assert all(drawn.pieces[k] is before.pieces[k] for k in same)
            before = drawn


def refreshed_by_hand(folder: Path, text: str):
    """A session on `text` as chains.yaml in `folder`, its messages in a list, refreshed by
    the test (its worker stopped), once already; (session, its messages)."""
    path = folder / "chains.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    sent, worker = [], Worker()
    worker.stop()
    session = Session(Folder(str(path)), path.name, "c", worker, sent.append, 30.0)
    session.want()
    session.refresh()
    return session, sent


def test_a_gesture_drawn_ahead_is_answered_as_drawn_without_it(tmp_path, monkeypatch):
    """A gesture the page is about to make (a block resting on a cell, a wire's end on an
    input, a name typed) is checked and drawn ahead: nothing is sent and the text stays;
    made, its answer is the one a session without it gives, from the check and drawing made
    ahead (each made once); made otherwise than foreseen, checked and drawn as before."""
    from blocksim.serve import session as sessions
    made = {"drawing": [], "examine": []}
    monkeypatch.setattr(sessions, "drawing", lambda *a: made["drawing"].append(a) or drawing(*a))
    monkeypatch.setattr(sessions, "examine", lambda *a: made["examine"].append(a) or examine(*a))
    text = CHAINS.replace("s2: {type: Scope, n: 1}", "s2: {type: Scope, n: 2}")  # s2.in2 free
    steps = [(("move_block", {"block": "g1_3", "column": 3, "row": 7}),) * 2,
             (("add_wire", {"source": "g0_1", "target": "s2.in2"}),) * 2,
             (("rename_block", {"old": "g1_1", "new": "first"}),) * 2,
             (("move_block", {"block": "g1_3", "column": 3, "row": 8}),  # left for another
              ("move_block", {"block": "g1_3", "column": 3, "row": 9}))]
    answers = {}
    for ahead in (False, True):
        session, sent = refreshed_by_hand(tmp_path / f"{ahead}", text)
        for seq, (foreseen, gesture) in enumerate(steps, 1):
            for calls in made.values():
                del calls[:]
            if ahead:
                before, count = session._wanted["text"], len(sent)
                session.want(ahead=foreseen)
                session.refresh()
                assert len(sent) == count and session._wanted["text"] == before
            session.want(seq=seq, gesture=gesture)
            session.refresh()
            if foreseen == gesture:  # checked (a move: not again) and drawn once, ahead or made
                assert len(made["drawing"]) == 1 and len(made["examine"]) == (gesture[0] != "move_block")
        answers[ahead] = [m for m in sent if m["type"] == "edited"]
    assert answers[True] == answers[False] and len(answers[True]) == len(steps)
    assert "  - g0_1 -> s2.in2" in answers[True][1]["text"] and "  first:" in answers[True][2]["text"]
    assert answers[True][3]["text"].count("layout: {column: 3, row: 9}") == 1


def test_a_look_ahead_asked_past_while_it_is_checked_is_not_drawn(tmp_path, monkeypatch):
    """A name typed on while the look-ahead of the name before is checked: that one is not
    drawn (half its work, which the page would wait behind), the newer one is; its gesture
    arriving while it is checked finds it drawn, and is answered from it."""
    from blocksim.serve import session as sessions
    made = {"drawing": [], "examine": []}
    meanwhile = []  # what the page asks while a text is checked

    def examined(*a):
        made["examine"].append(a[0])
        if meanwhile:
            session.want(**meanwhile.pop())
        return examine(*a)
    monkeypatch.setattr(sessions, "drawing", lambda *a: made["drawing"].append(a[0].text) or drawing(*a))
    monkeypatch.setattr(sessions, "examine", examined)
    session, sent = refreshed_by_hand(tmp_path, CHAINS)
    typed = [("rename_block", {"old": "g1_1", "new": name}) for name in ("fir", "first")]
    for calls in made.values():
        del calls[:]
    meanwhile.append({"ahead": typed[1]})
    session.want(ahead=typed[0])
    session.refresh()
    assert len(made["examine"]) == 1 and made["drawing"] == []  # checked, asked past: not drawn
    session.refresh()
    assert len(made["examine"]) == 2 and len(made["drawing"]) == 1 and "  first:" in made["drawing"][0]
    for calls in made.values():
        del calls[:]
    meanwhile.append({"seq": 1, "gesture": typed[1]})
    session._ahead_drawn = None
    session.want(ahead=typed[1])
    session.refresh()  # its gesture came while it was checked: drawn
    session.refresh()  # the gesture, answered from the look-ahead
    assert len(made["examine"]) == 1 and len(made["drawing"]) == 1
    edited = [m for m in sent if m["type"] == "edited"]
    assert [m["seq"] for m in edited] == [1] and "  first:" in edited[0]["text"]


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP)
def test_a_value_typed_and_left_at_once_is_sent(tmp_path):
    """A parameter typed and left before the field's delay (for the next field, or as the
    panel is drawn again) is sent as it is left, once: it was dropped."""
    ed = "window.blocksimEditor"
    with chains_page(tmp_path) as (path, chrome):
        chrome.click(chrome.center('#diagram g.block[data-block="g0_1"]'))
        chrome.wait("document.querySelector('#block-info').dataset.block === 'g0_1'")
        before = chrome.evaluate(f"{ed}.lastEdited ? {ed}.lastEdited.seq : 0")
        gain, label = '#block-info input[data-key="gain"]', '#block-info input[data-key="label"]'
        chrome.click(chrome.center(gain))
        chrome.evaluate(f"document.querySelector({json.dumps(gain)}).select()")
        chrome.call("Input.insertText", text="2.5")
        chrome.click(chrome.center(label))  # at once: the gain field is left
        chrome.wait(f"{ed}.lastEdited && {ed}.lastEdited.seq > {before}", timeout=20)
        assert chrome.evaluate(f"{ed}.lastEdited.op") == "set_param"
        assert "  g0_1: {type: Gain, gain: 2.5, label: g0_1}\n" in chrome.evaluate(
            "document.querySelector('#editor').value")
        time.sleep(0.6)  # past the field's delay: sent once
        assert len([t for t in json.loads(chrome.evaluate(f"JSON.stringify({ed}.timings)"))
                    if t["op"] == "set_param"]) == 1
        assert console_errors(chrome) == []
