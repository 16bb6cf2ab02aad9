"""The engines: every catalogue block's fused form (block rule 12) computes what its numpy
form does, block by block (outputs, derivatives and discrete updates at random inputs and
states, to 1e-12); and which engine runs a diagram (auto, numpy, fused), with its warnings.

A block type with a fused form needs an entry in EXAMPLES (its parameters as a diagram file
gives them, and the shape of each input); a new block without one fails here. An example
whose fused form is None (a case the type does not fuse) is skipped.
"""

import collections
import itertools
import json
import math
import re
import sys

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from llvmlite import ir

import blocksim
from blocksim.backends import engine, modules, native, stage
from blocksim.backends.emit import Emitter
from blocksim.backends.engine import EngineWarning
from blocksim.backends.fused import Program
from blocksim.backends.lowering import Lowering
from blocksim.cli import main
from blocksim.errors import DiagramError
from blocksim.framework.block import Block, bound
from blocksim.library import CATALOGUE
from blocksim.solvers import StiffWarning
from conftest import LECTURE, ROOT

ROBOTS = {
    "one": {"model": "planar", "links": [1.3]},
    "arm": {"model": "planar", "links": [1.0, 0.8]},
    "arm3": {"model": "planar", "links": [1.0, 0.8, 0.5]},
    "stopped": {"model": "planar", "links": [1.0, 0.8], "qlim": [[0.3, 0.9], [0.4, 1.0]]},
    "heavy": {"model": "planar", "links": [1.0, 0.8], "masses": [1.2, 0.7]},
    "heavy_stopped": {"model": "planar", "links": [1.0, 0.8], "masses": [1.2, 0.7],
                      "qlim": [[-0.5, 1.5], [-1.0, 1.5]]},
    "ur5": {"model": "ur5"},
    "puma": {"model": "puma560"},
    "scara": {"model": "scara"},
}
COMPILERS = ["native", "numba"]  # blocksim.backends.modules: $BLOCKSIM_COMPILER
Q2, Q3, Q6 = {"q": (2,)}, {"q": (3,)}, {"q": (6,)}
EXAMPLES = {  # type: [(parameters, {input: shape}), ...]
    "Sum": [({"signs": "+-+"}, {"in1": (2,), "in2": (2,), "in3": (2,)}),
            ({"signs": "-"}, {"in1": (2, 2)})],
    "Gain": [({"gain": 2.5}, {"in": (3,)}), ({"gain": [1.0, -2.0]}, {"in": (2,)}),
             ({"gain": [[1.0, 2.0, 0.5], [0.5, -1.0, 3.0]]}, {"in": (3,)})],
    "Saturation": [({"lower": 0.4, "upper": [0.9, 1.0]}, {"in": (2,)})],
    "Mux": [({"n": 3}, {"in1": (), "in2": (2,), "in3": (1,)})],
    "Demux": [({"sizes": [1, 2]}, {"in": (3,)})],
    "Product": [({"ops": "**/"}, {"in1": (2,), "in2": (2,), "in3": (2,)}),
                ({"matrix": True}, {"in1": (2, 3), "in2": (3,)})],
    "Integrator": [({"x0": [0.1, 0.2]}, {"in": (2,)}),
                   ({"x0": [0.5, 0.6], "lower": 0.3, "upper": 0.9}, {"in": (2,)}),
                   ({"x0": 0.5, "reset": "falling", "reset_value": "external"},
                    {"in": (), "reset": (), "reset_value": ()}),
                   ({"x0": [0.5, 0.6], "reset": "either", "reset_value": [1.5, 0.1],
                     "lower": 0.3, "upper": 1.0}, {"in": (2,), "reset": ()})],
    "RobotKinematics": [({"robot": "arm", "q0": [0.3, 1.2]}, {"qdot": (2,)}),
                        ({"robot": "stopped", "q0": [0.5, 0.6], "limits": True},
                         {"qdot": (2,)})],
    "Clock": [({}, {})],
    "Sine": [({"amplitude": [1.0, 2.0], "omega": 3.0, "phase": 0.4, "offset": -0.5}, {})],
    "Ramp": [({"slope": [2.0, -1.0], "start": 1.0, "offset": 0.3}, {})],
    "Pulse": [({"period": 0.5, "amplitude": [1.0, 2.0], "width": 0.3, "delay": 0.2}, {})],
    "Constant": [({"value": [1.5, -2.0]}, {})],
    "Step": [({"time": 1.0, "before": [0.0, 1.0], "after": 2.0}, {})],
    "DeadZone": [({"lower": 0.4, "upper": 0.9}, {"in": (3,)})],
    "HitCrossing": [({"level": 0.5, "direction": "rising"}, {"in": ()})],
    "Stop": [({"level": 0.5}, {"in": ()})],
    "Relay": [({"on": 0.7, "off": 0.4, "on_value": 2.0, "off_value": -1.0}, {"in": ()})],
    "Sign": [({}, {"in": ()}), ({"shape": [3]}, {"in": (3,)})],
    "Switch": [({"threshold": 0.6, "criterion": criterion},
                {"in1": (2,), "control": (), "in2": (2,)}) for criterion in (">=", ">", "!=")],
    "ForwardKinematics": [({"robot": "arm"}, Q2), ({"robot": "arm", "task": "pose"}, Q2),
                          ({"robot": "ur5"}, Q6)],
    "Jacobian": [({"robot": "arm"}, Q2), ({"robot": "arm3", "task": "pose"}, Q3),
                 ({"robot": "puma"}, Q6)],
    "JacobianInverse": [
        ({"robot": "arm"}, {"q": (2,), "v": (2,)}),
        ({"robot": "arm3", "method": "pinv"}, {"q": (3,), "v": (2,)}),
        ({"robot": "arm3", "method": "dls", "damping": 0.1}, {"q": (3,), "v": (2,)}),
        ({"robot": "arm3", "method": "transpose"}, {"q": (3,), "v": (2,)}),
        ({"robot": "arm3", "method": "pinv", "nullspace": True},
         {"q": (3,), "v": (2,), "qdot0": (3,)}),
        ({"robot": "ur5", "method": "dls"}, {"q": (6,), "v": (3,)}),
        ({"robot": "arm", "method": "pinv", "task": "pose"}, {"q": (2,), "v": (3,)}),
        ({"robot": "arm", "method": "dls", "threshold": 0.5, "task": "pose"},
         {"q": (2,), "v": (3,)}),
        ({"robot": "arm3", "method": "dls", "threshold": 2.0, "task": "pose"},
         {"q": (3,), "v": (3,)}),
        ({"robot": "ur5", "method": "dls", "threshold": 0.3}, {"q": (6,), "v": (3,)})],
    "InverseKinematics": [({"robot": "arm", "branch": "up"}, {"mu": (2,)}),
                          ({"robot": "arm"}, {"mu": (2,)}), ({"robot": "arm3"}, {"mu": (2,)})],
    "ZeroOrderHold": [({"sample_time": 0.1}, {"in": (2,)})],
    "UnitDelay": [({"sample_time": 0.1, "x0": [0.5, -0.5]}, {"in": (2,)})],
    "DiscreteIntegrator": [({"sample_time": 0.1, "x0": [0.5, 1.0]}, {"in": (2,)})],
    "Function": [({"inputs": ["a", "b"], "expr": "a * b + sin(a) - b @ b"}, {"a": (2,), "b": (2,)}),
                 ({"inputs": ["x"], "outputs": {"u": "[x[1], -x[0]]", "n": "sqrt(x @ x)"}},
                  {"x": (2,)})],
    "ODE": [({"inputs": ["u"], "x0": [0.1, 0.2], "dxdt": "(u - x) / 0.3",
              "output": "x * x"}, {"u": (2,)})],
    "StateSpace": [({"A": [[-1.0, 0.5], [0.0, -2.0]], "B": [[1.0], [0.5]], "C": [[1.0, 2.0]],
                     "D": [[0.3]], "x0": [0.1, -0.1]}, {"in": (1,)})],
    "TransferFunction": [({"num": [1.0, 2.0], "den": [1.0, 3.0, 2.0], "shape": [2]},
                          {"in": (2,)})],
    "DiscreteStateSpace": [({"A": [[0.9, 0.1], [0.0, 0.8]], "B": [[1.0], [0.5]],
                             "C": [[1.0, 2.0]], "D": [[0.3]], "sample_time": 0.1},
                            {"in": (1,)})],
    "DiscreteTransferFunction": [({"num": [0.5, 0.2], "den": [1.0, -0.6], "shape": [2],
                                   "sample_time": 0.1}, {"in": (2,)})],
    "PID": [({"Kp": 2.0, "Ki": 1.0, "Kd": 0.1, "lower": -0.8, "upper": 0.9}, {"in": ()}),
            ({"Kp": 2.0, "Ki": 1.0, "Kd": 0.1, "shape": [2], "sample_time": 0.01},
             {"in": (2,)})],
    "RobotDynamics": [({"robot": "heavy", "q0": [0.3, 1.2]}, {"tau": (2,)}),
                      ({"robot": "heavy_stopped", "q0": [0.3, 1.2], "limits": True,
                        "restitution": 0.5}, {"tau": (2,)})],
    "InverseDynamics": [({"robot": "heavy"}, {"q": (2,), "qdot": (2,), "qddot": (2,)})],
    "Gravity": [({"robot": "heavy"}, Q2)],
    "Inertia": [({"robot": "heavy"}, Q2)],
    "Coriolis": [({"robot": "heavy"}, {"q": (2,), "qdot": (2,)})],
    "JacobianDot": [({"robot": "arm"}, {"q": (2,), "qdot": (2,)})],
    "JointLimits": [({"robot": "arm3", "qlim": [[-1, 1], [-0.5, 1.5], [-2, 0.5]]}, Q3)],
    "Manipulability": [({"robot": "arm3"}, Q3), ({"robot": "ur5"}, Q6), ({"robot": "puma"}, Q6)],
    "OrientationError": [({"form": form}, {"desired": desired, "actual": actual})
                         for form in ("angle_axis", "sine", "quaternion")
                         for desired, actual in (((3,), (3,)), ((4,), (3, 3)), ((3, 3), (4,)),
                                                 ((3, 3), (3, 3)))],
    "PoseError": [({"form": form}, {"desired": (6,), "actual": (6,)})
                  for form in ("angle_axis", "sine", "quaternion")],
    "TrajectoryPlanner": [({"profile": "circle", "center": [1.0, 0.5], "radius": 0.3,
                            "period": 5.0}, {}),
                          ({"profile": "quintic", "start": [0.0, 1.0], "goal": [1.0, -1.0],
                            "duration": 1.5}, {}),
                          ({"profile": "trapezoid", "start": [0.0, 1.0], "goal": [1.0, -1.0],
                            "duration": 1.5, "blend": 0.4}, {})],
}
FUSED = sorted(name for name in CATALOGUE if CATALOGUE[name].origin == "blocksim" and any(
    getattr(CATALOGUE[name], m) is not getattr(Block, m)
    for m in ("fused", "fused_derivative", "fused_update")))
