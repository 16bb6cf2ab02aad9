"""Hybrid time (SPEC 7): breakpoints and events, against closed forms."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from blocksim.errors import DiagramError, SimulationError

HYBRID = Path(__file__).resolve().parent.parent / "diagrams" / "hybrid"
G, E, H0 = 9.81, 0.9, 1.0


def loop_error(ts, dt, solver="rk4"):
    """bdsim's eg1 with its step at ts, against 5/6 (1 - e^(-3 (t - ts)))."""
    result = blocksim.load(HYBRID / "step_in_the_loop.yaml").run(
        dt=dt, solver=solver, set={"ts": ts}, engine="numpy")
    t = result.t
    exact = np.where(t >= ts, 5 / 6 * (1 - np.exp(-3 * (t - ts))), 0.0)
    return np.max(np.abs(result["plant.out"] - exact))


@pytest.mark.parametrize("ts", [1.0, 1.0005])  # on the dt grid, and off it
def test_a_step_in_the_loop_keeps_rk4_fourth_order(ts):
    coarse, fine = loop_error(ts, 0.002), loop_error(ts, 0.001)
    assert fine < 1e-10
    assert 12 < coarse / fine < 20  # 2^4 = 16


@pytest.mark.parametrize("solver", ["rk45", "dop853", "radau"])
def test_adaptive_solvers_stop_and_restart_at_the_step(solver):
    assert loop_error(1.0005, 0.001, solver) < 1e-8


def bounce_times(count):
    times = [np.sqrt(2 * H0 / G)]
    for k in range(1, count):
        times.append(times[-1] + 2 * E ** k * np.sqrt(2 * G * H0) / G)
    return np.array(times)


@pytest.mark.parametrize("solver, tol", [("rk4", 1e-9), ("rk45", 1e-8), ("dop853", 1e-8)])
def test_the_bouncing_ball_bounces_at_the_closed_form_times(tmp_path, solver, tol):
    result = CliRunner().invoke(main, ["run", str(HYBRID / "bouncing_ball.yaml"), "-o",
                                       str(tmp_path), "--no-plots", "--solver", solver])
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["event_count"] == 11 and info["status"] == "done"
    assert {(e["block"], e["kind"]) for e in info["events"]} == {("velocity", "reset")}
    times = np.array([e["t"] for e in info["events"]])
    np.testing.assert_allclose(times, bounce_times(11), rtol=0, atol=tol)


def test_the_ball_follows_the_parabolas_between_its_bounces():
    result = blocksim.load(HYBRID / "bouncing_ball.yaml").run(engine="numpy")
    t, h = result.t, result["position.out"]
    starts = np.concatenate([[0.0], bounce_times(11)])
    k = np.searchsorted(starts, t, side="right") - 1
    speed = np.where(k == 0, 0.0, E ** k * np.sqrt(2 * G * H0))
    tau = t - starts[k]
    exact = np.where(k == 0, H0, 0.0) + speed * tau - G * tau ** 2 / 2
    np.testing.assert_allclose(h, exact, rtol=0, atol=1e-9)
    assert [e["t"] for e in result.events] == pytest.approx(bounce_times(11), abs=1e-9)


def test_a_sweep_of_restitution_is_each_variants_own_run():
    diagram = blocksim.load(HYBRID / "bouncing_ball.yaml")
    es = np.array([0.5, 0.7, 0.9])
    swept = diagram.run(set={"e": es}, t_final=1.3, engine="numpy")
    for j, e in enumerate(es):
        one = diagram.run(set={"e": e}, t_final=1.3, engine="numpy")
        np.testing.assert_allclose(swept["position.out"][:, j], one["position.out"], rtol=0,
                                   atol=1e-12)
        assert [r["t"] for r in swept.events if r["variant"] == j] == pytest.approx(
            [r["t"] for r in one.events], abs=1e-12)


def test_bounces_that_pile_up_are_zeno_naming_the_block_and_keeping_the_traces():
    # e = 0.5: the bounces accumulate at t_inf = t_1 + 2 e sqrt(2 g h0) / (g (1 - e))
    t_inf = np.sqrt(2 * H0 / G) + 2 * 0.5 * np.sqrt(2 * G * H0) / (G * 0.5)
    with pytest.raises(SimulationError) as caught:
        blocksim.load(HYBRID / "bouncing_ball.yaml").run(set={"e": 0.5}, engine="numpy")
    error = caught.value
    assert str(error).startswith("block 'velocity': Zeno behaviour: its events come closer "
                                 "than event_tol = 1e-10 s at t = 1.35457 s")
    assert error.time == pytest.approx(t_inf, abs=1e-6)
    assert error.partial.t[-1] == pytest.approx(t_inf, abs=1e-3)


