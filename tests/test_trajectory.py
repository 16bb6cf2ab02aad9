"""Trajectory profiles against closed forms derived here, finite differences, and exact errors."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from blocksim.errors import ParameterError
from blocksim.robotics.trajectory import PROFILES, make_profile

RNG = np.random.default_rng(0)
START, GOAL = np.array([0.5, -1.0, 2.0]), np.array([1.5, 1.0, 2.0])

# name: (values, breakpoints where vel or acc may jump, a time span to sample)
CASES = {
    "setpoint": (dict(value=[1.0, 2.0]), [], (-1, 3)),
    "sine": (dict(offset=[1.0, 0.0], amplitude=[0.5, 2.0], omega=3.0, phase=[0.0, 1.0]), [], (-1, 3)),
    "circle": (dict(center=[1.0, 0.5, 0.2], radius=0.3, period=2.0, phase=0.4), [], (-1, 3)),
    "line": (dict(start=START, goal=GOAL, duration=2.0), [0, 2], (-1, 3)),
    "cubic": (dict(start=START, goal=GOAL, duration=2.0), [0, 2], (-1, 3)),
    "quintic": (dict(start=START, goal=GOAL, duration=2.0), [0, 2], (-1, 3)),
    "trapezoid": (dict(start=START, goal=GOAL, duration=2.0, blend=0.5), [0, 0.5, 1.5, 2], (-1, 3)),
    "via": (dict(points=[[0.0, 1.0], [1.0, 3.0], [0.5, 2.0], [2.0, 0.0]], times=[0.0, 1.0, 1.5, 3.0]),
            [0, 1, 1.5, 3], (-1, 4)),
}


def profile(name, **overrides):
    values = {key: np.asarray(value, dtype=float) for key, value in CASES[name][0].items()}
    return make_profile(name, **{**values, **overrides})


def smooth_times(name, count=200, margin=1e-3):
    """Random times away from the profile's breakpoints."""
    _, breaks, (low, high) = CASES[name]
    t = RNG.uniform(low, high, count)
    return t[np.all(np.abs(t[:, None] - np.array(breaks + [np.inf])) > margin, axis=1)]


def test_profiles_are_the_spec_table():
    assert PROFILES == ("setpoint", "sine", "circle", "line", "cubic", "quintic", "trapezoid", "via")
    assert set(CASES) == set(PROFILES)


