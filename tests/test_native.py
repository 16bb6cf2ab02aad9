"""The native compiler (blocksim.backends.native, .subset, .lowering) against CPython running the
same source: the subset is Python, so Python is the reference for every operator and
statement; then the fused engine's own modules, and what falls back to numba."""

import math
import re
import sys

import numpy as np
import pytest

pytest.importorskip("llvmlite")

import blocksim  # noqa: E402
from blocksim.backends import cache, modules, native  # noqa: E402
from blocksim.backends.subset import Unsupported  # noqa: E402
from blocksim.backends.native import Module  # noqa: E402
from conftest import LECTURE, ROOT  # noqa: E402

ARITHMETIC = '''
import math
import sys
import numpy as np

def run(a, b, n, out):
    out[0] = a // b
    out[1] = a % b
    out[2] = n // 3
    out[3] = n % 3
    out[4] = n // -3
    out[5] = n % -3
    out[6] = min(a, b, 0.5)
    out[7] = max(n, 2)
    out[8] = abs(a) + abs(n)
    out[9] = a ** 2 + b ** 0.5 if b > 0 else -1.0
    out[10] = math.atan2(a, b) + math.hypot(a, b) + math.tanh(a) + math.sqrt(abs(b))
    out[11] = float(n) / 7 + int(b)
    out[12] = 1.0 if 0 < n <= 5 else 2.0
    out[13] = -a + +b - -n
    out[14] = math.floor(b) + math.ceil(-b)
    out[15] = (n & 6) + (n | 1) + (n ^ 3)
    out[16] = math.pi * (not a > b) + math.isfinite(a / b) + 2 * math.isnan(a - a)
'''

FLOW = '''
import numpy as np

C = np.array([[1.0, 2.0], [3.0, 4.0]])
K = 3

def helper(x, i):
    if i % 2 == 0:
        return x[i] * C[1, 0]
    return -x[i]

def run(x, flags, counts, out):
    total = 0.0
    hits = 0
    for i in range(x.shape[0] - 1, -1, -1):
        if x[i] < 0.0:
            continue
        if x[i] > 10.0:
            break
        total += helper(x, i)
        hits = hits + 1
    scratch = np.zeros((K, 2))
    for k in range(K):
        scratch[k, 1] = k * total
    flags[0] = total > 0 and hits > 2
    flags[1] = total < 0 or x[0] / (x[1] - x[1]) > 0
    flags[2] = flags.any()
    counts[0] = hits
    counts[1] = len(x) + C.shape[1]
    out[0] = total
    out[1] = scratch[2, 1] + scratch[0, 0] + C[-1, -1]
'''


def python(source: str):
    namespace: dict = {}
    exec(compile(source, "<subset>", "exec"), namespace)  # the reference: CPython itself
    return namespace


@pytest.mark.parametrize("a, b, n", [(7.5, 2.0, 7), (-7.5, 2.0, -7), (7.5, -2.25, 11),
                                     (-0.3, -4.0, 0), (0.1, 0.01, 5), (1e150, 1e-300, -1)])
def test_operators_and_functions_compute_what_python_computes(a, b, n):
    compiled, reference = np.zeros(17), np.zeros(17)
    Module(ARITHMETIC).run(a, b, n, compiled)
    python(ARITHMETIC)["run"](a, b, n, reference)
    np.testing.assert_array_equal(compiled, reference)  # a ** 2: C's pow, as CPython's


@pytest.mark.parametrize("x", [[1.0, 2.0, 3.0, 4.0, 5.0], [1.0, -2.0, 30.0, 4.0, 5.0],
                               [-1.0, -2.0], [0.0, 2.0, 1.0]])
def test_loops_branches_calls_and_arrays_behave_as_in_python(x):
    results = []
    for run in (Module(FLOW).run, python(FLOW)["run"]):
        flags, counts, out = np.zeros(3, dtype=bool), np.zeros(2, dtype=np.int64), np.zeros(2)
        with np.errstate(all="ignore"):
            run(np.array(x), flags, counts, out)
        results.append((flags, counts, out))
    for compiled, reference in zip(*results):
        np.testing.assert_array_equal(compiled, reference)