RNG = np.random.default_rng(13)


def made(type_name, params, inputs):
    """The block of one example and its Signature, built as a diagram file builds it (each
    input fed by a Constant)."""
    blocks = {"b": {"type": type_name, **params}}
    for port, shape in inputs.items():
        blocks[f"in_{port}"] = {"type": "Constant", "value": np.zeros(shape).tolist()}
    diagram = blocksim.load({"robots": ROBOTS, "blocks": blocks,
                             "wires": [f"in_{port} -> b.{port}" for port in inputs],
                             "simulation": {"t_final": 1.0, "dt": 0.01}})
    return diagram.blocks["b"], diagram.signatures["b"]


def run_lines(e: Emitter, names: dict, t: float, results: list) -> list[float]:
    """The values of `results` (names) after running the emitted lines as plain Python, given
    the values of `names`; the variant's checks must pass."""
    scope = {"math": math, "ok": True, "j": 0, "t": t, **e.arrays(), **names}
    exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code, as numba would run it)
    assert scope["ok"], "a check of the fused form failed where the numpy form did not"
    return [float(eval(r, scope)) for r in results]  # noqa: S307 (a name or a number)


def named(prefix: str, values: np.ndarray) -> tuple[list[str], dict]:
    names = [f"{prefix}{i}" for i in range(values.size)]
    return names, dict(zip(names, values.ravel().tolist()))


