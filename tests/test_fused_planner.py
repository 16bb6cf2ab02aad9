"""A swept planner in the fused stage: each profile's expressions of t against its numpy form,
before, during and after its motion, alone and batched; and sweeps of a planner's numbers
computed in the compiled stage, each variant as its own single run."""

import math

import numpy as np
import pytest

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.robotics.trajectory import make_profile
from conftest import LECTURE
from test_engines import assert_close, run_lines

TASK = LECTURE / "task_space_control.yaml"
PROFILES = [
    ("setpoint", {"value": [0.3, -1.0]}),
    ("sine", {"amplitude": [0.4, 0.3], "omega": [2.0, 3.0], "offset": [0.5, 1.0],
              "phase": 0.2}),
    ("circle", {"center": [1.0, 0.5, 0.2], "radius": 0.3, "period": 5.0, "phase": 0.4}),
    ("line", {"start": [0.0, 1.0], "goal": [1.0, -1.0], "duration": 2.0}),
    ("cubic", {"start": [0.0, 1.0], "goal": [1.0, -1.0], "duration": 2.0}),
    ("quintic", {"start": [0.0, 1.0], "goal": [1.0, -1.0], "duration": 2.0}),
    ("trapezoid", {"start": [0.0, 1.0], "goal": [1.0, -1.0], "duration": 2.0, "vmax": 1.6}),
    ("trapezoid", {"start": [0.0, 1.0], "goal": [1.0, -1.0], "duration": 2.0, "blend": 0.5}),
]
TIMES = (-0.5, 0.0, 0.3, 0.5, 1.0, 1.7, 2.0, 2.6)  # before, in each phase, at the ends, after


@pytest.mark.parametrize("kind, values", PROFILES)
def test_a_profiles_fused_form_is_its_numpy_form(kind, values):
    profile = make_profile(kind, **values)
    e = Emitter(())
    fused = profile.fused(e, "t")
    for t in TIMES:
        for names, expected in zip(fused, profile(t)):
            assert_close(run_lines(e, {}, t, names), expected, f"{kind} at t = {t}")


@pytest.mark.parametrize("kind, values", PROFILES[1:])
def test_a_batched_profiles_fused_form_reads_each_variants_values(kind, values):
    number = next(k for k, v in values.items() if np.ndim(v) == 0 and k != "vmax")
    variants = [make_profile(kind, **{**values, number: values[number] * (1 + 0.1 * j)})
                for j in range(3)]
    batched = variants[0].batched(variants, (3,))
    e = Emitter((3,))
    fused = batched.fused(e, "t")
    for j, variant in enumerate(variants):
        for t in TIMES:
            scope = {"math": math, "j": j, "t": t, **e.arrays()}
            exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code)
            for names, expected in zip(fused, variant(t)):
                got = [float(eval(n, scope)) for n in names]  # noqa: S307 (a name or a number)
                assert_close(got, expected, f"{kind} variant {j} at t = {t}")


def test_the_pose_and_via_profiles_have_no_fused_form():
    assert make_profile("via", points=[[0.0], [1.0], [0.5]], times=[0, 1, 2]).fused(
        Emitter(()), "t") is None
    assert make_profile("pose_line", start=[0, 0, 0, 0, 0, 0], goal=[1, 0, 0, 0, 0, 1],
                        duration=1.0).fused(Emitter(()), "t") is None


@pytest.mark.parametrize("sweep", [{"planner.radius": np.linspace(0.1, 0.4, 7)},
                                   {"period": np.linspace(3.0, 8.0, 5)}])
def test_a_swept_planner_is_computed_in_the_stage_each_variant_as_its_single_run(sweep):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(TASK)
    swept = diagram.run(set=sweep, engine="fused", t_final=0.5)
    program, = swept.diagram._programs.values()
    assert [s.name for s in program.staged] == ["planner"] and not program.looked_up
    (name, values), = sweep.items()
    for j in (0, len(values) - 1):
        alone = diagram.run(set={name: values[j]}, engine="numpy", t_final=0.5)
        for signal in alone.names:
            scale = max(1.0, float(np.abs(alone[signal]).max()))
            np.testing.assert_allclose(swept[signal][:, j], alone[signal], rtol=0,
                                       atol=1e-12 * scale, err_msg=signal)


def test_a_planner_not_swept_or_without_a_fused_form_stays_in_the_tables(write_diagram):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    gains = {"gamma.gain": np.linspace(1.0, 20.0, 5)}
    program, = blocksim.load(TASK).run(set=gains, engine="fused", t_final=0.2) \
        .diagram._programs.values()
    assert program.staged == [] and program.looked_up  # shared by all: one table
    text = TASK.read_text().replace(
        "profile: circle, center: [1.0, 0.5], radius: 0.3, period: period",
        "profile: via, points: [[1.3, 0.5], [1.0, 0.8], [0.7, 0.5]], times: [0.0, 1.0, 2.0]")
    diagram = blocksim.load(write_diagram(text))
    sweep = {"planner.times": np.array([[0.0, 1.0, 2.0], [0.0, 0.5, 2.0]])}
    swept = diagram.run(set=sweep, engine="fused", t_final=0.5)
    program, = swept.diagram._programs.values()
    assert program.staged == [] and program.tables
    numpy = diagram.run(set=sweep, engine="numpy", t_final=0.5)
    for signal in numpy.names:
        np.testing.assert_allclose(swept[signal], numpy[signal], rtol=0, atol=1e-12)
