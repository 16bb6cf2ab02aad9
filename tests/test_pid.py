"""PID (blocksim/library/pid.py) against its closed forms: open loop on a ramp, PI and PID
around a first-order plant, anti-windup, the discrete PID at its hits; sweeps of its gains
and the fused mode against numpy; its errors."""

import numpy as np
import pytest
import scipy.signal as sg

import blocksim
from blocksim.errors import DiagramError, ParameterError
from blocksim.files.batch import prepare
from blocksim.library import PID

RK4 = {"t_final": 2.0, "dt": 0.001, "solver": "rk4"}


def open_loop(pid, source, simulation=RK4):
    return blocksim.load({"simulation": simulation, "blocks": {"e": source, "pid": pid},
                          "wires": ["e -> pid"]})


def around_plant(pid, a=2.0, b=3.0, simulation=RK4):
    """r = 1 -> (r - y) -> PID -> b/(s + a) -> y."""
    blocks = {"r": {"type": "Step", "time": 0.0}, "e": {"type": "Sum", "signs": "+-"},
              "pid": pid, "plant": {"type": "TransferFunction", "num": [b], "den": [1.0, a]}}
    return blocksim.load({"simulation": simulation, "blocks": blocks,
                          "wires": ["r -> e.in1", "plant -> e.in2", "e -> pid", "pid -> plant"]})


def test_open_loop_on_a_ramp():
    """e = t: out = Kp t + Ki t^2/2 + Kd (1 - exp(-N t))."""
    pid = {"type": "PID", "Kp": 2.0, "Ki": 1.5, "Kd": 0.3, "N": 20.0}
    result = open_loop(pid, {"type": "Ramp"}).run()
    t = result.t
    want = 2 * t + 0.75 * t ** 2 + 0.3 * (1 - np.exp(-20 * t))
    np.testing.assert_allclose(result["pid.out"], want, rtol=0, atol=1e-9)


def test_pi_cancelling_the_plant_pole_gives_a_first_order_loop():
    """Ki/Kp = a: C G = Kp b/s, so y = 1 - exp(-Kp b t)."""
    result = around_plant({"type": "PID", "Kp": 1.5, "Ki": 3.0}).run()
    np.testing.assert_allclose(result["plant.out"], 1 - np.exp(-4.5 * result.t), rtol=0, atol=1e-9)