def test_stop_ends_the_run_at_the_crossing(tmp_path):
    result = CliRunner().invoke(main, ["run", str(HYBRID / "task_space_stop.yaml"), "-o",
                                       str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "stopped"
    traces = np.load(tmp_path / "traces.npz")
    e0 = np.linalg.norm(traces["error.out"][0])
    t_star = np.log(e0 / 1e-4) / 5.0  # ln(|e0| / tol) / Gamma
    assert traces["t"][-1] == pytest.approx(t_star, abs=1e-9)
    assert info["events"] == [{"t": traces["t"][-1], "block": "stop", "kind": "stop"}]
    assert np.linalg.norm(traces["error.out"][-1]) == pytest.approx(1e-4, rel=1e-9)


def test_relay_feedback_around_an_integrator_is_the_exact_triangle_wave():
    result = blocksim.load(HYBRID / "relay_oscillator.yaml").run(engine="numpy")
    a, t = 0.5, result.t
    exact = np.where(t < a, t, np.abs(np.mod(t - a, 4 * a) - 2 * a) - a)
    np.testing.assert_allclose(result["x.out"], exact, rtol=0, atol=1e-12)
    assert [e["t"] for e in result.events] == pytest.approx([0.5, 1.5, 2.5, 3.5, 4.5], abs=1e-12)
    assert [e["kind"] for e in result.events] == ["on", "off", "on", "off", "on"]


def clipped_sine(t):
    """x' = cos t, x(0) = 0 within [-0.5, 0.5]: sin t up to 0.5 at pi/6, held to pi/2, then
    falling as sin t - 0.5 to -0.5 at pi, held to 3 pi/2, rising as sin t + 0.5, and so on."""
    times = np.pi * np.array([1 / 6, 1 / 2, 1, 3 / 2, 2, 5 / 2, 3, 7 / 2])
    pieces = [np.sin(t), 0.5 + 0 * t, np.sin(t) - 0.5, -0.5 + 0 * t, np.sin(t) + 0.5,
              0.5 + 0 * t, np.sin(t) - 0.5, -0.5 + 0 * t, np.sin(t) + 0.5]
    return np.choose(np.searchsorted(times, t, side="right"), pieces)


def test_a_limited_integrator_of_cos_is_the_exact_clipped_solution():
    diagram = blocksim.load({
        "blocks": {"c": {"type": "Sine", "phase": np.pi / 2},
                   "x": {"type": "Integrator", "x0": 0.0, "lower": -0.5, "upper": 0.5}},
        "wires": ["c -> x"], "simulation": {"t_final": 10.0, "dt": 0.001}})
    result = diagram.run(engine="numpy")
    np.testing.assert_allclose(result["x.out"], clipped_sine(result.t), rtol=0, atol=1e-9)
    kinds = [e["kind"] for e in result.events]
    assert kinds[:4] == ["upper", "leaves upper", "lower", "leaves lower"]
    np.testing.assert_allclose([e["t"] for e in result.events[:4]],
                               [np.pi / 6, np.pi / 2, np.pi, 3 * np.pi / 2], atol=1e-9)


def test_a_joint_commanded_into_its_limit_follows_the_exact_clipped_path():
    diagram = blocksim.load({
        "robots": {"arm": {"model": "planar", "links": [1.0, 0.8],
                           "qlim": [[-1.0, 0.5], [-2.0, 2.0]]}},
        "blocks": {"cmd": {"type": "Step", "time": 2.0, "before": [0.4, -0.3],
                           "after": [-0.4, 0.3]},
                   "robot": {"type": "RobotKinematics", "robot": "arm", "q0": [0.0, 0.0],
                             "limits": True}},
        "wires": ["cmd -> robot"], "simulation": {"t_final": 4.0, "dt": 0.001}})
    result = diagram.run(engine="numpy")
    t, q = result.t, result["robot.q"]
    np.testing.assert_allclose(q[:, 0], np.where(t < 2, np.minimum(0.4 * t, 0.5),
                                                 0.5 - 0.4 * (t - 2)), atol=1e-12)
    np.testing.assert_allclose(q[:, 1], np.where(t < 2, -0.3 * t, -0.6 + 0.3 * (t - 2)),
                               atol=1e-12)
    assert [(e["kind"], round(e["t"], 9)) for e in result.events] == [
        ("upper", 1.25), ("leaves upper", 2.0)]


def leave_time(diagram, **values):
    result = blocksim.load(HYBRID / diagram).run(engine="numpy", set=values, t_final=5)
    return next(e["t"] for e in result.events if e["block"] == "robot"
                and e["kind"] == "leaves upper")


def test_p_control_leaves_the_limit_at_once_and_pi_winds_up():
    p = leave_time("joint_space_pi_limits.yaml", Ki=0.0)
    assert p == pytest.approx(np.pi - np.arcsin(0.3 / 0.5), abs=1e-9)
    pi = leave_time("joint_space_pi_limits.yaml")
    assert pi > p + 0.3  # the wound-up integral holds the joint on its stop
    bounded = leave_time("joint_space_pi_antiwindup.yaml")
    assert p <= bounded <= np.pi - np.arcsin((0.6 - 3.0 * 0.02 / 4.0 - 0.3) / 0.5)


def test_saturation_ends_an_adaptive_step_where_it_saturates():
    # x' = clip(1 - x, -0.5, 0.5), x(0) = 0: x = t/2 to t = 1, then 1 - e^(-(t - 1)) / 2
    diagram = blocksim.load({
        "blocks": {"one": {"type": "Constant", "value": 1.0},
                   "e": {"type": "Sum", "signs": "+-"},
                   "sat": {"type": "Saturation", "lower": -0.5, "upper": 0.5},
                   "x": {"type": "Integrator", "x0": 0.0}},
        "wires": ["one -> e.in1", "x -> e.in2", "e -> sat", "sat -> x"],
        "simulation": {"t_final": 3.0, "dt": 0.01, "solver": "rk45", "rtol": 1e-10,
                       "atol": 1e-12}})
    result = diagram.run()  # located on the dense output of the step that crossed
    t = result.t
    exact = np.where(t < 1, t / 2, 1 - np.exp(-(t - 1)) / 2)
    np.testing.assert_allclose(result["x.out"], exact, rtol=0, atol=1e-8)
    assert [(e["block"], e["kind"]) for e in result.events] == [("sat", "upper")]
    assert result.events[0]["t"] == pytest.approx(1.0, abs=1e-9)
    plain = diagram.run(set={"sat.upper": 1e9})  # no crossing: no event, the ramp to 1
    assert plain.events == []
    assert diagram.run(solver="rk4").events == []  # fixed-step: the kink inside a step


def test_hit_crossing_counts_and_switch_sign_dead_zone_follow_their_input():
    diagram = blocksim.load({
        "blocks": {"s": {"type": "Sine", "omega": 2.0},
                   "hits": {"type": "HitCrossing", "level": 0.5, "direction": "rising"},
                   "sign": {"type": "Sign"}, "dz": {"type": "DeadZone", "lower": -0.5,
                                                    "upper": 0.5},
                   "a": {"type": "Constant", "value": 1.0}, "b": {"type": "Constant", "value": -1.0},
                   "sw": {"type": "Switch", "threshold": 0.2},
                   "x": {"type": "Integrator"}},
        "wires": ["s -> hits", "s -> sign", "s -> dz", "a -> sw.in1", "s -> sw.control",
                  "b -> sw.in2", "sw -> x"],
        "simulation": {"t_final": 5.0, "dt": 0.001}})
    result = diagram.run(engine="numpy")
    t, s = result.t, np.sin(2 * result.t)
    rising = np.pi / 12 + np.pi * np.arange(2)  # sin 2t rises through 0.5 at pi/12 + k pi
    np.testing.assert_array_equal(result["hits.count"], np.searchsorted(rising, t, "right"))
    np.testing.assert_array_equal(result["sign.out"], np.sign(s))
    np.testing.assert_allclose(result["dz.out"], np.where(np.abs(s) > 0.5,
                                                          s - 0.5 * np.sign(s), 0), atol=1e-15)
    # x' = +1 where sin 2t >= 0.2, else -1: the switch's crossings are events, so exact
    a = np.arcsin(0.2) / 2
    ups = np.sort(np.concatenate([a + np.pi * np.arange(2), np.pi / 2 - a + np.pi * np.arange(2)]))
    edges = np.concatenate([[0.0], ups[ups < 5], [5.0]])
    signs = np.where(np.sin(2 * (edges[:-1] + 1e-6)) >= 0.2, 1.0, -1.0)
    x_at = np.concatenate([[0.0], np.cumsum(signs * np.diff(edges))])
    k = np.searchsorted(edges, t, side="right") - 1
    exact = x_at[np.minimum(k, len(signs) - 1)] + signs[np.minimum(k, len(signs) - 1)] * (
        t - edges[np.minimum(k, len(signs) - 1)])
    np.testing.assert_allclose(result["x.out"], exact, rtol=0, atol=1e-12)


def test_the_fused_engine_runs_a_step_on_the_grid_as_numpy_and_refuses_one_off_it():
    diagram = blocksim.load(HYBRID / "step_in_the_loop.yaml")
    fused, numpy_ = diagram.run(engine="fused"), diagram.run(engine="numpy")
    assert fused.engine == "fused"
    np.testing.assert_allclose(fused["plant.out"], numpy_["plant.out"], rtol=0, atol=1e-12)
    with pytest.raises(DiagramError, match="switches at t = 1.0005 s, off the dt grid"):
        diagram.run(engine="fused", set={"ts": 1.0005})
    assert diagram.run(set={"ts": 1.0005}, t_final=60).engine == "numpy"


@pytest.mark.parametrize("block, message", [
    ({"type": "Relay", "on": 0.0, "off": 1.0},
     "block 'r' (Relay): the switch-off point is above the switch-on point (off = 1 > on = 0)"),
    ({"type": "Integrator", "lower": 1.0, "upper": 0.0}, "block 'r' (Integrator): lower > upper (1 > 0)"),
    ({"type": "Integrator", "reset_value": "external"},
     "block 'r' (Integrator): reset_value: external needs reset; give reset: rising, falling "
     "or either"),
    ({"type": "Integrator", "reset": "up"},
     "block 'r': 'reset' must be one of rising, falling, either, not 'up'"),
    ({"type": "HitCrossing", "direction": "down"},
     "block 'r': 'direction' must be one of rising, falling, either, not 'down'"),
    ({"type": "DeadZone", "lower": 1.0, "upper": -1.0}, "block 'r' (DeadZone): lower > upper (1 > -1)"),
])
def test_bad_hybrid_parameters_are_exit_2_naming_block_and_key(tmp_path, block, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"blocks": {"c": {"type": "Constant", "value": 0.0},
                                               "r": block},
                                    "wires": ["c -> r"] + (
                                        ["c -> r.reset"] if "reset" in block else [])}))
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 2
    assert message in result.stderr, result.stderr


