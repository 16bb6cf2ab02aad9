"""The gallery's pictures: each diagram drawn, run for a short time, and its key plots (the
report's own: each error's norm against its law, each Scope) drawn into one PNG."""

from __future__ import annotations

import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import gallery

COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]


def render(path: Path, out: Path) -> str:
    """Draw `path` into out/<stem>.svg, run it, plot into out/<stem>.png; the page's text."""
    import blocksim
    from blocksim.present.draw import draw
    from blocksim.present.figures import error_plots, scope_plots, stride

    out.mkdir(parents=True, exist_ok=True)
    diagram = blocksim.load(path)
    draw(diagram, out / f"{path.stem}.svg")
    meta = gallery.info(path)
    t_final = gallery.short_time(meta["t_final"])
    failure = ""
    try:
        result = diagram.run(t_final=t_final)
    except blocksim.SimulationError as error:
        result = error.partial
        failure = f"\n\nThe run stops (exit status 1 from `blocksim run`):\n\n```text\n{error}\n```"
    plots = error_plots(result, stride(result, 1000)) + scope_plots(result, stride(result, 1000))
    span = (f"The first {t_final:g} s of the file's {meta['t_final']:g} s"
            if meta["t_final"] and t_final < float(meta["t_final"]) else f"The whole run, {t_final:g} s")
    if not plots:
        return (f"This diagram compares no signals (no Sum \"+-\" and no Scope), so it has no key "
                f"plots. {span} ran in the {result.engine} engine.{failure}")
    _figure(result, plots, out / f"{path.stem}.png")
    return (f"```{{image}} /_generated/{path.parent.name}/{path.stem}.png\n"
            f":alt: key plots of {path.name}\n```\n\n"
            f"{span}, in the {result.engine} engine: each error's norm on a log axis with the "
            f"norm its law predicts (dashed, where blocksim knows the law from the wiring), and "
            f"each Scope's desired (dashed) against actual.{failure}")


def _figure(result, plots, target: Path) -> None:
    """The plots in a grid of two columns, as report.html draws them."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t[::max(1, math.ceil(len(result.t) / 1000))]
    columns = min(2, len(plots))
    rows = math.ceil(len(plots) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 2.8 * rows), squeeze=False)
    for ax, plot in zip(axes.flat, plots):
        for trace in plot.traces:
            y = trace.y[:len(t)]
            ax.plot(t[:len(y)], y, color=COLORS[trace.color % len(COLORS)],
                    linestyle="--" if trace.dash else "-", linewidth=1.3, label=trace.name)
        if plot.log:
            ax.set_yscale("log")
        ax.set_title(plot.title if len(plot.title) < 70 else plot.title[:67] + "...", fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
        if len(plot.traces) <= 8:
            ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(plots):]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(target, dpi=90)
    plt.close(fig)


def _job(args) -> tuple[str, str]:
    path, out = args
    return str(path), render(path, out)


def render_all(files: list[Path], out: Path) -> dict[Path, str]:
    """Every file rendered, two at a time in fresh processes (Sphinx's may hold threads, which
    a fork would copy mid-step); each page's text by file."""
    jobs = [(path, out / path.parent.name) for path in files]
    workers = max(1, min(2, os.cpu_count() or 1))
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return {Path(path): text for path, text in pool.map(_job, jobs)}
