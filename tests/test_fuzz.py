"""Fuzzing the loader: every diagram, however wrong, ends in a Diagram or a DiagramError.

Two sources of input: diagram mappings generated from the block tables of SPEC.md (mostly
plausible, so that many of them build and run, then damaged), and the lecture's diagram files
mutated line by line and value by value (missing and extra keys, wrong types, huge and
non-finite numbers, unicode and empty names, deep nesting, wires to nowhere, duplicate keys).
Loading one ends in a Diagram or a DiagramError whose every line has a message and names the
file; a short run ends in a Result whose traces are all finite or a SimulationError whose
partial traces are. Anything else fails the test. Most examples only load (fast); fewer run.
The failing examples hypothesis found are kept: mappings with `@example`, the rest as the cases
of `test_what_the_fuzzer_found`.
"""

import copy
import math
import re
from unittest import mock

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, example, given, settings, strategies as st

import blocksim
from blocksim.files import spec
from blocksim.cli import main
from blocksim.files.batch import single_run
from blocksim.simulation import traces
from blocksim.errors import BlockFailure, DiagramError, DiagramErrors, SimulationError
from conftest import LECTURE

FILES = {path.name: path.read_text(encoding="utf-8") for path in sorted(LECTURE.glob("*.yaml"))}
TREES = {name: yaml.safe_load(text) for name, text in FILES.items()}
DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's, when there: 10x faster