def test_a_stop_whose_input_is_not_wired_is_exit_2(tmp_path):
    path = tmp_path / "stop.yaml"
    path.write_text("blocks:\n  stop: {type: Stop}\n")
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 2
    assert "stop.in" in result.stderr


def test_a_link_driven_into_its_stop_bounces_geometrically_then_rests_then_leaves():
    # q'' = tau / I = 1 (a rod of 1 kg and 1 m about its joint: I = 1/3, tau = 1/3), from
    # q = 0 to the stop at 0.5: impacts at t_1 = 1 (speed 1), then t_(k+1) = t_k + 2 e^k
    # (e = 0.5), at rest on the stop after their sum, 3 s; the torque reversed at t = 4
    # pulls it away: q = 0.5 - (t - 4)^2 / 2 until it reaches the lower stop at 4 + sqrt(3)
    diagram = blocksim.load({
        "robots": {"link": {"model": "planar", "links": [1.0], "masses": [1.0],
                            "gravity": [0.0, 0.0], "qlim": [[-1.0, 0.5]]}},
        "blocks": {"tau": {"type": "Step", "time": 4.0, "before": [1 / 3], "after": [-1 / 3]},
                   "arm": {"type": "RobotDynamics", "robot": "link", "limits": True,
                           "restitution": 0.5}},
        "wires": ["tau -> arm"], "simulation": {"t_final": 5.5, "dt": 0.002}})
    result = diagram.run(engine="numpy")
    impacts = [e["t"] for e in result.events if e["kind"] == "upper"]
    series = 1 + np.concatenate([[0.0], np.cumsum(2 * 0.5 ** np.arange(1, 30))])
    np.testing.assert_allclose(impacts[:12], series[:12], rtol=0, atol=1e-9)
    assert 3 - 1e-5 < impacts[-1] < 3  # the rebound below rest_speed (1e-6): at rest
    t, q, qdot = result.t, result["arm.q"][:, 0], result["arm.qdot"][:, 0]
    resting = (t >= 3) & (t < 4)
    assert np.all(q[resting] == 0.5) and np.all(qdot[resting] == 0.0)
    leaving = [e for e in result.events if e["kind"] == "leaves upper"]
    assert [e["t"] for e in leaving] == pytest.approx([4.0], abs=1e-9)
    after = t >= 4
    np.testing.assert_allclose(q[after], 0.5 - (t[after] - 4) ** 2 / 2, rtol=0, atol=1e-9)


