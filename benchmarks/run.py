"""blocksim against hand-written RK4 loops, interleaved in one process: times, ratios, memory.

    .venv/bin/python benchmarks/run.py [--rounds 5]

Each round runs every case once, in turn, so a busy machine slows all of them alike; the
figures are medians over the rounds. The cases: the lecture's task-space and joint-space
diagrams (every wire logged) against benchmarks/reference.py's numpy and scalar loops of the
same equations; rk45 on the task-space diagram against its closed form; a sweep of 1000
gains of the task-space diagram in one batched run (the signals its metrics need), each
variant checked against its own single run; `blocksim run --no-plots` as a command,
against the same run in process, and `blocksim run` with its plots against it. Peak memory
is traced (tracemalloc) in a separate pass.
With numba installed (`blocksim[fast]`), the same runs and the sweep in the fused mode too
(the sweep on every core and on one), and the fused command's start-up, compiling afresh
and with numba's cache.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blocksim  # noqa: E402
import reference  # noqa: E402

DIAGRAMS = HERE.parent / "diagrams" / "lecture38"
TASK, JOINT = DIAGRAMS / "task_space_control.yaml", DIAGRAMS / "joint_space_control.yaml"
VARIANTS = 1000
SWEPT = ["error.out", "jinv.qdot"]  # what `blocksim sweep` keeps for its metrics


def task_space_law(result):
    """Largest deviation of the task error from mu_tilde(0) e^(-Gamma t), Gamma = 5."""
    t = result.t
    angles = np.cumsum(result["robot.q"], axis=-1)
    mu = np.stack([np.cos(angles) @ reference.LINKS, np.sin(angles) @ reference.LINKS], -1)
    w = 2 * np.pi / 5
    mu_d = np.stack([1.0 + 0.3 * np.cos(w * t), 0.5 + 0.3 * np.sin(w * t)], -1)
    return float(np.abs(mu_d - mu - (mu_d[0] - mu[0]) * np.exp(-5.0 * t)[:, None]).max())


def one_core(run):
    """`run` with numba's parallel loops on one thread."""
    import numba

    def on_one():
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return run()
        finally:
            numba.set_num_threads(threads)
    return on_one


def fused_cases(task, joint, gains) -> dict:
    try:
        import numba  # noqa: F401
    except ImportError:
        return {}
    sweep = lambda: task.run(set={"gamma.gain": gains}, signals=SWEPT, fused=True)  # noqa: E731
    return {"task fused": lambda: task.run(fused=True),
            "joint fused": lambda: joint.run(fused=True),
            "task sweep 1000 fused": sweep,
            "  the same on 1 core": one_core(sweep)}


def cases():
    """name -> function running the case once and returning what it computed."""
    task, joint = blocksim.load(TASK), blocksim.load(JOINT)
    gains = np.linspace(1.0, 20.0, VARIANTS)
    return {**{
        "task numpy loop": reference.task_space_numpy,
        "task scalar loop": reference.task_space_scalar,
        "task blocksim": task.run,
        "task blocksim rk45": lambda: task.run(solver="rk45"),
        "task sweep 1000": lambda: task.run(set={"gamma.gain": gains}, signals=SWEPT),
        "joint numpy loop": reference.joint_space_numpy,
        "joint scalar loop": reference.joint_space_scalar,
        "joint blocksim": joint.run,
    }, **fused_cases(task, joint, gains)}


def command_time(*flags, env=None, plots=False) -> float:
    """Wall time of `blocksim run DIAGRAM --no-plots [flags]` (or with its plots) as a command."""
    command = [str(Path(sys.executable).with_name("blocksim")), "run", str(TASK),
               *([] if plots else ["--no-plots"]), *flags]
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run(command + ["-o", out], check=True, capture_output=True,
                       env=None if env is None else {**os.environ, **env})
        return time.perf_counter() - started


def fused_start_up() -> tuple[float, float]:
    """`blocksim run --fused --no-plots` as a command: compiling afresh, and from the cache."""
    with tempfile.TemporaryDirectory() as cache:
        fresh = command_time("--fused", env={"BLOCKSIM_CACHE": cache})
        return fresh, command_time("--fused", env={"BLOCKSIM_CACHE": cache})


def command_overhead(rounds: int) -> tuple[float, float]:
    """Median wall time of `blocksim run --no-plots` as a command, and of its run in process."""
    walls, runs = [], []
    for _ in range(rounds):
        walls.append(command_time())
        started = time.perf_counter()
        blocksim.load(TASK).run()
        runs.append(time.perf_counter() - started)
    return statistics.median(walls), statistics.median(runs)


def plots_cost(rounds: int) -> tuple[float, float]:
    """Median wall times of `blocksim run` with its plots and with --no-plots, taking turns."""
    with_plots, without = [], []
    for _ in range(rounds):
        with_plots.append(command_time(plots=True))
        without.append(command_time())
    return statistics.median(with_plots), statistics.median(without)


