"""Test signals (blocksim/library/signals.py): Sine, Ramp and Pulse against their formulas,
Noise's sequences (one per seed, the same on every run), FromFile's interpolation and the
errors of a malformed table."""

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.interpolate import CubicSpline

import blocksim
from blocksim.cli import main
from blocksim.errors import DiagramError, ParameterError, SimulationError
from blocksim.files import parts
from blocksim.files.batch import prepare
from blocksim.library import FromFile, Noise, Pulse, Ramp, Sine

T = np.linspace(-1.0, 3.0, 20).reshape(4, 5)
SHORT = {"t_final": 1.0, "dt": 0.001}


@pytest.mark.parametrize("block", [Sine, Ramp, Pulse, Noise, FromFile])
def test_each_source_documents_its_equation_and_ports(block):
    assert block.inputs == () and block.equation and "Ports: (none) -> out" in block.__doc__


def test_sine():
    block = Sine(amplitude=2.0, omega=3.0, phase=0.5, offset=1.0)
    np.testing.assert_array_equal(block.output(T, None, {})["out"],
                                  1.0 + 2.0 * np.sin(3.0 * T + 0.5))
    assert block.shapes({}) == {"out": ()} and block.offset == 0.0  # the sample offset stays


def test_a_vector_parameter_makes_a_vector_signal():
    block = Sine(amplitude=[1.0, 2.0], omega=3.0)
    out = block.output(T, None, {})["out"]
    assert block.shapes({}) == {"out": (2,)} and out.shape == (4, 5, 2)
    np.testing.assert_array_equal(out[..., 1], 2.0 * np.sin(3.0 * T))


def test_ramp():
    out = Ramp(slope=2.0, start=0.5, offset=-1.0).output(T, None, {})["out"]
    np.testing.assert_array_equal(out, -1.0 + 2.0 * np.maximum(0.0, T - 0.5))


def test_pulse_is_on_for_its_width_from_its_delay():
    block = Pulse(period=0.3, amplitude=2.0, width=0.25, delay=0.1)
    starts = 0.1 + 0.3 * np.arange(10)
    on = block.output(starts, None, {})["out"]
    off = block.output(0.1 + (np.arange(10) + 0.25) * 0.3, None, {})["out"]  # its edges
    before = block.output(np.array([0.0, 0.099]), None, {})["out"]
    np.testing.assert_array_equal(on, 2.0)
    np.testing.assert_array_equal(off, 0.0)
    np.testing.assert_array_equal(before, 0.0)
    np.testing.assert_array_equal(block.output(starts + 0.07, None, {})["out"], 2.0)


@pytest.mark.parametrize("make, param, message", [
    (lambda: Pulse(period=0.0), "period", "period must be > 0"),
    (lambda: Pulse(period=1.0, width=1.5), "width",
     "width must be a fraction of the period, 0 < width <= 1"),
    (lambda: Sine(amplitude=[1.0, 2.0], omega=[1.0, 2.0, 3.0]), None,
     "Sine's parameters must have one shape or be scalars: amplitude (2,), omega (3,)"),
    (lambda: Ramp(slope=np.nan), "slope", "slope must be finite, got nan"),
])
def test_wave_errors(make, param, message):
    with pytest.raises(ParameterError) as info:
        make()
    assert (info.value.param, info.value.message) == (param, message)


def sine_diagram():
    return blocksim.load({"simulation": SHORT, "blocks": {
        "s": {"type": "Sine", "amplitude": 2.0, "omega": 3.0},
        "i": {"type": "Integrator"}}, "wires": ["s -> i"]})


def test_a_swept_sine_equals_each_single_run():
    diagram = sine_diagram()
    sweep = {"s.amplitude": np.array([1.0, 2.0, 4.0]), "s.omega": np.array([1.0, 3.0, 5.0])}
    assert not getattr(prepare(diagram.spec, sweep).blocks["s"], "per_variant", False)
    result = diagram.run(set=sweep)
    for j in range(3):
        single = diagram.run(set={name: values[j] for name, values in sweep.items()})
        for name in ("s.out", "i.out"):
            np.testing.assert_allclose(result[name][:, j], single[name], rtol=0, atol=1e-12)


