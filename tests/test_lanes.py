"""Four variants a stage call (blocksim.backends.lanes) and the sweep's threads: the rewrite
of a stage exactly, libmvec's sin and cos against libm's, and sweeps by lanes and threads
equal to their variants' single runs."""

import importlib.util
import math

import numpy as np
import pytest

import blocksim
from blocksim.backends import lanes, threads
from conftest import LECTURE

vector = pytest.mark.skipif(not lanes.available(), reason="no AVX2 or no libmvec here")
needs_numba = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                 reason="numba is not installed")

TASK = LECTURE / "task_space_control.yaml"
STAGE = ["    v0 = x[j, 0]",
         "    v1 = math.sin(v0 + P[0])",
         "    v2 = math.sin(v0) * math.cos(v0)",
         "    ok = ok & (not (abs(v1) > Q[j, 1]))",
         "    s[j, q, 0] = v1",
         "    v3 = P[1]",
         "    v4 = math.cos(v3)",
         "    s[j, q, 1] = v4",
         "    if log:",
         "        L[j, i, 0] = v2"]


def test_a_stage_widened_for_four_lanes():
    assert lanes.widen(STAGE, "x.shape[0] - 1") == [
        "    j_0 = min(j + 0, x.shape[0] - 1)", "    j_1 = min(j + 1, x.shape[0] - 1)",
        "    j_2 = min(j + 2, x.shape[0] - 1)", "    j_3 = min(j + 3, x.shape[0] - 1)",
        *(f"    v0_{n} = x[j_{n}, 0]" for n in range(4)),
        "    v1_0, v1_1, v1_2, v1_3 = sin4(v0_0 + P[0], v0_1 + P[0], v0_2 + P[0], v0_3 + P[0])",
        *(f"    v2_{n} = math.sin(v0_{n}) * math.cos(v0_{n})" for n in range(4)),
        *(f"    ok = ok & (not (abs(v1_{n}) > Q[j_{n}, 1]))" for n in range(4)),
        *(f"    s[j_{n}, q, 0] = v1_{n}" for n in range(4)),
        "    v3 = P[1]",                          # the same in every lane: once
        "    v4 = math.cos(v3)",
        *(f"    s[j_{n}, q, 1] = v4" for n in range(4)),
        "    if log:",
        *(f"        L[j_{n}, i, 0] = v2_{n}" for n in range(4))]


def test_lanes_pay_only_for_trigonometry_and_never_across_a_branch_on_a_lane(monkeypatch):
    monkeypatch.setattr(lanes, "available", lambda: True)
    assert lanes.pays(STAGE)
    assert not lanes.pays([line for line in STAGE if "math." not in line])
    assert not lanes.pays(STAGE + ["    if v1 > 0.0:", "        s[j, q, 1] = v1"])
    monkeypatch.setattr(lanes, "available", lambda: False)
    assert not lanes.pays(STAGE)


SIN4_COS4 = ("from blocksim.backends.lanes import sin4, cos4\n\n"
             "def both(a, out):\n"
             "    for j in range(0, a.shape[0], 4):\n"
             "        s0, s1, s2, s3 = sin4(a[j], a[j + 1], a[j + 2], a[j + 3])\n"
             "        c0, c1, c2, c3 = cos4(a[j], a[j + 1], a[j + 2], a[j + 3])\n"
             + "".join(f"        out[0, j + {i}] = s{i}\n        out[1, j + {i}] = c{i}\n"
                       for i in range(4)))


@vector
@pytest.mark.parametrize("compiler", ["native", pytest.param("numba", marks=needs_numba)])
def test_libmvec_sin_and_cos_within_four_units_in_the_last_place(compiler):
    """sin4 and cos4, as each compiler builds them, against libm's sin and cos (CPython's
    math), NaN for an infinity."""
    if compiler == "native":
        from blocksim.backends.native import Module
        both = Module(SIN4_COS4).both
    else:
        import numba
        namespace = {}
        exec(SIN4_COS4, namespace)
        both = numba.njit(namespace["both"])
    a = np.concatenate([np.random.default_rng(3).uniform(-10, 10, 4000),
                        [0.0, -0.0, math.pi, 1e5, -1e7, 1e-300, 1e300, math.inf]])
    got = np.empty((2, a.size))
    both(a, got)
    expected = [np.array([f(v) if math.isfinite(v) else math.nan for v in a])
                for f in (math.sin, math.cos)]
    for values, want in zip(got, expected):
        finite = np.isfinite(want)
        assert np.isnan(values[~finite]).all()
        ulps = np.abs(values[finite] - want[finite]) / np.spacing(np.abs(want[finite]))
        assert ulps.max() <= 4


