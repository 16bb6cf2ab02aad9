"""Source blocks: shapes, outputs at scalar and array t, parameters and their errors."""

import numpy as np
import pytest

from blocksim.framework.block import REQUIRED
from blocksim.library.sources import Clock, Constant, Step, TrajectoryPlanner
from blocksim.errors import ParameterError
from blocksim.robotics.trajectory import POSE_PROFILES, PROFILES, make_profile

T = np.linspace(-1.0, 3.0, 20).reshape(4, 5)
CIRCLE = dict(center=np.array([1.0, 0.5]), radius=np.array(0.3), period=np.array(5.0))


@pytest.mark.parametrize("block", [Clock, Constant, Step, TrajectoryPlanner])
def test_sources_have_no_inputs_and_document_their_equation(block):
    assert block.inputs == ()
    assert block.equation
    assert "=" in block.__doc__.splitlines()[0]
    assert "Ports:" in block.__doc__


def test_planner_params_are_the_profile_values():
    profile, *values = TrajectoryPlanner.params
    assert (profile.name, profile.kind, profile.choices, profile.required) == (
        "profile", "choice", PROFILES + POSE_PROFILES, True)
    takes = {name for kind in PROFILES + POSE_PROFILES for name in _takes(kind)}
    assert {p.name for p in values} == takes
    assert all(p.kind == "number" and p.default is None for p in values)


def _takes(kind):
    with pytest.raises(ParameterError) as info:
        make_profile(kind, **{"no such value": np.zeros(1)})
    return info.value.hint.split(": ")[1].split(", ")


def test_planner_outputs():
    block = TrajectoryPlanner("circle", **CIRCLE, goal=None)
    assert [port.name for port in block.outputs] == ["pos", "vel", "acc"]
    assert block.shapes({}) == {"pos": (2,), "vel": (2,), "acc": (2,)}
    assert block.label() == "planner\ncircle"
    reference = make_profile("circle", **CIRCLE)
    for t, shape in [(0.7, (2,)), (T, (4, 5, 2))]:
        out = block.output(t, np.zeros(0), {})
        for name, want in zip(("pos", "vel", "acc"), reference(t)):
            assert out[name].shape == shape
            np.testing.assert_array_equal(out[name], want)


def test_planner_parameter_errors():
    with pytest.raises(ParameterError) as info:
        TrajectoryPlanner("circle", center=np.zeros(2), period=np.array(1.0))
    assert (info.value.param, info.value.message) == ("radius", "profile 'circle' needs 'radius'")
    with pytest.raises(ParameterError) as info:
        TrajectoryPlanner("line", **CIRCLE)
    assert (info.value.param, info.value.message) == ("center", "profile 'line' takes no 'center'")


@pytest.mark.parametrize("value", [2.5, [1.0, 2.0, 3.0], [[1.0, 2.0], [3.0, 4.0]]])
def test_constant(value):
    block = Constant(np.array(value))
    shape = np.shape(value)
    assert block.params[0].required and block.params[0].default is REQUIRED
    assert block.shapes({}) == {"out": shape}
    np.testing.assert_array_equal(block.output(0.3, None, {})["out"], value)
    out = block.output(T, None, {})["out"]
    assert out.shape == (4, 5, *shape)
    np.testing.assert_array_equal(out, np.broadcast_to(value, out.shape))


def test_constant_label():
    assert Constant(np.array(2.5)).label() == "2.5"
    assert Constant(np.ones(2)).label() == "constant"


def test_step_scalar():
    block = Step(np.array(1.0))
    assert block.shapes({}) == {"out": ()}
    assert [block.output(t, None, {})["out"] for t in (0.999, 1.0, 2.0)] == [0.0, 1.0, 1.0]
    np.testing.assert_array_equal(block.output(T, None, {})["out"], (T >= 1.0) * 1.0)
    assert block.label() == "step\nt = 1"


def test_step_vector_with_scalar_before():
    block = Step(np.array(0.5), before=np.array(0.0), after=np.array([1.0, -2.0]))
    assert block.shapes({}) == {"out": (2,)}
    np.testing.assert_array_equal(block.output(0.0, None, {})["out"], [0, 0])
    np.testing.assert_array_equal(block.output(0.5, None, {})["out"], [1, -2])
    out = block.output(T, None, {})["out"]
    assert out.shape == (4, 5, 2)
    np.testing.assert_array_equal(out, np.where((T >= 0.5)[..., None], [1.0, -2.0], 0.0))


def test_step_errors():
    with pytest.raises(ParameterError) as info:
        Step(np.array([1.0, 2.0]))
    assert (info.value.param, info.value.message) == ("time", "'time' must be a scalar, got shape (2,)")
    with pytest.raises(ParameterError) as info:
        Step(np.array(1.0), before=np.zeros(2), after=np.ones(3))
    assert (info.value.param, info.value.message, info.value.hint) == (
        "after", "'after' has shape (3,) but 'before' has shape (2,)",
        "give both one shape, or a scalar for one of them")


def test_clock():
    block = Clock()
    assert block.params == ()
    assert block.shapes({}) == {"out": ()}
    assert block.output(0.25, None, {})["out"] == 0.25
    np.testing.assert_array_equal(block.output(T, None, {})["out"], T)