def checks(outputs) -> list[str]:
    """That each case computed what the others did, and the accuracy targets."""
    lines = []
    for kind in ("task", "joint"):
        mine = outputs[f"{kind} blocksim"]
        for loop in ("numpy", "scalar"):
            _, logs = outputs[f"{kind} {loop} loop"]
            gap = max(float(np.abs(mine[name] - trace).max()) for name, trace in logs.items())
            lines.append(f"{kind}: blocksim and the {loop} loop agree to {gap:.1e} on every wire")
    law = task_space_law(outputs["task blocksim rk45"])
    lines.append(f"task rk45: largest error against the closed form {law:.1e} (target <= 5e-7)")
    sweep, task = outputs["task sweep 1000"], blocksim.load(TASK)
    gains = np.linspace(1.0, 20.0, VARIANTS)
    gap = 0.0
    for i in (0, VARIANTS // 2, VARIANTS - 1):
        single = task.run(set={"gamma.gain": gains[i]})
        gap = max(gap, *(float(np.abs(sweep[n][:, i] - single[n]).max()) for n in SWEPT))
    lines.append(f"task sweep: variants 0, {VARIANTS // 2}, {VARIANTS - 1} equal their own single "
                 f"runs to {gap:.1e} (target 1e-12)")
    if "task fused" in outputs:
        for kind in ("task", "joint"):
            mine, theirs = outputs[f"{kind} fused"], outputs[f"{kind} blocksim"]
            gap = max(float(np.abs(mine[n] - theirs[n]).max()) for n in theirs.names)
            lines.append(f"{kind} fused: agrees with the numpy loop to {gap:.1e} on every wire")
        gap = max(float(np.abs(outputs["task sweep 1000 fused"][n] - sweep[n]).max())
                  for n in SWEPT)
        lines.append(f"task sweep fused: agrees with the numpy sweep to {gap:.1e}")
    return lines


def peak_memory(run) -> float:
    """Peak traced allocation of one call, MB."""
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    rounds = parser.parse_args(argv).rounds
    runs = cases()
    times = {name: [] for name in runs}
    outputs = {}
    for name, run in runs.items():  # warm up: imports, caches
        outputs[name] = run()
    for _ in range(rounds):
        for name, run in runs.items():
            started = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - started)
    median = {name: statistics.median(values) for name, values in times.items()}
    memory = {name: peak_memory(run) for name, run in runs.items()}
    wall, in_process = command_overhead(rounds)
    plotted, unplotted = plots_cost(rounds)

    print(f"blocksim {blocksim.__version__}, numpy {np.__version__}, Python "
          f"{sys.version.split()[0]}: medians of {rounds} interleaved rounds")
    print(f"{'case':24} {'time':>9} {'peak MB':>9}")
    for name in runs:
        print(f"{name:24} {median[name]:8.3f}s {memory[name]:9.1f}")
    print("ratios")
    for kind in ("task", "joint"):
        mine = median[f"{kind} blocksim"]
        print(f"  {kind}: blocksim / numpy loop = {mine / median[f'{kind} numpy loop']:.2f}x "
              f"(target <= 1.0x), blocksim / scalar loop = "
              f"{mine / median[f'{kind} scalar loop']:.1f}x")
    print(f"  task rk45: {median['task blocksim rk45']:.3f} s (target <= 0.2 s)")
    print(f"  task sweep of {VARIANTS}: {median['task sweep 1000'] / median['task blocksim']:.2f}x "
          f"one run (target <= 3x)")
    print(f"  `blocksim run --no-plots`: {wall:.3f} s as a command, {in_process:.3f} s in process: "
          f"+{wall - in_process:.3f} s (target <= 0.5 s)")
    print(f"  `blocksim run` with its plots: {plotted:.2f} s, {plotted / unplotted:.2f}x its "
          f"--no-plots {unplotted:.2f} s (target <= 2x)")
    if "task fused" in median:
        for kind in ("task", "joint"):
            print(f"  {kind} fused: {median[f'{kind} fused'] / median[f'{kind} scalar loop']:.2f}x "
                  f"the scalar loop (target <= 2x), "
                  f"{median[f'{kind} fused'] / median[f'{kind} numpy loop']:.3f}x the numpy loop")
        one, fused = median["task blocksim"], median["task sweep 1000 fused"]
        print(f"  task sweep of {VARIANTS}, fused: {fused / one:.2f}x one run (target <= 3x), "
              f"{median['  the same on 1 core'] / one:.2f}x on one core; "
              f"{fused / median['task fused']:.0f}x one fused run")
        fresh, cached = fused_start_up()
        print(f"  `blocksim run --fused --no-plots`: {fresh:.2f} s compiling afresh, {cached:.2f} s "
              "with numba's cache")
    print("checks")
    for line in checks(outputs):
        print(f"  {line}")


if __name__ == "__main__":
    main()