def test_a_sweep_with_a_stop_ends_each_variant_at_its_own_crossing_in_one_pass(monkeypatch):
    from blocksim.backends import engine
    diagram = blocksim.load(HYBRID / "task_space_stop.yaml")
    gammas = np.array([4.0, 5.0, 8.0])
    ones = [diagram.run(set={"Gamma": gamma}) for gamma in gammas]
    monkeypatch.setattr(engine, "_one_by_one", None)  # one batched pass, or this fails
    swept = diagram.run(set={"Gamma": gammas})
    stops = [e for e in swept.events if e["kind"] == "stop"]
    assert [e["variant"] for e in stops] == [2, 1, 0]  # in time: the highest gain first
    stops.reverse()
    for j, one in enumerate(ones):
        assert stops[j]["t"] == pytest.approx(one.stopped, abs=1e-12)
        kept = len(one.t) - 1  # its last sample, at the crossing, is off the grid
        np.testing.assert_allclose(swept["error.out"][:kept, j], one["error.out"][:kept],
                                   rtol=0, atol=1e-12)
        assert np.isnan(swept["error.out"][kept:, j]).all()
    assert len(swept.t) == max(len(one.t) for one in ones) - 1  # the grid's samples
    assert swept.status == "stopped" and swept.stopped == max(e["t"] for e in stops)


