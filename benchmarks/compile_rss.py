"""The resident memory of one process over 1000 edits, as a long `blocksim serve` session
makes them: each edit a diagram with another Function block's expression, so another
generated module, compiled by the fused engine (BLOCKSIM_COMPILER, native by
default) and run. Prints the RSS every 100 edits, and its growth per edit over the last 500;
and the most the native compiler's worker process took (blocksim.backends.optimizer, which is
replaced after 100 modules), read after each edit.

    PYTHONPATH=. python benchmarks/compile_rss.py [EDITS]

A fresh cache folder of its own (BLOCKSIM_CACHE) is used and removed after, so that every
edit compiles.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time


def rss_mb(process: str = "self") -> float:
    """A process's resident set, from /proc (Linux); 0 for one that has ended."""
    try:
        with open(f"/proc/{process}/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except FileNotFoundError:
        return 0.0


def worker_mb() -> float:
    """The native compiler's worker's resident set (0 where none runs)."""
    from blocksim.backends import modules
    if not modules.native():
        return 0.0
    from blocksim.backends.native import machine
    process = machine().worker.process
    return rss_mb(str(process.pid)) if process else 0.0


def diagram(edit: int) -> dict:
    """x' = -x + 0.001 (a sum of sin(x) and cos(x), one term for each bit of `edit`): each
    edit's module its own (a literal number would be a parameter of one module)."""
    terms = " + ".join("sin(a)" if edit >> bit & 1 else "cos(a)" for bit in range(10))
    return {"blocks": {"x": {"type": "Integrator", "x0": [1.0]},
                       "f": {"type": "Function", "inputs": ["a"],
                             "expr": f"-a + 0.001 * ({terms})"}},
            "wires": ["x -> f.a", "f -> x"],
            "simulation": {"t_final": 0.01, "dt": 0.001, "solver": "rk4"}}


def main(edits: int = 1000) -> None:
    with tempfile.TemporaryDirectory() as cache:
        os.environ["BLOCKSIM_CACHE"] = cache
        import blocksim
        from blocksim.backends import modules
        samples, worker, started = {}, 0.0, time.perf_counter()
        for edit in range(edits + 1):
            model = blocksim.load(diagram(edit))
            result = model.run(engine="fused")
            assert result.engine == "fused"
            worker = max(worker, worker_mb())
            if edit % 100 == 0:
                reference = model.run(engine="numpy")["x.out"]
                assert abs(result["x.out"] - reference).max() < 1e-12
                samples[edit] = rss_mb()
                print(f"edit {edit:5d}: RSS {samples[edit]:7.1f} MB, the worker at most "
                      f"{worker:6.1f} MB ({time.perf_counter() - started:6.1f} s)", flush=True)
        half = edits // 2 // 100 * 100
        growth = (samples[edits // 100 * 100] - samples[half]) / (edits // 100 * 100 - half)
        print(f"{modules.used()} compiler: {samples[0]:.1f} MB after the first edit, "
              f"{samples[edits // 100 * 100]:.1f} MB after {edits}; "
              f"{growth * 1024:.1f} kB per edit over the last {edits // 100 * 100 - half}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
