"""The messages a new user meets first, each with its exact text (exit 2, nothing run)."""

import pytest
from click.testing import CliRunner

from blocksim.cli import main
from conftest import LECTURE

CT = (LECTURE.parent / "dynamics" / "computed_torque.yaml").read_text()


def line_of(text, fragment):
    return next(i for i, line in enumerate(text.splitlines(), 1) if fragment in line)


def errors(write_diagram, text):
    path = write_diagram(text)
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return [line.replace(str(path), "FILE") for line in result.stderr.splitlines()]


def mutate(old, new, text=CT):
    assert old in text
    return text.replace(old, new, 1)


def test_a_wire_to_a_third_input_of_a_sum_of_two_signs_hints_a_third_sign(write_diagram):
    text = mutate('command:  {type: Sum, signs: "+++"}', 'command:  {type: Sum, signs: "+-"}')
    assert errors(write_diagram, text) == [
        f"error: FILE:{line_of(text, 'kp -> command.in3')}: wire 'kp -> command.in3': block "
        "'command' has no input 'in3'; it has 2 inputs; give it 3 with signs: \"+-+\""]


@pytest.mark.parametrize("kind", ["Scope", "Mux"])
def test_a_wire_past_the_last_input_of_a_scope_or_mux_hints_n(write_diagram, kind):
    text = mutate("scope:    {type: Scope, n: 2}", f"scope:    {{type: {kind}}}")
    text = mutate("robot.q -> scope.in2", "robot.q -> scope.in4", text)
    assert errors(write_diagram, text)[0] == (
        f"error: FILE:{line_of(text, 'scope.in4')}: wire 'robot.q -> scope.in4': block 'scope' "
        "has no input 'in4'; it has 2 inputs; give it 4 with n: 4")


def test_a_parameter_named_in_another_case_is_suggested(write_diagram):
    text = mutate("gain: Kd}", "gain: kd}")
    assert errors(write_diagram, text) == [
        f"error: FILE:{line_of(text, 'gain: kd')}: block 'kd': gain: expression 'kd': unknown "
        "name 'kd'; did you mean 'Kd'?"]


@pytest.mark.parametrize("matlab, ours", [("ode45", "rk45"), ("ode23", "rk23"),
                                          ("ode15s", "bdf")])
def test_matlab_solver_names_suggest_ours(write_diagram, matlab, ours):
    text = mutate("solver: rk4", f"solver: {matlab}")
    assert errors(write_diagram, text) == [
        f"error: FILE:{line_of(text, matlab)}: simulation: unknown solver '{matlab}'; did you "
        f"mean '{ours}'? ({matlab} is MATLAB's name for it)"]


def test_an_unquoted_colon_in_a_title_gives_the_column_and_the_quoting(write_diagram):
    text = mutate("title: Joint-space computed torque", "title: Control: computed torque")
    assert errors(write_diagram, text) == [
        f"error: FILE:{line_of(text, 'title:')}: YAML syntax error at column 15: mapping values "
        "are not allowed here; a \": \" inside a value starts a mapping: quote the value, "
        "title: \"Control: computed torque\""]


def test_an_expression_syntax_error_gives_its_character(write_diagram):
    text = mutate("gain: Kp}", 'gain: "2 * (Kp + 1"}')
    assert errors(write_diagram, text) == [
        f"error: FILE:{line_of(text, '(Kp + 1')}: block 'kp': gain: expression '2 * (Kp + 1': "
        "syntax error at character 5 ('('): '(' was never closed"]


def test_the_summary_line_gives_the_run_time_and_the_total_wall_time(tmp_path):
    import json
    import re
    import time
    started = time.perf_counter()
    result = CliRunner().invoke(main, ["run", str(LECTURE / "joint_space_p.yaml"), "-o",
                                       str(tmp_path), "--report"])
    total = time.perf_counter() - started
    assert result.exit_code == 0, result.output
    found = re.fullmatch(r"joint_space_p\.yaml: 5001 samples of 6 signals \(rk4, dt = 0\.001 s\): "
                         r"run in (\d+\.\d{3}) s, (\d+\.\d{3}) s in all with its files -> "
                         + re.escape(f"{tmp_path}/") + "\n", result.stdout)  # a slow run's
    assert found, result.output                                  # progress bar is on stderr
    run, whole = map(float, found.groups())
    wall = json.loads((tmp_path / "run.json").read_text())["wall_time"]
    assert run == pytest.approx(wall, abs=6e-4)
    assert run <= whole <= total  # the plots and the report are in the total, not the run
