"""A half-wired draft (blocksim/serve/draft.py): an algebraic loop or a shape mismatch among
the wires already drawn is refused at once, with the message `blocksim validate` gives once
the rest is wired, though other inputs are still unwired; a draft whose wires are right so
far stays a draft."""

import pytest

pytest.importorskip("ruamel.yaml", reason="blocksim[serve] is not installed")
from blocksim.serve import edits  # noqa: E402
from test_serve_edits import (assert_refused_as_validate, gestures, session_of,  # noqa: E402
                              validate_message)

UNWIRE_GAMMA_AND_ERROR = [("delete_wire", {"wire": "error -> gamma"}),
                          ("delete_wire", {"wire": "planner.pos -> error.in1"})]
THREE = ("add_block", {"name": "c3", "type_name": "Constant", "params": {"value": "[1, 2, 3]"}})


@pytest.mark.parametrize("before, refused, rest, what", [
    (UNWIRE_GAMMA_AND_ERROR, ("command", "gamma"), [("planner.pos", "error.in1")],
     "algebraic loop through 'gamma', 'command': gamma.out -> command.in2 -> command.out -> "
     "gamma.in -> gamma.out; "),
    ([THREE, ("delete_wire", {"wire": "fk -> error.in2"}),
      ("delete_wire", {"wire": "planner.pos -> scope.in1"})],
     ("c3", "error.in2"), [("planner.pos", "scope.in1")],
     "block 'error' (Sum), input 'in2' (from c3.out): "),
], ids=["loop", "shape"])
def test_a_loop_or_a_shape_mismatch_is_refused_while_other_inputs_are_unwired(
        tmp_path, before, refused, rest, what):
    path, sent, worker, session = session_of(tmp_path)
    try:
        gestures(session, *before)
        assert [m["type"] for m in sent] == ["edited"] * len(before)
        text = session._wanted["text"]
        assert session._examine(text).draft  # inputs still to wire, nothing else wrong
        gestures(session, ("add_wire", {"source": refused[0], "target": refused[1]}))
    finally:
        worker.stop()
    would = edits.add_wire(text, *refused)
    half = validate_message(tmp_path, path.name, would)
    assert "is not connected" in half and what not in half  # validate sees it only once wired
    wired = would
    for source, target in rest:
        wired = edits.add_wire(wired, source, target)
    assert_refused_as_validate(sent, session, text, validate_message(tmp_path, path.name, wired),
                               what)


def test_a_draft_whose_wires_are_right_so_far_stays_a_draft(tmp_path):
    path, sent, worker, session = session_of(tmp_path)
    try:
        gestures(session, *UNWIRE_GAMMA_AND_ERROR,
                 ("add_wire", {"source": "planner.pos", "target": "error.in1"}))
        examined = session._examine(session._wanted["text"])
    finally:
        worker.stop()
    assert [m["type"] for m in sent] == ["edited"] * 3
    assert examined.draft
    assert [e.message for e in examined.errors] == ["input 'gamma.in' is not connected"]
