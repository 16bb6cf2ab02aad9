"""A subsystem open on the editor's canvas (blocksim/serve/nested.py): gestures inside an
inline subsystem edit the inner diagram's lines alone; a file subsystem's inside is drawn
and its gestures refused with the command that edits its file; a scope whose subsystem is
gone draws the top; the page's scope is checked."""

import difflib
import json
import shutil

import pytest
from conftest import LECTURE, ROOT

pytest.importorskip("ruamel.yaml", reason="blocksim[serve] is not installed")
import blocksim  # noqa: E402
from blocksim.serve.app import _request  # noqa: E402
from blocksim.serve.folder import Folder  # noqa: E402
from blocksim.serve.session import Session, Worker  # noqa: E402
from test_serve_edits import gestures, session_of  # noqa: E402


def drawn(sent) -> dict:
    return [m for m in sent if m["type"] == "diagram"][-1]


def test_a_gesture_inside_an_inline_subsystem_edits_its_lines_alone(tmp_path):
    path, sent, worker, session = session_of(tmp_path)
    try:
        gestures(session, ("group", {"blocks": ["robot", "fk"], "name": "plant"}))
        session.want(seq=2, scope=("plant",))
        session._catch_up()
        inside = drawn(sent)
        before = session._wanted["text"]
        session._gestures.append((3, "rename_block", {"old": "fk", "new": "kin"}))
        session._gestures.append((4, "move_block", {"block": "kin", "column": 2, "row": 1}))
        session._catch_up()
        after = session._wanted["text"]
        renamed = drawn(sent)
    finally:
        worker.stop()
    assert inside["scope"] == ["plant"] and set(inside["geometry"]["blocks"]) == {
        "qdot", "robot", "fk", "mu", "q"}
    assert set(inside["blocks"]) == {"qdot", "robot", "fk", "mu", "q"}
    assert inside["blocks"]["robot"]["params"]["q0"] == "[0.3, 1.2]"
    diff = [line for line in difflib.unified_diff(before.splitlines(), after.splitlines(), n=0,
                                                  lineterm="") if line[:1] in "+-"][2:]
    assert diff == [
        "-        fk:      {type: ForwardKinematics, robot: arm}",
        "+        kin:     {type: ForwardKinematics, robot: arm, layout: {column: 2, row: 1}}",
        "-        - fk.mu -> mu", "+        - kin.mu -> mu",
        "-        - robot -> fk", "+        - robot -> kin"]
    assert renamed["scope"] == ["plant"] and (renamed["geometry"]["blocks"]["kin"]["column"],
                                              renamed["geometry"]["blocks"]["kin"]["row"]) == (2, 1)
    path.write_text(after)
    flat = blocksim.load(str(LECTURE / "task_space_control.yaml")).run(engine="numpy")
    assert (blocksim.load(str(path)).run(engine="numpy")["plant.kin.mu"] == flat["fk.mu"]).all()


def test_a_file_subsystem_is_drawn_inside_and_its_gestures_refused(tmp_path):
    folder = tmp_path / "served"
    shutil.copytree(ROOT / "diagrams" / "subsystems", folder)
    path, sent, worker = folder / "task_space_control.yaml", [], Worker()
    session = Session(Folder(path), str(path), "c", worker, sent.append, 30.0)
    try:
        session.want(seq=1, scope=("plant",))
        session._catch_up()
        inside = drawn(sent)
        gestures(session, ("move_block", {"block": "fk", "column": 3, "row": 1}))
    finally:
        worker.stop()
    assert inside["scope"] == ["plant"] and set(inside["geometry"]["blocks"]) == {
        "qdot", "robot", "fk", "mu", "q"}
    assert sent[-1]["type"] == "refused" and [e["message"] for e in sent[-1]["errors"]] == [
        "subsystem 'plant' is the diagram of arm_with_fk.yaml: double-click it at the top to "
        "edit that file on a page of its own"]


def test_a_scope_whose_subsystem_is_gone_draws_the_top(tmp_path):
    path, sent, worker, session = session_of(tmp_path)
    try:
        session.want(seq=1, scope=("plant",))
        session._catch_up()
    finally:
        worker.stop()
    assert drawn(sent)["scope"] == [] and "jinv" in drawn(sent)["geometry"]["blocks"]


@pytest.mark.parametrize("scope", ["plant", ["plant", "no such"], ["a"] * 9, [1]])
def test_a_scope_from_the_page_is_a_short_list_of_names(scope):
    seq, request = _request(json.dumps({"type": "open", "seq": 3, "scope": scope}))
    assert (seq, request) == (3, "a scope is a list of at most 8 subsystem names")


def test_a_scope_of_names_is_the_sessions_request():
    assert _request(json.dumps({"type": "open", "seq": 3, "scope": ["plant", "arm"]})) == (
        3, {"seq": 3, "scope": ("plant", "arm")})


@pytest.mark.parametrize("file, reason", [
    ("../secret.yaml", "'../secret.yaml' is outside served/"),
    ("notes.txt", "no diagram file 'notes.txt' in served/"),
    ("missing.yaml", "no diagram file 'missing.yaml' in served/"),
])
def test_a_page_on_a_file_of_the_folder_only(tmp_path, file, reason):
    from serve_helpers import Server
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect
    folder = tmp_path / "served"
    shutil.copytree(ROOT / "diagrams" / "subsystems", folder)
    (folder / "notes.txt").write_text("blocks:\n")
    (tmp_path / "secret.yaml").write_text("blocks: {}\n")
    server = Server(folder / "task_space_control.yaml")
    try:
        with connect(f"ws://127.0.0.1:{server.port}/ws?token={server.token}&file=arm_with_fk.yaml",
                     origin=server.origin, max_size=None) as page:
            first = json.loads(page.recv(60))
            assert first["type"] == "diagram" and first["file"] == "arm_with_fk.yaml"
        with pytest.raises(ConnectionClosed) as closed, connect(
                f"ws://127.0.0.1:{server.port}/ws?token={server.token}&file={file}",
                origin=server.origin) as page:
            page.recv(30)
    finally:
        server.stop()
    assert (closed.value.rcvd.code, closed.value.rcvd.reason) == (1008, reason)


NESTED = """\
blocks:
  src: {type: Constant, value: 1}
  a:
    type: Subsystem
    diagram:
      blocks:
        u: {type: Inport}
        b:
          type: Subsystem
          diagram:
            blocks:
              v: {type: Inport}
              g: {type: Gain, gain: 2}   # the gain inside

              y: {type: Outport}
            wires:
              - v -> g
              - g -> y
        y: {type: Outport}
      wires:
        - u -> b.v
        - b.y -> y
  s: {type: Scope, n: 1}
wires:
  - src -> a.u
  - a.y -> s.in1
"""


def test_a_gesture_two_subsystems_down_changes_its_line_alone():
    from blocksim.serve import edits, nested
    moved = nested.inside(NESTED, ("a", "b"), lambda t: edits.move_block(t, "g", 1, 0))
    assert [(a, b) for a, b in zip(NESTED.splitlines(), moved.splitlines()) if a != b] == [(
        "              g: {type: Gain, gain: 2}   # the gain inside",
        "              g: {type: Gain, gain: 2, layout: {column: 1, row: 0}}   # the gain inside")]
    added = nested.inside(NESTED, ("a", "b"), lambda t: edits.add_wire(t, "v", "g2.in"))
    assert added == NESTED.replace("              - g -> y\n",
                                   "              - g -> y\n              - v -> g2.in\n")
    assert nested.inner_text(NESTED, ("a", "b")).startswith("blocks:\n  v: {type: Inport}\n")