@vector
@pytest.mark.parametrize("variants", [5, 18, 35])
def test_a_sweep_by_lanes_equals_each_variant_run_alone(variants):
    """Groups of four, the last one short (its lanes repeat the last variant), in parts on
    threads: each variant as its own single run (libm's sin there) to 1e-12."""
    diagram = blocksim.load(TASK)
    gains = np.linspace(1.0, 20.0, variants)
    swept = diagram.run(set={"gamma.gain": gains}, engine="fused", t_final=0.5)
    program, = swept.diagram._programs.values()
    assert program.width == lanes.WIDTH and "sin4(" in program.source
    for j in (0, variants // 2, variants - 1):
        alone = diagram.run(set={"gamma.gain": gains[j]}, engine="fused", t_final=0.5)
        for name in alone.names:
            scale = max(1.0, float(np.abs(alone[name]).max()))
            np.testing.assert_allclose(swept[name][:, j], alone[name], rtol=0,
                                       atol=1e-12 * scale, err_msg=name)


def test_the_variants_parts_are_whole_blocks_one_a_thread(monkeypatch):
    swept = blocksim.load(TASK).run(set={"gamma.gain": np.linspace(1, 2, 1000)},
                                    engine="fused", t_final=0.01)
    program, = swept.diagram._programs.values()
    monkeypatch.setattr(threads, "count", lambda: 3)
    assert threads.parts(program.variants) == [(0, 336), (336, 672), (672, 1000)]
    monkeypatch.setattr(threads, "count", lambda: 1)
    assert threads.parts(program.variants) == [(0, 1000)]


def test_a_sweep_on_three_threads_equals_it_on_one_to_the_bit(monkeypatch):
    diagram = blocksim.load(TASK)
    sweep = {"gamma.gain": np.linspace(1.0, 20.0, 70)}  # five blocks of 16, the last short
    runs = []
    for count in (1, 3):
        monkeypatch.setattr(threads, "count", lambda count=count: count)
        runs.append(diagram.run(set=sweep, engine="fused", t_final=0.5))
    for name in runs[0].names:
        np.testing.assert_array_equal(runs[1][name], runs[0][name], err_msg=name)


@vector
@pytest.mark.parametrize("compiler", ["native", pytest.param("numba", marks=needs_numba)])
def test_a_module_of_four_lanes_compiles_with_the_slp_vectorizer(tmp_path, monkeypatch,
                                                                  compiler):
    """Its lanes' arithmetic in packed AVX instructions (four doubles in a ymm register), by
    either compiler; numba's global setting as it was, after."""
    from blocksim.backends import modules, native
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))  # compiled here, not loaded
    monkeypatch.setenv("BLOCKSIM_COMPILER", compiler)
    monkeypatch.setattr(modules, "_MODULES", {})
    config = importlib.import_module("numba.core.config") if compiler == "numba" else None
    was = config and config.SLP_VECTORIZE
    swept = blocksim.load(TASK).run(set={"gamma.gain": np.linspace(1.0, 20.0, 8)},
                                    engine="fused", t_final=0.01)
    program, = swept.diagram._programs.values()
    run = modules.load(program.source).run
    if compiler == "native":
        signature, = run.compiled
        assembly = native.machine().assembly(run._lower(signature, "probe"))
    else:
        assembly = run.inspect_asm(run.signatures[0])
    packed = [line for line in assembly.splitlines() if "ymm" in line
              and any(f"{op}pd" in line for op in ("vmul", "vadd", "vsub", "vdiv"))]
    assert packed and (config is None or config.SLP_VECTORIZE == was)
