"""Diagram files that attack: code in expressions wherever a file may put one, work bombs,
YAML alias bombs, files of several MB. Each is refused with exit 2 and a message, within a
second, and runs nothing. (The evaluator's own defences are tested in test_expr.py; these go
through the loader and the command line.)"""

import functools
import time

import pytest
import yaml
from click.testing import CliRunner

from blocksim.cli import main
from blocksim.files.spec import MAX_BYTES
from blocksim.files.yamltext import MAX_NODES
from conftest import LECTURE

BASE = (LECTURE / "task_space_control.yaml").read_text()


@functools.cache
def budget() -> float:
    """The work a refusal may cost, measured here (CPU time, the fastest of five), so that a
    slower or busier machine gets its own budget and no floor in seconds applies: 200
    validations of the lecture's file (the heaviest refusal by errors, 3000 in 3000 lines,
    costs about 125), and three times PyYAML's pure-Python parser reading MAX_NODES values
    (the parser a file at the value bound is read by, for its message). A linear bound, not
    a timing."""
    runner, path = CliRunner(), str(LECTURE / "task_space_control.yaml")
    runner.invoke(main, ["validate", path])  # its imports out of the measure
    values = "[" + ", ".join(["1"] * MAX_NODES) + "]"
    return 200 * fastest(lambda: runner.invoke(main, ["validate", path])) + 3 * fastest(
        lambda: yaml.load(values, Loader=yaml.SafeLoader))


def fastest(work) -> float:
    times = []
    for _ in range(5):
        started = time.process_time()
        work()
        times.append(time.process_time() - started)
    return min(times)


def refused(path, *args, command="validate"):
    """The stderr of `blocksim COMMAND path ARGS` after checking it exits 2 within its budget of
    work (CPU time: other processes on the machine do not count; `budget`)."""
    started = time.process_time()
    result = CliRunner().invoke(main, [command, str(path), *map(str, args)])
    elapsed = time.process_time() - started
    assert result.exit_code == 2, result.output
    assert elapsed < budget(), f"{elapsed:.2f} s (the budget here: {budget():.2f} s)"
    assert result.stderr.startswith("error: ") and "internal error" not in result.stderr
    return result.stderr


def replace(old, new, text=BASE):
    assert old in text
    return text.replace(old, new, 1)


CODE = [
    "__import__('os').system('touch {marker}')",
    "open('{marker}', 'w')",
    "().__class__.__bases__[0].__subclasses__()",
    "Gamma.__class__.__init__.__globals__",
    "getattr(Gamma, 'real')",
    "exec('open(\"{marker}\", \"w\")')",
    "[x for x in [open('{marker}', 'w')]]",
    "lambda: open('{marker}', 'w')",
    "__builtins__",
]
PLACES = {                                   # where a file may put an expression
    "block parameter": ("gain: Gamma}", "gain: \"{code}\"}"),
    "vector item": ("q0: [0.3, 1.2]", "q0: [0.3, \"{code}\"]"),
    "robot field": ("links: [1.0, 0.8]", "links: [1.0, \"{code}\"]"),
    "trajectory value": ("radius: 0.3", "radius: \"{code}\""),
}


@pytest.mark.parametrize("place", PLACES)
@pytest.mark.parametrize("code", CODE, ids=lambda code: code[:24])
def test_code_in_an_expression_anywhere_in_a_file_is_refused(write_diagram, tmp_path, place, code):
    marker = tmp_path / "pwned"
    old, new = PLACES[place]
    text = replace(old, new.replace("{code}", code.format(marker=marker).replace('"', '\\"')))
    message = refused(write_diagram(text), command="run")
    assert "is not allowed" in message or "unknown" in message or "not a function" in message
    assert not marker.exists()


@pytest.mark.parametrize("setting", ["Gamma={code}", "gamma.gain={code}", "robot.q0=[0, {code}]"])
def test_code_in_a_set_value_is_refused(tmp_path, setting):
    marker = tmp_path / "pwned"
    code = CODE[0].format(marker=marker)
    message = refused(LECTURE / "task_space_control.yaml", "--set", setting.format(code=code),
                      "-o", tmp_path / "out", command="run")
    assert "attribute access '.system' is not allowed" in message
    assert not marker.exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("tag", ["!!python/object/apply:os.system ['touch {marker}']",
                                 "!!python/name:os.system", "!!python/module:os",
                                 "!!python/object/new:os.system ['touch {marker}']", "!custom x"])
def test_a_yaml_tag_that_builds_objects_is_refused(write_diagram, tmp_path, tag):
    marker = tmp_path / "pwned"
    message = refused(write_diagram(replace("Gamma: 5.0", f"Gamma: {tag.format(marker=marker)}")),
                      command="run")
    assert "unsafe YAML tag" in message
    assert not marker.exists()