def fuzz(examples: int):
    """Hypothesis settings of a fuzz test: `examples` examples, no per-example deadline."""
    return settings(max_examples=examples, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


MAX_VALUES = 10_000   # floats per sample above which a generated diagram is only loaded, not run

NAMES = ["", " ", "é", "名前", "🙂", "a.b", "a b", "1a", "_", "__class__", "lambda", "None",
         "x" * 300, "in1", "type", "-", "->", "a->b", "\t", "null", "true"]
NUMBERS = [0, -0.0, 1, -1, 0.5, 1e308, -1e308, 1e-320, math.nan, math.inf, -math.inf, 10**400,
           -10**400, 2**63, True, False, None]
TEXTS = ["", "nan", "inf", "-inf", "1e999", "10**10**10", "__import__('os')", "().__class__",
         "open('x')", "zeros(10**6)", "eye(1000)", "zeros(1000, 1000)", "ones(10**6)", "é", "\x00",
         "a" * 1000, "1/0", "sqrt(-1)", "[1, 2", "pi", "Gamma", "period", "lambda", "t",
         "+-", "++", "circle", "rk45", "planar", "arm", "robot", "2*pi/period"]
NESTED = [[], {}, [None], [[]], [[1, 2], [3]], [[[1]]], [[1, 2], [3, 4]], [1e308, -1e308],
          [math.nan, 1], ["x", 1], [True], {"a": 1}, {"type": "Gain"}, {"model": "planar"},
          {"": None}, [[1.0] * 3] * 3, list(range(50)), {"é": [1, {"b": []}]}]
POOL = st.sampled_from(NUMBERS + TEXTS + NESTED).map(copy.deepcopy)  # the tests change them
VALUES = (POOL | st.integers() | st.floats() | st.text(max_size=8)
          | st.lists(POOL, max_size=3) | st.dictionaries(st.sampled_from(NAMES), POOL, max_size=2))


def nested(depth: int, leaf="1", kind: str = "list"):
    """A value nested `depth` levels deep: [[[...]]] or {a: {a: ...}}."""
    value = leaf
    for _ in range(depth):
        value = [value] if kind == "list" else {"a": value}
    return value


# --- plausible diagrams, from the tables of SPEC.md sections 1-2 ------------------------------

SMALL = st.floats(-3, 3, allow_nan=False).map(lambda x: round(x, 3))
POSITIVE = st.floats(0.05, 3).map(lambda x: round(x, 3))
VECTOR = st.lists(SMALL, min_size=2, max_size=2)
GAIN = SMALL | VECTOR | st.sampled_from(["Gamma", "2*Gamma", "[Gamma, 1]", "eye(2)"])
SIGNAL = VECTOR | st.sampled_from(["[Gamma, 1]", "[0, period]", 1.5])


def odd(strategy, damaged: bool):
    """`strategy`; in a damaged diagram, one time in 10 anything at all."""
    return st.one_of([strategy] * 9 + [VALUES]) if damaged else strategy


def numbered(prefix: str, count: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(1, count + 1)]


@st.composite
def planners(draw, damaged):
    profile = draw(st.sampled_from(["setpoint", "sine", "circle", "line", "cubic", "quintic",
                                    "trapezoid", "via"]))
    values = {"setpoint": {"value": VECTOR},
              "sine": {"amplitude": VECTOR, "omega": POSITIVE, "offset": VECTOR},
              "circle": {"center": VECTOR, "radius": POSITIVE, "period": POSITIVE},
              "line": {"start": VECTOR, "goal": VECTOR, "duration": POSITIVE},
              "cubic": {"start": VECTOR, "goal": VECTOR, "duration": POSITIVE},
              "quintic": {"start": VECTOR, "goal": VECTOR, "duration": POSITIVE},
              "trapezoid": {"start": VECTOR, "goal": VECTOR, "duration": POSITIVE,
                            "blend": st.floats(0.01, 0.5)},
              "via": {"points": st.just([[0, 0], [1, 1], [0, 2]]), "times": st.just([0, 1, 2])},
              }[profile]
    body = {"type": "TrajectoryPlanner", "profile": draw(odd(st.just(profile), damaged))}
    body.update({key: draw(odd(value, damaged)) for key, value in values.items()})
    return body, [], ["pos", "vel", "acc"]


@st.composite
def blocks(draw, damaged):
    """(body, inputs, outputs) of one block, its ports as SPEC.md gives them."""
    kind = draw(st.sampled_from(["Constant", "Step", "Clock", "TrajectoryPlanner", "Gain", "Sum",
                                 "Integrator", "Saturation", "Mux", "Demux", "Scope",
                                 "ForwardKinematics", "Jacobian", "JacobianInverse",
                                 "RobotKinematics"] + ["Gian", "NoSuchBlock"] * damaged))
    if kind == "TrajectoryPlanner":
        return draw(planners(damaged))
    if kind == "Sum":
        signs = draw(odd(st.text("+-", min_size=1, max_size=4), damaged))
        count = len(signs) if isinstance(signs, str) else 2
        return {"type": kind, "signs": signs}, numbered("in", count), ["out"]
    if kind in ("Mux", "Scope"):
        n = draw(odd(st.integers(1, 3), damaged))
        count = n if isinstance(n, int) and 1 <= n <= 3 else 2
        return {"type": kind, "n": n}, numbered("in", count), ["out"] if kind == "Mux" else []
    if kind == "Demux":
        sizes = draw(odd(st.sampled_from([[1, 1], [2], [1]]), damaged))
        count = len(sizes) if isinstance(sizes, list) else 1
        return {"type": kind, "sizes": sizes}, ["in"], numbered("out", count)
    robot = draw(odd(st.sampled_from(["arm", "arm", "puma"] + ["ghost"] * damaged), damaged))
    table = {
        "Constant": ({"value": SIGNAL}, [], ["out"]),
        "Step": ({"time": POSITIVE, "before": SIGNAL, "after": SIGNAL}, [], ["out"]),
        "Clock": ({}, [], ["out"]),
        "Gain": ({"gain": GAIN}, ["in"], ["out"]),
        "Integrator": ({"x0": SIGNAL}, ["in"], ["out"]),
        "Saturation": ({"lower": st.just(-1), "upper": st.just(1)}, ["in"], ["out"]),
        "ForwardKinematics": ({"robot": st.just(robot)}, ["q"], ["mu"]),
        "Jacobian": ({"robot": st.just(robot)}, ["q"], ["J"]),
        "JacobianInverse": ({"robot": st.just(robot),
                             "method": st.sampled_from(["inverse", "pinv", "dls", "transpose"])},
                            ["q", "v"], ["qdot"]),
        "RobotKinematics": ({"robot": st.just(robot), "q0": VECTOR}, ["qdot"], ["q"]),
    }
    values, inputs, outputs = table.get(kind, ({"gain": GAIN}, ["in"], ["out"]))
    body = {"type": kind}
    body.update({key: draw(odd(value, damaged)) for key, value in values.items()
                 if not damaged or draw(st.integers(0, 9))})  # now and then one is missing
    if damaged and not draw(st.integers(0, 9)):
        body[draw(st.sampled_from(NAMES + ["gian", "x0", "robot"]))] = draw(VALUES)
    return body, inputs, outputs


ROBOTS = {"arm": {"model": "planar", "links": [1.0, 0.8]}, "puma": {"model": "puma560"}}
SIMULATION = {"t_final": POSITIVE, "dt": st.sampled_from([0.01, 0.05, 0.1]),
              "solver": st.sampled_from(["euler", "rk4", "rk45", "rk23", "dop853", "radau", "bdf",
                                         "lsoda"]),
              "rtol": st.sampled_from([1e-3, 1e-6, 1e-12]), "log_every": st.integers(1, 3)}


@st.composite
def diagrams(draw):
    """A diagram mapping: blocks from SPEC's tables, each input wired from some output, then
    damaged: wires dropped, doubled or sent nowhere, sections and values replaced."""
    damaged = draw(st.booleans())
    count = draw(st.integers(1, 6))
    made = [draw(blocks(damaged)) for _ in range(count)]
    names = draw(st.lists(st.sampled_from(["a", "b", "c", "gain", "x1", "fk", "robot"])
                          | st.tuples(st.sampled_from("abxyz_"), st.text("ab_01", max_size=3))
                          .map("".join), min_size=count, max_size=count, unique=True))
    diagram = {"parameters": {"Gamma": draw(odd(SMALL, damaged)),
                              "period": draw(odd(POSITIVE, damaged))},
               "robots": {name: dict(body) for name, body in ROBOTS.items()},
               "simulation": {key: draw(odd(value, damaged)) for key, value in SIMULATION.items()
                              if draw(st.booleans())},
               "blocks": {name: body for name, (body, _, _) in zip(names, made)},
               "wires": []}
    outputs = [(name, port, len(ports)) for name, (_, _, ports) in zip(names, made)
               for port in ports]
    for name, (_, inputs, _) in zip(names, made):
        for port in inputs:
            if outputs and (not damaged or draw(st.integers(0, 9))):
                source, source_port, many = draw(st.sampled_from(outputs))
                left = f"{source}.{source_port}" if many > 1 or draw(st.booleans()) else f"{source}"
                diagram["wires"].append(f"{left} -> {name}.{port}")
    wires = diagram["wires"]
    for _ in range(draw(st.integers(1, 2)) if damaged else 0):
        damage = draw(st.sampled_from(["wire to nowhere", "wire from nowhere", "double a wire",
                                       "odd wire", "odd name", "odd section", "odd key", "deep",
                                       "drop"]))
        if damage == "wire to nowhere":
            wires.append(f"{names[0]}.out -> {draw(st.sampled_from(NAMES))}.in")
        elif damage == "wire from nowhere":
            wires.append(f"ghost.{draw(st.sampled_from(NAMES))} -> {names[0]}.in")
        elif damage == "double a wire" and wires:
            wires.append(draw(st.sampled_from(wires)))
        elif damage == "odd wire":
            wires.append(draw(VALUES))
        elif damage == "odd name" and diagram.get("blocks") and isinstance(diagram["blocks"], dict):
            bodies = diagram["blocks"]
            odd_name = draw(st.sampled_from(NAMES) | st.sampled_from(NUMBERS))
            bodies[odd_name] = bodies.pop(draw(st.sampled_from(list(bodies))))
        elif damage == "odd section":
            diagram[draw(st.sampled_from(list(diagram)))] = draw(VALUES)
        elif damage == "odd key":
            diagram[draw(st.sampled_from(NAMES + ["version", "title", "blocks "]))] = draw(VALUES)
        elif damage == "deep" and isinstance(diagram.get("parameters"), dict):
            diagram["parameters"]["deep"] = nested(draw(st.integers(3, 300)),
                                                   kind=draw(st.sampled_from(["list", "dict"])))
        elif damage == "drop":
            diagram.pop(draw(st.sampled_from(list(diagram))), None)
    return diagram


# --- checking an outcome --------------------------------------------------------------------

def check_reported(error: DiagramError, file: str | None = None) -> None:
    """Every error of `error` says what is wrong (and, for a file, which file)."""
    for each in error.errors if isinstance(error, DiagramErrors) else [error]:
        assert each.message.strip(), repr(each)
        if file is not None:
            assert str(each).startswith(file), str(each)


def load_text(text: str, file: str = "fuzz.yaml"):
    """What `blocksim.load` makes of a file holding `text` (without writing one)."""
    return single_run(spec.from_data(spec.parse_yaml(text, file), file, text))


def load(source, file: str | None = None):
    """The Diagram of `source` (a mapping, a path, or the text of a file named `file`), or None
    after checking the DiagramError it raised."""
    try:
        return load_text(source, file) if isinstance(source, str) else blocksim.load(source)
    except DiagramError as error:
        check_reported(error, file)
        return None


def finite(traces) -> bool:
    return all(np.isfinite(trace).all() for trace in traces.values())


def short_run(diagram):
    """Run ~10 samples of `diagram`: a Result whose traces are all finite, or a SimulationError
    whose partial traces are and end before its time."""
    if sum(math.prod(s.shape) for s in diagram.signals) + diagram.x0.size > MAX_VALUES:
        return
    dt = diagram.settings.dt
    try:
        result = diagram.run(t_final=min(diagram.settings.t_final, 10 * dt))
    except SimulationError as error:
        assert error.message.strip()
        assert not isinstance(error, BlockFailure), f"no cause a user can act on: {error}"
        partial = error.partial
        assert partial is not None and finite(partial.traces)
        if error.time is not None and len(partial.t):
            assert partial.t[-1] <= error.time
        return
    except DiagramError as error:          # e.g. the settings with the shorter t_final
        check_reported(error)
        return
    assert finite(result.traces)
    if diagram.signals:  # a diagram without signals keeps no samples (Traces counts columns)
        assert len(result.t) == len(result.settings.grid()[::result.settings.log_every])


# --- generated mappings ---------------------------------------------------------------------

@fuzz(2000)
@given(diagrams())
@example({"blocks": {"a": {"type": "Integrator", "x0": 1}}, "wires": ["a -> a"],
          "simulation": {"t_final": 10**400}})                          # OverflowError
@example({"blocks": {"a": {"type": "Integrator", "x0": 1}}, "wires": ["a -> a"],
          "simulation": {"t_final": 1e300, "dt": 1e-300}})              # OverflowError
@example({"blocks": {"a": {"type": "Mux", "n": 10**7}}, "wires": []})  # minutes
@example({"blocks": {"a": {"type": "Demux", "sizes": "ones(10**6)"}}, "wires": []})
@example({"robots": {"arm": {"model": "planar", "links": "ones(10**6)"}},
          "blocks": {}, "wires": []})                                  # MemoryError
def test_generated_diagrams_load_or_raise_a_diagram_error(diagram):
    load(diagram)


@fuzz(400)
@given(diagrams())
@example({"blocks": {"x": {"type": "Integrator", "x0": 1}, "k": {"type": "Gain", "gain": -1e12}},
          "wires": ["x -> k", "k -> x"], "simulation": {"solver": "rk45"}})  # ran for days
@example({"blocks": {"x": {"type": "Integrator", "x0": [0.0, 2.6]}, "m": {"type": "Mux", "n": 2}},
          "wires": ["m.out -> x.in", "x -> m.in1", "x.out -> m.in2"],
          "simulation": {"solver": "lsoda"}})                     # RuntimeError in scipy
@example({"blocks": {"x": {"type": "Integrator", "x0": [0.0, 0.0]}, "c": {"type": "Constant",
                                                                         "value": 2.0}},
          "wires": ["c -> x"], "simulation": {"solver": "rk45"}})  # (2,) state, () derivative
@example({"blocks": {"s": {"type": "Step", "time": 0.05, "before": 0, "after": 1e300},
                     "k": {"type": "Gain", "gain": 1e300}, "x": {"type": "Integrator", "x0": 0}},
          "wires": ["s -> k", "k -> x"], "simulation": {"solver": "radau"}})  # ValueError in LU
@example({"robots": {"arm": {"model": "planar", "links": [1.0, 0.8]}},
          "blocks": {"a": {"type": "Integrator", "x0": 1.5},
                     "b": {"type": "RobotKinematics", "robot": "arm", "q0": [0.0, 0.0]}},
          "wires": ["a -> a.in", "b -> b.qdot"]})                # states (1,) and (2,) broadcast
@example({"blocks": {"a": {"type": "Integrator", "x0": [1, 2]}, "b": {"type": "Integrator",
                                                                     "x0": 3.0},
                     "m": {"type": "Mux", "n": 2}, "v": {"type": "Constant", "value": [0, 0]},
                     "s": {"type": "Constant", "value": 1}},
          "wires": ["v -> a", "s -> b", "a -> m.in1", "b -> m.in2"]})  # Mux broadcast its axis
def test_generated_diagrams_run_to_a_result_or_a_simulation_error(diagram):
    model = load(diagram)
    if model is not None:
        short_run(model)


@st.composite
def overrides(draw):
    """`--set` items for the task-space diagram: its names, near misses and odd ones, with
    values as the command line gives them (text)."""
    names = ["Gamma", "period", "Gama", "gamma.gain", "gamma.label", "gamma.layout", "gamma.gian",
             "robot.q0", "robot.robot", "jinv.method", "jinv.damping", "planner.profile",
             "planner.radius", "arm.links", "arm.model", "arm.task", "ghost.x", "gamma.", ".x", ""]
    values = st.sampled_from(TEXTS + ["10", "[1, 2]", "[0.3, 1.2]", "dls", "dh", "pose"]) | \
        st.floats().map(repr) | st.text(max_size=6)
    return draw(st.dictionaries(st.sampled_from(names), values, max_size=3))


@fuzz(500)
@given(overrides())
@example({"gamma.label": "foo"})                                        # KeyError
def test_set_overrides_load_or_raise_a_diagram_error(items):
    path = LECTURE / "task_space_control.yaml"
    try:
        blocksim.load(path, items)
    except DiagramError as error:
        check_reported(error, str(path))


# --- mutated lecture files ------------------------------------------------------------------

TOKENS = ["nan", ".nan", ".inf", "-.inf", "1e999", "1e308", "-1e308", "1e-320", "0", "-1", "10" * 200,
          "10**10**10", "null", "~", "[]", "{}", "''", "'é'", "名前", "🙂", "&a", "*a", "<<: *a",
          "!!python/object/apply:os.system ['true']", "!!binary aGk=", "!!set {a}", "2001-12-14",
          "- ", ":", ": x", "{", "[", "]", "#", "|", ">", "'", '"', "\t", "true", "Gian", "rk45",
          "->", "ghost.out -> x.in", "__class__", "().__class__.__bases__", "zeros(10**6)"]
LINE_OPS = ["delete", "duplicate", "duplicate key", "swap", "replace token", "insert", "truncate",
            "indent", "dedent"]


def mutate_line(data, text: str) -> str:
    """One line-level mutation of `text`."""
    lines = text.splitlines()
    if not lines:
        return draw_token(data)
    op = data.draw(st.sampled_from(LINE_OPS))
    i = data.draw(st.integers(0, len(lines) - 1))
    if op == "delete":
        del lines[i]
    elif op == "duplicate":
        lines.insert(i, lines[i])
    elif op == "duplicate key":             # `key: value` again, in the same mapping
        keyed = [j for j, line in enumerate(lines) if re.match(r"\s*\w+:", line)]
        if keyed:
            j = data.draw(st.sampled_from(keyed))
            flow = re.match(r"(\s*\w+:\s*\{)(\w+:[^,}]*)(.*)", lines[j])
            lines[j:j + 1] = ([f"{flow[1]}{flow[2]}, {flow[2]}{flow[3]}"] if flow
                              else [lines[j], lines[j]])
    elif op == "swap":
        j = data.draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "replace token":
        words = list(re.finditer(r"[^\s,:{}\[\]]+", lines[i]))
        if words:
            word = data.draw(st.sampled_from(words))
            lines[i] = lines[i][:word.start()] + draw_token(data) + lines[i][word.end():]
    elif op == "insert":
        lines.insert(i, data.draw(st.sampled_from(["  ", "", "    "])) + draw_token(data)
                     + data.draw(st.sampled_from(["", ": 1", ": [1, 2]", ": {type: Gain}"])))
    elif op == "truncate":
        return text[:data.draw(st.integers(0, len(text)))]
    elif op == "indent":
        lines[i] = "  " + lines[i]
    elif op == "dedent":
        lines[i] = lines[i].lstrip()
    return "\n".join(lines) + "\n"


def draw_token(data) -> str:
    return data.draw(st.sampled_from(TOKENS) | st.text(max_size=6))


def paths(value, prefix=()):
    """Every (path, value) inside nested dicts and lists."""
    yield prefix, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield from paths(item, prefix + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from paths(item, prefix + (index,))


TREE_OPS = ["delete", "replace", "extra key", "rename", "wrap", "wire to nowhere", "huge"]


def mutate_tree(data, tree):
    """One value-level mutation of the parsed file: a key dropped, added or renamed, a value
    replaced by one of another type, wrapped deep, or a wire sent to a block that isn't there."""
    path, _ = data.draw(st.sampled_from(list(paths(tree))[1:] or [((), tree)]))
    if not path:
        return data.draw(VALUES)
    parent = tree
    for key in path[:-1]:
        parent = parent[key]
    key, op = path[-1], data.draw(st.sampled_from(TREE_OPS))
    if op == "delete":
        del parent[key]
    elif op == "replace":
        parent[key] = data.draw(VALUES)
    elif op == "extra key" and isinstance(parent, dict):
        parent[data.draw(st.sampled_from(NAMES) | st.text(max_size=5))] = data.draw(VALUES)
    elif op == "rename" and isinstance(parent, dict):
        parent[data.draw(st.sampled_from(NAMES) | st.text(max_size=5))] = parent.pop(key)
    elif op == "wrap":
        parent[key] = nested(data.draw(st.integers(1, 60)), parent[key],
                             data.draw(st.sampled_from(["list", "dict"])))
    elif op == "wire to nowhere" and "wires" in path[:1] and isinstance(parent, list):
        parent[key] = data.draw(st.sampled_from([
            "ghost.out -> error.in1", "planner.nowhere -> error.in1", "planner.pos -> ghost.in",
            "planner.pos -> error.in9", "planner.pos -> planner.pos", "planner.pos ->", "->",
            "é.out -> error.in1", ".out -> error.in1"]))
    elif op == "huge":
        parent[key] = data.draw(st.sampled_from([10**400, -10**400, 1e308, math.inf, math.nan,
                                                 "1e308*10", "zeros(10**6)", [1e308] * 3]))
    return tree


def mutated(data) -> str:
    """A lecture file with value-level mutations (then re-dumped), line-level ones, or both."""
    name = data.draw(st.sampled_from(sorted(FILES)))
    text = FILES[name]
    kind = data.draw(st.sampled_from(["values", "lines", "both"]))
    if kind != "lines":
        tree = copy.deepcopy(TREES[name])
        for _ in range(data.draw(st.integers(1, 3))):
            tree = mutate_tree(data, tree)
        text = yaml.dump(tree, Dumper=DUMPER, allow_unicode=True, sort_keys=False)
    for _ in range(data.draw(st.integers(1, 3)) if kind != "values" else 0):
        text = mutate_line(data, text)
    return text


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """One folder for all examples of a test (hypothesis reruns a test, not its fixtures)."""
    return tmp_path_factory.mktemp("fuzz")


@fuzz(2000)
@given(st.data())
def test_mutated_lecture_files_load_or_raise_a_diagram_error(data):
    load(mutated(data), "fuzz.yaml")


@pytest.fixture(scope="module")
def memory():
    """4 GB of memory available, whatever the machine has: what a check of a run's memory
    refuses depends on no machine (nor on what other tests hold at the time)."""
    with mock.patch.object(traces, "available_memory", lambda: 4 * 2 ** 30):
        yield


@fuzz(300)
@given(st.data())
def test_mutated_lecture_files_through_the_cli(folder, memory, data):
    """`validate` and a short `run` agree with the API and exit 0, 1 or 2 with a message."""
    path = folder / "fuzz.yaml"
    path.write_text(mutated(data), encoding="utf-8")
    diagram = load(path, str(path))
    if diagram is not None:
        try:  # what validate checks besides loading: a run's settings and its memory
            diagram.check()
        except DiagramError as error:
            check_reported(error, str(path))
            diagram = None
    runner = CliRunner()
    checked = runner.invoke(main, ["validate", str(path)])
    assert checked.exit_code == (0 if diagram is not None else 2), checked.output
    if diagram is None:
        assert checked.stderr.startswith("error: ") and "internal error" not in checked.stderr
        return
    if sum(math.prod(s.shape) for s in diagram.signals) > MAX_VALUES:
        return
    out = folder / "out"
    dt = diagram.settings.dt
    ran = runner.invoke(main, ["run", str(path), "-o", str(out), "--no-plots",
                               "--t-final", repr(min(diagram.settings.t_final, 10 * dt))])
    assert ran.exit_code in (0, 1, 2), ran.output
    assert "internal error" not in ran.stderr and "Traceback" not in ran.output
    assert "Warning" not in checked.stderr + ran.stderr
    if ran.exit_code:
        assert ran.stderr.startswith("error: ")
    if ran.exit_code in (0, 1):
        assert (out / "traces.csv").exists() and (out / "run.json").exists()


@pytest.mark.parametrize("depth", [50, 500, 5000, 50000])
@pytest.mark.parametrize("kind", ["list", "dict"])
def test_deeply_nested_mappings_are_refused_with_a_message(depth, kind):
    diagram = {"parameters": {"deep": nested(depth, kind=kind)}, "blocks": {}, "wires": []}
    with pytest.raises(DiagramError) as caught:
        blocksim.load(diagram)
    check_reported(caught.value)


@pytest.mark.parametrize("depth", [50, 500, 5000, 50000])
@pytest.mark.parametrize("kind", ["[", "{a: "])
def test_deeply_nested_files_are_refused_with_a_message(write_diagram, depth, kind):
    closing = "]" if kind == "[" else "}"
    path = write_diagram(f"parameters:\n  deep: {kind * depth}1{closing * depth}\nblocks: {{}}\n"
                         "wires: []\n")
    with pytest.raises(DiagramError) as caught:
        blocksim.load(path)
    check_reported(caught.value, str(path))


FOUND = {           # files that crashed blocksim, and the first words of what it says now
    "control character": ("parameters:\n  a: 1\x06\nblocks: {}\nwires: []\n",
                          "fuzz.yaml:2: the file holds the control character #x0006"),
    "5000 digits": ("parameters:\n  a: " + "9" * 5000 + "\nblocks: {}\nwires: []\n",
                    "fuzz.yaml:2: cannot read the value '9999"),
    "no such date": ("parameters:\n  a: 2001-13-45\nblocks: {}\nwires: []\n",
                     "fuzz.yaml:2: cannot read the value '2001-13-45': month must be in 1..12"),
    "a robot named .nan": ("robots:\n  .nan: {model: planar, links: [1]}\nblocks:\n"
                           "  r: {type: RobotKinematics, robot: arm}\nwires: [r -> r]\n",
                           "fuzz.yaml:4: block 'r': unknown robot 'arm'; robots: nan"),
    "10**400 setting": ("simulation: {log_every: " + "1" + "0" * 400 + "}\nblocks: {}\nwires: []\n",
                        "fuzz.yaml:1: simulation: log_every must be a finite number > 0, not inf"),
}


@pytest.mark.parametrize("case", FOUND)
def test_what_the_fuzzer_found(case):
    text, message = FOUND[case]
    with pytest.raises(DiagramError) as caught:
        load_text(text)
    assert str(caught.value).startswith(message), str(caught.value)
