"""The editor's gestures as edits of the YAML text (blocksim/serve/edits.py): each changes
only the lines it must, comments and alignment kept; a gesture that would make the diagram
invalid is refused with `blocksim validate`'s message, and changes nothing."""

import difflib
import subprocess

import pytest
from conftest import LECTURE

pytest.importorskip("ruamel.yaml", reason="blocksim[serve] is not installed")
from blocksim.serve import edits  # noqa: E402
from blocksim.serve.draft import examine  # noqa: E402
from blocksim.serve.folder import Folder  # noqa: E402
from blocksim.serve.session import Session, Worker  # noqa: E402
from serve_helpers import BLOCKSIM, served_copy  # noqa: E402

TASK = LECTURE / "task_space_control.yaml"
TEXT = TASK.read_text()
LINES = TEXT.splitlines()


def changed(before: str, after: str) -> list[tuple[str, int, str]]:
    """(op, line number in `before` (1-based), text) of each line removed ('-') or added ('+')."""
    found = []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(None, before.splitlines(),
                                                        after.splitlines()).get_opcodes():
        if tag in ("replace", "delete"):
            found += [("-", k + 1, before.splitlines()[k]) for k in range(i1, i2)]
        if tag in ("replace", "insert"):
            found += [("+", i1 + 1, line) for line in after.splitlines()[j1:j2]]
    return found


def comments(text: str) -> list[str]:
    return [line[line.index("#"):] for line in text.splitlines() if "#" in line]


def line_of(text: str) -> int:
    return LINES.index(text) + 1


def test_moving_a_block_changes_its_line_alone_to_a_layout_hint():
    after = edits.move_block(TEXT, "fk", 3, 1)
    old = "  fk:      {type: ForwardKinematics, robot: arm}"
    assert changed(TEXT, after) == [
        ("-", line_of(old), old),
        ("+", line_of(old), "  fk:      {type: ForwardKinematics, robot: arm, layout: {column: 3, row: 1}}")]
    again = edits.move_block(after, "fk", 4, 0)
    assert changed(after, again)[1][2].endswith("layout: {column: 4, row: 0}}")
    assert edits.clear_layout(again) == TEXT


def test_setting_a_parameter_rewrites_its_value_and_keeps_the_comment():
    after = edits.set_param(TEXT, "error", "signs", '"-+"')
    old = '  error:   {type: Sum, signs: "+-"}            # mu_tilde = mu_d - mu'
    assert changed(TEXT, after) == [("-", line_of(old), old),
                                    ("+", line_of(old), old.replace('"+-"', '"-+"'))]
    assert comments(after) == comments(TEXT)
    removed = edits.set_param(TEXT, "robot", "q0", "")
    assert [c[2] for c in changed(TEXT, removed)] == [
        "  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}",
        "  robot:   {type: RobotKinematics, robot: arm}"]


def test_renaming_a_block_rewires_it_and_keeps_the_names_aligned():
    after = edits.rename_block(TEXT, "fk", "kin")
    wires = ["  - fk -> error.in2", "  - robot -> fk", "  - fk -> scope.in2"]
    old = "  fk:      {type: ForwardKinematics, robot: arm}"
    expected = [(old, "  kin:     {type: ForwardKinematics, robot: arm}")] + [
        (w, w.replace("fk", "kin")) for w in wires]
    assert sorted(changed(TEXT, after)) == sorted(
        [("-", line_of(a), a) for a, _ in expected] + [("+", line_of(a), b) for a, b in expected])
    assert examine(after, "task.yaml").diagram is not None


def test_adding_a_block_and_a_wire_appends_one_line_each_in_the_files_style():
    after = edits.add_wire(edits.add_block(TEXT, "k2", "Gain", {"gain": "3"}, (4, 1)), "k2", "scope.in3")
    assert [c for c in changed(TEXT, after)] == [
        ("+", line_of("  scope:   {type: Scope, n: 2}") + 1,
         "  k2:      {type: Gain, gain: 3, layout: {column: 4, row: 1}}"),
        ("+", len(LINES) + 1, "  - k2 -> scope.in3")]


def test_deleting_a_block_takes_out_its_line_and_its_wires_lines():
    after = edits.delete_block(TEXT, "gamma")
    gone = ["  gamma:   {type: Gain, gain: Gamma}", "  - error -> gamma", "  - gamma -> command.in2"]
    assert changed(TEXT, after) == [("-", line_of(line), line) for line in gone]
    assert edits.delete_wire(TEXT, "fk.mu -> error.in2") == TEXT.replace("  - fk -> error.in2\n", "")


