"""Events in the fused engine (SPEC 7.4): the compiled search equals the numpy engine's, event
times included, in single runs and in one batched pass of a sweep; what it cannot do is said."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import blocksim
from blocksim.errors import DiagramError, SimulationError

HYBRID = Path(__file__).resolve().parent.parent / "diagrams" / "hybrid"
H0, G, E = 1.0, 9.81, 0.9


def assert_same(fused, numpy_):
    """Two runs equal to 1e-12: status, stop, every event (its block, kind and time) and
    every trace."""
    assert fused.engine == "fused" and numpy_.engine == "numpy"
    assert (fused.status, fused.stopped is None) == (numpy_.status, numpy_.stopped is None)
    if numpy_.stopped is not None:
        assert fused.stopped == pytest.approx(numpy_.stopped, abs=1e-12)
    key = lambda e: (e.get("variant", 0), e["t"])  # noqa: E731
    ours, theirs = sorted(fused.events, key=key), sorted(numpy_.events, key=key)
    assert [(e["block"], e["kind"], e.get("variant")) for e in ours] == [
        (e["block"], e["kind"], e.get("variant")) for e in theirs]
    np.testing.assert_allclose([e["t"] for e in ours], [e["t"] for e in theirs], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(fused.t, numpy_.t, rtol=0, atol=1e-12)  # a stop's, off the grid
    for name in numpy_.names:
        np.testing.assert_allclose(fused[name], numpy_[name], rtol=0, atol=1e-12,
                                   err_msg=name)


@pytest.mark.parametrize("name", ["bouncing_ball", "relay_oscillator", "task_space_stop",
                                  "joint_space_pi_limits", "joint_space_pi_antiwindup",
                                  "computed_torque_stop"])
def test_each_shipped_hybrid_diagram_runs_fused_as_numpy_runs_it(name):
    diagram = blocksim.load(HYBRID / f"{name}.yaml")
    assert_same(diagram.run(engine="fused"), diagram.run(engine="numpy"))


def test_the_fused_ball_bounces_at_the_closed_form_times():
    result = blocksim.load(HYBRID / "bouncing_ball.yaml").run(engine="fused")
    times = [np.sqrt(2 * H0 / G)]
    for k in range(1, 11):
        times.append(times[-1] + 2 * E ** k * np.sqrt(2 * G * H0) / G)
    assert result.engine == "fused"
    np.testing.assert_allclose([e["t"] for e in result.events], times, rtol=0, atol=1e-9)


def test_a_fused_sweep_locates_every_variants_events_in_one_pass_as_numpy(monkeypatch):
    from blocksim.backends import engine
    diagram = blocksim.load(HYBRID / "bouncing_ball.yaml")
    es = np.linspace(0.80, 0.95, 40)
    numpy_ = diagram.run(engine="numpy", t_final=3.0, set={"e": es})
    monkeypatch.setattr(engine, "_one_by_one", None)  # one batched pass, or this fails
    fused = diagram.run(engine="fused", t_final=3.0, set={"e": es})
    assert_same(fused, numpy_)
    assert [e["t"] for e in fused.events] == sorted(e["t"] for e in fused.events)
    assert {e["variant"] for e in fused.events} == set(range(len(es)))


def test_a_fused_sweep_with_a_stop_ends_each_variant_at_its_own_crossing():
    diagram = blocksim.load(HYBRID / "task_space_stop.yaml")
    gammas = np.array([4.0, 5.0, 8.0])
    fused = diagram.run(engine="fused", set={"Gamma": gammas})
    assert_same(fused, diagram.run(engine="numpy", set={"Gamma": gammas}))
    assert fused.status == "stopped" and np.isnan(fused["error.out"][-1, 2]).all()


def test_a_partial_stop_in_a_fused_sweep_leaves_the_others_running():
    diagram = blocksim.load(HYBRID / "task_space_stop.yaml")
    gammas = np.array([0.5, 8.0])  # the first does not converge within the run
    fused = diagram.run(engine="fused", set={"Gamma": gammas}, t_final=2.0)
    assert_same(fused, diagram.run(engine="numpy", set={"Gamma": gammas}, t_final=2.0))
    assert fused.status == "done" and fused.t[-1] == 2.0
    assert np.isfinite(fused["error.out"][:, 0]).all()


MIXED = {  # every hybrid block, a held output (a hit), a breakpoint on the grid, a Sine
    "parameters": {"a": 0.5},
    "simulation": {"t_final": 5.0, "dt": 0.001, "solver": "rk4"},
    "blocks": {"relay": {"type": "Relay", "on": "a", "off": "-a", "on_value": 1.0,
                         "off_value": -1.0},
               "hold": {"type": "ZeroOrderHold", "sample_time": 0.05},
               "step": {"type": "Step", "time": 1.0, "after": 0.3},
               "sine": {"type": "Sine", "amplitude": 0.2, "omega": 7.0},
               "sum": {"type": "Sum", "signs": "-++"},
               "x": {"type": "Integrator", "x0": 0.0},
               "count": {"type": "HitCrossing", "level": 0.1, "direction": "rising"},
               "sign": {"type": "Sign"},
               "zone": {"type": "DeadZone", "lower": -0.2, "upper": 0.2},
               "switch": {"type": "Switch", "threshold": 0.0},
               "y": {"type": "Integrator", "x0": 0.0}},
    "wires": ["x -> relay", "relay -> hold", "hold -> sum.in1", "step -> sum.in2",
              "sine -> sum.in3", "sum -> x", "x -> count", "x -> sign", "sign -> zone",
              "zone -> switch.in1", "x -> switch.control", "sine -> switch.in2",
              "switch -> y"]}


@pytest.mark.parametrize("given", [{}, {"log_every": 3},
                                   {"set": {"a": np.array([0.3, 0.5, 0.7])}}])
def test_every_hybrid_block_with_a_hit_and_a_breakpoint_runs_fused_as_numpy(given):
    diagram = blocksim.load(MIXED)
    fused, numpy_ = diagram.run(engine="fused", **given), diagram.run(engine="numpy", **given)
    assert_same(fused, numpy_)
    assert {e["block"] for e in fused.events} == {"relay", "count", "sign", "zone", "switch"}


def test_zeno_under_the_fused_engine_is_the_numpy_engines_error_with_its_traces():
    with pytest.raises(SimulationError) as caught:
        blocksim.load(HYBRID / "bouncing_ball.yaml").run(set={"e": 0.5}, engine="fused")
    error = caught.value
    assert str(error).startswith("block 'velocity': Zeno behaviour: its events come closer "
                                 "than event_tol = 1e-10 s at t = 1.35457 s")
    assert error.partial.t[-1] == pytest.approx(1.35457, abs=1e-3)


def test_a_reset_integrator_with_bounds_runs_fused_as_numpy():
    # x' = 1 within [0, 0.6] from 0.1, reset to 0.1 where sin(2 pi (t - 0.25)) falls
    # through 0 (t = 0.75, 1.75, ...): a ramp clipped at 0.6, reset every second
    diagram = blocksim.load({
        "blocks": {"one": {"type": "Constant", "value": 1.0},
                   "clock": {"type": "Clock"},
                   "wave": {"type": "Function", "inputs": ["s"],
                            "expr": "sin(2 * pi * (s - 0.25))"},
                   "x": {"type": "Integrator", "x0": 0.1, "reset": "falling",
                         "reset_value": 0.1, "lower": 0.0, "upper": 0.6}},
        "wires": ["one -> x.in", "clock -> wave.s", "wave -> x.reset"],
        "simulation": {"t_final": 3.2, "dt": 0.01, "solver": "rk4"}})
    fused, numpy_ = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert_same(fused, numpy_)
    assert [e["kind"] for e in fused.events] == ["upper", "reset"] * 3
    t, x = fused.t, fused["x.out"]
    exact = np.minimum(0.1 + np.where(t < 0.75, t, (t - 0.75) % 1.0), 0.6)
    away = np.abs((t - 0.75 + 0.5) % 1.0 - 0.5) > 1e-6  # not at a reset's instant
    np.testing.assert_allclose(x[away], exact[away], rtol=0, atol=1e-9)


def test_a_source_with_no_fused_form_on_an_events_way_is_said_and_auto_runs_numpy(tmp_path):
    # a step cut at an event needs the sources on the way at instants no table holds
    (tmp_path / "rate.csv").write_text("t,rate\n0,1\n1,2\n2,0.5\n")
    (tmp_path / "limited.yaml").write_text(
        "blocks:\n"
        "  table: {type: FromFile, file: rate.csv}\n"
        "  x: {type: Integrator, x0: 0.0, upper: 0.8}\n"
        "wires: [table -> x.in]\n"
        "simulation: {t_final: 2.0, dt: 0.01, solver: rk4}\n")
    diagram = blocksim.load(tmp_path / "limited.yaml")
    with pytest.raises(DiagramError) as caught:
        diagram.run(engine="fused")
    assert str(caught.value) == (f"{tmp_path / 'limited.yaml'}:2: block 'table' (FromFile) "
                                 "has no fused form; run it with --engine numpy "
                                 "(engine=\"numpy\"), which runs every block")
    result = diagram.run()
    assert result.engine == "numpy" and [e["kind"] for e in result.events] == ["upper"]


def test_events_under_an_adaptive_solver_are_refused_by_the_fused_engine():
    ball = blocksim.load(HYBRID / "bouncing_ball.yaml")
    with pytest.raises(DiagramError) as caught:
        ball.run(engine="fused", solver="rk45")
    assert str(caught.value) == (f"{HYBRID / 'bouncing_ball.yaml'}:15: block 'velocity' "
                                 "(Integrator) has events, which the fused engine locates "
                                 "with a fixed-step solver only; use solver: rk4, or run it "
                                 "with --engine numpy (engine=\"numpy\"), which locates every "
                                 "event")


def test_a_sign_of_a_vector_switches_each_component_at_its_own_crossing():
    # out_i = sign(sin(w_i t + 0.3)): each component flips at t = (k pi - 0.3) / w_i
    omegas = [1.0, 2.5, 4.0]
    diagram = blocksim.load({
        "blocks": {"wave": {"type": "Sine", "omega": omegas, "phase": 0.3},
                   "sign": {"type": "Sign", "shape": [3]},
                   "x": {"type": "Integrator", "x0": [0.0, 0.0, 0.0]}},
        "wires": ["wave -> sign", "sign -> x"],
        "simulation": {"t_final": 4.0, "dt": 0.01, "solver": "rk4"}})
    fused, numpy_ = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert_same(fused, numpy_)
    flips = sorted((k * np.pi - 0.3) / w for w in omegas for k in range(1, 20)
                   if (k * np.pi - 0.3) / w < 4.0)
    np.testing.assert_allclose([e["t"] for e in fused.events], flips, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(fused["sign.out"], np.sign(np.sin(np.outer(fused.t, omegas)
                                                                     + 0.3)))


def test_a_sign_whose_input_is_not_its_shape_is_refused_with_the_shape_to_give():
    with pytest.raises(DiagramError) as caught:
        blocksim.load({"blocks": {"wave": {"type": "Sine", "omega": [1.0, 2.0]},
                                  "sign": {"type": "Sign"}},
                       "wires": ["wave -> sign"], "simulation": {"t_final": 1.0}})
    assert str(caught.value) == ("<diagram>: block 'sign' (Sign), input 'in' (from wave.out): "
                                 "Sign of shape [] takes in of that shape, got [2]; give "
                                 "shape: [2]")



@st.composite
def hybrid_loops(draw):
    """x' = r(t) - K g(x), a chain g of hybrid blocks (relays, signs, dead zones, switches,
    saturations, holds) drawn, x maybe bounded or reset, a crossing counted, maybe a Stop."""
    level = lambda low, high: round(draw(st.floats(low, high)), 3)  # noqa: E731
    x0 = level(-0.5, 0.5)
    integrator = {"type": "Integrator", "x0": x0}
    if draw(st.booleans()):
        integrator.update(lower=round(x0 - level(0.1, 1.0), 3), upper=round(x0 + level(0.1, 1.0), 3))
    blocks = {"x": integrator, "k": {"type": "Gain", "gain": "K"},
              "r": {"type": "Sine", "amplitude": level(0.2, 2.0), "omega": level(1.0, 12.0),
                    "phase": level(-1.0, 1.0)},
              "sum": {"type": "Sum", "signs": "+-"},
              "count": {"type": "HitCrossing", "level": level(-0.3, 0.3)}}
    wires, last = ["r -> sum.in1", "k -> sum.in2", "sum -> x.in", "x -> count"], "x"
    if draw(st.booleans()):
        blocks["x"].update(reset="falling", reset_value=x0)
        blocks["w"] = {"type": "Sine", "omega": level(2.0, 8.0), "phase": level(0.1, 1.0)}
        wires.append("w -> x.reset")
    if draw(st.booleans()):
        blocks["stop"] = {"type": "Stop", "level": level(0.6, 1.5), "direction": "rising"}
        wires.append("x -> stop")
    for i, kind in enumerate(draw(st.lists(st.sampled_from(
            ["relay", "sign", "zone", "switch", "saturation", "hold"]), min_size=1, max_size=4))):
        name, a = f"b{i}", level(0.05, 0.5)
        if kind == "relay":
            blocks[name] = {"type": "Relay", "on": a, "off": -a, "on_value": 1.0,
                            "off_value": -1.0}
        elif kind == "sign":
            blocks[name] = {"type": "Sign"}
        elif kind == "zone":
            blocks[name] = {"type": "DeadZone", "lower": -a, "upper": a}
        elif kind == "switch":
            blocks[name] = {"type": "Switch", "threshold": round(a - 0.25, 3),
                            "criterion": draw(st.sampled_from([">=", ">", "!="]))}
            blocks[f"c{i}"] = {"type": "Constant", "value": level(-1.0, 1.0)}
            wires += [f"{last} -> {name}.in1", f"{last} -> {name}.control",
                      f"c{i} -> {name}.in2"]
            last = name
            continue
        elif kind == "saturation":
            blocks[name] = {"type": "Saturation", "lower": -a, "upper": a}
        else:
            blocks[name] = {"type": "ZeroOrderHold", "sample_time": 0.01}
        wires.append(f"{last} -> {name}")
        last = name
    wires.append(f"{last} -> k")
    return {"parameters": {"K": level(0.5, 3.0)}, "blocks": blocks, "wires": wires,
            "simulation": {"t_final": 1.0, "dt": 0.001, "solver": "rk4"}}


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hybrid_loops())
def test_generated_hybrid_loops_run_fused_as_numpy_single_and_swept(mapping):
    diagram = blocksim.load(mapping)
    gains = mapping["parameters"]["K"] * np.array([0.7, 1.0, 1.3])
    for given in ({}, {"set": {"K": gains}}):
        try:
            numpy_ = diagram.run(engine="numpy", **given)
        except SimulationError as error:  # Zeno, say: the fused engine hands over, alike
            with pytest.raises(SimulationError) as fused:
                diagram.run(engine="fused", **given)
            assert str(fused.value) == str(error)
            continue
        assert_same(diagram.run(engine="fused", **given), numpy_)


def test_an_interrupted_fused_run_keeps_the_events_of_its_traces(monkeypatch):
    from blocksim.backends import fused
    from blocksim.errors import Interrupted
    diagram = blocksim.load(HYBRID / "bouncing_ball.yaml")
    whole = diagram.run(engine="fused")
    monkeypatch.setattr(fused, "WORK", 500)  # 500 steps per compiled call

    def progress(k, total):
        if k >= 2500:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as caught:
        diagram.run(engine="fused", progress=progress)
    partial = caught.value.partial
    assert partial.engine == "fused" and len(partial.t) == 2500
    kept = [e for e in whole.events if e["t"] <= partial.t[-1]]
    assert 0 < len(kept) < len(whole.events)
    assert partial.events == kept
    for name in whole.names:
        np.testing.assert_array_equal(partial[name], whole[name][:2500], err_msg=name)
