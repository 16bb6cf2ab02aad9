"""What the native compiler keeps, and what it frees: LLVM's O3 pipeline runs in a worker
process (blocksim.backends.optimizer), replaced after MODULES modules; a module evicted from
the loaded ones frees its JIT library, and a JIT is replaced after LINKS libraries, freed with
the last of them. A worker that fails or ends is a CompileError, which falls back as a link
error does. The resident memory itself is measured by benchmarks/compile_rss.py, not here."""

import gc
import sys
import weakref

import numpy as np
import pytest

pytest.importorskip("llvmlite")

import blocksim  # noqa: E402
from blocksim.backends import modules, native, optimizer  # noqa: E402
from blocksim.backends.native import Module  # noqa: E402
from conftest import LECTURE  # noqa: E402


def gain(value: float) -> str:
    return f"def run(x):\n    x[0] = x[0] * {value!r} + 1.0\n"


def library(module: Module):
    """The JIT library of a module's run(), compiled for one float array."""
    entry, = module.run.compiled.values()
    return entry.library


def test_an_evicted_modules_jit_library_is_released(tmp_path, monkeypatch):
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(modules, "_MODULES", {})
    monkeypatch.setattr(modules, "LOADED", 2)
    libraries = []
    for value in (2.0, 3.0, 5.0):
        x = np.ones(1)
        module = modules.load(gain(value))
        module.run(x)
        assert x[0] == value + 1.0
        libraries.append(weakref.ref(library(module)))
    del module
    gc.collect()
    assert [alive() is not None for alive in libraries] == [False, True, True]


def test_the_jit_is_replaced_after_links_and_its_libraries_still_run(monkeypatch):
    monkeypatch.setattr(native, "LINKS", 2)
    machine = native.machine()
    first = Module(gain(7.0))
    first.run(np.ones(1))
    jit = weakref.ref(machine.jit)
    for value in (11.0, 13.0, 17.0):
        Module(gain(value)).run(np.ones(1))
    gc.collect()
    assert jit() is None  # replaced, its Python object freed: the first library holds the JIT
    x = np.full(1, 2.0)
    first.run(x)
    assert x[0] == 15.0


def test_the_worker_is_replaced_after_modules(monkeypatch):
    monkeypatch.setattr(optimizer, "MODULES", 2)
    worker = native.machine().worker
    worker.stop()
    processes = []
    for value in (19.0, 23.0, 29.0):
        Module(gain(value)).run(np.ones(1))
        processes.append(worker.process)
    first, stopped, third = processes
    assert stopped is None and first.poll() is not None  # ended after its second module
    assert third is not first and third.poll() is None


def test_a_worker_that_ended_is_started_again():
    worker = native.machine().worker
    Module(gain(31.0)).run(np.ones(1))
    ended = worker.process
    ended.kill()
    ended.wait()
    x = np.ones(1)
    Module(gain(37.0)).run(x)
    assert x[0] == 38.0 and worker.process is not ended and worker.process.poll() is None


def test_ir_that_llvm_refuses_is_a_compile_error_and_the_worker_goes_on():
    worker = optimizer.Worker()
    try:
        with pytest.raises(optimizer.CompileError, match=r"^LLVM IR parsing error .*"
                                                         r"expected top-level entity"):
            worker.object("this is not IR")
        code = worker.object('define i64 @f() {\n  ret i64 42\n}\n')
        assert code[:4] == b"\x7fELF" and b"f" in code
    finally:
        worker.stop()
    assert worker.process is None


@pytest.fixture
def dying(tmp_path, monkeypatch):
    """A worker that exits at once with status 3, the plain install (no numba), an empty
    cache."""
    from blocksim.backends import engine
    native.machine().worker.stop()
    monkeypatch.setattr(optimizer, "_START", "import sys; sys.exit(3)")
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setenv("BLOCKSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(modules, "_MODULES", {})
    ticks = iter(range(10 ** 9))
    monkeypatch.setattr(engine, "clock", lambda: next(ticks) * 1e-3)  # auto compiles
    yield tmp_path
    native.machine().worker.stop()


def test_a_worker_that_dies_is_a_compile_error_that_falls_back_to_numpy(dying):
    from blocksim.backends.engine import EngineWarning
    with pytest.raises(optimizer.CompileError, match=r"^the compiler's process ended \(exit "
                                                     r"status 3\)$"):
        Module(gain(41.0)).run(np.ones(1))
    task = LECTURE / "task_space_control.yaml"
    with pytest.warns(EngineWarning, match=r"\(CompileError: the compiler's process ended "
                                           r"\(exit status 3\)\) and numba is not installed; "
                                           r"the numpy engine runs it$"):
        result = blocksim.load(task).run(t_final=0.5)
    assert result.engine == "numpy" and "CompileError" in result.fallback
    alone = blocksim.load(task).run(t_final=0.5, engine="numpy")
    np.testing.assert_array_equal(result["jinv.qdot"], alone["jinv.qdot"])
