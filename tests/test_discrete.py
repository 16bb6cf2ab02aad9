"""Sample times and discrete blocks (SPEC 6.1), against closed forms and hand sequences:
the lecture's joint-space law behind a zero-order hold, UnitDelay and DiscreteIntegrator,
offsets, staircases, the fixed-step rule, adaptive stops, sweeps and the fused mode."""

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from blocksim.errors import AlgebraicLoopError, DiagramError
from conftest import ROOT
from test_batch import assert_variants_equal_single_runs

ZOH = ROOT / "diagrams" / "discrete" / "joint_space_zoh.yaml"
T = 0.1  # the file's sample time
REGIMES = {"decay": 4.0, "ringing": 15.0, "growth": 25.0}  # lambda T = 0.4, 1.5, 2.5

MIXED = """
title: discrete blocks alone
simulation: {t_final: 1.0, dt: 0.01, solver: rk4}
blocks:
  clock: {type: Clock}
  delay: {type: UnitDelay, sample_time: 0.1, x0: 5.0}
  two:   {type: Constant, value: 2.0}
  sum:   {type: DiscreteIntegrator, sample_time: 0.1, offset: 0.05, x0: 1.0}
  one:   {type: Constant, value: 1.0}
  count: {type: UnitDelay, sample_time: 0.2}
  plus:  {type: Sum, signs: "++"}
  hold:  {type: ZeroOrderHold, sample_time: 0.25, offset: 0.1}
wires:
  - clock -> delay
  - two -> sum
  - count -> plus.in1
  - one -> plus.in2
  - plus -> count
  - clock -> hold
"""

TWO_RATES = """
title: a plant under a discrete controller at two rates
simulation: {t_final: 2.0, dt: 0.01, solver: rk4}
blocks:
  plant: {type: Integrator, x0: [1.0, -0.5]}
  hold:  {type: ZeroOrderHold, sample_time: 0.05}
  delay: {type: UnitDelay, sample_time: 0.05, x0: [0.0, 0.0]}
  integ: {type: DiscreteIntegrator, sample_time: 0.1, offset: 0.05, x0: [0.0, 0.0]}
  k:     {type: Gain, gain: 2.0}
  ki:    {type: Gain, gain: 0.5}
  sum:   {type: Sum, signs: "--"}
wires:
  - plant -> hold
  - hold -> delay
  - hold -> integ
  - delay -> k
  - integ -> ki
  - k -> sum.in1
  - ki -> sum.in2
  - sum -> plant
"""


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def hits_error(result, lam, every=1):
    """The error e_k at the hits k T (every `every`-th sample is one) and (1 - lambda T)^k e_0."""
    e = result["error.out"][::every]
    k = np.arange(len(e))[:, None]
    return e, (1 - lam * T) ** k * e[0]


@pytest.mark.parametrize("regime", REGIMES)
@pytest.mark.parametrize("solver", ["rk4", "euler", "rk45"])
def test_the_sampled_joint_space_law_holds_at_the_hits(regime, solver):
    """e_(k+1) = (1 - lambda T) e_k exactly: the robot integrates the held command exactly."""
    lam = REGIMES[regime]
    result = blocksim.load(ZOH).run(set={"lambda": lam}, solver=solver)
    e, expected = hits_error(result, lam, every=round(T / result.settings.dt))
    scale = np.abs(expected).max()
    tolerance = 1e-12 if solver != "rk45" else 1e-9  # rk45: its rtol, 1e-8, and better
    assert np.abs(e - expected).max() <= tolerance * scale
    steps = np.abs(e[1:]) / np.abs(e[:-1])
    signs = np.sign(e[1:]) * np.sign(e[:-1])
    if regime == "decay":
        assert (steps < 1).all() and (signs > 0).all()
    elif regime == "ringing":
        assert (steps < 1).all() and (signs < 0).all()
    else:
        assert (steps > 1).all() and (signs < 0).all()


def test_the_law_between_hits_with_an_adaptive_solver_off_the_grid():
    """T = 0.075 is no multiple of dt = 0.01: rk45 stops at each hit, and between hits the
    error falls on a line, e(t) = e_k (1 - lambda (t - t_k))."""
    lam, period = 4.0, 0.075
    result = blocksim.load(ZOH).run(set={"lambda": lam, "T": period}, solver="rk45")
    t, e = result.t, result["error.out"]
    k = np.floor(t / period + 1e-9)
    expected = ((1 - lam * period) ** k * (1 - lam * (t - k * period)))[:, None] * e[0]
    assert np.abs(e - expected).max() < 1e-9


