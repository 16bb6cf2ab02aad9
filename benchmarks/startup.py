"""What a new user waits for at the command line, as wall times of fresh processes.

    .venv/bin/python benchmarks/startup.py [--rounds 5] [--before FOLDER]

Each round runs, in turn: `blocksim run` of the task-space diagram with every plot and with
`--no-plots` (the default engine, its machine code from the cache after the first round, as
a user's second run finds it: case A's cached start), the Python-float hand loop of the same
diagram in a process of its own (Python, numpy, the loop), `blocksim --help`,
`python -c pass`, and case A's floor: a process that imports only the libraries case A cannot
start without (click, numpy, PyYAML, llvmlite.binding, to load its machine code) and writes a
table of its size (10,001 rows of 19 numbers) as traces.csv (`%.17g`, as blocksim writes it)
and traces.npz: what no change inside blocksim can undercut. The figures are medians over
the rounds, so a busy machine slows every case alike; the load average is printed beside
them. benchmarks/run.py takes these too.
The processes write and read Python's bytecode cache as a user's do: PYTHONDONTWRITEBYTECODE
(which this project's machines set) is left out of their environment, or every start would
compile blocksim's modules anew (a third of a second).
`--before FOLDER` (a checkout of other code: `git archive REV | tar -x -C FOLDER`) measures
its blocksim too, case by case in the same rounds, so that both meet the same load.
`--where` prints where a run with plots spends its processor time instead (see where).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TASK = HERE.parent / "diagrams" / "lecture38" / "task_space_control.yaml"
FLOAT_LOOP = f"import sys; sys.path.insert(0, {str(HERE)!r}); import reference; " \
             "reference.task_space_scalar()"
FLOOR = """\
import click, numpy, yaml, llvmlite.binding
table = numpy.random.default_rng(0).standard_normal((10001, 19))
line = ",".join(["%.17g"] * 19) + "\\n"
with open(OUT + "/floor.csv", "w", newline="") as handle:
    handle.write(",".join(f"c{i}" for i in range(19)) + "\\n")
    for start in range(0, len(table), 1000):
        rows = table[start:start + 1000]
        handle.write(line * len(rows) % tuple(rows.ravel().tolist()))
numpy.savez(OUT + "/floor.npz", table=table)
"""  # case A's floor: the libraries it cannot start without, and its two trace files written


def wall(command: list[str], env: dict | None = None) -> tuple[float, float]:
    """Wall time of one process running `command` to its end (it must succeed), and the
    processor time (user and system) of it and the processes it waited for."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=env)
    elapsed = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return elapsed, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def blocksim_command() -> list[str]:
    """The `blocksim` script beside this Python (that of the install being measured)."""
    return [str(Path(sys.executable).with_name("blocksim"))]


def measure(rounds: int, before: Path | None = None) -> dict:
    """Medians over `rounds` interleaved rounds of the wall times, in seconds, and of the
    processor times ("cpu": what a busy machine distorts least), and the load average; with
    `before`, a folder of other code, its figures too (under "before"), measured in turn."""
    blocksim = blocksim_command()
    cases = {
        "plots": lambda out: blocksim + ["run", str(TASK), "-o", out],
        "no plots": lambda out: blocksim + ["run", str(TASK), "--no-plots", "-o", out],
        "float loop process": lambda out: [sys.executable, "-c", FLOAT_LOOP],
        "floor": lambda out: [sys.executable, "-c", f"OUT = {out!r}\n" + FLOOR],
        "help": lambda out: blocksim + ["--help"],
        "python": lambda out: [sys.executable, "-c", "pass"],
    }
    codes = {"after": None, **({"before": str(Path(before).resolve())} if before else {})}
    times = {(code, name): [] for code in codes for name in cases}
    cpu = {key: [] for key in times}
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        user = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        environments = {code: {**user, "BLOCKSIM_CACHE": cache,
                               **({"PYTHONPATH": folder} if folder else {})}
                        for code, folder in codes.items()}
        for env in environments.values():  # fills the cache of machine code: a cached start
            wall(cases["no plots"](out), env)
        for _ in range(rounds):
            for name, command in cases.items():
                for code, env in environments.items():
                    elapsed, used = wall(command(out), env)
                    times[code, name].append(elapsed)
                    cpu[code, name].append(used)
            load.append(os.getloadavg()[0])
    figures = {code: {**{name: statistics.median(times[code, name]) for name in cases},
                      "cpu": {name: statistics.median(cpu[code, name]) for name in cases},
                      "rounds": rounds, "load": max(load), "cores": os.cpu_count()}
               for code in codes}
    return {**figures["after"], **({"before": figures["before"]} if before else {})}


