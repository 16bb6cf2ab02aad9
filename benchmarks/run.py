"""blocksim against hand-written RK4 loops, interleaved in one process: times, ratios, memory.

    .venv/bin/python benchmarks/run.py [--rounds 5]
    .venv/bin/python benchmarks/run.py --write-readme [FILE]

Each round runs every case once, in turn, so a busy machine slows all of them alike; the
figures are medians over the rounds. The cases: the lecture's task-space and joint-space
diagrams (every wire logged) by the default engine, the numpy engine and the fused engine,
against benchmarks/reference.py's numpy and scalar loops of the same equations; rk45 on the
task-space diagram against its closed form; a sweep of 1000 gains of the task-space diagram
in one batched run (the signals its metrics need), and a grid of 1000 (Gamma x qmax) of the
redundant 3R scheme with a Saturation on qdot, each variant checked against its own single
run; a sweep of 1000 planner radii (the planner then computed in the compiled stage); a
sweep of 1000 gains of the Puma's pose control (six joints, four lanes) against one run;
`blocksim run --no-plots` as a command, against the same run in process; and the start-up
a user meets (benchmarks/startup.py): `blocksim run` with its plots against `--no-plots`, case
A as a command in a fresh process against the Python-float loop's own process, and
`blocksim --help`. Peak memory is traced (tracemalloc) in a separate
pass. In fresh processes (each its own empty cache of compiled modules, then the same cache
again): case A, the default engine's first run of the task-space diagram; the 1000-gain
sweep by the default engine after one short warm-up run, compilation included; and
feedback loops through 10, 100 and 1000 Gains, compiled and run, against the numpy engine;
the sweep and the loops through 10 and 100 again with numba as the fused engine's compiler
(BLOCKSIM_COMPILER=numba).

The figures are written to benchmarks/results/<UTC time>.json; `--write-readme` writes the
README's Speed table from the last of them (benchmarks/speed_table.py) and measures nothing.
"""

from __future__ import annotations

import argparse
import datetime
import json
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
import speed_table  # noqa: E402
import startup  # noqa: E402

DIAGRAMS = HERE.parent / "diagrams" / "lecture38"
TASK, JOINT = DIAGRAMS / "task_space_control.yaml", DIAGRAMS / "joint_space_control.yaml"
PUMA = HERE.parent / "diagrams" / "toolbox" / "puma560_pose_control.yaml"  # 6 joints, a pose
VARIANTS = 1000
SWEPT = ["error.out", "jinv.qdot"]  # what `blocksim sweep` keeps for its metrics
LOOPS = (10, 100, 1000)             # feedback loops through this many Gains (benchmarks/loops.py)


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


def saturated_3r():
    """The lecture's redundant 3R scheme (J+) with qdot clipped to [-qmax, qmax] (issue 13)."""
    text = (DIAGRAMS / "task_space_redundant_3r.yaml").read_text()
    text = text.replace("parameters:\n", "parameters:\n  qmax: 0.8\n", 1)
    text = text.replace("  robot:   {type: RobotKinematics", "  clip:    {type: Saturation, lower: "
                        "-qmax, upper: qmax}\n  robot:   {type: RobotKinematics", 1)
    text = text.replace("  - jinv -> robot\n", "  - jinv -> clip\n  - clip -> robot\n", 1)
    path = Path(tempfile.mkdtemp()) / "saturated_3r.yaml"
    path.write_text(text)
    return blocksim.load(path)


THREE_R = {"Gamma": np.repeat(np.linspace(1.0, 40.0, 200), 5),  # --grid Gamma=1:40:200
           "qmax": np.tile(np.linspace(0.3, 1.5, 5), 200)}      # --grid qmax=0.3:1.5:5
THREE_R_SWEPT = ["error.out", "clip.out"]


