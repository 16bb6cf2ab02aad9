"""Subsystems (SPEC 6.4): a diagram inside a diagram, flattened when it is built. The
task-space scheme with the arm as a subsystem gives the flat file's traces exactly, in a run,
a sweep and with `--set` reaching inside; every error says where it is, in both files; `draw`
shows a subsystem as one box and `--expand` its inside, framed. Also the `sample_time:` and
`offset:` keys every block takes."""

import csv
import hashlib
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from blocksim.present.draw import Picture, svg
from conftest import LECTURE, ROOT

FLAT = LECTURE / "task_space_control.yaml"
SUB = ROOT / "diagrams" / "subsystems" / "task_space_control.yaml"
RENAMED = {"robot.q": "plant.robot.q", "fk.mu": "plant.fk.mu"}
NS = "{http://www.w3.org/2000/svg}"

GAIN = """parameters: {k: 2.0}
blocks:
  u: {type: Inport}
  g: {type: Gain, gain: k}
  y: {type: Outport}
wires:
  - u -> g
  - g -> y
"""


def cli(*args):
    return CliRunner().invoke(main, [str(arg) for arg in args])


def errors_of(path, *args):
    """The error lines of `blocksim validate`, which must exit 2 without a traceback."""
    result = cli("validate", path, *args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return result.stderr.splitlines()


def line_of(path, fragment):
    return next(i for i, text in enumerate(path.read_text().splitlines(), 1) if fragment in text)


def renamed(column: str) -> str:
    """A flat diagram's CSV column as the subsystem diagram names it."""
    signal = column.split("[")[0]
    return RENAMED[signal] + column[len(signal):] if signal in RENAMED else column


def assert_same_traces(flat, sub, tolerance=1e-12):
    assert sorted(RENAMED.get(name, name) for name in flat.names) == sorted(sub.names)
    for name in flat.names:
        assert np.max(np.abs(flat[name] - sub[RENAMED.get(name, name)])) <= tolerance, name


def test_the_arm_as_a_subsystem_gives_the_flat_diagrams_traces_with_rk4():
    flat, sub = blocksim.load(FLAT).run(), blocksim.load(SUB).run()
    assert sub.settings.solver == "rk4" and len(sub.t) == 10001
    assert_same_traces(flat, sub)
    error = sub["error.out"]
    expected = np.exp(-5.0 * sub.t)[:, None] * error[0]   # mu_tilde(0) e^(-Gamma t)
    assert np.max(np.abs(error - expected)) < 1e-9


def test_set_reaches_inside_a_subsystem():
    flat = blocksim.load(FLAT, {"robot.q0": "[0.5, 1.0]"}).run(t_final=2)
    sub = blocksim.load(SUB, {"plant.robot.q0": "[0.5, 1.0]"})
    assert sub.parameters_used["plant.robot.q0"].tolist() == [0.5, 1.0]
    assert_same_traces(flat, sub.run(t_final=2))
    assert np.allclose(sub.run(t_final=0.1)["plant.robot.q"][0], [0.5, 1.0])


def test_the_cli_run_writes_the_inner_signals_by_their_flat_names(tmp_path):
    done = {}
    for name, path, q0 in (("flat", FLAT, "robot.q0"), ("sub", SUB, "plant.robot.q0")):
        result = cli("run", path, "-o", tmp_path / name, "--t-final", 1, "--no-plots",
                     "--set", f"{q0}=[0.5,1.0]")
        assert result.exit_code == 0, result.output
        with open(tmp_path / name / "traces.csv") as handle:
            done[name] = list(csv.DictReader(handle))
    columns = list(done["sub"][0])
    assert {"plant.fk.mu[0]", "plant.fk.mu[1]", "plant.robot.q[0]", "plant.robot.q[1]"} <= set(columns)
    assert "plant.mu[0]" not in columns       # an Outport is no signal of its own
    assert sorted(columns) == sorted(map(renamed, done["flat"][0]))
    for flat_row, sub_row in zip(done["flat"], done["sub"]):
        for column, value in flat_row.items():
            assert float(sub_row[renamed(column)]) == pytest.approx(float(value), abs=1e-12)
    info = json.loads((tmp_path / "sub" / "run.json").read_text())
    assert info["parameters"]["plant.robot.q0"] == [0.5, 1.0]
    part = ROOT / "diagrams" / "subsystems" / "arm_with_fk.yaml"  # its own sha256, beside the top's
    assert info["includes"] == {"arm_with_fk.yaml": hashlib.sha256(part.read_bytes()).hexdigest()}


def test_a_sweep_over_a_subsystem_diagram_equals_the_flat_sweep(tmp_path):
    tables, traces = {}, {}
    for name, path in (("flat", FLAT), ("sub", SUB)):
        result = cli("sweep", path, "--grid", "Gamma=1:9:3", "--t-final", 1, "--keep-traces",
                     "-o", tmp_path / name)
        assert result.exit_code == 0, result.output
        with open(tmp_path / name / "sweep.csv") as handle:
            tables[name] = list(csv.DictReader(handle))
        traces[name] = dict(np.load(tmp_path / name / "traces.npz"))
    assert len(tables["sub"]) == 3
    for flat_row, sub_row in zip(tables["flat"], tables["sub"]):
        assert list(flat_row) == list(sub_row)
        for key, value in flat_row.items():
            assert float(sub_row[key]) == pytest.approx(float(value), rel=1e-12, abs=1e-12,
                                                      nan_ok=True), key
    for name, value in traces["flat"].items():
        assert np.max(np.abs(traces["sub"][RENAMED.get(name, name)] - value)) <= 1e-12, name


def test_a_sweep_of_an_inner_parameter_equals_the_flat_one(tmp_path):
    q0 = np.array([[0.3, 1.2], [0.5, 1.0], [0.1, 1.4]])
    flat = blocksim.load(FLAT).run(t_final=0.5, set={"robot.q0": q0})
    sub = blocksim.load(SUB).run(t_final=0.5, set={"plant.robot.q0": q0})
    assert sub.batch == (3,)
    assert_same_traces(flat, sub)
    grid = cli("sweep", SUB, "--grid", "plant.robot.q0=[[0.3, 1.2], [0.5, 1.0]]", "--t-final",
               0.2, "-o", tmp_path)
    assert grid.exit_code == 0, grid.output
    with open(tmp_path / "sweep.csv") as handle:
        assert list(next(csv.reader(handle)))[:3] == ["variant", "plant.robot.q0[0]",
                                                     "plant.robot.q0[1]"]


def test_set_values_use_the_including_files_parameters_inline_and_nested(write_diagram):
    write_diagram(GAIN, "gain.yaml")
    path = write_diagram("""
parameters: {K: 1.5}
simulation: {t_final: 0.01, dt: 0.01}
blocks:
  c: {type: Constant, value: [1.0, 2.0]}
  outer:
    type: Subsystem
    diagram:
      parameters: {j: 1.0}
      blocks:
        a: {type: Inport, shape: [2]}
        inner: {type: Subsystem, file: gain.yaml, set: {k: 2 * j}}
        b: {type: Outport}
      wires:
        - a -> inner.u
        - inner.y -> b
    set: {j: K}
  s: {type: Scope, n: 1}
wires:
  - c -> outer.a
  - outer.b -> s.in1
""", "outer.yaml")
    diagram = blocksim.load(path)
    assert list(diagram.blocks) == ["c", "outer.inner.g", "s"]
    assert np.allclose(diagram.run()["outer.inner.g.out"][0], [3.0, 6.0])   # k = 2 j, j = K
    deep = blocksim.load(path, {"outer.inner.g.gain": "5"}).run()
    assert np.allclose(deep["outer.inner.g.out"][0], [5.0, 10.0])
    assert np.allclose(blocksim.load(path, {"K": "0.5"}).run()["outer.inner.g.out"][0], [1, 2])


@pytest.mark.parametrize("written", ["../outside.yaml", "/etc/hostname", "link.yaml"])
def test_a_subsystem_file_outside_the_including_files_folder_is_refused(tmp_path, written):
    folder = tmp_path / "diagrams"
    folder.mkdir()
    (tmp_path / "outside.yaml").write_text(GAIN)
    (folder / "link.yaml").symlink_to(tmp_path / "outside.yaml")
    path = folder / "outer.yaml"
    path.write_text(f"blocks:\n  p: {{type: Subsystem, file: {written}}}\nwires: []\n")
    assert errors_of(path) == [
        f"error: {path}:2: block 'p': subsystem file '{written}' is outside the folder of "
        "outer.yaml; a subsystem's file lies in the including file's folder or below it"]


def test_a_file_that_includes_itself_is_refused_with_the_chain(write_diagram):
    path = write_diagram("blocks:\n  p: {type: Subsystem, file: self.yaml}\nwires: []\n",
                         "self.yaml")
    assert errors_of(path) == [
        f"error: {path}:2: block 'p': subsystem file 'self.yaml' includes itself: self.yaml -> "
        "self.yaml; a diagram cannot contain, directly or not, a file that contains it"]


def test_two_files_that_include_each_other_are_refused_with_the_chain(write_diagram):
    a = write_diagram("blocks:\n  p: {type: Subsystem, file: b.yaml}\nwires: []\n", "a.yaml")
    write_diagram("# b includes a\nblocks:\n  back: {type: Subsystem, file: a.yaml}\nwires: []\n",
                  "b.yaml")
    assert errors_of(a) == [
        f"error: {a}:2: in p (b.yaml:3): block 'back': subsystem file 'a.yaml' includes itself: "
        "a.yaml -> b.yaml -> a.yaml; a diagram cannot contain, directly or not, a file that "
        "contains it"]


def test_a_subsystem_input_fed_twice_and_an_unknown_port(write_diagram):
    write_diagram(GAIN, "gain.yaml")
    path = write_diagram("""blocks:
  c: {type: Constant, value: 1.0}
  d: {type: Constant, value: 2.0}
  p: {type: Subsystem, file: gain.yaml}
  s: {type: Scope, n: 2}
wires:
  - c -> p.u
  - d -> p.u
  - p.y -> s.in1
  - p.z -> s.in2
""")
    first, second = line_of(path, "c -> p.u"), line_of(path, "d -> p.u")
    assert errors_of(path) == [
        f"error: {path}:{second}: input 'p.u' has two wires (lines {first} and {second}); an "
        "input takes one wire; add the signals with a Sum block",
        f"error: {path}:{line_of(path, 'p.z')}: wire 'p.z -> s.in2': block 'p' has no output "
        "'z'; its outputs: y"]


def test_an_error_inside_the_inner_file_names_both_places(write_diagram):
    inner = write_diagram("""blocks:
  u: {type: Inport}
  g: {type: Gian, gain: 2}
  y: {type: Outport}
wires:
  - u -> g
""", "inner.yaml")
    path = write_diagram("""blocks:
  c: {type: Constant, value: 1.0}
  p: {type: Subsystem, file: inner.yaml}
  s: {type: Scope, n: 1}
wires:
  - c -> p.u
  - p.y -> s.in1
""")
    assert errors_of(path) == [
        f"error: {path}:3: in p (inner.yaml:{line_of(inner, 'Gian')}): block 'g': unknown block "
        "type 'Gian'; did you mean 'Gain'?",
        f"error: {path}:3: in p (inner.yaml:{line_of(inner, 'y:')}): input 'y.in' is not "
        "connected; add a wire '- SOURCE.PORT -> y.in'"]


def test_an_algebraic_loop_through_a_subsystem_is_spelled_port_by_port(write_diagram):
    write_diagram(GAIN, "gain.yaml")
    path = write_diagram("""blocks:
  c: {type: Constant, value: 1.0}
  add: {type: Sum, signs: "++"}
  p: {type: Subsystem, file: gain.yaml}
wires:
  - c -> add.in1
  - p.y -> add.in2
  - add -> p.u
""")
    assert errors_of(path) == [
        f"error: {path}:{line_of(path, 'p.y -> add')}: algebraic loop through 'p.g', 'add': "
        "p.g.out -> add.in2 -> add.out -> p.g.in -> p.g.out; every block on it passes its input "
        "straight to its output; break it with an Integrator (or another block with state, "
        "such as RobotKinematics or UnitDelay)"]


def test_shapes_inside_a_subsystem_are_checked_where_they_are_written(write_diagram):
    inner = write_diagram("""blocks:
  u: {type: Inport, shape: [3]}
  g: {type: Gain, gain: [[1, 0], [0, 1]]}
  y: {type: Outport}
wires:
  - u -> g
  - g -> y
""", "inner.yaml")
    outer = """blocks:
  c: {type: Constant, value: VALUE}
  p: {type: Subsystem, file: inner.yaml}
  s: {type: Scope, n: 1}
wires:
  - c -> p.u
  - p.y -> s.in1
"""
    path = write_diagram(outer.replace("VALUE", "[1.0, 2.0, 3.0]"))
    assert errors_of(path) == [
        f"error: {path}:3: in p (inner.yaml:{line_of(inner, 'g:')}): block 'p.g' (Gain), input "
        "'in' (from c.out): a matrix gain of shape (2, 2) takes a vector of 2, got shape (3,)"]
    inner.write_text(inner.read_text().replace("[[1, 0], [0, 1]]", "2"))
    path = write_diagram(outer.replace("VALUE", "[1.0, 2.0]"))
    assert errors_of(path) == [
        f"error: {path}:{line_of(path, 'c -> p.u')}: input 'p.u' has shape (2,) (from c.out), "
        "but its Inport declares shape (3,); wire a signal of shape (3,), or change the "
        "Inport's shape: (line 2 of inner.yaml)"]


def test_wrong_subsystem_keys_are_named(write_diagram):
    write_diagram(GAIN, "gain.yaml")
    path = write_diagram("""blocks:
  c: {type: Constant, value: 1.0}
  p: {type: Subsystem, file: gain.yaml, set: {kk: 3}, fil: x}
  q: {type: Subsystem}
  s: {type: Scope, n: 1}
wires:
  - c -> p.u
  - p.y -> s.in1
""")
    assert errors_of(path, "--set", "p.gg.gain=3") == [
        f"error: {path}:4: block 'q' (Subsystem) needs 'file' or 'diagram'; file: a diagram "
        "file beside this one, or diagram: {blocks: ..., wires: ...} written inline"]
    path.write_text(path.read_text().replace("  q: {type: Subsystem}\n", ""))
    assert errors_of(path, "--set", "p.gg.gain=3") == [
        f"error: {path}:3: block 'p' (Subsystem) has no parameter 'fil'; did you mean 'file'?",
        f"error: {path}:3: block 'p': set: kk: the diagram has no parameter 'kk'; did you mean "
        "'k'?",
        f"error: {path}: block 'p': --set p.gg.gain: the diagram has no block or robot 'gg'; "
        "did you mean 'g'?"]


def _groups(text):
    return [g for g in ET.fromstring(text).iter(f"{NS}g") if g.get("class")]


def _bbox(group):
    return tuple(float(v) for v in group.get("data-bbox").split())


def _inside(inner, outer):
    return outer[0] <= inner[0] and inner[2] <= outer[2] and outer[1] <= inner[1] and inner[3] <= outer[3]


def test_draw_shows_a_subsystem_as_one_box_with_its_ports_named():
    found = _groups(svg(blocksim.load(SUB)))
    boxes = {g.get("data-block"): g for g in found if g.get("class") == "block"}
    assert set(boxes) == {"planner", "error", "gamma", "command", "jinv", "plant", "scope"}
    assert boxes["plant"].get("data-type") == "Subsystem"
    ports = {g.get("data-port"): g for g in found if g.get("class") == "port"}
    assert set(ports) == {"qdot", "mu", "q"}
    assert all(_inside(_bbox(g), _bbox(boxes["plant"])) for g in ports.values())
    text = next(g for g in found if g.get("id") == "block-text-plant")
    assert all(not _overlap(_bbox(text), _bbox(g)) for g in ports.values())
    wires = {(g.get("data-source"), g.get("data-target")) for g in found if g.get("class") == "wire"}
    assert {("jinv.qdot", "plant.qdot"), ("plant.mu", "error.in2"), ("plant.q", "jinv.q"),
            ("plant.mu", "scope.in2")} <= wires
    labels = {g.get("data-signal"): g.get("data-text") for g in found if g.get("class") == "label"}
    assert labels["plant.mu"] == "$\\mu$" and labels["plant.q"] == "$q$"
    assert labels["error.out"] == "$\\tilde{\\mu}$"   # mu_d - mu: the inner FK's symbol
    checked = [g for g in found if g.get("class") in ("block", "label", "sign", "name", "title")]
    for i, a in enumerate(checked):
        assert all(not _overlap(_bbox(a), _bbox(b)) for b in checked[i + 1:]), a.get("id")


def _overlap(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_draw_expand_draws_the_inside_with_prefixed_names_in_frames(write_diagram, tmp_path):
    found = _groups(svg(blocksim.load(SUB), expand=True))
    boxes = {g.get("data-block"): _bbox(g) for g in found if g.get("class") == "block"}
    assert set(boxes) == {"planner", "error", "gamma", "command", "jinv", "plant.robot",
                          "plant.fk", "scope"}
    frame, = [g for g in found if g.get("class") == "subsystem"]  # one, round robot and FK
    assert frame.get("data-subsystem") == "plant" and frame.get("data-grouped") == "True"
    assert {name for name, box in boxes.items() if _overlap(box, _bbox(frame))} == {
        "plant.robot", "plant.fk"}
    assert all(_inside(boxes[name], _bbox(frame)) for name in ("plant.robot", "plant.fk"))
    caption, = [g for g in found if g.get("class") == "subsystem-name"]
    assert caption.get("data-text") == "plant"
    write_diagram("""parameters: {lam: 4.0}
blocks:
  ref:   {type: Inport, shape: [2]}
  ref_dot: {type: Inport, shape: [2]}
  meas:  {type: Inport, shape: [2]}
  error: {type: Sum, signs: "+-"}
  k:     {type: Gain, gain: lam}
  cmd:   {type: Sum, signs: "++"}
  u:     {type: Outport}
wires:
  - ref -> error.in1
  - meas -> error.in2
  - error -> k
  - ref_dot -> cmd.in1
  - k -> cmd.in2
  - cmd -> u
""", "control.yaml")
    path = write_diagram("""title: Joint-space control, the controller a subsystem
robots: {arm: {model: planar, links: [1.0, 0.8]}}
blocks:
  planner: {type: TrajectoryPlanner, profile: sine, offset: [0.3, 1.2], amplitude: [0.2, 0.1], omega: [1.0, 2.0]}
  control: {type: Subsystem, file: control.yaml, set: {lam: 6.0}}
  robot:   {type: RobotKinematics, robot: arm, q0: [0.5, 1.0]}
wires:
  - planner.pos -> control.ref
  - planner.vel -> control.ref_dot
  - robot -> control.meas
  - control.u -> robot
""", "joint.yaml")
    found = _groups(svg(blocksim.load(path), expand=True))
    boxes = {g.get("data-block"): _bbox(g) for g in found if g.get("class") == "block"}
    frame = next(_bbox(g) for g in found if g.get("class") == "subsystem")
    assert {name for name, box in boxes.items() if _overlap(box, frame)} == {
        "control.error", "control.k", "control.cmd"}
    assert all(_inside(boxes[name], frame) for name in ("control.error", "control.k", "control.cmd"))
    title = next(g for g in found if g.get("class") == "subsystem-name")
    assert title.get("data-text") == "control"
    picture = Picture(blocksim.load(path))
    assert list(picture.layout.nodes) == ["planner", "control", "robot"]
    assert picture.labels == ["$q_d$", "$\\dot{q}_d$", "$q$", "$\\dot{q}$"]
    for flag in ((), ("--expand",)):
        out = tmp_path / f"joint{len(flag)}.svg"
        result = cli("draw", path, "-o", out, *flag)
        assert result.exit_code == 0, result.output
        classes = {g.get("class") for g in _groups(out.read_text())}
        assert ("subsystem" in classes) == bool(flag) and ("port" in classes) != bool(flag)


def test_draw_expand_nests_the_frames_of_nested_subsystems(write_diagram):
    write_diagram("blocks:\n  qdot: {type: Inport, shape: [2]}\n"
                  "  robot: {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}\n"
                  "  q: {type: Outport}\nrobots: {arm: {model: planar, links: [1.0, 0.8]}}\n"
                  "wires:\n  - qdot -> robot\n  - robot -> q\n", "arm.yaml")
    write_diagram("blocks:\n  qdot: {type: Inport, shape: [2]}\n"
                  "  joints: {type: Subsystem, file: arm.yaml}\n"
                  "  fk: {type: ForwardKinematics, robot: arm}\n"
                  "  mu: {type: Outport}\n  q: {type: Outport}\n"
                  "robots: {arm: {model: planar, links: [1.0, 0.8]}}\n"
                  "wires:\n  - qdot -> joints.qdot\n  - joints.q -> fk\n  - fk -> mu\n"
                  "  - joints.q -> q\n", "plant.yaml")
    path = write_diagram(SUB.read_text().replace("file: arm_with_fk.yaml", "file: plant.yaml"))
    found = _groups(svg(blocksim.load(path), expand=True))
    boxes = {g.get("data-block"): _bbox(g) for g in found if g.get("class") == "block"}
    frames = {g.get("data-subsystem"): g for g in found if g.get("class") == "subsystem"}
    assert set(frames) == {"plant", "plant.joints"}
    assert all(g.get("data-grouped") == "True" for g in frames.values())
    outer, inner = _bbox(frames["plant"]), _bbox(frames["plant.joints"])
    assert _inside(inner, outer) and inner != outer
    assert {n for n, box in boxes.items() if _overlap(box, outer)} == {"plant.joints.robot",
                                                                      "plant.fk"}
    assert {n for n, box in boxes.items() if _overlap(box, inner)} == {"plant.joints.robot"}
    captions = {g.get("data-text"): _bbox(g) for g in found if g.get("class") == "subsystem-name"}
    assert set(captions) == {"plant", "plant.joints"}
    assert _overlap(captions["plant.joints"], outer) and not _overlap(captions["plant"], inner)


def test_every_block_takes_sample_time_and_offset(write_diagram):
    text = """parameters: {T: 0.01}
blocks:
  c: {type: Constant, value: 1.0}
  k: {type: Gain, gain: 2, RATE}
  hold: {type: ZeroOrderHold, sample_time: 0.1, offset: 0.05}
  s: {type: Scope, n: 2}
wires:
  - c -> k
  - c -> hold
  - k -> s.in1
  - hold -> s.in2
"""
    diagram = blocksim.load(write_diagram(text.replace("RATE", "sample_time: T, offset: T / 2")))
    assert (diagram.blocks["k"].sample_time, diagram.blocks["k"].offset) == (0.01, 0.005)
    assert (diagram.blocks["hold"].sample_time, diagram.blocks["hold"].offset) == (0.1, 0.05)
    assert diagram.blocks["c"].sample_time is None
    assert blocksim.load(diagram.file, {"k.sample_time": "0.02"}).blocks["k"].sample_time == 0.02
    for rate, message in (
            ("sample_time: -1", "sample_time must be a number > 0, not -1; in seconds, e.g. "
                                "sample_time: 0.01"),
            ("offset: 0.1", "offset needs a sample_time; e.g. sample_time: 0.01, offset: 0.005"),
            ("sample_time: Tt", "sample_time: expression 'Tt': unknown name 'Tt'; did you mean "
                                "'T'?"),
            ("sample_time: 0.01, offset: 0.02", "offset must be less than sample_time (0.02 >= "
                                                "0.01); an offset delays the first hit within "
                                                "one period")):
        path = write_diagram(text.replace("RATE", rate))
        assert errors_of(path) == [f"error: {path}:4: block 'k' (Gain): {message}"]