def where() -> list[str]:
    """Where the processor time of a run with plots goes, measured in a fresh process (medians
    are not needed: processor time is what the load distorts least): the imports the drawing
    process makes, its warm-up, then each PNG, drawn one after the other as a worker draws
    them: made (the figure, its lines, legends and titles), drawn by matplotlib, encoded."""
    done = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(HERE)!r}); "
                           "import startup; startup._where_here()"], check=True,
                          capture_output=True, text=True,
                          env={k: v for k, v in os.environ.items()
                               if k != "PYTHONDONTWRITEBYTECODE"})
    return done.stdout.splitlines()


def _where_here() -> None:
    clock = time.process_time
    started = clock()
    import numpy  # noqa: F401
    imported = {"numpy": clock() - started}
    mark = clock()
    from blocksim.files.load import load
    imported["blocksim's run (files, blocks, engines)"] = clock() - mark
    result = load(TASK).run()
    mark = clock()
    from blocksim.present import plotting
    plotting._matplotlib()
    imported["matplotlib (backend_agg, figure)"] = clock() - mark
    mark = clock()
    plotting._warm()
    imported["the warm-up (fonts, mathtext, PNG encoder)"] = clock() - mark
    for name, spent in imported.items():
        print(f"{name}: {spent:.3f} s")

    class Timed(plotting.Canvas):
        def save(self, fig, path):
            mark = clock()
            fig.canvas.draw()
            self.drawn = clock() - mark
            mark = clock()
            plotting._encode(fig, path)
            self.encoded = clock() - mark

    canvas, totals = Timed(), [0.0, 0.0, 0.0]
    print("PNG: made, drawn by matplotlib, encoded (processor seconds)")
    with tempfile.TemporaryDirectory() as out, plotting._style():
        for draw, args in plotting._work(result, None, Path(out)):
            mark = clock()
            draw(canvas, *args)
            spent = (clock() - mark - canvas.drawn - canvas.encoded, canvas.drawn, canvas.encoded)
            totals = [total + part for total, part in zip(totals, spent)]
            print(f"  {args[-1].name}: " + ", ".join(f"{part:.3f}" for part in spent))
    print(f"  all {len(plotting.jobs(result, None, Path(out)))} PNGs: "
          + ", ".join(f"{part:.3f}" for part in totals) + f" = {sum(totals):.3f} s")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


def report(figures: dict) -> list[str]:
    """The figures as lines, with their targets."""
    return [
        f"`blocksim run` with every plot: {figures['plots']:.2f} s, "
        f"{figures['plots'] / figures['no plots']:.2f}x its --no-plots {figures['no plots']:.2f} s "
        "(target <= 2x, stretch 1.3x)",
        f"case A as a command, `blocksim run --no-plots`, fresh process: {figures['no plots']:.3f} s, "
        f"{figures['no plots'] / figures['float loop process']:.2f}x the Python-float loop's "
        f"process {figures['float loop process']:.3f} s (target <= 0.4 s)",
        f"case A's floor, a process that imports what it cannot start without (click, numpy, "
        f"PyYAML, llvmlite.binding) and writes a table of its size as traces.csv and "
        f"traces.npz: {figures['floor']:.3f} s",
        f"a run with every plot does {figures['cpu']['plots']:.2f} s of processor work: on "
        f"{figures['cores']} cores no less than {figures['cpu']['plots'] / figures['cores']:.2f} s "
        f"of wall, {figures['cpu']['plots'] / figures['cores'] / figures['no plots']:.2f}x "
        "--no-plots",
        f"`blocksim --help`: {figures['help']:.3f} s (target < 0.2 s); `python -c pass` "
        f"{figures['python']:.3f} s",
        "processor time (user and system, the processes waited for included): "
        + ", ".join(f"{name} {used:.3f} s" for name, used in figures["cpu"].items()),
        f"medians of {figures['rounds']}; load average up to {figures['load']:.1f} on "
        f"{figures['cores']} cores",
    ]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    parser.add_argument("--before", type=Path, metavar="FOLDER",
                        help="also measure the blocksim package in FOLDER, in the same rounds")
    parser.add_argument("--where", action="store_true",
                        help="where a run with plots spends its processor time, instead")
    arguments = parser.parse_args(argv)
    if arguments.where:
        print("\n".join(where()))
        return
    figures = measure(arguments.rounds, arguments.before)
    if "before" in figures:
        print(f"before ({arguments.before}):")
        for line in report(figures["before"]):
            print(f"  {line}")
        print("after (this install):")
    for line in report(figures):
        print(f"  {line}" if "before" in figures else line)


if __name__ == "__main__":
    main()
