"""Divergence: a state that blows up stops the run with exit 1, its traces kept (both engines)."""

import numpy as np
import pytest
from click.testing import CliRunner

import blocksim
from blocksim.cli import main
from blocksim.errors import SimulationError
from blocksim.simulation.divergence import SignalWatch
from conftest import LECTURE

DIAGRAMS = sorted(LECTURE.parent.rglob("*.yaml"))
CT = LECTURE.parent / "dynamics" / "computed_torque.yaml"
DIVERGES = ("block 'robot' (RobotDynamics): its state robot.qdot[1] diverges "
            "(|robot.qdot[1]| = 3.37e+09, over 1e6 times its scale 1, at least doubling at each "
            "of the last 3 steps) at t = 0.003 s; the solver's step is too long for this loop: "
            "give a smaller dt (--dt), or a stiff solver (solver: bdf or radau)")


@pytest.mark.parametrize("engine", ["numpy", "fused"])
def test_computed_torque_at_huge_gains_stops_naming_the_state_the_block_and_the_time(
        engine, tmp_path):
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(CT), "--set", "Kp=1e7", "--set", "Kd=1e4",
                                       "--no-plots", "--engine", engine, "-o", str(out)])
    assert result.exit_code == 1
    assert f"error: {DIVERGES}\n" in result.output
    t = np.load(out / "traces.npz")["t"]
    np.testing.assert_allclose(t, [0.0, 0.001, 0.002, 0.003], rtol=0, atol=1e-15)


def _growth(a: float, t_final: float, x0=1.0, source=None) -> dict:
    """x' = a x (Euler: x_k = (1 + a dt)^k x0), or x' = source with `source` given."""
    blocks = {"x": {"type": "Integrator", "x0": x0}}
    if source is None:
        blocks["a"] = {"type": "Gain", "gain": a}
        wires = ["x -> a", "a -> x"]
    else:
        blocks["c"] = {"type": "Constant", "value": source}
        wires = ["c -> x"]
    return {"simulation": {"t_final": t_final, "dt": 0.001, "solver": "euler"},
            "blocks": blocks, "wires": wires}


@pytest.mark.parametrize("engine", ["numpy", "fused"])
def test_a_state_growing_fourfold_a_step_trips_at_the_sample_it_passes_1e6(engine):
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    with pytest.raises(SimulationError) as caught:
        blocksim.load(_growth(3000.0, 1.0)).run(engine=engine)
    error = caught.value
    assert error.block == "x" and error.time == pytest.approx(0.010, abs=1e-15)  # 4^10 > 1e6
    assert error.message.startswith("block 'x' (Integrator): its state x.out diverges "
                                    "(|x.out| = 1.05e+06, over 1e6 times its scale 1,")
    np.testing.assert_allclose(error.partial["x.out"], 4.0 ** np.arange(11), rtol=1e-12)


def test_the_scale_is_the_initial_state_when_it_is_larger_than_1():
    with pytest.raises(SimulationError) as caught:
        blocksim.load(_growth(3000.0, 1.0, x0=1e3)).run(engine="numpy")
    assert caught.value.time == pytest.approx(0.010, abs=1e-15)  # 1e3 4^k > 1e9 from k = 10
    # (on a scale of 1 it would have tripped at k = 5: 1e3 4^5 > 1e6)


def test_slower_growth_and_large_states_by_nature_run_to_the_end():
    slow = blocksim.load(_growth(500.0, 0.1)).run(engine="numpy")  # 1.5^100 = 4e17, no trip
    assert slow["x.out"][-1] == pytest.approx(1.5 ** 100, rel=1e-12)
    ramp = blocksim.load(_growth(0.0, 0.1, x0=0.0, source=1e9)).run(engine="numpy")
    assert ramp["x.out"][-1] == pytest.approx(1e8, rel=1e-12)  # 1e6 after a step, then linear


def test_the_fused_watch_finds_the_first_sample_across_chunks():
    watch = SignalWatch(every=2)
    rows = (4.0 ** (2 * np.arange(12)))[:, None, None] * np.ones((12, 2, 3))
    assert watch.check(rows[:5], 0) is None          # 4^8 = 65536 < 1e6
    assert watch.check(rows[5:], 5) == 5             # 4^10 > 1e6, every sample 16-fold


@pytest.mark.parametrize("path", DIAGRAMS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_no_shipped_diagram_trips_it_at_its_own_settings(path):
    diagram = blocksim.load(path)
    t_final = min(diagram.settings.t_final, 1.0)  # numerical divergence shows within steps
    result = diagram.run(t_final=t_final, engine="numpy")
    assert result.t[-1] == pytest.approx(t_final)