def test_a_sine_runs_fused():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = sine_diagram()
    fused, numpy = diagram.run(fused=True), diagram.run()
    assert fused.fused
    np.testing.assert_allclose(fused["i.out"], numpy["i.out"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(numpy["i.out"], 2.0 / 3.0 * (1 - np.cos(3.0 * numpy.t)),
                               rtol=0, atol=1e-12)


# Noise

def noise_diagram(**noise):
    return blocksim.load({"simulation": SHORT, "blocks": {
        "n": {"type": "Noise", "sample_time": 0.01, **noise}, "i": {"type": "Integrator"}},
        "wires": ["n -> i"]})


def test_one_seed_gives_one_sequence_on_every_run():
    first = noise_diagram(seed=7).run()["n.out"]
    again = noise_diagram(seed=7).run()["n.out"]
    other = noise_diagram(seed=8).run()["n.out"]
    np.testing.assert_array_equal(first, again)
    assert np.abs(first - other).max() > 0.5


def test_the_sequence_is_pinned_for_every_machine():
    """numpy's Generator(PCG64([seed, k])).standard_normal, the k-th sample."""
    out = Noise(0.1, seed=7).output(np.arange(4) * 0.1, None, {})["out"]
    np.testing.assert_array_equal(out, [0.0012301533574825742, 0.34736176866043106,
                                        0.17511970440671426, -1.667279001670178])


def test_any_time_gives_the_sample_of_its_interval():
    block = Noise(0.1, std=2.0, mean=1.0, seed=3, offset=0.05)
    hits = block.output(0.05 + 0.1 * np.arange(20), None, {})["out"]
    inside = block.output(0.05 + 0.1 * np.arange(20) + 0.0999, None, {})["out"]
    np.testing.assert_array_equal(hits, inside)
    np.testing.assert_array_equal(block.output(0.05 + 0.1 * 13, None, {})["out"], hits[13])


def test_noise_is_held_between_hits_and_has_its_statistics():
    result = noise_diagram(seed=1, std=0.5, mean=2.0).run(t_final=20.0)
    out = result["n.out"]
    hits = out[::10]
    np.testing.assert_array_equal(np.repeat(hits[:-1], 10), out[:-1])
    assert abs(hits.mean() - 2.0) < 0.05 and abs(hits.std() - 0.5) < 0.03


def test_a_vector_noise_has_independent_components():
    out = Noise(0.01, shape=[2], seed=4).output(0.01 * np.arange(2000), None, {})["out"]
    assert out.shape == (2000, 2) and abs(np.corrcoef(out.T)[0, 1]) < 0.1


def test_a_sweep_of_seeds_gives_each_variant_its_own_sequence():
    diagram = noise_diagram(seed=0)
    seeds = np.array([0.0, 1.0, 2.0])
    result = diagram.run(set={"n.seed": seeds})
    for j, seed in enumerate(seeds):
        single = diagram.run(set={"n.seed": seed})
        np.testing.assert_array_equal(result["n.out"][:, j], single["n.out"])


@pytest.mark.parametrize("kwargs, param, message", [
    (dict(seed=1.5), "seed", "seed must be a whole number from 0 to 2^53, got 1.5"),
    (dict(seed=-1.0), "seed", "seed must be a whole number from 0 to 2^53, got -1.0"),
    (dict(std=-1.0), "std", "std must be finite and >= 0"),
    (dict(std=[1.0, 2.0, 3.0], shape=[2]), "std", "std of shape (3,) does not fit shape [2]"),
])
def test_noise_errors(kwargs, param, message):
    with pytest.raises(ParameterError) as info:
        Noise(0.1, **kwargs)
    assert (info.value.param, info.value.message) == (param, message)


def test_noise_needs_a_sample_time():
    with pytest.raises(DiagramError, match="needs parameter 'sample_time'"):
        blocksim.load({"blocks": {"n": {"type": "Noise"}}, "wires": []})


# FromFile

TABLE = "t,x,y\n0,0,1\n0.5,1,3\n1.0,4,2\n2.0,0,0\n"


@pytest.fixture
def table(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text(TABLE)
    return path


@pytest.mark.parametrize("interpolation", ["linear", "zoh", "spline"])
def test_from_file_is_exact_on_its_samples(table, interpolation):
    block = FromFile(table, interpolation=interpolation)
    times = np.array([0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(block.output(times, None, {})["out"],
                               [[0, 1], [1, 3], [4, 2], [0, 0]], rtol=0, atol=1e-15)


def test_from_file_between_its_samples(table):
    t = np.array([0.25, 0.75, 1.5])
    linear = FromFile(table, columns="y").output(t, None, {})["out"]
    np.testing.assert_allclose(linear, [2.0, 2.5, 1.0], rtol=0, atol=1e-15)
    zoh = FromFile(table, columns="x", interpolation="zoh").output(t, None, {})["out"]
    np.testing.assert_array_equal(zoh, [0.0, 1.0, 4.0])
    spline = FromFile(table, columns="y, x", interpolation="spline").output(t, None, {})["out"]
    want = CubicSpline([0, 0.5, 1, 2], [[1, 0], [3, 1], [2, 4], [0, 0]], axis=0)(t)
    np.testing.assert_allclose(spline, want, rtol=0, atol=1e-15)


def test_from_file_holds_its_end_rows_or_stops(table):
    held = FromFile(table).output(np.array([-1.0, 5.0]), None, {})["out"]
    np.testing.assert_array_equal(held, [[0, 1], [0, 0]])
    with pytest.raises(SimulationError, match=r"t = 5 s is outside the times of data.csv "
                                              r"\(0 to 2 s\)"):
        FromFile(table, extrapolation="error").output(np.array([1.0, 5.0]), None, {})


@pytest.mark.parametrize("text, message", [
    ("t,x\n0,1\n0.2,2\n0.1,3\n",
     "data.csv:4: t = 0.1 does not increase (the row before has t = 0.2)"),
    ("t,x\n0,1\n0.2,2\n0.2,3\n",
     "data.csv:4: t = 0.2 does not increase (the row before has t = 0.2)"),
    ("t,x\n0,1\n0.2,abc\n", "data.csv:3: column x: 'abc' is not a finite number"),
    ("t,x\n0,1\n0.2,nan\n", "data.csv:3: column x: 'nan' is not a finite number"),
    ("t,x\n0,1\n0.2,2,3\n", "data.csv:3: 3 values, but the header names 2 columns"),
    ("time,x\n0,1\n0.2,2\n", ("data.csv:1: the header must name a column t and at least one "
                             "more, each once, got time, x")),
    ("t,x\n0,1\n", "data.csv has 1 rows of values; at least 2 are needed"),
    ("", "data.csv is empty"),
])
def test_a_malformed_table_names_its_line(tmp_path, text, message):
    path = tmp_path / "data.csv"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        FromFile(path)
    assert (info.value.param, info.value.message) == ("file", message)


def test_an_unknown_column_is_named(table):
    with pytest.raises(ParameterError) as info:
        FromFile(table, columns="x, z")
    assert info.value.message == "data.csv has no column 'z'"
    assert info.value.hint == "its columns: x, y"


DIAGRAM = """\
simulation: {t_final: 2.0, dt: 0.01}
blocks:
  src: {type: FromFile, file: data.csv, interpolation: linear}
  i: {type: Integrator, x0: [0, 0]}
wires:
  - src -> i
"""


def test_a_malformed_table_is_exit_2_naming_its_line(tmp_path, monkeypatch):
    (tmp_path / "data.csv").write_text("t,x,y\n0,1,2\n0.5,1,2\n0.4,1,2\n")
    (tmp_path / "diagram.yaml").write_text(DIAGRAM)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["validate", "diagram.yaml"])
    assert result.exit_code == 2
    assert "diagram.yaml:3: block 'src' (FromFile): data.csv:4: t = 0.4 does not increase" in \
        result.output


def test_a_diagram_reads_its_table_and_integrates_it(tmp_path, monkeypatch):
    (tmp_path / "data.csv").write_text(TABLE)
    (tmp_path / "diagram.yaml").write_text(DIAGRAM)
    monkeypatch.chdir(tmp_path)
    result = blocksim.load("diagram.yaml").run()
    np.testing.assert_allclose(result["src.out"][::50], [[0, 1], [1, 3], [4, 2], [2, 1], [0, 0]],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["i.out"][-1], [0.25 + 1.25 + 2.0, 1.0 + 1.25 + 1.0],
                               rtol=0, atol=1e-12)  # the trapezoids, exact for RK4




def test_the_path_is_relative_to_the_diagrams_folder(tmp_path, monkeypatch):
    folder = tmp_path / "inside"
    folder.mkdir()
    (folder / "data.csv").write_text(TABLE)
    (folder / "diagram.yaml").write_text(DIAGRAM)
    monkeypatch.chdir(tmp_path)
    block = blocksim.load(folder / "diagram.yaml").blocks["src"]
    assert block.file == (folder / "data.csv").resolve()


def test_a_path_outside_the_diagrams_folder_is_refused(tmp_path):
    folder = tmp_path / "inside"
    folder.mkdir()
    (tmp_path / "data.csv").write_text(TABLE)
    (folder / "diagram.yaml").write_text(DIAGRAM.replace("data.csv", "../data.csv"))
    with pytest.raises(DiagramError, match="file '../data.csv' is outside the folder of "
                                           "diagram.yaml"):
        blocksim.load(folder / "diagram.yaml")
