"""Numerical failures stop a run with a message that says what went wrong where: a non-finite
signal at the block that made it (whatever the solver), an adaptive solver that cannot meet its
tolerance or is stuck on a stiff system, a solution that grows without bound. And the same
file gives the same bytes every time."""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

import blocksim
from blocksim.errors import SimulationError
from blocksim.solvers import SOLVERS

BLOCKSIM = os.path.join(os.path.dirname(sys.executable), "blocksim")


def loop(gain, x0=1.0, **simulation):
    """x' = gain x: an Integrator fed back through a Gain."""
    return blocksim.load({
        "blocks": {"x": {"type": "Integrator", "x0": x0}, "k": {"type": "Gain", "gain": gain}},
        "wires": ["x -> k", "k -> x"], "simulation": {"t_final": 1.0, "dt": 0.01, **simulation}})


def failure(diagram, **settings) -> SimulationError:
    with pytest.raises(SimulationError) as caught:
        diagram.run(**settings)
    return caught.value


OVERFLOW_AT_A_QUARTER = {     # x' = 1e300 * (0 before t = 0.25, 1e300 after): inf from t = 0.25
    "blocks": {"step": {"type": "Step", "time": 0.25, "before": 0, "after": 1e300},
               "gain": {"type": "Gain", "gain": 1e300}, "x": {"type": "Integrator", "x0": 0}},
    "wires": ["step -> gain", "gain -> x"], "simulation": {"t_final": 1.0, "dt": 0.001}}


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_non_finite_signal_is_named_at_its_block_whatever_the_solver(solver):
    # lsoda too: the Step's time is a breakpoint, so its step ends there and the next starts
    # on the non-finite signal (it used to crawl towards it until MAX_STEPS_PER_SAMPLE)
    error = failure(blocksim.load(OVERFLOW_AT_A_QUARTER), solver=solver)
    assert str(error) == ("block 'gain' (Gain): signal 'gain.out' is not finite at t = 0.25 s; "
                          "check the block's parameters and the size of its inputs at that time")
    partial = error.partial
    assert 0 < partial.t[-1] <= 0.25 and np.all(partial["x.out"] == 0)  # up to the last step


def test_an_adaptive_solver_that_cannot_meet_its_tolerance_stops_with_a_message():
    # x' = -sat(1e300 x, -1, 1) = -sign(x): x = 1 - t reaches 0 at t = 1 and then chatters,
    # which no step meets with rtol 1e-13 and atol 1e-300: the step size underflows there
    diagram = blocksim.load({
        "blocks": {"x": {"type": "Integrator", "x0": 1.0}, "k": {"type": "Gain", "gain": -1e300},
                   "sign": {"type": "Saturation", "lower": -1, "upper": 1}},
        "wires": ["x -> k", "k -> sign", "sign -> x"],
        "simulation": {"t_final": 2.0, "dt": 0.01, "solver": "rk45", "rtol": 1e-13, "atol": 1e-300}})
    error = failure(diagram)
    assert error.message == ("solver rk45 cannot meet its tolerance (rtol = 1e-13, atol = 1e-300): "
                             "Required step size is less than spacing between numbers")
    assert error.hint.startswith("the system is stiff or not smooth here: use a stiff solver")
    assert error.time == pytest.approx(1.0, abs=1e-9)
    partial = error.partial
    assert partial.t[-1] == pytest.approx(0.99)
    np.testing.assert_allclose(partial["x.out"], 1 - partial.t, atol=1e-12)


def test_a_stiff_diagram_stops_an_explicit_solver_and_a_stiff_one_solves_it():
    diagram = loop(-1e9)
    error = failure(diagram, solver="rk45")
    assert error.message.startswith("solver rk45 took 10000 steps without reaching the next "
                                    "sample (t = 0.01 s): its step is down to ")
    solved = diagram.run(solver="radau")
    assert solved["x.out"][0] == 1.0 and np.all(np.abs(solved["x.out"][1:]) < 1e-8)


def test_a_solution_that_grows_without_bound_stops_an_adaptive_solver():
    error = failure(loop(1000.0), solver="rk45")
    assert error.message.startswith("solver rk45 failed: the state grows without bound (max |x| = ")
    assert np.log(1e150) / 1000 < error.time < np.log(np.finfo(float).max) / 1000   # x = e^(1000 t)
    partial = error.partial
    np.testing.assert_allclose(partial["x.out"], np.exp(1000 * partial.t), rtol=1e-5)


ARM = """
robots:
  arm: {model: planar, links: [1.0, 0.8]}
parameters: {Gamma: 5.0}
simulation: {t_final: 0.5, dt: 0.001}
blocks:
  planner: {type: TrajectoryPlanner, profile: circle, center: [1.0, 0.5], radius: 0.3, period: 2}
  fk: {type: ForwardKinematics, robot: arm}
  error: {type: Sum, signs: "+-"}
  gamma: {type: Gain, gain: Gamma}
  command: {type: Sum, signs: "++"}
  jinv: {type: JacobianInverse, robot: arm, method: dls}
  robot: {type: RobotKinematics, robot: arm, q0: [0.3, 1.2]}
wires:
  - planner.pos -> error.in1
  - fk -> error.in2
  - error -> gamma
  - planner.vel -> command.in1
  - gamma -> command.in2
  - command -> jinv.v
  - robot -> jinv.q
  - jinv -> robot
  - robot -> fk
"""


def digests(out):
    return {name: hashlib.sha256((out / name).read_bytes()).hexdigest()
            for name in ("traces.csv", "traces.npz")}


@pytest.mark.parametrize("solver, engine", [("rk4", "numpy"), ("rk45", "numpy"),
                                            ("rk4", "fused")])
def test_the_same_file_gives_the_same_bytes_every_time(write_diagram, tmp_path, solver, engine):
    # the same file and engine: the engines agree to 1e-12, not to the bit (run.json says which)
    if engine == "fused":
        pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    path = write_diagram(ARM)
    outs = []
    for seed in ("1", "2"):                    # two processes, two orders of Python's sets
        out = tmp_path / f"run{seed}"
        subprocess.run([BLOCKSIM, "run", str(path), "-o", str(out), "--solver", solver,
                        "--engine", engine, "--no-plots"], check=True, capture_output=True,
                       env={**os.environ, "PYTHONHASHSEED": seed})
        outs.append(out)
    again = blocksim.load(path).run(solver=solver, engine=engine).save(tmp_path / "again")
    assert digests(outs[0]) == digests(outs[1]) == digests(again)