def test_a_new_file_gets_its_sections_and_a_block_style_block():
    text = "title: new\n\nblocks:\n\nwires:\n"
    after = edits.add_wire(edits.add_block(text, "c", "Constant", {"value": "[1, 2]"}, (0, 0)),
                           "c", "scope.in1")
    assert after == ("title: new\n\nblocks:\n  c: {type: Constant, value: [1, 2], layout: "
                     "{column: 0, row: 0}}\n\nwires:\n  - c -> scope.in1\n")
    assert edits.add_block("", "c", "Clock") == "blocks:\n  c: {type: Clock}\n"


def test_block_style_entries_are_edited_line_by_line():
    text = ("blocks:\n  a:\n    type: Gain   # the gain\n    gain: 2\n\n  # the sum\n"
            "  b: {type: Sum}\nwires:\n  - a -> b.in1  # a wire\n")
    assert edits.set_param(text, "a", "gain", "4") == text.replace("gain: 2", "gain: 4")
    assert edits.set_param(text, "a", "x0", "[1]") == text.replace("gain: 2\n", "gain: 2\n    x0: [1]\n")
    assert edits.delete_block(text, "a") == "blocks:\n\n  # the sum\n  b: {type: Sum}\nwires:\n"
    assert edits.rename_block(text, "a", "g") == text.replace("  a:\n", "  g:\n").replace("- a ->", "- g ->")


@pytest.mark.parametrize("gesture, args, message", [
    (edits.rename_block, ("fk", "gamma"), "there is a block 'gamma' already; give another name"),
    (edits.rename_block, ("fk", "2fk"), "'2fk' is not a block name: a letter or _, then letters, digits or _"),
    (edits.delete_block, ("nope",), "there is no block 'nope'"),
    (edits.set_param, ("fk", "robot", "[1,\n2]"), "'[1,\\n2]' is not one value on one line, e.g. 2.5, [0.3, 1.2] or Gamma"),
    (edits.delete_wire, ("fk -> scope.in1",), "there is no wire 'fk -> scope.in1'"),
])
def test_a_gesture_that_cannot_be_made_says_why(gesture, args, message):
    with pytest.raises(edits.Refused) as refused:
        gesture(TEXT, *args)
    assert str(refused.value) == message


def validate_message(folder, name: str, text: str) -> str:
    """What `blocksim validate` says of `text` as the file `name`, without `error: `."""
    path = folder / "cli" / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    cli = subprocess.run([BLOCKSIM, "validate", name], capture_output=True, text=True, cwd=path.parent)
    assert cli.returncode == 2
    return cli.stderr.strip().removeprefix("error: ")


def session_of(tmp_path):
    path, sent = served_copy(tmp_path, TASK), []
    worker = Worker()
    session = Session(Folder(path), path.name, "c", worker, sent.append, 30.0)
    return path, sent, worker, session


def gestures(session, *made):
    """Make each (op, args) as the page asks for it, on the worker's thread of this test."""
    for seq, (op, args) in enumerate(made, 1):
        session._gestures.append((seq, op, args))
    while session._gestures:
        session._gesture(*session._gestures.popleft())


@pytest.mark.parametrize("before, refused, what", [
    ([], ("add_wire", {"source": "gamma", "target": "error.in1"}), "has two wires"),
    ([("delete_wire", {"wire": "error -> gamma"})],
     ("add_wire", {"source": "command", "target": "gamma"}), "algebraic loop through"),
    ([("add_block", {"name": "c3", "type_name": "Constant", "params": {"value": "[1, 2, 3]"}}),
      ("delete_wire", {"wire": "fk -> error.in2"})],
     ("add_wire", {"source": "c3", "target": "error.in2"}), "shape"),
])
def test_a_gesture_that_would_make_the_diagram_invalid_is_refused_with_validates_message(
        tmp_path, before, refused, what):
    path, sent, worker, session = session_of(tmp_path)
    try:
        gestures(session, *before)
        assert [m["type"] for m in sent] == ["edited"] * len(before)
        text = session._wanted["text"]
        gestures(session, refused)
    finally:
        worker.stop()
    op, args = refused
    would = edits.GESTURES[op](text, **args)
    assert_refused_as_validate(sent, session, text, validate_message(tmp_path, path.name, would),
                               what)


