"""Manipulability's fused form: w and its gradient from `Robot.fused_jacobian_hessian` as the
numpy form computes them (planar, DH with a prismatic joint, a URDF chain), the redundant 3R
diagram fused alone and in sweeps as numpy runs it, and a singular start reported as numpy."""

import numpy as np
import pytest
from conftest import ROOT
from test_engines import assert_close, named, run_lines
from test_fused_blocks import assert_fused_as_numpy

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.library.redundancy import Manipulability
from blocksim.robotics.entries import robot

DIAGRAM = ROOT / "diagrams" / "toolbox" / "redundant_3r_manipulability.yaml"
MODELS = {
    "planar-3r": {"model": "planar", "links": [0.8, 0.6, 0.4]},
    "puma560": "puma560",
    "ur5": "ur5",
    "stanford": "stanford",                                  # RRPRRR: a prismatic joint
    "urdf-puma560": {"model": "urdf", "file": str(ROOT / "diagrams" / "dynamics" / "puma560.urdf"),
                     "base": "base_link", "tip": "flange"},
}
RNG = np.random.default_rng(7)


@pytest.mark.parametrize("name", MODELS)
def test_the_fused_form_is_the_numpy_form_at_random_q(name):
    block = Manipulability(robot(MODELS[name]), task="position")
    for _ in range(10):
        q = RNG.uniform(-np.pi, np.pi, block.robot.n)
        names, values = named("q", q)
        e = Emitter(())
        result = block.fused(e, None, {"q": names})
        expected = block.output(0.0, None, {"q": q})
        for port in ("w", "grad"):
            assert_close(run_lines(e, values, 0.0, result[port]), expected[port],
                         f"{name} at {q.tolist()}: {port}")


def test_the_redundant_3r_diagram_runs_fused_as_numpy():
    result = assert_fused_as_numpy(blocksim.load(DIAGRAM))
    assert result["manip.w"].min() > 0.7  # the self-motion keeps the arm dexterous


@pytest.mark.parametrize("grid", [{"k0.gain": np.linspace(0.0, 4.0, 3)},
                                  {"arm.links": np.array([[0.8, 0.6, 0.4], [0.9, 0.5, 0.5]])}])
def test_a_sweep_runs_fused_and_each_variant_is_its_single_run(grid):
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(DIAGRAM)
    swept = assert_fused_as_numpy(diagram, set=grid, t_final=0.5)
    (key, values), = grid.items()
    for i, value in enumerate(values):
        single = diagram.run(set={key: value}, engine="fused", t_final=0.5)
        assert single.engine == "fused"
        for name in single.names:
            scale = max(1.0, float(np.abs(single[name]).max()))
            np.testing.assert_allclose(swept[name][:, i], single[name], rtol=0,
                                       atol=1e-12 * scale, err_msg=f"{key}={value}: {name}")


SINGULAR = """\
robots:
  arm: {model: planar, links: [0.8, 0.6, 0.4]}
simulation: {t_final: 1.0, dt: 0.001, solver: rk4}
blocks:
  rate:  {type: Constant, value: [0.5, -1.0, 1.0]}
  q:     {type: Integrator, x0: [0.3, 0.0, 0.0]}
  manip: {type: Manipulability, robot: arm}
wires: [rate -> q, q -> manip]
"""  # the arm starts straight (q2 = q3 = 0): w = 0, J's rows parallel


def test_a_singular_start_stops_the_fused_run_as_numpy(write_diagram):
    """The fused check fails at t = 0, and the numpy loop reruns the run to say why."""
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(write_diagram(SINGULAR))
    errors = []
    for engine in ("fused", "numpy"):
        with pytest.raises(blocksim.SimulationError) as caught:
            diagram.run(engine=engine)
        errors.append(str(caught.value))
    assert errors[0] == errors[1]
    assert errors[0].startswith("block 'manip' (Manipulability): the gradient of the "
                                "manipulability does not exist where J(q) is singular")