def cases():
    """name -> function running the case once and returning what it computed."""
    task, joint, three = blocksim.load(TASK), blocksim.load(JOINT), saturated_3r()
    puma = blocksim.load(PUMA)
    gains, radii = np.linspace(1.0, 20.0, VARIANTS), np.linspace(0.1, 0.4, VARIANTS)
    sweep = lambda **engine: task.run(set={"gamma.gain": gains}, signals=SWEPT, **engine)  # noqa: E731
    return {
        "task numpy loop": reference.task_space_numpy,
        "task scalar loop": reference.task_space_scalar,
        "task default": task.run,
        "task numpy engine": lambda: task.run(engine="numpy"),
        "task fused engine": lambda: task.run(engine="fused"),
        "task rk45": lambda: task.run(solver="rk45"),
        "task sweep 1000": sweep,
        "task sweep 1000 numpy": lambda: sweep(engine="numpy"),
        "  fused on 1 core": one_core(lambda: sweep(engine="fused")),
        "task radius sweep 1000": lambda: task.run(set={"planner.radius": radii}, signals=SWEPT),
        "3R numpy engine": lambda: three.run(engine="numpy"),
        "3R grid 1000": lambda: three.run(set=THREE_R, signals=THREE_R_SWEPT),
        "Puma numpy engine": lambda: puma.run(engine="numpy", t_final=2.0),
        "Puma sweep 1000": lambda: puma.run(set={"Gamma": gains}, signals=["error.out"],
                                            t_final=2.0),
        "joint numpy loop": reference.joint_space_numpy,
        "joint scalar loop": reference.joint_space_scalar,
        "joint default": joint.run,
        "joint numpy engine": lambda: joint.run(engine="numpy"),
        "joint fused engine": lambda: joint.run(engine="fused"),
    }


FRESH = """
import sys, time
sys.path.insert(0, {here!r})
started = time.perf_counter()
import numpy as np
import blocksim
from loops import loop
print("import", time.perf_counter() - started)
{body}
"""
CASE_A = """
task = blocksim.load({task!r})
started = time.perf_counter()
result = task.run()
print("run", time.perf_counter() - started, result.engine)
"""
SWEEP = """
task = blocksim.load({task!r})
gains = np.linspace(1.0, 20.0, {variants})
task.run(t_final=0.1)  # the short warm-up run
started = time.perf_counter()
task.run(engine="numpy")
print("numpy", time.perf_counter() - started)
started = time.perf_counter()
result = task.run(set={{"gamma.gain": gains}}, signals={swept!r})
print("sweep", time.perf_counter() - started, result.engine)
"""
LOOP = """
import warnings
from blocksim.backends import engine, modules
compiler = "native" if modules.native() else "numba"
diagram = blocksim.load(loop({gains}, t_final=1.0))
started = time.perf_counter()
program = engine._program(diagram, "rk4", diagram.signals)
print("generate", time.perf_counter() - started, program.lines)
if program.lines <= engine.MAX_LINES[compiler]:
    import numba
    started = time.perf_counter()
    program.compile(diagram.settings)
    print("compile", time.perf_counter() - started)
    started = time.perf_counter()
    fused = diagram.run(engine="fused")
    print("fused", time.perf_counter() - started, fused.engine)
started = time.perf_counter()
numpy = diagram.run(engine="numpy")
print("numpy", time.perf_counter() - started)
if program.lines <= engine.MAX_LINES[compiler]:
    print("gap", max(float(np.abs(fused[n] - numpy[n]).max()) for n in numpy.names))
"""


def fresh(body: str, cache: str, compiler: str = "native") -> dict:
    """The figures a fresh Python process prints (`name value [engine]` lines), its cache of
    compiled modules `cache`, the fused engine's compiler `compiler`."""
    code = FRESH.format(here=str(HERE), body=body)
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                          env={**os.environ, "BLOCKSIM_CACHE": cache,
                               "BLOCKSIM_COMPILER": compiler})
    figures = {}
    for line in done.stdout.splitlines():
        name, value, *rest = line.split()
        figures[name] = (float(value), *rest)
    return figures


def fresh_cases(rounds: int) -> dict:
    """The figures of `rounds` rounds of fresh_round, each the median over the rounds."""
    done = [fresh_round() for _ in range(rounds)]
    return {case: {name: (statistics.median(r[case][name][0] for r in done),
                          *done[0][case][name][1:]) for name in done[0][case]}
            for case in done[0]}