def test_the_report_lists_the_events_and_the_plots_mark_them():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from blocksim.present import plotting
    from blocksim.present.report import render
    result = blocksim.load(HYBRID / "relay_oscillator.yaml").run()
    page = render(result)
    assert "<h2>Events (5)</h2>" in page
    assert '<td class="num">1.5</td><td class="">relay</td><td class="">off</td>' in page
    fig, ax = plt.subplots()
    plotting._draw(ax, result, "x.out")
    marks = [line for line in ax.get_lines() if line.get_label() == "events (5)"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [0.5, 1.5, 2.5, 3.5, 4.5]
    plt.close(fig)


def _impacts(e0: float, stop: float, w: float, restitution: float, count: int):
    """The impact times and speeds of e'' + 2 w e' + w^2 e = 0 from (e0, 0) on a stop at
    e = stop: e(s) = (e0 + (e0' + w e0) s) e^(-w s) from each impact, each root by brentq."""
    from scipy.optimize import brentq
    t, start, slope, found = 0.0, e0, 0.0, []
    for _ in range(count):
        def error(s, e0=start, d0=slope):
            return (e0 + (d0 + w * e0) * s) * np.exp(-w * s) - stop
        s = np.linspace(1e-9, 1.0, 100001)
        k = np.flatnonzero(np.diff(np.sign(error(s))))[0]
        s = brentq(error, s[k], s[k + 1], xtol=1e-15)
        t += s
        speed = -((slope + w * start) - w * (start + (slope + w * start) * s)) * np.exp(-w * s)
        found.append((t, speed))
        start, slope = stop, restitution * speed  # qdot -> -e qdot, and e' = -qdot
    return found


def test_a_computed_torque_arm_bounces_on_its_stop_by_the_exact_law_then_rests():
    result = blocksim.load(HYBRID / "computed_torque_stop.yaml").run()
    w, q_d = 5.0, (1.2, 0.2)  # w = sqrt(Kp), Kd = 2 w
    exact = _impacts(q_d[0] - 0.0, q_d[0] - 0.8, w, 0.5, 12)
    impacts = [e["t"] for e in result.events if e["block"] == "robot" and e["kind"] == "upper"]
    np.testing.assert_allclose(impacts[:12], [t for t, _ in exact], rtol=0, atol=1e-9)
    t, q, qdot = result.t, result["robot.q"], result["robot.qdot"]
    first = t <= exact[0][0]  # both joints by e(s) = e0 (1 + w s) e^(-w s) up to the impact
    for j, q0 in enumerate((0.0, 0.8)):
        e = (q_d[j] - q0) * (1 + w * t[first]) * np.exp(-w * t[first])
        np.testing.assert_allclose(q[first, j], q_d[j] - e, rtol=0, atol=1e-9)
    resting = t > impacts[-1]
    assert resting.sum() > 300 and np.all(q[resting, 0] == 0.8) and np.all(qdot[resting, 0] == 0)
    # the stop's reaction couples into joint 2: it leaves its own law while joint 1 rests
    free = q_d[1] - (q_d[1] - 0.8) * (1 + w * t) * np.exp(-w * t)
    assert np.max(np.abs(q[resting, 1] - free[resting])) > 1e-3


def test_the_explorer_is_sent_the_event_times_to_mark():
    from blocksim.serve.messages import result_message
    result = blocksim.load(HYBRID / "bouncing_ball.yaml").run(engine="numpy")
    message = result_message(result, seq=1, status="done")
    assert message["events"] == pytest.approx(bounce_times(11), abs=1e-9)
    assert json.loads(json.dumps(message))["events"] == message["events"]


@pytest.mark.skipif(__import__("chromium").CHROMIUM is None, reason=__import__("chromium").SKIP)
def test_the_explorers_plots_mark_each_bounce_on_the_time_axis(tmp_path):
    from chromium import DevTools
    from serve_helpers import Server, served_copy
    server = Server(served_copy(tmp_path, HYBRID / "bouncing_ball.yaml"))
    chrome = DevTools(tmp_path / "profile")
    try:
        chrome.open(server.url, 1200, 900)
        chrome.wait("window.blocksim && window.blocksim.ready === true")
        chrome.evaluate("document.getElementById('wires').open = true")  # every wire's plot
        plot = "document.querySelector('div.plot[data-group=\"wire\"]')"
        chrome.wait(f"{plot} !== null && {plot}.layout !== undefined")
        ticks = json.loads(chrome.evaluate(f"JSON.stringify({plot}.layout.shapes.map(s => s.x0))"))
    finally:
        chrome.close()
        server.stop()
    assert ticks == pytest.approx(bounce_times(11), abs=1e-9)


def test_a_reset_integrator_is_labelled_by_its_name_and_a_gain_of_minus_one_as_a_minus():
    from blocksim.present.notation import Notation

    def labels(file):
        diagram = blocksim.load(HYBRID / file)
        notation = Notation(diagram)
        return {(w.source_signal, w.target_signal): notation.wire(w) for w in diagram.wires}
    ball = labels("bouncing_ball.yaml")  # no longer the integral of gravity: it bounces
    assert ball[("velocity.out", "position.in")] == "$\\mathrm{velocity}$"
    assert ball[("rebound.out", "velocity.reset_value")] == "$-0.9\\,\\mathrm{velocity}$"
    assert ball[("position.out", "velocity.reset")] == "$\\int\\mathrm{velocity}\\,dt$"
    relay = labels("relay_oscillator.yaml")
    assert relay[("negate.out", "x.in")] == "$-\\mathrm{relay}$"


def test_what_only_the_events_read_is_not_computed_at_every_stage():
    # the rebound gain feeds the velocity's reset_value and the position its reset: the
    # solver's stages need neither; the event functions and the reset read them
    plan = blocksim.load(HYBRID / "bouncing_ball.yaml").plan
    assert [s.name for s in plan.path] == ["velocity"]
    assert {"rebound", "position"} <= {s.name for s in plan.guard_path}


def test_a_reset_integrator_is_drawn_with_its_reset_ports_marked(tmp_path):
    # the reset port by the crossing's direction (the ball's falling position), x0 by the
    # value it is reset to; a plain integrator's one port is not marked
    result = CliRunner().invoke(main, ["draw", str(HYBRID / "bouncing_ball.yaml"), "-o",
                                       str(tmp_path / "ball.svg")])
    assert result.exit_code == 0, result.output
    svg = (tmp_path / "ball.svg").read_text()
    assert ('id="port-velocity-reset" class="port" data-block="velocity" data-port="reset" '
            'data-text="$\\downarrow$"') in svg
    assert 'data-port="reset_value" data-text="$x_0$"' in svg
    assert 'id="port-position-in"' not in svg
