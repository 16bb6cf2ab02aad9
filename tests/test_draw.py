"""`blocksim draw`: the SVG's elements (one box per block, one arrow and one label per wire, no
two boxes or labels overlapping), the routing (no wire through a block, feedback under the
forward path), the lecture's notation, layout and label hints, and the command line."""

import itertools
import xml.etree.ElementTree as ET

import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from blocksim.present.draw import Picture, svg
from blocksim.errors import DiagramError
from conftest import LECTURE, ROOT

LECTURE_FILES = sorted(LECTURE.glob("*.yaml"))
NS = "{http://www.w3.org/2000/svg}"
CHECKED = ("block", "label", "sign", "name", "title")

EXTRA = {
    "two_feedback_blocks": """
title: A filter after FK in the feedback path
robots: {arm: {model: planar, links: [1.0, 0.8]}}
blocks:
  planner: {type: TrajectoryPlanner, profile: setpoint, value: [1.2, 0.4]}
  error:   {type: Sum, signs: "+-"}
  gain:    {type: Gain, gain: [2.0, 3.0]}
  jinv:    {type: JacobianInverse, robot: arm, method: dls, damping: 0.05}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
  fk:      {type: ForwardKinematics, robot: arm}
  filter:  {type: Saturation, lower: -2, upper: 2}
  scope:   {type: Scope, n: 2}
wires:
  - planner.pos -> error.in1
  - filter -> error.in2
  - error -> gain
  - gain -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
  - fk -> filter
  - planner.pos -> scope.in1
  - fk -> scope.in2
""",
    "sources_and_branches": """
blocks:
  clock: {type: Clock}
  c:     {type: Constant, value: [2.0]}
  step:  {type: Step, time: 1.0, before: [0.0], after: [1.0]}
  k:     {type: Gain, gain: 3}
  total: {type: Sum, signs: "+-+"}
  mux:   {type: Mux, n: 2}
  split: {type: Demux, sizes: [1, 1]}
  integ: {type: Integrator, x0: [0.0, 0.0]}
  back:  {type: Gain, gain: 0.5}
  scope: {type: Scope, n: 3}
wires:
  - c -> k
  - k -> total.in1
  - step -> total.in2
  - back.out -> total.in3
  - total -> mux.in1
  - clock -> mux.in2
  - mux -> integ
  - integ -> split
  - split.out1 -> back
  - clock -> scope.in1
  - split.out2 -> scope.in2
  - integ -> scope.in3
""",
}


def _diagrams():
    for path in LECTURE_FILES:
        yield pytest.param(lambda p=path: blocksim.load(p), id=path.stem)
    for name, text in EXTRA.items():
        yield pytest.param(lambda t=text, n=name: _from_text(t, n), id=name)


DIAGRAMS = list(_diagrams())


def _from_text(text, name):
    import yaml
    from blocksim.files.batch import single_run
    from blocksim.files.spec import from_data
    return single_run(from_data(yaml.safe_load(text), f"{name}.yaml", text))


def groups(text):
    root = ET.fromstring(text)
    return [g for g in root.iter(f"{NS}g") if g.get("class")]


def bbox(group):
    return tuple(float(v) for v in group.get("data-bbox").split())