def fresh_round() -> dict:
    """Case A, the sweep with compilation and the loops of gains, each in fresh processes:
    with an empty cache of compiled modules ("cold"), then with the one the first filled;
    the sweep and the loops again with numba as the compiler, for comparison."""
    figures = {}
    sweep = SWEEP.format(task=str(TASK), variants=VARIANTS, swept=SWEPT)
    for compiler in ("native", "numba"):
        with tempfile.TemporaryDirectory() as cache:
            for state in ("cold", "cached"):
                name = state if compiler == "native" else f"{state}, numba"
                if compiler == "native":
                    figures[f"case A {name}"] = fresh(CASE_A.format(task=str(TASK)), cache)
                figures[f"sweep {name}"] = fresh(sweep, cache, compiler)
        for gains in LOOPS[:2] if compiler == "numba" else LOOPS:
            with tempfile.TemporaryDirectory() as cache:
                name = f"{gains}" if compiler == "native" else f"{gains}, numba"
                figures[f"loop {name}"] = fresh(LOOP.format(gains=gains), cache, compiler)
    return figures


def command_time(*flags, env=None) -> float:
    """Wall time of `blocksim run DIAGRAM --no-plots [flags]` as a command (the numpy engine
    unless `flags` say otherwise)."""
    command = [*startup.blocksim_command(), "run", str(TASK), "--no-plots",
               *(flags or ["--engine", "numpy"])]
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run(command + ["-o", out], check=True, capture_output=True,
                       env=None if env is None else {**os.environ, **env})
        return time.perf_counter() - started


def fused_start_up() -> tuple[float, float]:
    """`blocksim run --engine fused --no-plots` as a command: compiling afresh, and from the
    cache."""
    with tempfile.TemporaryDirectory() as cache:
        first = command_time("--engine", "fused", env={"BLOCKSIM_CACHE": cache})
        return first, command_time("--engine", "fused", env={"BLOCKSIM_CACHE": cache})


def command_overhead(rounds: int) -> tuple[float, float]:
    """Median wall time of `blocksim run --no-plots` as a command, and of its run in process."""
    walls, runs = [], []
    for _ in range(rounds):
        walls.append(command_time())
        started = time.perf_counter()
        blocksim.load(TASK).run(engine="numpy")
        runs.append(time.perf_counter() - started)
    return statistics.median(walls), statistics.median(runs)