BOMBS = {
    "power tower": ("gain: Gamma}", "gain: \"10**10**10\"}", "'gamma': gain: expression"),
    "huge matrix": ("gain: Gamma}", "gain: \"zeros(10**6, 10**6)\"}", "(limit 1000000)"),
    "matrix chain": ("gain: Gamma}", "gain: \"" + " @ ".join(["ones(1000, 1000)"] * 20) + "\"}",
                     "needs too much computation"),
    "many ports": ("type: Sum, signs: \"++\"}", "type: Mux, n: 1000000000}",
                   "1000000000 ports 'in1 ...' are too many (at most 1000)"),
    "many inputs": ("signs: \"++\"}", "signs: \"" + "+" * 200_000 + "\"}",
                    "200000 ports 'in1 ...' are too many"),
    "many outputs": ("type: Sum, signs: \"++\"}", "type: Demux, sizes: \"ones(10**6)\"}",
                     "1000000 ports 'out1 ...' are too many"),
    "many links": ("links: [1.0, 0.8]", "links: \"ones(10**6)\"", "1000000 links are too many"),
    "huge steps": ("dt: 0.001", "dt: 1.0e-300", "t_final / dt = 1e+301 steps are too many"),
    "long integer": ("t_final: 10.0", "t_final: " + "9" * 5000,
                     "cannot read the value '99999"),
    "big integer": ("t_final: 10.0", "t_final: " + "9" * 4000,
                    "t_final must be a finite number > 0, not inf"),
    "no such date": ("Gamma: 5.0", "Gamma: 2001-13-45", "cannot read the value '2001-13-45': month"),
}


@pytest.mark.parametrize("name", BOMBS)
def test_a_work_bomb_is_refused_fast(write_diagram, tmp_path, name):
    old, new, message = BOMBS[name]
    assert message in refused(write_diagram(replace(old, new)), "-o", tmp_path / "out",
                              command="run")
    assert not (tmp_path / "out").exists()


def laughs(levels: int, width: int = 10) -> str:
    """The billion laughs: each anchor a list of `width` aliases of the one before."""
    lines = ["parameters:", '  l0: &l0 ["lol"]']
    lines += [f"  l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\nblocks: {}\nwires: []\n"


@pytest.mark.parametrize("levels", [5, 9, 30])
def test_an_alias_bomb_is_refused_before_it_expands(write_diagram, levels):
    path = write_diagram(laughs(levels))
    assert refused(path).splitlines() == [
        f"error: {path}:1: the file expands to more than {MAX_NODES} values; YAML aliases nested "
        "inside each other multiply; write the values out"]


def test_a_merge_key_bomb_is_refused(write_diagram):
    lines = ["parameters:", "  m0: &m0 {a: 1, b: 2, c: 3, d: 4, e: 5, f: 6, g: 7, h: 8}"]
    lines += [f"  m{i}: &m{i} {{<<: *m{i - 1}, x{i}: *m{i - 1}, y{i}: *m{i - 1}}}" for i in range(1, 25)]
    assert "expands to more than" in refused(write_diagram("\n".join(lines) + "\n"))


@pytest.mark.parametrize("text", ["parameters:\n  a: &a [1, *a]\n", "parameters: &p\n  b: *p\n"])
def test_a_recursive_alias_is_refused(write_diagram, text):
    assert "recursive node" in refused(write_diagram(text + "blocks: {}\nwires: []\n"))


def test_aliases_that_stay_small_are_read(write_diagram):
    text = replace("Gamma: 5.0", "center: &c [1.0, 0.5]\n  Gamma: 5.0").replace(
        "center: [1.0, 0.5]", "center: *c")
    result = CliRunner().invoke(main, ["validate", str(write_diagram(text))])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("filler", ["comment", "string", "values"])
def test_a_file_of_several_megabytes_is_refused_unread(write_diagram, filler):
    padding = {"comment": ("# " + "x" * 98 + "\n") * 50_000,
               "string": "title: '" + "x" * 5_000_000 + "'\n",
               "values": "  big: [" + ", ".join(["1"] * 2_000_000) + "]\n"}[filler]
    text = replace("parameters:\n", "parameters:\n" + padding) if filler == "values" else (
        padding + BASE.replace("title:", "# title:"))
    path = write_diagram(text)
    assert path.stat().st_size > 4_000_000
    assert refused(path).splitlines() == [
        f"error: {path}: the file is larger than {MAX_BYTES} bytes; a diagram holds parameters, "
        "blocks and wires, not data sets"]


def test_a_file_just_under_the_size_limit_is_refused_after_its_values(write_diagram):
    values = "  big: [" + ", ".join(["1"] * (MAX_BYTES // 3 - 1000)) + "]\n"
    path = write_diagram(replace("parameters:\n", "parameters:\n" + values))
    assert MAX_BYTES - 10_000 < path.stat().st_size <= MAX_BYTES
    (line,) = refused(path).splitlines()
    assert line.startswith(f"error: {path}:") and line.endswith(
        f": the file has more than {MAX_NODES} values; a diagram holds parameters, blocks and "
        "wires, not data sets")


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_an_endless_file_is_refused(device):
    if not __import__("os").path.exists(device):
        pytest.skip(f"no {device}")
    assert "the file is larger than" in refused(device)


def test_many_errors_stop_after_fifty(write_diagram):
    wires = "".join(f"  - ghost{i} -> gamma\n" for i in range(2000))
    blocks = "".join(f"  g{i}: {{type: Gain, gain: 1}}\n" for i in range(1000))
    path = write_diagram(replace("wires:\n", "wires:\n" + wires, replace("blocks:\n", "blocks:\n" + blocks)))
    lines = refused(path).splitlines()
    assert len(lines) == 51
    assert lines[-1] == f"error: {path}: 50 errors: stopped looking for more; fix these first"
