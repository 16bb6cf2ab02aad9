"""Differential fuzzing of the engines: generated diagrams run alike everywhere.

Each generated diagram is a feedback loop, x' = r(t) - K g(x), through a random chain g of
blocks (gains, saturations, functions, sources added, a Demux and a Mux, lags as transfer
functions or state space, products, a zero-order hold), or the lecture's task-space loop with
random gains, paths and methods. Where it runs, its traces are the same, to 1e-12 of each
signal's size, from the numpy engine, the fused engine, a batch of one, and a batch of three
(each variant its own single run); an adaptive solver agrees with RK4 to its tolerance.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import blocksim
from blocksim.errors import SimulationError


SIMULATION = {"t_final": 0.3, "dt": 0.001, "solver": "rk4"}
ADAPTIVE = {"solver": "dop853", "rtol": 1e-10, "atol": 1e-12}
AGREE = 1e-12      # engines and batches: rounding only
CLOSE = 1e-5       # dop853 against RK4 at dt = 1 ms: RK4 at a fixed step loses its order at a
                   # saturation's kink (2.3e-6 seen), where dop853 shortens its steps
GAINS = st.floats(0.5, 3.0).map(lambda v: round(v, 3))


@st.composite
def chains(draw):
    """x' = r(t) - K g(x): a chain g of 1 to 5 blocks between the integrator and the gain K."""
    n = draw(st.sampled_from([1, 2]))
    vector = lambda low, high: [round(draw(st.floats(low, high)), 3) for _ in range(n)]  # noqa: E731
    blocks = {"x": {"type": "Integrator", "x0": vector(-1.0, 1.0)},
              "r": {"type": "TrajectoryPlanner", "profile": "sine", "offset": vector(-0.5, 0.5),
                    "amplitude": vector(0.1, 1.0), "omega": vector(1.0, 20.0)},
              "k": {"type": "Gain", "gain": "K"}, "sum": {"type": "Sum", "signs": "+-"},
              "c": {"type": "Constant", "value": vector(0.5, 2.0)}}
    wires, last = ["r.pos -> sum.in1", "k -> sum.in2", "sum -> x"], "x"
    kinds = draw(st.lists(st.sampled_from(["gain", "saturation", "function", "source", "split",
                                           "lag", "space", "product", "hold"]),
                          min_size=1, max_size=5))
    for i, kind in enumerate(kinds):
        name = f"b{i}"
        if kind == "gain":
            blocks[name] = {"type": "Gain", "gain": draw(st.sampled_from([vector(0.5, 2.0),
                                                                          draw(GAINS)]))}
        elif kind == "saturation":
            bound = draw(GAINS)
            blocks[name] = {"type": "Saturation", "lower": -bound, "upper": bound}
        elif kind == "function":
            blocks[name] = {"type": "Function", "inputs": ["a"],
                            "expr": draw(st.sampled_from(["a + 0.2 * sin(a)", "tanh(a) + 0.5 * a",
                                                          "a * (1 + 0.1 * (a @ a))"]))}
        elif kind == "source":
            blocks[name] = {"type": "Sum", "signs": "++"}
            blocks[f"s{i}"] = {"type": "TrajectoryPlanner", "profile": "sine",
                               "offset": vector(-0.2, 0.2), "amplitude": vector(0.0, 0.3),
                               "omega": vector(1.0, 10.0)}
            wires += [f"{last} -> {name}.in1", f"s{i}.pos -> {name}.in2"]
            last = name
            continue
        elif kind == "split" and n == 2:
            blocks[f"d{i}"] = {"type": "Demux", "sizes": [1, 1]}
            blocks[name] = {"type": "Mux", "n": 2}
            wires += [f"{last} -> d{i}", f"d{i}.out1 -> {name}.in1", f"d{i}.out2 -> {name}.in2"]
            last = name
            continue
        elif kind in ("lag", "split") or kind == "space" and n == 1:  # (a 1 x 1 one is scalar)
            w = round(draw(st.floats(5.0, 30.0)), 3)
            blocks[name] = {"type": "TransferFunction", "num": [w], "den": [1.0, w], "shape": [n]}
        elif kind == "space":
            w = round(draw(st.floats(5.0, 30.0)), 3)
            blocks[name] = {"type": "StateSpace", "A": (-w * np.eye(n)).tolist(),
                            "B": (w * np.eye(n)).tolist(), "C": np.eye(n).tolist()}
        elif kind == "product":
            blocks[name] = {"type": "Product", "ops": "**"}
            wires += [f"{last} -> {name}.in1", f"c -> {name}.in2"]
            last = name
            continue
        else:
            blocks[name] = {"type": "ZeroOrderHold", "sample_time": 0.01}
        wires.append(f"{last} -> {name}")
        last = name
    wires.append(f"{last} -> k")
    return {"parameters": {"K": draw(GAINS)}, "simulation": SIMULATION, "blocks": blocks,
            "wires": wires}