def test_a_variable_given_an_int_and_a_float_is_a_float():
    source = "def run(out):\n    v = 1\n    for i in range(3):\n        v = v / 2\n    out[0] = v\n"
    out = np.zeros(1)
    Module(source).run(out)
    assert out[0] == 0.125


def test_where_cpython_raises_the_native_build_gives_numpys_values():
    """x / 0, 0 / 0, x % 0, x // 0, n / 0, n // 0, n % 0, math.log(-x), math.sqrt(-x), an exp
    that overflows: where CPython raises, numpy's scalars' values (numba's error model), on
    the plain install too (x // 0 was NaN, where numpy and numba give x / 0)."""
    source = ("import math\n\ndef run(x, n, out, k):\n"
              "    out[0] = x[0] / x[1]\n    out[1] = -x[0] / x[1]\n    out[2] = x[1] / x[1]\n"
              "    out[3] = math.log(-x[0])\n    out[4] = math.sqrt(-x[0])\n"
              "    out[5] = math.exp(1000.0 * x[0])\n    out[6] = x[0] % x[1]\n"
              "    out[7] = n / (n - n)\n    k[0] = n // (n - n)\n    k[1] = n % (n - n)\n"
              "    out[8] = x[0] // x[1]\n    out[9] = -x[0] // x[1]\n    out[10] = x[1] // x[1]\n")
    out, k = np.zeros(11), np.zeros(2, dtype=np.int64)
    Module(source).run(np.array([1.5, 0.0]), 3, out, k)
    x, zero, n = np.float64(1.5), np.float64(0.0), np.int64(3)
    with np.errstate(all="ignore"):
        want = [x / zero, -x / zero, zero / zero, np.log(-x), np.sqrt(-x), np.exp(1000.0 * x),
                x % zero, n / (n - n), x // zero, -x // zero, zero // zero]
        whole = [n // (n - n), n % (n - n)]
    np.testing.assert_array_equal(out, want)
    np.testing.assert_array_equal(k, whole)


@pytest.mark.parametrize("source, message", [
    ("def run(x):\n    while x[0] > 0:\n        x[0] -= 1\n", "While in run()"),
    ("def run(x):\n    x[0] = x[1:].sum()\n", "Slice in run()"),
    ("def run(x):\n    for i in range(3):\n        pass\n    else:\n        x[0] = 1\n",
     "For in run()"),
    ("X = [1, 2]\n\ndef run(x):\n    pass\n", "the constant X"),
    ("X = np.array(['a'])\n\ndef run(x):\n    pass\n", "the constant X"),
    ("X = f(2)\n\ndef run(x):\n    pass\n", "the constant X"),
])
def test_what_the_subset_has_not_is_refused_by_name(source, message):
    with pytest.raises(Unsupported) as caught:
        Module(source).run(np.zeros(3))
    assert str(caught.value) == message


def test_a_function_it_cannot_lower_is_numbas_and_runs_the_same(tmp_path, monkeypatch):
    """A call the lowering has not (np.sum) falls back to numba's module, whole."""
    pytest.importorskip("numba")
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    source = ("import numpy as np\nfrom numba import njit\n\n@njit(cache=True)\n"
              "def run(x, out):\n    out[0] = np.sum(x)\n")
    out = np.zeros(1)
    module = modules.load(source)
    module.run(np.arange(4.0), out)
    from numba.core.registry import CPUDispatcher
    compiled, = module.run.compiled.values()
    assert isinstance(module, Module) and isinstance(compiled, CPUDispatcher) and out[0] == 6.0


def test_blocksim_compiler_chooses_numba_or_refuses_an_unknown_one(monkeypatch):
    from blocksim.errors import DiagramError
    monkeypatch.setenv("BLOCKSIM_COMPILER", "numba")
    assert modules.compiler() == "numba"
    monkeypatch.setenv("BLOCKSIM_COMPILER", "gcc")
    with pytest.raises(DiagramError, match="unknown compiler BLOCKSIM_COMPILER='gcc'"):
        modules.compiler()


TASK = LECTURE / "task_space_control.yaml"
BUILDS = [(TASK, {"gamma.gain": np.linspace(1.0, 20.0, 8)}),            # four lanes, libmvec
          (ROOT / "diagrams" / "discrete" / "joint_space_zoh.yaml", {}),    # hits, held outputs
          (ROOT / "diagrams" / "dynamics" / "computed_torque.yaml", {})]    # M, C, g: Cholesky


@pytest.mark.parametrize("path, sweep", BUILDS, ids=["lanes", "hits", "dynamics"])
def test_the_native_and_numba_builds_compute_the_same_bits(tmp_path, monkeypatch, path, sweep):
    """The same generated module, both compilers: IEEE arithmetic without contraction into
    fused multiply-adds, the same libm and libmvec, so the same traces to the bit."""
    pytest.importorskip("numba")
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    runs = []
    for compiler in ("native", "numba"):
        monkeypatch.setenv("BLOCKSIM_COMPILER", compiler)
        monkeypatch.setattr(modules, "_MODULES", {})
        runs.append(blocksim.load(path).run(set=sweep or None, engine="fused", t_final=0.3))
    by_native, by_numba = runs
    assert by_native.engine == by_numba.engine == "fused"
    for name in by_native.names:
        np.testing.assert_array_equal(by_native[name], by_numba[name], err_msg=name)


def test_a_new_process_loads_the_machine_code_kept_on_disk(tmp_path, monkeypatch):
    """Compiled once into the cache folder; loaded from it after (compiling would fail); a
    file whose checksum does not match is compiled again."""
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    first = blocksim.load(TASK).run(engine="fused", t_final=0.2)
    kept, = tmp_path.glob("native_*.o")
    monkeypatch.setattr(modules, "_MODULES", {})  # a new process, as far as the modules go
    monkeypatch.setattr(native.Machine, "compile", lambda self, module: pytest.fail("compiled"))
    assert modules.status(first.diagram._programs[next(iter(first.diagram._programs))]
                          .source) == "cached"
    again = blocksim.load(TASK).run(engine="fused", t_final=0.2)
    np.testing.assert_array_equal(again["jinv.qdot"], first["jinv.qdot"])
    monkeypatch.undo()
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    kept.write_bytes(kept.read_bytes()[:-100])  # damaged
    third = blocksim.load(TASK).run(engine="fused", t_final=0.2)
    np.testing.assert_array_equal(third["jinv.qdot"], first["jinv.qdot"])
    assert len(kept.read_bytes()) > 100 and native.checked(kept.read_bytes())


def test_without_numba_the_fused_engine_runs_on_llvmlite_alone(tmp_path, monkeypatch):
    """llvmlite is the dependency; numba, the `fast` extra, is not needed to compile."""
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    swept = blocksim.load(TASK).run(set={"gamma.gain": np.linspace(1.0, 20.0, 8)},
                                    engine="fused", t_final=0.2)
    alone = blocksim.load(TASK).run(set={"gamma.gain": 20.0}, engine="numpy", t_final=0.2)
    assert swept.engine == "fused"
    np.testing.assert_allclose(swept["jinv.qdot"][:, -1], alone["jinv.qdot"], rtol=0, atol=1e-12)


# --- failures that fall back, never crash ----------------------------------------------------

def _missing_malloc(monkeypatch):
    """The lowering made to call a symbol found nowhere (run() allocates with np.empty)."""
    from blocksim.backends.lowering import Lowering
    declare = Lowering.declare
    monkeypatch.setattr(Lowering, "declare", lambda self, name, *types: declare(
        self, "blocksim_missing_malloc" if name == "malloc" else name, *types))


def test_a_symbol_the_jit_cannot_resolve_is_a_link_error_not_a_crash(tmp_path, monkeypatch):
    _missing_malloc(monkeypatch)
    source = "import numpy as np\n\ndef run(x):\n    y = np.empty(3)\n    y[0] = 1.0\n" \
             "    x[0] = y[0]\n"
    with pytest.raises(native.LinkError, match=r"^the machine code of run\(\) calls "
                                               r"blocksim_missing_malloc, found in no library$"):
        Module(source, cache=tmp_path).run(np.zeros(1))


@pytest.fixture
def plain(tmp_path, monkeypatch):
    """The plain install (no numba), an empty cache, and a numpy engine slow enough that auto
    compiles (its clock: a millisecond a derivative)."""
    from blocksim.backends import engine
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(modules, "_MODULES", {})
    ticks = iter(range(10 ** 9))
    monkeypatch.setattr(engine, "clock", lambda: next(ticks) * 1e-3)
    return tmp_path


def test_a_module_that_does_not_link_runs_on_numpy_with_a_notice(plain, monkeypatch):
    from blocksim.backends.engine import EngineWarning
    _missing_malloc(monkeypatch)
    with pytest.warns(EngineWarning, match=r"^the fused engine cannot compile this diagram: the "
                                           r"native compiler cannot compile this diagram "
                                           r"\(LinkError: .*\) and numba is not installed; the "
                                           r"numpy engine runs it$"):
        result = blocksim.load(TASK).run(t_final=1.0)
    alone = blocksim.load(TASK).run(t_final=1.0, engine="numpy")
    assert result.engine == "numpy" and "LinkError" in result.fallback
    np.testing.assert_array_equal(result["jinv.qdot"], alone["jinv.qdot"])
    assert alone.fallback is None and alone.info()["fallback"] is None


def test_the_command_line_says_the_fallback_or_exits_2_under_engine_fused(plain, monkeypatch):
    import json

    from click.testing import CliRunner

    from blocksim.cli import main
    _missing_malloc(monkeypatch)
    runner = CliRunner()
    ran = runner.invoke(main, ["run", str(TASK), "-o", str(plain / "auto"), "--no-plots",
                               "--t-final", "1"])
    assert ran.exit_code == 0, ran.output
    warned, = [line for line in ran.stderr.splitlines() if line.startswith("warning:")]
    assert "LinkError" in warned and warned.endswith("; the numpy engine runs it")
    info = json.loads((plain / "auto" / "run.json").read_text())
    assert info["engine"] == "numpy" and "LinkError" in info["fallback"]
    refused = runner.invoke(main, ["run", str(TASK), "-o", str(plain / "fused"), "--no-plots",
                                   "--t-final", "1", "--engine", "fused"])
    assert refused.exit_code == 2
    assert re.search(r"^error: the native compiler cannot compile this diagram \(LinkError: the "
                     r"machine code of run\(\) calls blocksim_missing_malloc, found in no "
                     r"library\) and numba is not installed; "
                     r"pip install 'blocksim\[fast\]', or run it with --engine numpy$",
                     refused.stderr, re.M), refused.stderr
    assert "Traceback" not in refused.output


def test_outside_the_subset_without_numba_auto_runs_numpy_and_fused_exits_2(plain,
                                                                           monkeypatch):
    """A generated module the subset has not (made so here): the numpy engine with a notice,
    or the clear error under engine "fused"."""
    from blocksim.backends import fused
    from blocksim.backends.engine import EngineWarning
    from blocksim.errors import DiagramError
    generate = fused.Program._generate
    monkeypatch.setattr(fused.Program, "_generate", lambda self, cut: (
        lambda made: (made[0].replace("    ok = True", "    ok = not ~True", 1), *made[1:]))(
        generate(self, cut)))
    with pytest.warns(EngineWarning, match=r"\(Unsupported: ~True: ~ of a b1 \(of ints only\)\) "
                                           r"and numba is not installed; the numpy engine runs it"):
        assert blocksim.load(TASK).run(t_final=1.0).engine == "numpy"
    with pytest.raises(DiagramError, match=r"^the native compiler cannot compile this diagram"):
        blocksim.load(TASK).run(t_final=1.0, engine="fused")


def test_a_run_that_goes_out_of_bounds_in_compiled_code_is_an_index_error():
    source = "def run(x, i, out):\n    out[0] = x[i]\n    x[i] = 2.0\n"
    x, out = np.arange(3.0), np.zeros(1)
    for i, value in ((-1, 2.0), (-3, 0.0), (2, 2.0)):
        Module(source).run(x.copy(), i, out)
        assert out[0] == value
    for i in (3, -4, 2 ** 40):
        kept = x.copy()
        with pytest.raises(IndexError, match="index out of bounds in compiled code"):
            Module(source).run(kept, i, out)
        np.testing.assert_array_equal(kept, x)  # nothing written out of its place
    with pytest.raises(ValueError, match="negative dimensions in compiled code"):
        Module("import numpy as np\n\ndef run(n):\n    y = np.zeros(n)\n").run(-2)


def test_a_read_out_of_bounds_that_decides_a_branch_is_still_an_index_error():
    """The scratch element (the caller's word after the status word) holds a defined value,
    so the branch it decides is no grounds for LLVM to assume the read in bounds."""
    source = ("def run(x, i, out):\n    if x[i] > 0.0:\n        out[0] = 1.0\n"
              "    else:\n        out[0] = 2.0\n    out[1] = x[i] * 0.0 + 3.0\n")
    out = np.zeros(2)
    Module(source).run(np.array([1.0, -1.0]), 1, out)
    np.testing.assert_array_equal(out, [2.0, 3.0])
    for i in (2, -3):
        with pytest.raises(IndexError, match="index out of bounds in compiled code"):
            Module(source).run(np.array([1.0, -1.0]), i, out)


def test_a_compiler_switch_in_one_process_loads_each_compilers_module(tmp_path, monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    source = "import numpy as np\nfrom numba import njit\n\n@njit\ndef run(x):\n    x[0] = 1.0\n"
    monkeypatch.setenv("BLOCKSIM_COMPILER", "native")
    assert isinstance(modules.load(source), Module) and modules.status(source) == "loaded"
    monkeypatch.setenv("BLOCKSIM_COMPILER", "numba")
    assert modules.status(source) == "new"
    assert not isinstance(modules.load(source), Module) and modules.status(source) == "loaded"


def test_modules_no_longer_used_are_freed_least_recently_used_first(tmp_path, monkeypatch):
    import gc
    import weakref
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    monkeypatch.setattr(modules, "LOADED", 2)
    sources = [f"def run(x):\n    x[0] = {gain!r}\n" for gain in (1.0, 2.0, 3.0)]
    kept = []
    for source in sources[:2]:
        module = modules.load(source)
        module.run(np.zeros(1))
        kept.append(weakref.ref(module))
    modules.load(sources[0])  # used again: the second is now the least recent
    modules.load(sources[2])
    del module
    gc.collect()
    assert kept[0]() is not None and kept[1]() is None
    assert [modules.status(s) for s in sources] == ["loaded", "cached", "loaded"]


def test_the_cache_is_pruned_by_age_then_size_least_recently_used_first(tmp_path):
    import os
    now = 1e9
    ages = {"native_a.o": 40, "native_b.o": 5, "native_c.o": 3, "blocksim_fused_d.py": 1,
            "native_e.o": 0}  # days since last use
    for name, days in ages.items():
        (tmp_path / name).write_bytes(b"x" * 1000)
        os.utime(tmp_path / name, (now - days * 86400,) * 2)
    (tmp_path / "other.txt").write_text("not ours")
    removed = cache.prune(tmp_path, max_bytes=3000, max_age=30 * 86400, now=now)
    assert [p.name for p in removed] == ["native_a.o", "native_b.o"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "blocksim_fused_d.py", "native_c.o", "native_e.o", "other.txt"]


def test_blocksim_cache_info_and_clear(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from blocksim.cli import main
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    Module("def run(x):\n    x[0] = 1.0\n", cache=tmp_path).run(np.zeros(1))
    size = sum(p.stat().st_size for p in tmp_path.glob("native_*.o"))
    shown = CliRunner().invoke(main, ["cache", "info"])
    assert shown.exit_code == 0
    assert shown.output.splitlines() == [
        f"cache: {tmp_path}", f"  native machine code: 1 files, {size / 2 ** 20:.1f} MB",
        "  numba modules: 0 files, 0.0 MB",
        "  limits: 256 MB, 30 days unused (least recently used removed first)"]
    cleared = CliRunner().invoke(main, ["cache", "clear"])
    assert cleared.output == f"cache: {tmp_path}: 1 files removed\n"
    assert not any(tmp_path.iterdir())
