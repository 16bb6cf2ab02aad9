"""Every class of wrong input: one precise message on stderr, exit 2, nothing simulated or written."""

import hashlib

import pytest
from click.testing import CliRunner

from blocksim.cli import main
from conftest import LECTURE

BASE = (LECTURE / "task_space_control.yaml").read_text()


def line_of(text, fragment):
    """1-based line of the first line containing `fragment`, found independently of blocksim."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if fragment in line)


def cli(*args):
    return CliRunner().invoke(main, list(map(str, args)))


def check(write_diagram, text, expected, *, command="validate"):
    """Run `command` on `text`; exactly the expected error lines, exit 2, no traceback."""
    path = write_diagram(text)
    result = cli(command, path)
    lines = [line.replace("{file}", str(path)) for line in expected]
    assert result.exit_code == 2, result.output
    assert result.stderr.splitlines() == lines
    assert "Traceback" not in result.output
    return path


def mutate(old, new, text=BASE):
    assert old in text
    return text.replace(old, new, 1)


def test_unknown_block_type_suggests_the_closest(write_diagram):
    text = mutate("type: Gain,", "type: Gian,")
    check(write_diagram, text, [f"error: {{file}}:{line_of(text, 'Gian')}: block 'gamma': unknown "
                                "block type 'Gian'; did you mean 'Gain'?"])


def test_unknown_port_suggests_the_closest(write_diagram):
    text = mutate("planner.vel -> command.in1", "planner.vell -> command.in1")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'vell')}: wire 'planner.vell -> command.in1': block "
        "'planner' has no output 'vell'; did you mean 'vel'?"])


def test_unknown_block_in_a_wire_suggests_the_closest(write_diagram):
    text = mutate("- gamma -> command.in2", "- gama -> command.in2")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'gama ->')}: wire 'gama -> command.in2': unknown block "
        "'gama'; did you mean 'gamma'?"])


def test_an_input_port_as_a_source_is_explained(write_diagram):
    text = mutate("- error -> gamma", "- error.in1 -> gamma")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'error.in1 -> gamma')}: wire 'error.in1 -> gamma': block "
        "'error' has no output 'in1'; 'in1' is an input of 'error'; a wire goes from an output "
        "to an input"])


def test_unconnected_input(write_diagram):
    text = mutate("  - robot -> jinv.q\n", "")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'jinv:')}: input 'jinv.q' is not connected; add a wire "
        "'- SOURCE.PORT -> jinv.q'"])


def test_two_wires_into_one_input(write_diagram):
    text = mutate("  - robot -> fk\n", "  - robot -> fk\n  - planner.pos -> jinv.v\n")
    first, second = line_of(text, "command -> jinv.v"), line_of(text, "planner.pos -> jinv.v")
    check(write_diagram, text, [
        f"error: {{file}}:{second}: input 'jinv.v' has two wires (lines {first} and {second}); "
        "an input takes one wire; add the signals with a Sum block"])


def test_a_port_left_out_where_the_block_has_several(write_diagram):
    text = mutate("- planner.pos -> error.in1", "- planner -> error.in1")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'planner -> error.in1')}: wire 'planner -> error.in1': "
        "block 'planner' has 3 outputs (pos, vel, acc); name one; e.g. planner.pos"])


def test_algebraic_loop_is_spelled_port_by_port(write_diagram):
    text = BASE.replace("  - error -> gamma\n", "  - error -> command.in2\n") \
               .replace("  - gamma -> command.in2\n", "  - gamma -> error.in2\n") \
               .replace("  - fk -> error.in2\n", "  - command -> gamma\n") \
               .replace("  - command -> jinv.v\n", "  - fk -> jinv.v\n")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'command -> gamma')}: algebraic loop through 'command', "
        "'gamma', 'error': command.out -> gamma.in -> gamma.out -> error.in2 -> error.out -> "
        "command.in2 -> command.out; every block on it passes its input straight to its output; "
        "break it with an Integrator (or another block with state, such as RobotKinematics or "
        "UnitDelay)"])


def test_yaml_syntax_error_names_its_line(write_diagram):
    text = mutate("q0: [0.3, 1.2]}", "q0: [0.3, 1.2}")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'q0: [0.3, 1.2}')}: YAML syntax error at column "
        f"{text.splitlines()[line_of(text, 'q0: [0.3, 1.2}') - 1].index('}') + 1}: expected ',' or "
        "']', but got '}'; while parsing a flow sequence"])


def test_unsafe_yaml_tag_is_refused_and_nothing_runs(write_diagram, tmp_path):
    marker = tmp_path / "pwned"
    text = mutate("Gamma: 5.0", f'Gamma: !!python/object/apply:os.system ["touch {marker}"]')
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'Gamma: !!')}: unsafe YAML tag "
        "'!!python/object/apply:os.system'; diagram files hold plain values only: remove the tag"])
    assert not marker.exists()


@pytest.mark.parametrize("expression", [
    '__import__("os").system("touch {marker}")',
    'open("{marker}", "w")',
    'eval("1")',
    'Gamma.real',
    '().__class__.__bases__',
])
def test_an_expression_that_calls_imports_or_reaches_an_attribute_is_refused(
        write_diagram, tmp_path, expression):
    marker = tmp_path / "pwned"
    text = mutate("Gamma: 5.0", f"Gamma: 5.0\n  bad: '{expression.format(marker=marker)}'")
    path = write_diagram(text)
    result = cli("validate", path)
    assert result.exit_code == 2
    (message,) = result.stderr.splitlines()
    assert message.startswith(f"error: {path}:{line_of(text, 'bad:')}: parameter 'bad': expression ")
    assert "is not allowed" in message or "unknown function" in message
    assert not marker.exists()


def test_shape_mismatch_names_block_port_and_source(write_diagram):
    text = mutate("gain: Gamma}", "gain: [[1, 2, 3]]}")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, '- error -> gamma')}: block 'gamma' (Gain), input 'in' "
        "(from error.out): a matrix gain of shape (1, 3) takes a vector of 3, got shape (2,)"])


@pytest.mark.parametrize("old,new,message", [
    ("dt: 0.001", "dt: -0.001", "simulation: dt must be a finite number > 0, not -0.001"),
    ("dt: 0.001", "dt: 0", "simulation: dt must be a finite number > 0, not 0"),
    ("t_final: 10.0", "t_final: 0", "simulation: t_final must be a finite number > 0, not 0"),
    ("t_final: 10.0", "t_final: -3", "simulation: t_final must be a finite number > 0, not -3"),
    ("solver: rk4", "solver: rk5", "simulation: unknown solver 'rk5'; did you mean 'rk45'?"),
    ("solver: rk4", "solver: magic", "simulation: unknown solver 'magic'; solvers: euler, rk4, "
                                     "rk45, rk23, dop853, radau, bdf, lsoda"),
    ("dt: 0.001", "dt: 20", "simulation: dt = 20 is longer than t_final = 10"),
    ("dt: 0.001", "dtt: 0.001", "simulation: unknown setting 'dtt'; did you mean 'dt'?"),
])
def test_bad_simulation_settings(write_diagram, old, new, message):
    text = mutate(old, new)
    check(write_diagram, text, [f"error: {{file}}:{line_of(text, 'simulation:')}: {message}"])


def test_q0_of_the_wrong_length(write_diagram):
    text = mutate("q0: [0.3, 1.2]", "q0: [0.3, 1.2, 0.1]")
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'q0: [0.3, 1.2, 0.1]')}: block 'robot' (RobotKinematics): "
        "q0 has 3 values; the robot has 2 joints; give q0 as a list of 2 numbers"])


def test_missing_file():
    result = cli("run", "no/such/diagram.yaml")
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        "error: no/such/diagram.yaml: no such file; check the path; shipped diagrams are under "
        "diagrams/"]


def test_several_errors_of_one_file_are_reported_together(write_diagram):
    text = mutate("type: Gain,", "type: Gian,", mutate("q0: [0.3, 1.2]", "q0: [0.3]"))
    check(write_diagram, text, [
        f"error: {{file}}:{line_of(text, 'Gian')}: block 'gamma': unknown block type 'Gian'; "
        "did you mean 'Gain'?",
        f"error: {{file}}:{line_of(text, 'q0: [0.3]')}: block 'robot' (RobotKinematics): q0 has 1 "
        "values; the robot has 2 joints; give q0 as a list of 2 numbers"])


def test_unknown_set_name_suggests_the_closest():
    result = cli("run", LECTURE / "task_space_control.yaml", "--set", "Gama=3", "--no-plots")
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        f"error: {LECTURE / 'task_space_control.yaml'}: --set Gama: the diagram has no "
        "parameter 'Gama'; did you mean 'Gamma'?"]


def test_unknown_block_parameter(write_diagram):
    text = mutate("gain: Gamma}", "gian: Gamma}")
    line = line_of(text, "gian:")
    check(write_diagram, text, [
        f"error: {{file}}:{line}: block 'gamma' (Gain) has no parameter 'gian'; did you mean 'gain'?",
        f"error: {{file}}:{line}: block 'gamma' (Gain) needs parameter 'gain'; scalar, vector "
        "(diagonal) or matrix"])


def digest(folder):
    return {p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_rejected_run_leaves_the_output_folder_as_it_was(write_diagram, tmp_path):
    out = tmp_path / "out"
    good = write_diagram(BASE.replace("t_final: 10.0", "t_final: 0.2"), "good.yaml")
    assert cli("run", good, "-o", out, "--no-plots").exit_code == 0
    before = digest(out)
    bad = write_diagram(mutate("type: Gain,", "type: Gian,"), "bad.yaml")
    assert cli("run", bad, "-o", out).exit_code == 2
    assert cli("run", good, "-o", out, "--dt", "-1").exit_code == 2
    assert digest(out) == before
