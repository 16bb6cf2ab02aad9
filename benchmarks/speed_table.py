"""The Speed table of the README, made from a benchmark output file (benchmarks/results/).

    .venv/bin/python benchmarks/run.py --write-readme [FILE]

fills the region between `<!-- speed-table:start -->` and `<!-- speed-table:end -->` of FILE
(README.md by default) with the table of the last file in benchmarks/results/, written by the
last `benchmarks/run.py`. tests/test_speed_table.py checks that README.md's table has the
shape this module makes of that file: the same columns and the same cases, in order.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
START, END = "<!-- speed-table:start -->", "<!-- speed-table:end -->"
HEADER = ["case (10 s at dt = 1 ms unless said)", "blocksim", "numpy RK4 loop",
          "Python-float loop"]


def latest(folder: Path = RESULTS) -> Path:
    """The last benchmark output file: the names are UTC times, so the greatest."""
    found = sorted(folder.glob("*.json"))
    if not found:
        raise FileNotFoundError(f"no benchmark output in {folder}: run benchmarks/run.py")
    return found[-1]


def rows(figures: dict) -> list[list[str]]:
    """The table's rows: the case, then blocksim's figure, the numpy loop's, the float loop's."""
    m, engine, fresh = figures["median"], figures["engines"], figures["processes"]
    start = figures["startup"]
    numpy_loop, scalar = m["task numpy loop"], m["task scalar loop"]
    one = m["task numpy engine"]

    def case_a(state):
        run, used = fresh[f"case A {state}"]["run"][:2]
        return run, used

    cold, used = case_a("cold")
    cached, _ = case_a("cached")
    sweep = {state: fresh[f"sweep {state}"] for state in
             ("cold", "cached", "cold, numba", "cached, numba")}

    def swept(state):
        return sweep[state]["sweep"][0], sweep[state]["sweep"][0] / sweep[state]["numpy"][0]

    loops = [fresh[f"loop {n}"] for n in (10, 100, 1000)]
    compiled = [loop for loop in loops if "compile" in loop]
    return [
        ["task-space diagram, RK4, default engine, fresh process (case A)",
         f"{cold:.3f} s ({used}, compiled afresh: {cold / numpy_loop:.2f}x the numpy loop); "
         f"{cached:.3f} s from the disk ({cached / numpy_loop:.2f}x)",
         f"{numpy_loop:.3f} s", f"{scalar:.3f} s"],
        ["the same as a command, `blocksim run --no-plots`, fresh process (machine code from "
         "the disk)", f"{start['no plots']:.3f} s", "",
         f"{start['float loop process']:.3f} s as a process of its own "
         f"({start['no plots'] / start['float loop process']:.2f}x)"],
        ["the same, `blocksim run` with every plot",
         f"{start['plots']:.2f} s ({start['plots'] / start['no plots']:.2f}x --no-plots)", "", ""],
        ["`blocksim --help`", f"{start['help']:.3f} s (`python -c pass`: "
         f"{start['python']:.3f} s)", "", ""],
        ["the same diagram, numpy engine", f"{one:.3f} s ({one / numpy_loop:.2f}x)", "", ""],
        ["the same, fused engine (compiled)", f"{m['task fused engine']:.4f} s "
         f"({m['task fused engine'] / scalar:.2f}x the Python-float loop)", "", ""],
        ["joint-space diagram (5 s), numpy engine",
         f"{m['joint numpy engine']:.3f} s ({m['joint numpy engine'] / m['joint numpy loop']:.2f}x)",
         f"{m['joint numpy loop']:.3f} s", f"{m['joint scalar loop']:.3f} s"],
        ["the same, fused engine", f"{m['joint fused engine']:.4f} s "
         f"({m['joint fused engine'] / m['joint scalar loop']:.2f}x the Python-float loop)", "", ""],
        ["task-space diagram, rk45", f"{m['task rk45']:.3f} s, error {figures['rk45 error']:.1e} "
         "against the closed form", "", ""],
        [f"sweep of 1000 Γ values, default engine ({engine['task sweep 1000']}), in process",
         f"{m['task sweep 1000']:.2f} s: {m['task sweep 1000'] / one:.2f}x one numpy-engine run "
         f"({m['  fused on 1 core'] / one:.2f}x on one core)", "", ""],
        ["the same, fresh process after a short run, compiled afresh",
         "{:.2f} s ({:.2f}x; with numba {:.2f} s, {:.2f}x)".format(*swept("cold"),
                                                                 *swept("cold, numba")), "", ""],
        ["the same, fresh process, machine code from the disk",
         "{:.2f} s ({:.2f}x; with numba {:.2f} s, {:.2f}x)".format(*swept("cached"),
                                                                 *swept("cached, numba")), "", ""],
        ["the same, numpy engine", f"{m['task sweep 1000 numpy'] / one:.1f}x", "", ""],
        [f"redundant 3R, J⁺ and a Saturation on q̇, grid Γ x qmax of 1000, default engine "
         f"({engine['3R grid 1000']}), in process",
         f"{m['3R grid 1000'] / m['3R numpy engine']:.2f}x one numpy-engine run", "", ""],
        [f"Puma 560 pose control (2 s), sweep of 1000 Γ values, default engine "
         f"({engine['Puma sweep 1000']}), in process",
         f"{m['Puma sweep 1000'] / m['Puma numpy engine']:.2f}x one numpy-engine run "
         f"({m['Puma sweep 1000']:.2f} s)", "", ""],
        ["loop through 10 / 100 / 1000 Gains, 1 s: compile",
         " / ".join(f"{loop['compile'][0]:.2f} s" for loop in compiled)
         + f" ({int(loops[-1]['generate'][1])} lines)", "", ""],
        ["the same: fused run / numpy run",
         " / ".join(f"{loop['fused'][0] * 1e3:.1f} ms" for loop in compiled) + "; "
         + " / ".join(f"{loop['numpy'][0]:.3f} s" for loop in loops), "", ""],
    ]


def table(figures: dict) -> str:
    """The markdown table, with the line that says where and how it was measured."""
    lines = [f"| {' | '.join(HEADER)} |", "|" + "---|" * len(HEADER)]
    lines += [f"| {' | '.join(row)} |" for row in rows(figures)]
    return (f"Measured by `benchmarks/run.py` ({figures['when']}, medians of "
            f"{figures['rounds']}; load average up to {figures['startup']['load']:.1f} on "
            f"{figures['startup']['cores']} cores, blocksim {figures['version']}):\n\n"
            + "\n".join(lines) + "\n")


def region(text: str) -> tuple[int, int]:
    """Where the table goes in `text`: between the ends of the two markers."""
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"no {START} ... {END} region")
    return start + len(START), end


def write(path: Path, results: Path | None = None) -> Path:
    """The table of `results` (the last output file by default) into `path`'s region."""
    figures = json.loads(Path(results or latest()).read_text())
    text = Path(path).read_text()
    start, end = region(text)
    Path(path).write_text(f"{text[:start]}\n{table(figures)}{text[end:]}")
    return Path(path)


def shape(markdown: str) -> list[list[str]]:
    """A markdown table's shape: its header, then each row's first cell and number of cells."""
    found = []
    for line in markdown.splitlines():
        if line.startswith("|") and not re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", line):
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            found.append(cells if not found else [cells[0], str(len(cells))])
    return found