def assert_close(fused, numpy, what):
    numpy = np.ravel(np.asarray(numpy, dtype=float))
    scale = max(1.0, float(np.abs(numpy).max(initial=0.0)))
    np.testing.assert_allclose(fused, numpy, rtol=0, atol=1e-12 * scale, err_msg=what)


@pytest.mark.parametrize("type_name", FUSED)
def test_the_fused_form_is_the_numpy_form(type_name):
    if type_name not in EXAMPLES:
        pytest.fail(f"block type {type_name} has a fused form: give it an example in EXAMPLES "
                    "of tests/test_engines.py")
    compared = 0
    for params, inputs in EXAMPLES[type_name]:
        block, sig = made(type_name, params, inputs)
        discrete = block.discrete_size > 0
        size = block.discrete_size if discrete else block.state_size
        for trial in range(5):
            t = float(RNG.uniform(0.1, 2.0))
            u = {port: RNG.uniform(0.2, 1.2, shape) for port, shape in sig.inputs.items()}
            x = RNG.uniform(0.2, 1.2, size) if size else None
            given = {port: named(f"u_{port}_", value) for port, value in u.items()}
            state, values = named("x", x) if size else (None, {})
            for _, each in given.values():
                values.update(each)
            events = len(bound(block.events, sig)())
            fired = RNG.integers(-1, 2, events).astype(float)  # +1, -1 or 0 (rule 15)
            codes, more = named("f", fired)
            values.update(more)
            methods = [("fused", "output")] + ([("fused_update", "update")] if discrete else
                                               [("fused_derivative", "derivative")] if size else [])
            methods += [("fused_guards", "guards")] + ([("fused_on_event", "on_event"), (
                "fused_start", "start")] if size else []) if events else []
            for fused_name, numpy_name in methods:
                e = Emitter(())
                ports = {port: names for port, (names, _) in given.items()}
                if fused_name == "fused" and not block.feedthrough:
                    ports = {}
                extra = ((codes,), (fired,)) if numpy_name == "on_event" else ((), ())
                result = bound(getattr(block, fused_name), sig)(e, state, ports, *extra[0])
                if result is None:  # this example is not fused (the engine runs it in numpy)
                    break
                expected = bound(getattr(block, numpy_name), sig)(t, x, u, *extra[1])
                if fused_name == "fused":
                    for port in sig.outputs:
                        assert_close(run_lines(e, values, t, result[port]), expected[port],
                                     f"{type_name} {params}: output {port}")
                else:
                    assert_close(run_lines(e, values, t, result), expected,
                                 f"{type_name} {params}: {numpy_name}")
                compared += 1
    if not compared:
        pytest.skip(f"{type_name}: no example has a fused form")