def test_the_held_command_is_a_staircase_of_the_command_at_the_hits():
    result = blocksim.load(ZOH).run(set={"lambda": 4.0})
    held, command = result["hold.out"], result["command.out"]
    hits = np.arange(0, len(result.t), 100)  # T / dt samples apart; at a hit, the new value
    np.testing.assert_array_equal(held[hits], command[hits])
    for start in hits[:-1]:
        assert (held[start:start + 100] == held[start]).all()
    assert (np.diff(command[1:100], axis=0) != 0).all()  # which itself moves between hits


def test_the_three_regimes_from_the_command_line(tmp_path):
    for regime, lam in REGIMES.items():
        out = tmp_path / regime
        result = cli("run", ZOH, "-o", out, "--set", f"lambda={lam}", "--no-plots")
        assert result.exit_code == 0, result.output
        e, expected = hits_error(np.load(out / "traces.npz"), lam, every=100)
        assert np.abs(e - expected).max() <= 1e-12 * np.abs(expected).max()


def test_unit_delay_discrete_integrator_and_hold_against_hand_sequences(write_diagram):
    diagram = blocksim.load(write_diagram(MIXED))
    for solver in ("rk4", "euler", "rk45"):  # no continuous state: every solver only steps
        result = diagram.run(solver=solver)
        t = result.t
        k = np.arange(len(t)) // 10  # hits of the 0.1 s blocks so far, less one
        delayed = np.where(k == 0, 5.0, t[np.maximum(k - 1, 0) * 10])
        np.testing.assert_array_equal(result["delay.out"], delayed)  # out_k = in_(k-1)
        states = [1.0]
        for _ in range(10):
            states.append(states[-1] + 0.1 * 2.0)      # x_(k+1) = x_k + T in_k
        hit = (np.arange(len(t)) - 5) // 10            # offset 0.05: hits at samples 5, 15, ...
        np.testing.assert_array_equal(result["sum.out"], np.array(states)[np.maximum(hit, 0)])
        np.testing.assert_array_equal(result["count.out"], np.arange(len(t)) // 20)
        before = t < 0.1                               # offset 0.1, T 0.25: zero before
        held = t[np.maximum((np.arange(len(t)) - 10) // 25 * 25 + 10, 0)]
        np.testing.assert_array_equal(result["hold.out"], np.where(before, 0.0, held))


def test_a_hold_fed_by_a_source_alone_is_not_of_time_alone(write_diagram):
    """Clock -> ZOH -> Integrator: x(t) = sum of T t_j over the whole periods, plus the part."""
    path = write_diagram("""
simulation: {t_final: 1.0, dt: 0.01}
blocks:
  clock: {type: Clock}
  hold:  {type: ZeroOrderHold, sample_time: 0.2}
  x:     {type: Integrator}
wires: [clock -> hold, hold -> x]
""")
    result = blocksim.load(path).run()
    t = result.t
    k = np.floor(t / 0.2 + 1e-9)
    expected = 0.2 * 0.2 * k * (k - 1) / 2 + 0.2 * k * (t - 0.2 * k)
    assert np.abs(result["x.out"] - expected).max() < 1e-14


def test_blocks_with_a_sample_time_compute_in_the_order_of_the_signal_flow(write_diagram):
    """Any block may take sample_time: a chain at one rate sees this hit's values, and holds."""
    path = write_diagram("""
simulation: {t_final: 1.0, dt: 0.01}
blocks:
  clock: {type: Clock}
  g:     {type: Gain, gain: 3.0, sample_time: 0.25, offset: 0.1}
  g2:    {type: Gain, gain: 2.0, sample_time: 0.25, offset: 0.1}
  x:     {type: Integrator}
wires: [clock -> g, g -> g2, g2 -> x]
""")
    result = blocksim.load(path).run()
    t = result.t
    k = np.floor((t - 0.1) / 0.25 + 1e-9)
    held = np.where(t < 0.1 - 1e-12, 0.0, 3.0 * (0.1 + 0.25 * k))
    np.testing.assert_allclose(result["g.out"], held, rtol=0, atol=1e-15)
    np.testing.assert_allclose(result["g2.out"], 2.0 * held, rtol=0, atol=1e-15)
    assert result["x.out"][35] == pytest.approx(0.25 * 2.0 * 0.3, abs=1e-14)


def test_a_block_given_a_rate_in_python_computes_at_its_hits():
    """gain.with_rate(T): lambda e(t_k) holds, so e_(k+1) = (1 - lambda T) e_k even behind a
    hold as fast as dt."""
    diagram = blocksim.load(ZOH, {"T": 0.001})
    sampled = diagram.batched({"gain": diagram.blocks["gain"].with_rate(T)}, ())
    assert diagram.blocks["gain"].sample_time is None  # with_rate made a copy
    e, expected = hits_error(sampled.run(), 4.0, every=100)
    assert np.abs(e - expected).max() <= 1e-12 * np.abs(expected).max()
    with pytest.raises(DiagramError, match="'robot' .* has continuous state and a sample time"):
        diagram.batched({"robot": diagram.blocks["robot"].with_rate(T)}, ())


def test_a_loop_closes_through_a_unit_delay_but_not_through_a_hold(write_diagram):
    text = MIXED.replace("count: {type: UnitDelay, sample_time: 0.2}",
                         "count: {type: ZeroOrderHold, sample_time: 0.2}")
    with pytest.raises(AlgebraicLoopError):
        blocksim.load(write_diagram(text))


def test_a_sample_time_that_is_no_multiple_of_dt_is_refused_with_a_valid_dt(write_diagram):
    path = write_diagram(MIXED)
    result = cli("run", path, "--dt", "0.03", "--no-plots")
    assert result.exit_code == 2
    assert result.stderr == (
        f"error: {path}:6: block 'delay' (UnitDelay): sample_time = 0.1 is not a whole multiple "
        "of dt = 0.03; a fixed-step solver steps onto every sample hit: use dt = 0.025, which "
        "divides every sample time and offset, or an adaptive solver (rk45), which stops at "
        "each hit\n")


def test_an_offset_that_is_no_multiple_of_dt_is_refused(write_diagram):
    with pytest.raises(DiagramError) as error:
        blocksim.load(write_diagram(MIXED)).run(dt=0.02)
    assert str(error.value).endswith(
        ":8: block 'sum' (DiscreteIntegrator): offset = 0.05 is not a whole multiple of "
        "dt = 0.02; a fixed-step solver steps onto every sample hit: use dt = 0.0166666666667, "
        "which divides every sample time and offset, or an adaptive solver (rk45), which stops "
        "at each hit")
    assert (error.value.block, error.value.line) == ("sum", 8)
    blocksim.load(write_diagram(MIXED)).run(dt=0.0166666666667, t_final=0.2)  # which runs


@pytest.mark.parametrize("value", ["0.0", "-0.1"])
def test_a_sample_time_not_above_zero_is_refused(write_diagram, value):
    path = write_diagram(MIXED.replace("sample_time: 0.2}", f"sample_time: {value}}}"))
    result = cli("validate", path)
    assert result.exit_code == 2
    shown = "0" if value == "0.0" else "-0.1"
    assert result.stderr == (f"error: {path}:10: block 'count' (UnitDelay): sample_time must be "
                             f"a number > 0, not {shown}; in seconds, e.g. sample_time: 0.01\n")


def test_a_block_with_continuous_state_cannot_take_a_sample_time(write_diagram):
    path = write_diagram(TWO_RATES.replace("x0: [1.0, -0.5]}",
                                           "x0: [1.0, -0.5], sample_time: 0.1}"))
    with pytest.raises(DiagramError) as error:
        blocksim.load(path)
    assert error.value.message == ("block 'plant' (Integrator) has continuous state and a "
                                   "sample time")
    assert error.value.hint == ("remove its sample_time, or use a discrete block "
                                "(DiscreteIntegrator)")


def test_a_sweep_over_lambda_equals_its_single_runs():
    lams = np.array(list(REGIMES.values()))
    singles = [((i,), {"lambda": lam}) for i, lam in enumerate(lams)]
    result, _ = assert_variants_equal_single_runs(blocksim.load(ZOH), {"lambda": lams}, singles)
    for i, lam in enumerate(lams):
        e = result["error.out"][::100, i]
        expected = (1 - lam * T) ** np.arange(len(e))[:, None] * e[0]
        assert np.abs(e - expected).max() <= 1e-12 * np.abs(expected).max()


@pytest.mark.parametrize("sweep", [
    {"k.gain": np.array([1.0, 2.0, 3.0]), "integ.x0": np.array([[0.0, 0.0], [1.0, 1.0], [2, 3.0]])},
    {"delay.x0": np.array([[0.0, 0.0], [0.5, -0.5]])},
    {"delay.sample_time": np.array([0.05, 0.1])},   # its hits differ: a pass per rate
])
def test_a_sweep_of_discrete_blocks_equals_its_single_runs(write_diagram, sweep):
    diagram = blocksim.load(write_diagram(TWO_RATES))
    count = len(next(iter(sweep.values())))
    singles = [((i,), {n: (str(v[i].tolist()) if v.ndim > 1 else v[i]) for n, v in sweep.items()})
               for i in range(count)]
    assert_variants_equal_single_runs(diagram, sweep, singles)
    assert_variants_equal_single_runs(diagram, sweep, singles, solver="rk45", t_final=0.5)


@pytest.mark.parametrize("engine", ["numpy", "fused"])
def test_a_sweep_over_sample_times_runs_one_batched_pass_per_rate(write_diagram, monkeypatch,
                                                                   engine):
    """Variants grouped by their hits: 6 variants at 2 sample times are 2 passes of 3, each
    variant equal to its own single run to 1e-12."""
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    from blocksim.backends import engine as engines
    diagram = blocksim.load(write_diagram(TWO_RATES))
    times, gains = np.array([0.05, 0.1] * 3), np.repeat([1.0, 2.0, 3.0], 2)
    passes, run = [], engines.run

    def counted(diagram, *args, **kwargs):
        passes.append(diagram.batch)
        return run(diagram, *args, **kwargs)
    monkeypatch.setattr(engines, "run", counted)
    swept = diagram.run(set={"delay.sample_time": times, "k.gain": gains}, engine=engine)
    assert passes == [(6,), (3,), (3,)]  # the sweep, then a pass for each sample time
    monkeypatch.undo()
    assert swept.engine == engine
    for j in range(6):
        single = diagram.run(set={"delay.sample_time": times[j], "k.gain": gains[j]},
                             engine="numpy")
        for name in single.names:
            np.testing.assert_allclose(swept[name][:, j], single[name], rtol=0, atol=1e-12)


@pytest.fixture
def same_traces():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    from test_fused import assert_same_traces
    return assert_same_traces


@pytest.mark.parametrize("solver", ["rk4", "euler"])
def test_fused_equals_the_numpy_loop(write_diagram, same_traces, solver):
    zoh = blocksim.load(ZOH)
    for lam in REGIMES.values():
        same_traces(zoh.run(set={"lambda": lam}, solver=solver, fused=True),
                    zoh.run(set={"lambda": lam}, solver=solver, engine="numpy"))
    two = blocksim.load(write_diagram(TWO_RATES))
    same_traces(two.run(solver=solver, fused=True), two.run(solver=solver, engine="numpy"))
    same_traces(two.run(solver=solver, fused=True, log_every=3, t_final=1.005),
                two.run(solver=solver, log_every=3, t_final=1.005, engine="numpy"))


def test_a_fused_sweep_equals_the_numpy_sweep(write_diagram, same_traces):
    lams = {"lambda": np.array(list(REGIMES.values()))}
    zoh = blocksim.load(ZOH)
    same_traces(zoh.run(set=lams, fused=True), zoh.run(set=lams, engine="numpy"))
    gains = {"k.gain": np.array([1.0, 2.0, 3.0]), "integ.x0": np.array([[0.0, 0.0], [1.0, 1.0],
                                                                        [2.0, 3.0]])}
    two = blocksim.load(write_diagram(TWO_RATES))
    same_traces(two.run(set=gains, fused=True), two.run(set=gains, engine="numpy"))


def test_a_discrete_block_that_cannot_batch_runs_variant_by_variant(write_diagram, monkeypatch):
    """The fallback (blocksim.files.batch.Variants) keeps its discrete state per variant."""
    from blocksim.library.discrete import UnitDelay
    monkeypatch.setattr(UnitDelay, "batched", lambda self, variants, batch: None)
    sweep = {"delay.x0": np.array([[0.0, 0.0], [0.5, -0.5]])}
    singles = [((i,), {"delay.x0": str(v.tolist())}) for i, v in enumerate(sweep["delay.x0"])]
    assert_variants_equal_single_runs(blocksim.load(write_diagram(TWO_RATES)), sweep, singles)


def test_a_hold_that_is_not_finite_is_named_at_its_hit(write_diagram):
    path = write_diagram(MIXED.replace("two:   {type: Constant, value: 2.0}",
                                       "two:   {type: Constant, value: 1e308}")
                         .replace("x0: 1.0}", "x0: 1.7e308}"))
    with pytest.raises(blocksim.SimulationError) as error:
        blocksim.load(path).run()
    assert str(error.value) == ("block 'sum' (DiscreteIntegrator): signal 'sum.out' is not finite "
                                "at t = 0.15 s; check the block's parameters and the size of its "
                                "inputs at that time")
    partial = error.value.partial
    assert partial.t[-1] == pytest.approx(0.14) and np.isfinite(partial["sum.out"]).all()