def test_pid_with_its_filtered_derivative_on_a_first_order_plant():
    """C = (Kp s (s + N) + Ki (s + N) + Kd N s^2) / (s (s + N)), G = b/(s + a), T = CG/(1 + CG)."""
    Kp, Ki, Kd, N, a, b = 2.0, 4.0, 0.2, 10.0, 2.0, 3.0
    result = around_plant({"type": "PID", "Kp": Kp, "Ki": Ki, "Kd": Kd, "N": N}, a, b).run()
    num_c = np.polyadd(np.polyadd(Kp * np.array([1.0, N, 0.0]), Ki * np.array([1.0, N])),
                       Kd * N * np.array([1.0, 0.0, 0.0]))
    den_c = np.array([1.0, N, 0.0])
    num, den = b * num_c, np.polyadd(np.polymul(den_c, [1.0, a]), b * num_c)
    want = sg.lsim((num, den), np.ones_like(result.t), result.t)[1]
    np.testing.assert_allclose(result["plant.out"], want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_anti_windup_stops_the_integral_at_the_limit(sign):
    """e = ±1 until t = 1, then 0: the output stays within the limits, and once e is 0 it is
    the integral held at the limit, not the 1.0 an unbounded integral would have reached."""
    pid = {"type": "PID", "Kp": 0.0, "Ki": 1.0, "lower": -0.25, "upper": 0.25}
    step = {"type": "Step", "time": 1.0, "before": sign, "after": 0.0}
    result = open_loop(pid, step).run()
    out = result["pid.out"]
    assert np.all(np.abs(out) <= 0.25)
    after = out[result.t > 1.0]
    np.testing.assert_allclose(after, sign * 0.25, rtol=0, atol=1e-3)  # within one step's e dt


def test_anti_windup_in_a_loop_recovers_faster_than_a_wound_up_integral():
    """A saturated PI around an integrator: with clamping the overshoot of a unit step stays
    below 10 %, where a wound-up integral overshoots by far more."""
    blocks = {"r": {"type": "Step", "time": 0.0}, "e": {"type": "Sum", "signs": "+-"},
              "pid": {"type": "PID", "Kp": 4.0, "Ki": 8.0, "lower": -0.5, "upper": 0.5},
              "plant": {"type": "Integrator"}}
    diagram = blocksim.load({"simulation": {"t_final": 8.0, "dt": 0.001}, "blocks": blocks,
                             "wires": ["r -> e.in1", "plant -> e.in2", "e -> pid", "pid -> plant"]})
    result = diagram.run()
    assert np.all(np.abs(result["pid.out"]) <= 0.5)
    assert result["plant.out"].max() < 1.1
    assert abs(result["plant.out"][-1] - 1.0) < 1e-3


def discrete_closed_form(e, T, Kp, Ki, Kd, N):
    """u_k = Kp e_k + Ki xi_k + Kd N (e_k - f_k), xi_(k+1) = xi_k + T e_k,
    f_(k+1) = a f_k + (1 - a) e_k, a = exp(-N T), written out here."""
    a, xi, f, out = np.exp(-N * T), 0.0, 0.0, []
    for value in e:
        out.append(Kp * value + Ki * xi + Kd * N * (value - f))
        xi, f = xi + T * value, a * f + (1 - a) * value
    return np.array(out)


def test_the_discrete_pid_at_its_hits():
    T, gains = 0.01, dict(Kp=2.0, Ki=1.5, Kd=0.3, N=40.0)
    pid = {"type": "PID", **gains, "sample_time": T}
    result = open_loop(pid, {"type": "Sine", "omega": 3.0}).run()
    index = np.arange(0, len(result.t), 10)
    want = discrete_closed_form(np.sin(3.0 * result.t[index]), T, **gains)
    np.testing.assert_allclose(result["pid.out"][index], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result["pid.out"][index[:-1] + 7], result["pid.out"][index[:-1]])


def test_the_discrete_pid_is_the_zoh_equivalent_of_the_continuous_one():
    """On a slow input the two agree to the sampling's first-order error."""
    gains = {"type": "PID", "Kp": 1.0, "Ki": 2.0, "Kd": 0.1, "N": 30.0}
    source = {"type": "Sine", "omega": 1.0}
    continuous = open_loop(gains, source).run()["pid.out"]
    discrete = open_loop({**gains, "sample_time": 0.001}, source).run()["pid.out"]
    assert np.abs(continuous - discrete).max() < 2e-3


def test_the_discrete_pid_clamps_too():
    pid = {"type": "PID", "Kp": 0.0, "Ki": 1.0, "upper": 0.25, "sample_time": 0.05}
    step = {"type": "Step", "time": 1.0, "before": 1.0, "after": 0.0}
    result = open_loop(pid, step).run()
    assert result["pid.out"].max() <= 0.25
    np.testing.assert_allclose(result["pid.out"][-1], 0.25, rtol=0, atol=0.05)


@pytest.mark.parametrize("extra", [{}, {"sample_time": 0.01}], ids=["continuous", "discrete"])
def test_swept_gains_equal_each_single_run(extra):
    diagram = around_plant({"type": "PID", "Kp": 2.0, "Ki": 4.0, "Kd": 0.2, "N": 50.0,
                            "upper": 1.5, **extra})
    sweep = {"pid.Kp": np.array([1.0, 2.0, 5.0]), "pid.Ki": np.array([0.5, 4.0, 9.0]),
             "pid.N": np.array([50.0, 20.0, 80.0])}
    assert not getattr(prepare(diagram.spec, sweep).blocks["pid"], "per_variant", False)
    result = diagram.run(set=sweep)
    for i in range(3):
        single = diagram.run(set={name: values[i] for name, values in sweep.items()})
        for name in ("pid.out", "plant.out"):
            np.testing.assert_allclose(result[name][:, i], single[name], rtol=0, atol=1e-12)


@pytest.mark.parametrize("extra", [{}, {"sample_time": 0.01}], ids=["continuous", "discrete"])
def test_fused_equals_numpy(extra):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = around_plant({"type": "PID", "Kp": 2.0, "Ki": 4.0, "Kd": 0.2, "N": 50.0,
                            "upper": 1.5, **extra})
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    for name in ("pid.out", "plant.out"):
        np.testing.assert_allclose(fused[name], numpy[name], rtol=0, atol=1e-12)
    swept = diagram.run(set={"pid.Kd": np.array([0.0, 0.2, 0.5])}, fused=True)
    np.testing.assert_allclose(swept["plant.out"][:, 1], numpy["plant.out"], rtol=0, atol=1e-12)


def test_a_vector_error_is_controlled_per_component():
    blocks = {"e": {"type": "Constant", "value": [1.0, -2.0]},
              "pid": {"type": "PID", "Kp": 2.0, "Ki": 0.5, "shape": [2]}}
    result = blocksim.load({"simulation": RK4, "blocks": blocks, "wires": ["e -> pid"]}).run()
    t = result.t[:, None]
    np.testing.assert_allclose(result["pid.out"], np.array([1.0, -2.0]) * (2 + 0.5 * t),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs, param, message", [
    (dict(N=0.0), "N", "N must be > 0, got 0"),
    (dict(lower=1.0, upper=-1.0), "lower", "lower must be below upper (1 >= -1)"),
    (dict(Kp=[1.0, 2.0]), "Kp", "Kp must be a finite number, got [1.0, 2.0]"),
    (dict(Ki=np.inf), "Ki", "Ki must be a finite number, got inf"),
    (dict(offset=0.1), "offset", "offset needs a sample_time"),
    (dict(sample_time=0.0), "sample_time", "sample_time must be a number > 0, not 0"),
])
def test_pid_errors(kwargs, param, message):
    with pytest.raises(ParameterError) as info:
        PID(**kwargs)
    assert (info.value.param, info.value.message) == (param, message)


def test_a_wrong_input_shape_says_what_to_give():
    blocks = {"e": {"type": "Constant", "value": [1.0, 2.0]}, "pid": {"type": "PID"}}
    with pytest.raises(DiagramError, match=r"PID of shape \(\) takes an input of that shape, "
                                           r"got \(2,\); give shape: \[2\]"):
        blocksim.load({"blocks": blocks, "wires": ["e -> pid"]})


def test_labels_name_the_terms():
    assert PID(Kp=1.0, Ki=2.0).label() == "PI"
    assert PID(Kp=1.0, Kd=0.1).label() == "PD"
    assert PID(Kp=1.0, Ki=1.0, Kd=1.0, sample_time=0.01).label() == "PID\nT = 0.01"