def overlap(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@pytest.mark.parametrize("make", DIAGRAMS)
def test_svg_has_one_box_per_block_one_arrow_and_label_per_wire(make):
    diagram = make()
    found = groups(svg(diagram))
    boxes = [g for g in found if g.get("class") == "block"]
    assert sorted(g.get("data-block") for g in boxes) == sorted(diagram.blocks)
    arrows = [g for g in found if g.get("class") == "wire"]
    assert sorted((g.get("data-source"), g.get("data-target")) for g in arrows) == sorted(
        (w.source_signal, w.target_signal) for w in diagram.wires)
    labels = {int(g.get("data-wire")): g for g in found if g.get("class") == "label"}
    assert sorted(labels) == list(range(len(diagram.wires)))
    for index, wire in enumerate(diagram.wires):
        label = labels[index]
        assert label.get("data-signal") == wire.source_signal
        assert label.get("data-text").strip("$")
        assert label.find(f".//{NS}path") is not None or label.find(f".//{NS}use") is not None
    names = {g.get("data-block") for g in found if g.get("class") == "name"}
    assert names == set(diagram.blocks)


@pytest.mark.parametrize("make", DIAGRAMS)
def test_no_two_boxes_or_labels_overlap(make):
    found = [g for g in groups(svg(make())) if g.get("class") in CHECKED]
    for a, b in itertools.combinations(found, 2):
        assert not overlap(bbox(a), bbox(b)), (a.get("id"), b.get("id"))


@pytest.mark.parametrize("make", DIAGRAMS)
def test_each_block_text_sits_inside_its_box(make):
    found = groups(svg(make()))
    boxes = {g.get("data-block"): bbox(g) for g in found if g.get("class") == "block"}
    for text in (g for g in found if g.get("class") == "block-text"):
        inner, outer = bbox(text), boxes[text.get("data-block")]
        assert outer[0] <= inner[0] and inner[2] <= outer[2], text.get("id")
        assert outer[1] <= inner[1] and inner[3] <= outer[3], text.get("id")


def _crosses(segment, rect, eps=1e-6):
    """The axis-parallel segment passes through the inside of rect (its edge does not count)."""
    (x0, y0), (x1, y1) = segment
    return (min(x0, x1) < rect[2] - eps and max(x0, x1) > rect[0] + eps
            and min(y0, y1) < rect[3] - eps and max(y0, y1) > rect[1] + eps)


def _enters_circle(segment, node, eps=1e-6):
    """The segment comes nearer the centre of a Sum's circle than its radius."""
    (x0, y0), (x1, y1) = segment
    length = ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5
    u = max(0.0, min(1.0, ((node.x - x0) * (x1 - x0) + (node.y - y0) * (y1 - y0)) / length ** 2))
    nearest = (x0 + u * (x1 - x0) - node.x, y0 + u * (y1 - y0) - node.y)
    return (nearest[0] ** 2 + nearest[1] ** 2) ** 0.5 < node.w / 2 - eps


@pytest.mark.parametrize("make", DIAGRAMS + [
    pytest.param(lambda p=path: blocksim.load(p), id=f"{path.parent.name}/{path.stem}")
    for path in sorted((ROOT / "diagrams").rglob("*.yaml")) if path.parent != LECTURE])
def test_wires_are_orthogonal_and_cross_no_block(make):
    layout = Picture(make()).layout
    for link in layout.links:
        *_, before, end = link.points  # the last segment comes to the port from outside the box
        side = layout.nodes[link.target].ports[(link.target_port, "in")][2]
        outward = {"left": end[0] - before[0], "right": before[0] - end[0],
                   "bottom": end[1] - before[1], "top": before[1] - end[1]}[side]
        assert end == layout.nodes[link.target].ports[(link.target_port, "in")][:2] and outward > 0, (
            link.source, link.target, side, before, end)
        segments = list(zip(link.points, link.points[1:]))
        assert segments, link
        for a, b in segments:
            assert a[0] == b[0] or a[1] == b[1], (link.source, link.target, a, b)
        for name, node in layout.nodes.items():
            for segment in segments:
                crosses = (_enters_circle(segment, node) if node.circle else
                           _crosses(segment, node.rect()))
                assert not crosses, (link.source, link.target, name)


def test_task_space_scheme_reads_left_to_right_with_feedback_underneath():
    layout = Picture(blocksim.load(LECTURE / "task_space_control.yaml")).layout
    nodes = layout.nodes
    path = ["planner", "error", "gamma", "command", "jinv", "robot"]
    xs = [nodes[n].x for n in path]
    assert xs == sorted(xs) and len(set(xs)) == len(xs)
    assert {nodes[n].y for n in path} == {0.0}
    assert nodes["fk"].feedback and nodes["fk"].y < -nodes["robot"].h / 2
    for link in layout.links:
        if (link.source, link.target) in {("robot", "jinv"), ("robot", "fk"), ("fk", "error")}:
            assert all(y <= 0 for _, y in link.points[1:]), link
            assert link.points[-1][1] <= 0


def test_task_space_labels_use_the_lectures_notation():
    diagram = blocksim.load(LECTURE / "task_space_control.yaml")
    picture = Picture(diagram)
    labels = {(w.source_signal, w.target_signal): label for w, label in
              zip(diagram.wires, picture.labels)}
    assert labels[("planner.pos", "error.in1")] == "$\\mu_d$"
    assert labels[("planner.vel", "command.in1")] == "$\\dot{\\mu}_d$"
    assert labels[("error.out", "gamma.in")] == "$\\tilde{\\mu}$"
    assert labels[("gamma.out", "command.in2")] == "$\\Gamma\\tilde{\\mu}$"
    assert labels[("jinv.qdot", "robot.qdot")] == "$\\dot{q}$"
    assert labels[("robot.q", "fk.q")] == "$q$"
    assert labels[("fk.mu", "error.in2")] == "$\\mu$"
    assert picture.texts["gamma"] == "$\\Gamma$"
    assert picture.texts["jinv"] == "$J^{-1}(q)$"
    assert picture.texts["error"] == ""      # a Sum is a circle; its signs stand beside it
    signs = {(name, port): text for name, port, text, _ in picture.signs}
    assert signs[("error", "in1")] == "$+$" and signs[("error", "in2")] == "$-$"


def test_joint_space_labels_name_joint_signals():
    diagram = blocksim.load(LECTURE / "joint_space_pi.yaml")
    picture = Picture(diagram)
    labels = {(w.source_signal, w.target_signal): label for w, label in
              zip(diagram.wires, picture.labels)}
    assert labels[("planner.pos", "error.in1")] == "$q_d$"
    assert labels[("error.out", "kp.in")] == "$\\tilde{q}$"
    assert labels[("kp.out", "command.in1")] == "$K_{p}\\tilde{q}$"
    assert labels[("integral.out", "ki.in")] == "$\\int\\tilde{q}\\,dt$"
    assert labels[("command.out", "robot.qdot")] == "$\\dot{q}$"


def test_layout_and_label_hints_override(write_diagram):
    path = write_diagram("""
blocks:
  source: {type: Constant, value: 1.0, label: r}
  k:      {type: Gain, gain: 2.0, layout: {column: 3, row: 1}, label: {box: "$K_0$", out: u}}
  scope:  {type: Scope, n: 1}
wires:
  - source -> k
  - k -> scope.in1
""")
    picture = Picture(blocksim.load(path))
    assert (picture.layout.nodes["k"].column, picture.layout.nodes["k"].row) == (3, 1)
    assert picture.texts["k"] == "$K_0$"
    assert picture.labels == ["$r$", "$u$"]


@pytest.mark.parametrize("hint,message", [
    ("{colum: 2}", "block 'k': layout has no key 'colum'"),
    ("{column: -1}", "block 'k': layout column must be a whole number >= 0, not -1"),
    ("[1, 2]", "block 'k': layout must be a mapping"),
])
def test_bad_layout_hints_are_reported_at_their_line(write_diagram, hint, message):
    path = write_diagram(f"""blocks:
  source: {{type: Constant, value: 1.0}}
  k:      {{type: Gain, gain: 2.0, layout: {hint}}}
wires:
  - source -> k
""")
    with pytest.raises(DiagramError) as caught:
        Picture(blocksim.load(path))
    assert caught.value.message == message
    assert caught.value.line == 3


def test_two_blocks_in_one_cell_are_reported(write_diagram):
    path = write_diagram("""blocks:
  a: {type: Constant, value: 1.0, layout: {column: 0, row: 0}}
  b: {type: Constant, value: 2.0, layout: {column: 0, row: 0}}
  s: {type: Sum, signs: "++"}
wires:
  - a -> s.in1
  - b -> s.in2
""")
    with pytest.raises(DiagramError, match="blocks 'a' and 'b' are both at layout column 0, row 0"):
        Picture(blocksim.load(path))


def test_a_text_label_on_a_block_with_several_outputs_is_refused(write_diagram):
    path = write_diagram("""blocks:
  p: {type: TrajectoryPlanner, profile: setpoint, value: [1.0], label: x}
  s: {type: Scope, n: 1}
wires:
  - p.pos -> s.in1
""")
    with pytest.raises(DiagramError, match="a text names the output of a block with one "
                                           "output; this one has 3"):
        Picture(blocksim.load(path))


def test_cli_draws_png_and_svg_and_refuses_other_formats(tmp_path):
    runner = CliRunner()
    diagram = str(LECTURE / "joint_space_control.yaml")
    for name in ("figure.png", "figure.svg"):
        done = runner.invoke(main, ["draw", diagram, "-o", str(tmp_path / name)])
        assert done.exit_code == 0, done.output
        assert f"6 blocks, 8 wires -> {tmp_path / name}" in done.output
    assert (tmp_path / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ET.parse(tmp_path / "figure.svg").getroot().tag == f"{NS}svg"
    done = runner.invoke(main, ["draw", diagram, "-o", str(tmp_path / "figure.pdf")])
    assert done.exit_code == 2
    assert "error: cannot draw into 'figure.pdf': unknown picture format '.pdf'; name a .svg " \
           "or .png file, e.g. -o diagram.svg" in done.output