def assert_refused_as_validate(sent, session, text, message, what) -> None:
    """The last gesture refused with validate's `message` (which says `what`), and the text
    as it was."""
    assert what in message
    assert sent[-1]["type"] == "refused"
    assert [e["message"] for e in sent[-1]["errors"]] == [message]
    assert session._wanted["text"] == text  # nothing changed


def test_a_draft_with_inputs_to_wire_and_parameters_to_set_is_accepted_and_drawn(tmp_path):
    path, sent, worker, session = session_of(tmp_path)
    try:
        gestures(session, ("add_block", {"name": "g2", "type_name": "Gain", "cell": (5, 2)}),
                 ("add_block", {"name": "p2", "type_name": "TrajectoryPlanner"}))
        session.refresh()
    finally:
        worker.stop()
    assert [m["type"] for m in sent[:2]] == ["edited", "edited"]
    drawn = next(m for m in sent if m["type"] == "diagram")
    assert drawn["draft"] is True
    cli = validate_message(tmp_path, path.name, sent[1]["text"]).splitlines()
    assert [e["message"] for e in drawn["to_do"]] == [line.removeprefix("error: ") for line in cli]
    assert len(cli) == 2  # gain and profile to set (g2.in is reported once g2 is made)
    g2 = drawn["geometry"]["blocks"]["g2"]
    assert (g2["column"], g2["row"]) == (5, 2) and [p["port"] for p in g2["ports"]] == ["in", "out"]
    ports = [p["port"] for p in drawn["geometry"]["blocks"]["p2"]["ports"]]
    assert sorted(ports) == ["acc", "pos", "vel"]
    assert 'data-block="g2"' in sent[0]["svg"]  # the page had no drawing: all of it
    assert any('data-block="p2"' in piece for op in sent[1]["patch"]["ops"] if op[0] == "put"
               for piece in op[3])  # then what changed; the diagram message, nothing more
    assert "svg" not in drawn and "patch" not in drawn


def test_grouping_the_robot_and_its_kinematics_makes_an_inline_subsystem_that_runs_as_flat(tmp_path):
    import numpy as np

    import blocksim
    from blocksim.serve.group import group
    after = group(TEXT, ["robot", "fk"], "plant", examine(TEXT, "task.yaml").diagram)
    removed = {line for op, _, line in changed(TEXT, after) if op == "-"}
    assert removed == {"  fk:      {type: ForwardKinematics, robot: arm}",
                       "  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}",
                       "  - fk -> error.in2", "  - robot -> jinv.q", "  - jinv -> robot",
                       "  - robot -> fk", "  - fk -> scope.in2"}
    assert after.splitlines()[-4:] == ["  - plant.mu -> error.in2", "  - plant.q -> jinv.q",
                                       "  - jinv.qdot -> plant.qdot", "  - plant.mu -> scope.in2"]
    assert "        robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}" in after.splitlines()
    assert comments(after) == comments(TEXT)
    path = tmp_path / "grouped.yaml"
    path.write_text(after)
    grouped = blocksim.load(str(path)).run(engine="numpy")
    flat = blocksim.load(str(TASK)).run(engine="numpy")
    for inner, outer in [("plant.fk.mu", "fk.mu"), ("plant.robot.q", "robot.q"), ("error.out", "error.out"),
                         ("jinv.qdot", "jinv.qdot")]:
        assert np.array_equal(grouped[inner], flat[outer])


def test_grouping_passes_the_parameters_its_blocks_name_in_with_set():
    from blocksim.serve.group import group
    after = group(TEXT, ["gamma", "command"], "law", examine(TEXT, "task.yaml").diagram)
    lines = after.splitlines()
    start = lines.index("  law:")
    assert lines[start:start + 7] == ["  law:", "    type: Subsystem", "    set: {Gamma: Gamma}",
                                      "    diagram:", "      parameters:", "        Gamma: 5.0",
                                      "        period: 5"]
    assert "      robots:" not in lines  # its blocks name no robot
    import numpy as np
    grouped = examine(after, "task.yaml").diagram.run(engine="numpy", set={"Gamma": 9.0})
    flat = examine(TEXT, "task.yaml").diagram.run(engine="numpy", set={"Gamma": 9.0})
    assert np.array_equal(grouped["law.gamma.out"], flat["gamma.out"])  # the file's Gamma reaches inside