def test_every_example_names_a_catalogue_type():
    assert sorted(set(EXAMPLES) - set(CATALOGUE)) == []


# --- which engine runs: auto, numpy, fused ---------------------------------------------------

TASK = LECTURE / "task_space_control.yaml"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache of fused modules, ours alone."""
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(modules, "_MODULES", {})
    return tmp_path / "cache"


@pytest.fixture
def numpy_call(monkeypatch):
    """The numpy engine's derivative, as auto measures it, made to take `seconds` a call:
    auto's choice depends on no machine's speed."""
    def take(seconds: float):
        ticks = itertools.count()
        monkeypatch.setattr(engine, "clock", lambda: next(ticks) * seconds)
    return take


def test_auto_runs_a_short_run_in_numpy_and_compiles_where_it_pays(cache, numpy_call):
    pytest.importorskip("llvmlite")
    numpy_call(3e-5)  # about what the task-space loop's takes on a 2-core machine
    diagram = blocksim.load(TASK)
    assert diagram.run(t_final=0.5).engine == "numpy"  # compiling would cost more than the run
    long = diagram.run(t_final=60)
    assert long.engine == "fused"
    np.testing.assert_allclose(long["jinv.qdot"][:501], diagram.run(
        t_final=0.5, engine="numpy")["jinv.qdot"], rtol=0, atol=1e-12)
    assert blocksim.load(TASK).run(t_final=2).engine == "fused"  # compiled: it pays now
    modules._MODULES.clear()  # a new process: the machine code is on disk
    assert blocksim.load(TASK).run(t_final=2).engine == "fused"


def test_auto_measures_the_numpy_engine_before_it_decides(cache, numpy_call):
    """A computed torque's numpy run costs far more than its signals' elements tell (3 s
    for 1 s of it, against an estimate of 0.07 s; compiling takes 0.3 s): the measured derivative
    says so."""
    pytest.importorskip("llvmlite")
    numpy_call(7.5e-4)  # about what its derivative takes on a 2-core machine
    diagram = blocksim.load(ROOT / "diagrams" / "dynamics" / "computed_torque.yaml")
    assert diagram.run(signals=["robot.q"], t_final=1.0).engine == "fused"


def test_auto_without_numba_or_a_fused_form_or_a_fixed_step_runs_numpy(cache, monkeypatch):
    # TASK (fused at t_final=60 above) with a disturbance from a block without a fused form
    disturbed = yaml.safe_load(TASK.read_text(encoding="utf-8"))
    disturbed["blocks"]["dist"] = {"type": "Function", "inputs": ["e"],
                                   "expr": "0.0 * floor(e)"}  # floor: no scalar form
    disturbed["blocks"]["command"]["signs"] = "+++"
    disturbed["wires"] += ["error -> dist.e", "dist -> command.in3"]
    diagram = blocksim.load(disturbed)
    with pytest.raises(DiagramError, match="block 'dist' \\(Function\\) has no fused form"):
        diagram.run(engine="fused")
    assert diagram.run(t_final=60, signals=["jinv.qdot"]).engine == "numpy"
    assert blocksim.load(TASK).run(t_final=5, solver="rk45").engine == "numpy"
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setattr(modules.importlib.util, "find_spec", lambda name: None)
    assert blocksim.load(TASK).run(t_final=60).engine == "numpy"


@pytest.mark.parametrize("compiler, gains, limit", [("native", 4000, 20000),
                                                    ("numba", 1000, 4000)])
def test_a_diagram_too_large_for_the_compiler_runs_in_numpy_with_a_warning(cache, monkeypatch,
                                                                          compiler, gains,
                                                                          limit):
    pytest.importorskip("llvmlite" if compiler == "native" else "numba")
    monkeypatch.setenv("BLOCKSIM_COMPILER", compiler)
    blocks = {"x": {"type": "Integrator", "x0": [1.0]},
              **{f"g{i}": {"type": "Gain", "gain": -1.0 if i == 0 else 1.0}
                 for i in range(gains)}}
    wires = ["x -> g0", *(f"g{i} -> g{i + 1}" for i in range(gains - 1)), f"g{gains - 1} -> x"]
    diagram = blocksim.load({"blocks": blocks, "wires": wires,
                             "simulation": {"t_final": 0.002, "dt": 0.001}})
    with pytest.warns(EngineWarning, match=r"the fused engine does not compile this diagram: "
                                           rf"its stage has \d+ lines \(at most {limit}\); the "
                                           "numpy engine runs it"):
        result = diagram.run(engine="fused")
    assert result.engine == "numpy"
    np.testing.assert_allclose(result["x.out"][-1], [np.exp(-0.002)], rtol=1e-12)


def test_a_compiler_failure_runs_in_numpy_with_a_warning(cache, monkeypatch):
    pytest.importorskip("llvmlite")  # the native compiler: no numba needed

    def failing(self, settings):
        raise RecursionError("maximum recursion depth exceeded")

    monkeypatch.setattr(Program, "compile", failing)
    with pytest.warns(EngineWarning, match=r"the fused engine cannot compile this diagram "
                                           r"\(RecursionError: maximum recursion depth "
                                           r"exceeded\); the numpy engine runs it"):
        result = blocksim.load(TASK).run(engine="fused", t_final=0.1)
    assert result.engine == "numpy"


def test_the_command_line_chooses_and_records_the_engine(tmp_path):
    pytest.importorskip("llvmlite")  # the native compiler: no numba needed
    runner = CliRunner()
    for flags, engine_used in ((["--engine", "numpy"], "numpy"), (["--engine", "fused"], "fused"),
                               (["--fused"], "fused")):
        out = tmp_path / "-".join(flags)
        result = runner.invoke(main, ["run", str(TASK), "-o", str(out), "--no-plots",
                                      "--t-final", "0.2", *flags])
        assert result.exit_code == 0, result.output
        assert json.loads((out / "run.json").read_text())["engine"] == engine_used
    result = runner.invoke(main, ["run", str(TASK), "--fused", "--engine", "numpy"])
    assert result.exit_code == 2
    assert "error: --fused and --engine numpy: give one; --fused is --engine fused" in result.stderr


def test_a_stiff_run_says_so_once_early_and_in_the_progress_line(tmp_path, monkeypatch):
    """tqdm's clock a microsecond a reading: its rate reads "sample/s" on any machine (a slow
    one's real clock gives "s/sample")."""
    import tqdm.std
    from blocksim import progress
    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "LOG_INTERVAL", 0.0)
    ticks = itertools.count()
    monkeypatch.setattr(tqdm.std, "time", lambda: next(ticks) * 1e-6)
    result = CliRunner().invoke(main, ["run", str(TASK), "-o", str(tmp_path), "--no-plots",
                                       "--solver", "rk45", "--set", "Gamma=1e7",
                                       "--t-final", "0.002"])
    assert result.exit_code == 0, result.output
    warned = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1
    assert re.fullmatch(r"warning: solver rk45 crawls at t = [\d.e-]+ s: about [\d,]+ steps per "
                        r"sample \(its step is down to [\d.e-]+ s\); the system looks stiff: a "
                        r"stiff solver \(--solver radau or bdf\) takes far fewer", warned[0])
    per_sample = int(re.search(r"about ([\d,]+) steps", warned[0]).group(1).replace(",", ""))
    assert 1000 < per_sample < 10000
    assert any("stiff: ~" in line and "try radau" in line
               for line in result.stderr.splitlines() if "sample/s" in line)