@pytest.mark.parametrize("name", PROFILES)
def test_vel_and_acc_are_the_derivatives(name):
    p, t, h = profile(name), smooth_times(name), 1e-6
    pos, vel, acc = p(t)
    np.testing.assert_allclose(vel, (p(t + h)[0] - p(t - h)[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(acc, (p(t + h)[1] - p(t - h)[1]) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("name", PROFILES)
def test_array_t_equals_scalar_calls(name):
    p = profile(name)
    t = RNG.uniform(-1, 4, (4, 5))
    batch = p(t)
    for result in batch:
        assert result.shape == (4, 5, p.size)
    for index in np.ndindex(4, 5):
        for one, many in zip(p(float(t[index])), batch):
            assert one.shape == (p.size,)
            np.testing.assert_allclose(one, many[index], rtol=0, atol=1e-14)
    assert [r.shape for r in p(np.float64(0.3))] == [(p.size,)] * 3
    assert [r.shape for r in p(np.zeros(0))] == [(0, p.size)] * 3


def test_setpoint():
    pos, vel, acc = profile("setpoint")(np.array([-1.0, 0.0, 7.0]))
    np.testing.assert_array_equal(pos, [[1, 2]] * 3)
    np.testing.assert_array_equal(vel, 0)
    np.testing.assert_array_equal(acc, 0)
    assert make_profile("setpoint", value=np.array(4.0)).size == 1


def test_sine_closed_form():
    t = np.linspace(-1, 3, 9)[:, None]
    a, w, phase = np.array([0.5, 2.0]), 3.0, np.array([0.0, 1.0])
    pos, vel, acc = profile("sine")(t[:, 0])
    np.testing.assert_allclose(pos, [1.0, 0.0] + a * np.sin(w * t + phase))
    np.testing.assert_allclose(vel, a * w * np.cos(w * t + phase))
    np.testing.assert_allclose(acc, -a * w ** 2 * np.sin(w * t + phase))


def test_sine_offset_and_phase_default_to_zero():
    pos, _, _ = make_profile("sine", amplitude=np.array([1.0, 2.0]), omega=np.array(2.0))(0.25)
    np.testing.assert_allclose(pos, np.array([1, 2]) * np.sin(0.5))


def test_circle_closed_form():
    t = np.linspace(-1, 3, 9)
    angle = np.pi * t + 0.4  # w = 2 pi / 2
    pos, vel, acc = profile("circle")(t)
    np.testing.assert_allclose(pos[:, 0], 1.0 + 0.3 * np.cos(angle))
    np.testing.assert_allclose(pos[:, 1], 0.5 + 0.3 * np.sin(angle))
    np.testing.assert_allclose(vel[:, :2], 0.3 * np.pi * np.stack([-np.sin(angle), np.cos(angle)], -1))
    np.testing.assert_allclose(acc[:, :2], -np.pi ** 2 * (pos[:, :2] - [1.0, 0.5]))
    np.testing.assert_array_equal(pos[:, 2], 0.2)
    np.testing.assert_array_equal(vel[:, 2], 0)
    np.testing.assert_array_equal(acc[:, 2], 0)
    np.testing.assert_allclose(profile("circle")(2.7)[0], profile("circle")(0.7)[0])


@pytest.mark.parametrize("name, h, h1, h2", [
    ("line", lambda s: s, lambda s: 1 + 0 * s, lambda s: 0 * s),
    ("cubic", lambda s: 3 * s**2 - 2 * s**3, lambda s: 6 * s - 6 * s**2, lambda s: 6 - 12 * s),
    ("quintic", lambda s: 10 * s**3 - 15 * s**4 + 6 * s**5,
     lambda s: 30 * s**2 - 60 * s**3 + 30 * s**4, lambda s: 60 * s - 180 * s**2 + 120 * s**3),
])
def test_rest_to_rest_closed_form(name, h, h1, h2):
    p, T, d = profile(name), 2.0, GOAL - START
    s = np.linspace(0, 1, 11)[:-1, None]
    pos, vel, acc = p(s[:, 0] * T)
    np.testing.assert_allclose(pos, START + d * h(s), atol=1e-15)
    np.testing.assert_allclose(vel, d * h1(s) / T, atol=1e-15)
    np.testing.assert_allclose(acc, d * h2(s) / T ** 2, atol=1e-15)
    for t, held in [(-0.5, START), (T, GOAL), (5.0, GOAL)]:
        pos, vel, acc = p(t)
        np.testing.assert_array_equal(pos, held)
        np.testing.assert_array_equal(vel, 0)
        np.testing.assert_array_equal(acc, 0)
    np.testing.assert_allclose(p(T - 1e-12)[0], GOAL, atol=1e-11)


@pytest.mark.parametrize("name", ["cubic", "quintic"])
def test_rest_to_rest_ends_at_rest(name):
    p = profile(name)
    for t in (0.0, 2.0 - 1e-12):
        np.testing.assert_allclose(p(t)[1], 0, atol=1e-10)
    if name == "quintic":
        np.testing.assert_allclose(p(0.0)[2], 0, atol=1e-12)
        np.testing.assert_allclose(p(2.0 - 1e-12)[2], 0, atol=1e-10)


def lspb(t, q0, qf, T, tb):
    """The textbook LSPB, piece by piece."""
    V = (qf - q0) / (T - tb)
    a = V / tb
    if t < 0:
        return q0, 0 * V, 0 * V
    if t < tb:
        return q0 + a * t**2 / 2, a * t, a
    if t < T - tb:
        return q0 + V * (t - tb / 2), V, 0 * V
    if t < T:
        return qf - a * (T - t)**2 / 2, a * (T - t), -a
    return qf, 0 * V, 0 * V


@pytest.mark.parametrize("blend", [0.5, 1.0])
def test_trapezoid_closed_form(blend):
    p = profile("trapezoid", blend=np.array(blend))
    for t in np.linspace(-0.5, 2.5, 31):
        for got, want in zip(p(t), lspb(t, START, GOAL, 2.0, blend)):
            np.testing.assert_allclose(got, want, atol=1e-14)


def test_trapezoid_continuous_at_blends():
    p, eps = profile("trapezoid"), 1e-9
    for t in (0.0, 0.5, 1.5, 2.0):
        for before, after in zip(p(t - eps)[:2], p(t + eps)[:2]):
            np.testing.assert_allclose(before, after, atol=1e-8)
    np.testing.assert_array_equal(p(0.0)[0], START)
    np.testing.assert_array_equal(p(2.0)[0], GOAL)


def test_trapezoid_vmax_is_the_speed_of_the_farthest_component():
    # distances 1, 2, 0: the second component cruises at vmax; all share the blend time
    p = profile("trapezoid", blend=None, vmax=np.array(1.6))
    tb = 2.0 - 2.0 / 1.6
    assert p.blend == pytest.approx(tb)
    np.testing.assert_allclose(p(1.0)[1], [1 / (2 - tb), 1.6, 0])
    for t in np.linspace(-0.5, 2.5, 31):
        for got, want in zip(p(t), lspb(t, START, GOAL, 2.0, tb)):
            np.testing.assert_allclose(got, want, atol=1e-12)
    assert profile("trapezoid", blend=None, vmax=np.array(2.0)).blend == pytest.approx(1.0)


def test_trapezoid_without_motion_takes_any_vmax():
    p = make_profile("trapezoid", start=np.array([1.0]), goal=np.array([1.0]),
                     duration=np.array(2.0), vmax=np.array(5.0))
    for result, want in zip(p(np.linspace(-1, 3, 9)), (1, 0, 0)):
        np.testing.assert_array_equal(result, want)


def test_via_is_the_clamped_spline():
    values = CASES["via"][0]
    spline = CubicSpline(values["times"], values["points"], bc_type="clamped")
    p, t = profile("via"), np.linspace(0, 3, 31)[:-1]
    for order, result in enumerate(p(t)):
        np.testing.assert_allclose(result, spline(t, order), atol=1e-12)
    np.testing.assert_allclose(p(np.array(values["times"]))[0], values["points"], atol=1e-14)


def test_via_holds_its_ends():
    points = CASES["via"][0]["points"]
    p = profile("via")
    for t, held in [(-1.0, points[0]), (3.0, points[-1]), (10.0, points[-1])]:
        pos, vel, acc = p(t)
        np.testing.assert_allclose(pos, held, atol=1e-14)
        np.testing.assert_array_equal(vel, 0)
        np.testing.assert_array_equal(acc, 0)
    np.testing.assert_allclose(p(0.0)[1], 0, atol=1e-14)
    np.testing.assert_allclose(p(3.0 - 1e-12)[1], 0, atol=1e-10)


def test_via_of_two_points_is_the_cubic():
    via = make_profile("via", points=np.stack([START, GOAL]), times=np.array([0.0, 2.0]))
    cubic = profile("cubic")
    t = np.linspace(-1, 3, 17)
    for a, b in zip(via(t), cubic(t)):
        np.testing.assert_allclose(a, b, atol=1e-13)


def test_via_of_scalar_points():
    p = make_profile("via", points=np.array([0.0, 1.0, 0.0]), times=np.array([0.0, 1.0, 2.0]))
    assert p.size == 1
    np.testing.assert_allclose(p(1.0)[0], [1.0])


def test_none_means_not_given():
    p = make_profile("circle", center=np.zeros(2), radius=np.array(1.0), period=np.array(1.0),
                     goal=None, points=None)
    assert p.size == 2


def error(name, **values):
    with pytest.raises(ParameterError) as info:
        make_profile(name, **{key: np.asarray(value, dtype=float) for key, value in values.items()})
    return info.value


LINE = dict(start=[0.0, 0.0], goal=[1.0, 2.0], duration=2.0)
TRAP = dict(LINE, vmax=1.5)
CIRCLE = dict(center=[0.0, 0.0], radius=1.0, period=2.0)
VIA = dict(points=[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], times=[0.0, 1.0, 2.0])
LENGTHS = "vector values of a profile share one length; a scalar applies to every component"


@pytest.mark.parametrize("name, values, param, message, hint", [
    ("spiral", {}, "profile", "unknown profile 'spiral'",
     "choose one of: setpoint, sine, circle, line, cubic, quintic, trapezoid, via"),
    ("circle", dict(CIRCLE, radius=None), "radius", "profile 'circle' needs 'radius'",
     "profile 'circle' takes: center, radius, period, phase"),
    ("circle", dict(CIRCLE, goal=1.0), "goal", "profile 'circle' takes no 'goal'",
     "profile 'circle' takes: center, radius, period, phase"),
    ("sine", dict(amplitude=1.0), "omega", "profile 'sine' needs 'omega'",
     "profile 'sine' takes: amplitude, omega, offset, phase"),
    ("setpoint", {}, "value", "profile 'setpoint' needs 'value'", "profile 'setpoint' takes: value"),
    ("line", dict(LINE, goal=[1.0, 2.0, 3.0]), "goal", "'goal' has length 3 but 'start' has length 2",
     LENGTHS),
    ("sine", dict(amplitude=[1.0, 2.0], omega=[1.0, 2.0, 3.0]), "omega",
     "'omega' has length 3 but 'amplitude' has length 2", LENGTHS),
    ("cubic", dict(LINE, start=np.eye(2)), "start", "'start' must be a scalar or a vector, got shape (2, 2)",
     None),
    ("quintic", dict(LINE, duration=0.0), "duration", "'duration' must be positive, got 0", None),
    ("line", dict(LINE, duration=-1.5), "duration", "'duration' must be positive, got -1.5", None),
    ("line", dict(LINE, duration=[1.0, 2.0]), "duration", "'duration' must be a scalar, got shape (2,)",
     None),
    ("circle", dict(CIRCLE, period=0.0), "period", "'period' must be positive, got 0", None),
    ("circle", dict(CIRCLE, radius=-1.0), "radius", "'radius' must be positive, got -1", None),
    ("circle", dict(CIRCLE, phase=[0.0, 1.0]), "phase", "'phase' must be a scalar, got shape (2,)", None),
    ("circle", dict(CIRCLE, center=[1.0]), "center",
     "'center' must have at least 2 components (x, y), got 1", None),
    ("trapezoid", LINE, "vmax", "profile 'trapezoid' needs 'vmax' or 'blend'",
     "give the cruise speed 'vmax' or the blend time 'blend'"),
    ("trapezoid", dict(TRAP, blend=0.5), "blend", "profile 'trapezoid' takes 'vmax' or 'blend', not both",
     "give the cruise speed 'vmax' or the blend time 'blend'"),
    ("trapezoid", dict(TRAP, vmax=0.5), "vmax", "'vmax' = 0.5 cannot move 2 in duration 2",
     "choose 'vmax' in (1, 2]: above max|goal - start| / duration, at most twice that"),
    ("trapezoid", dict(TRAP, vmax=1.0), "vmax", "'vmax' = 1 cannot move 2 in duration 2",
     "choose 'vmax' in (1, 2]: above max|goal - start| / duration, at most twice that"),
    ("trapezoid", dict(TRAP, vmax=2.5), "vmax", "'vmax' = 2.5 cannot move 2 in duration 2",
     "choose 'vmax' in (1, 2]: above max|goal - start| / duration, at most twice that"),
    ("trapezoid", dict(TRAP, vmax=-1.0), "vmax", "'vmax' must be positive, got -1", None),
    ("trapezoid", dict(LINE, blend=1.5), "blend", "'blend' = 1.5 does not fit in duration 2",
     "choose 'blend' in (0, 1]: positive, at most half the duration"),
    ("trapezoid", dict(LINE, blend=0.0), "blend", "'blend' = 0 does not fit in duration 2",
     "choose 'blend' in (0, 1]: positive, at most half the duration"),
    ("via", dict(VIA, times=[0.0, 2.0, 1.0]), "times",
     "'times' must be strictly increasing, but times[2] = 1 follows times[1] = 2", None),
    ("via", dict(VIA, times=[0.0, 0.0, 1.0]), "times",
     "'times' must be strictly increasing, but times[1] = 0 follows times[0] = 0", None),
    ("via", dict(VIA, times=[0.0, 1.0]), "points", "'points' has 3 rows but 'times' has 2 entries",
     "give one time per point"),
    ("via", dict(points=[[1.0, 2.0]], times=[0.0]), "times", "'times' must have at least 2 entries, got 1",
     None),
    ("via", dict(VIA, times=np.eye(3)), "times", "'times' must be a scalar or a vector, got shape (3, 3)",
     None),
    ("via", dict(VIA, points=np.zeros((3, 2, 2))), "points",
     "'points' must be a vector or a matrix (one row per point), got shape (3, 2, 2)", None),
])
def test_errors(name, values, param, message, hint):
    got = error(name, **{key: value for key, value in values.items() if value is not None})
    assert (got.param, got.message, got.hint) == (param, message, hint)