def checks(outputs) -> list[str]:
    """That each case computed what the others did, and the accuracy targets."""
    lines = []
    for kind in ("task", "joint"):
        mine = outputs[f"{kind} numpy engine"]
        for loop in ("numpy", "scalar"):
            _, logs = outputs[f"{kind} {loop} loop"]
            gap = max(float(np.abs(mine[name] - trace).max()) for name, trace in logs.items())
            lines.append(f"{kind}: the numpy engine and the {loop} loop agree to {gap:.1e} on "
                         "every wire")
        for other in ("default", "fused engine"):
            theirs = outputs[f"{kind} {other}"]
            gap = max(float(np.abs(theirs[n] - mine[n]).max()) for n in mine.names)
            lines.append(f"{kind} {other} ({theirs.engine}): agrees with the numpy engine to "
                         f"{gap:.1e} on every wire")
    law = task_space_law(outputs["task rk45"])
    lines.append(f"task rk45: largest error against the closed form {law:.1e} (target <= 5e-7)")
    sweep, task = outputs["task sweep 1000 numpy"], blocksim.load(TASK)
    gains, radii = np.linspace(1.0, 20.0, VARIANTS), np.linspace(0.1, 0.4, VARIANTS)
    gap = 0.0
    for i in (0, VARIANTS // 2, VARIANTS - 1):
        single = task.run(set={"gamma.gain": gains[i]}, engine="numpy")
        gap = max(gap, *(float(np.abs(sweep[n][:, i] - single[n]).max()) for n in SWEPT))
    lines.append(f"task sweep: variants 0, {VARIANTS // 2}, {VARIANTS - 1} equal their own single "
                 f"runs to {gap:.1e} (target 1e-12)")
    default = outputs["task sweep 1000"]
    gap = max(float(np.abs(default[n] - sweep[n]).max()) for n in SWEPT)
    lines.append(f"task sweep by the default engine ({default.engine}): agrees with the numpy "
                 f"sweep to {gap:.1e}")
    grid, three = outputs["3R grid 1000"], saturated_3r()
    gap = 0.0
    for i in (0, 501, 999):
        single = three.run(set={name: values[i] for name, values in THREE_R.items()},
                           engine="numpy")
        gap = max(gap, *(float(np.abs(grid[n][:, i] - single[n]).max()) for n in THREE_R_SWEPT))
    lines.append(f"3R grid ({grid.engine}): variants 0, 501, 999 equal their own single runs to "
                 f"{gap:.1e} (target 1e-12)")
    swept, puma = outputs["Puma sweep 1000"], blocksim.load(PUMA)
    gains = np.linspace(1.0, 20.0, VARIANTS)
    gap = max(float(np.abs(swept["error.out"][:, i] - puma.run(
        set={"Gamma": gains[i]}, engine="numpy", t_final=2.0, signals=["error.out"])[
        "error.out"]).max()) for i in (0, VARIANTS - 1))
    lines.append(f"Puma sweep ({swept.engine}): variants 0, {VARIANTS - 1} equal their own single "
                 f"runs to {gap:.1e}")
    return lines


def peak_memory(run) -> float:
    """Peak traced allocation of one call, MB, and the arrays the fused engine maps in pages
    of its own (fused._mapped: a sweep's traces), which tracemalloc does not see."""
    from blocksim.backends import fused
    mapped, real = [], fused._mapped

    def counted(shape):
        array = real(shape)
        mapped.append(array.nbytes if array.base is not None else 0)  # else numpy's, traced
        return array
    fused._mapped = counted
    tracemalloc.start()
    try:
        run()
        return (tracemalloc.get_traced_memory()[1] + sum(mapped)) / 1e6
    finally:
        tracemalloc.stop()
        fused._mapped = real


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    parser.add_argument("--write-readme", nargs="?", const=HERE.parent / "README.md",
                        metavar="FILE", help="write the Speed table of the last output file "
                        "into FILE (default README.md) and measure nothing")
    arguments = parser.parse_args(argv)
    if arguments.write_readme:
        print(f"{speed_table.write(arguments.write_readme)}: the table of {speed_table.latest()}")
        return
    rounds = arguments.rounds
    processes, first = fresh_cases(rounds), fused_start_up()  # while this process holds little
    start_up = startup.measure(rounds)
    runs = cases()
    times = {name: [] for name in runs}
    outputs = {}
    for name, run in runs.items():  # warm up: imports, caches, compiling
        outputs[name] = run()
    for _ in range(rounds):
        for name, run in runs.items():
            started = time.perf_counter()
            outputs[name] = run()  # the last round's, whose engine the figures name
            times[name].append(time.perf_counter() - started)
    median = {name: statistics.median(values) for name, values in times.items()}
    memory = {name: peak_memory(run) for name, run in runs.items()}
    wall, in_process = command_overhead(rounds)
    checked = checks(outputs)
    path = save(median, outputs, memory, processes, start_up, rounds, checked)

    print(f"blocksim {blocksim.__version__}, numpy {np.__version__}, Python "
          f"{sys.version.split()[0]}: medians of {rounds} interleaved rounds")
    print(f"{'case':24} {'time':>9} {'peak MB':>9}")
    for name in runs:
        print(f"{name:24} {median[name]:8.3f}s {memory[name]:9.1f}")
    print("ratios")
    for kind in ("task", "joint"):
        numpy_loop, scalar = median[f"{kind} numpy loop"], median[f"{kind} scalar loop"]
        for case in ("default", "numpy engine", "fused engine"):
            mine = median[f"{kind} {case}"]
            print(f"  {kind} {case} ({outputs[f'{kind} {case}'].engine}): "
                  f"{mine / numpy_loop:.3f}x the numpy loop, {mine / scalar:.2f}x the scalar loop")
    print(f"  task rk45: {median['task rk45']:.3f} s (target <= 0.2 s)")
    one = median["task numpy engine"]
    print(f"  task sweep of {VARIANTS}, default engine ({outputs['task sweep 1000'].engine}): "
          f"{median['task sweep 1000'] / one:.2f}x one numpy-engine run (target <= 1.5x); "
          f"numpy engine {median['task sweep 1000 numpy'] / one:.2f}x; fused on one core "
          f"{median['  fused on 1 core'] / one:.2f}x")
    print(f"  task sweep of {VARIANTS} planner radii, default engine "
          f"({outputs['task radius sweep 1000'].engine}): "
          f"{median['task radius sweep 1000'] / one:.2f}x one numpy-engine run")
    print(f"  3R pinv + Saturation grid of 1000, default engine ({outputs['3R grid 1000'].engine}): "
          f"{median['3R grid 1000'] / median['3R numpy engine']:.2f}x one numpy-engine run "
          f"(target <= 3x)")
    print(f"  Puma pose sweep of 1000 gains (2 s), default engine "
          f"({outputs['Puma sweep 1000'].engine}): "
          f"{median['Puma sweep 1000'] / median['Puma numpy engine']:.2f}x one numpy-engine run")
    print(f"  `blocksim run --no-plots`: {wall:.3f} s as a command, {in_process:.3f} s in process: "
          f"+{wall - in_process:.3f} s (target <= 0.5 s)")
    print(f"  `blocksim run --engine fused --no-plots`: {first[0]:.2f} s compiling afresh, "
          f"{first[1]:.2f} s from the cache")
    print("fresh processes, medians of as many rounds (cold: an empty cache of compiled "
          "modules; cached: the same again)")
    loop = median["task numpy loop"]
    for state in ("cold", "cached"):
        run, engine = processes[f"case A {state}"]["run"]
        print(f"  case A {state}: the default engine ({engine}) {run:.3f} s, {run / loop:.2f}x "
              f"the numpy loop (target <= 1.0x)")
    for state in ("cold", "cached", "cold, numba", "cached, numba"):
        figures = processes[f"sweep {state}"]
        (sweep, engine), (numpy_run,) = figures["sweep"], figures["numpy"]
        print(f"  sweep of {VARIANTS} {state}, after a short warm-up run, compilation included: "
              f"the default engine ({engine}) {sweep:.2f} s, {sweep / numpy_run:.2f}x one "
              f"numpy-engine run of {numpy_run:.3f} s (target <= 1.5x)")
    for case in [*LOOPS, *(f"{n}, numba" for n in LOOPS[:2])]:
        figures = processes[f"loop {case}"]
        gains, _, by = str(case).partition(", ")
        gains = f"{gains} Gains" + (f" (compiled by {by})" if by else "")
        (_, lines), (numpy_run,) = figures["generate"], figures["numpy"]
        if "compile" in figures:
            print(f"  loop through {gains} ({int(float(lines))} lines): compile "
                  f"{figures['compile'][0]:.2f} s, run 1 s fused {figures['fused'][0]:.4f} s, "
                  f"numpy {numpy_run:.3f} s; traces agree to {figures['gap'][0]:.1e}")
        else:
            print(f"  loop through {gains} ({int(float(lines))} lines, over the compiler's "
                  f"limit): the numpy engine runs it, 1 s in {numpy_run:.3f} s")
    print("start-up, fresh processes (benchmarks/startup.py)")
    for line in startup.report(start_up):
        print(f"  {line}")
    print("checks")
    for line in checked:
        print(f"  {line}")
    print(f"-> {path}")


def save(median, outputs, memory, processes, started, rounds, checked) -> Path:
    """The figures as benchmarks/results/<UTC time>.json, which speed_table reads."""
    when = datetime.datetime.now(datetime.timezone.utc)
    figures = {
        "when": when.strftime("%Y-%m-%d %H:%M UTC"), "version": blocksim.__version__,
        "numpy": np.__version__, "python": sys.version.split()[0], "rounds": rounds,
        "median": median, "memory": memory,
        "engines": {name: getattr(output, "engine", None) for name, output in outputs.items()},
        "rk45 error": task_space_law(outputs["task rk45"]),
        "processes": processes, "startup": started, "checks": checked,
    }
    speed_table.RESULTS.mkdir(exist_ok=True)
    path = speed_table.RESULTS / f"{when.strftime('%Y%m%dT%H%M%SZ')}.json"
    path.write_text(json.dumps(figures, indent=1) + "\n")
    return path


if __name__ == "__main__":
    main()