def test_a_stiff_run_warns_through_python_warnings_once():
    with pytest.warns(StiffWarning) as caught:
        blocksim.load(TASK).run(solver="rk45", set={"Gamma": 1e7}, t_final=0.002)
    assert len(caught) == 1 and caught[0].message.time < 0.001


def compiled(program) -> dict:
    """Each generated function's number of compiled forms (one for each set of argument
    types it was called with), by the compiler in use."""
    module = modules.load(program.source)
    if isinstance(module, native.Module):
        signature, = module.run.compiled
        lowering = Lowering(module.source, ir.Module())
        lowering.function("run", signature)
        return collections.Counter(name for name, _ in lowering.lowered)
    return {name: len(f.signatures) for name, f in vars(module).items()
            if hasattr(f, "signatures")}


@pytest.mark.parametrize("compiler", COMPILERS)
def test_each_generated_function_compiles_once(cache, monkeypatch, compiler):
    """A constant argument would make numba compile a function anew for it (it is a type of
    its own): the compile time would grow with the calls."""
    pytest.importorskip("llvmlite" if compiler == "native" else "numba")
    monkeypatch.setenv("BLOCKSIM_COMPILER", compiler)
    diagram = blocksim.load(ROOT / "diagrams" / "discrete" / "joint_space_zoh.yaml")
    program = engine._program(diagram, "rk4", diagram.signals)
    program.compile(diagram.settings)
    counts = compiled(program)
    assert counts["run"] == counts["hit"] == 1 and max(counts.values()) == 1


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("path", [TASK, ROOT / "diagrams" / "discrete" / "joint_space_zoh.yaml"])
def test_a_stage_cut_into_parts_runs_as_the_numpy_engine(cache, monkeypatch, path, compiler):
    """Parts of a few lines each, the signals between them kept in the scratch array."""
    pytest.importorskip("llvmlite" if compiler == "native" else "numba")
    monkeypatch.setenv("BLOCKSIM_COMPILER", compiler)
    monkeypatch.setitem(stage.PART, compiler, 8)
    diagram = blocksim.load(path)
    program = engine._program(diagram, "rk4", diagram.signals)
    assert "stage_part3(" in program.source
    result, numpy = diagram.run(engine="fused", t_final=0.5), diagram.run(engine="numpy",
                                                                         t_final=0.5)
    assert result.engine == "fused"
    for name in numpy.names:
        np.testing.assert_allclose(result[name], numpy[name], rtol=0, atol=1e-12, err_msg=name)
    assert max(compiled(program).values()) == 1