@st.composite
def task_space(draw):
    """The lecture's task-space loop with its gain, path, start and method drawn."""
    radius, phase = round(draw(st.floats(0.05, 0.3)), 3), round(draw(st.floats(-3.0, 3.0)), 3)
    return {"parameters": {"K": round(draw(st.floats(1.0, 10.0)), 3)},
            "robots": {"arm": {"model": "planar", "links": [1.0, 0.8]}},
            "simulation": SIMULATION,
            "blocks": {
                "planner": {"type": "TrajectoryPlanner", "profile": "circle",
                            "center": [1.0, 0.5], "radius": radius, "period": 2.0,
                            "phase": phase},
                "fk": {"type": "ForwardKinematics", "robot": "arm"},
                "error": {"type": "Sum", "signs": "+-"},
                "gamma": {"type": "Gain", "gain": "K"},
                "command": {"type": "Sum", "signs": "++"},
                "jinv": {"type": "JacobianInverse", "robot": "arm",
                         "method": draw(st.sampled_from(["inverse", "pinv", "dls"]))},
                "robot": {"type": "RobotKinematics", "robot": "arm",
                          "q0": [round(draw(st.floats(0.1, 0.5)), 3),
                                 round(draw(st.floats(1.0, 1.5)), 3)]}},
            "wires": ["planner.pos -> error.in1", "fk -> error.in2", "error -> gamma",
                      "planner.vel -> command.in1", "gamma -> command.in2", "command -> jinv.v",
                      "robot -> jinv.q", "jinv -> robot", "robot -> fk"]}


def assert_agree(a, b, tolerance, what):
    assert a.keys() == b.keys()
    for name in a:
        scale = max(1.0, float(np.abs(b[name]).max()))
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=tolerance * scale,
                                   err_msg=f"{what}: {name}")


def traces(result, variant=None):
    return {n: result[n] if variant is None else result[n][:, variant] for n in result.names}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(chains(), task_space()))
def test_the_engines_batches_and_solvers_agree(mapping):
    diagram = blocksim.load(mapping)
    try:
        numpy = diagram.run(engine="numpy")
    except SimulationError as error:  # the fused engine fails alike (the numpy engine says why)
        with pytest.raises(SimulationError) as fused:
            diagram.run(engine="fused")
        assert str(fused.value) == str(error)
        return
    fused = diagram.run(engine="fused")
    assert numpy.engine == "numpy" and fused.engine == "fused"
    assert_agree(traces(fused), traces(numpy), AGREE, "fused against numpy")
    gain = mapping["parameters"]["K"]
    one = diagram.run(set={"K": np.array([gain])}, engine="numpy")
    assert_agree(traces(one, 0), traces(numpy), AGREE, "a batch of one")
    values = gain * np.array([0.7, 1.0, 1.3])
    batch = diagram.run(set={"K": values}, engine="numpy")
    for i, value in enumerate(values):
        single = traces(numpy) if i == 1 else traces(diagram.run(set={"K": value},
                                                                 engine="numpy"))
        assert_agree(traces(batch, i), single, AGREE, f"variant {i} of a batch of three")
    adaptive = diagram.run(**ADAPTIVE)
    assert_agree(traces(adaptive), traces(numpy), CLOSE, f"{ADAPTIVE['solver']} against rk4")
