"""The convergence plot of a tune: the objective over the runs (blocksim.analysis.tune)."""

from __future__ import annotations

import numpy as np


def convergence(tuned: dict, path) -> None:
    """The best feasible objective after each run, and every point's, into a PNG at `path`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_path
    history = tuned["history"]
    runs = np.array([h["run"] for h in history])
    values = np.array([h["objective"] if h["violation"] == 0 else np.inf for h in history])
    best = np.array([np.min(values[runs <= r]) for r in range(1, runs.max() + 1)])
    steps = np.arange(1, len(best) + 1)
    figure, (points, gap) = plt.subplots(1, 2, figsize=(10, 4))
    finite = np.isfinite(values)
    points.plot(runs[finite], values[finite], ".", color="0.7", label="points")
    points.plot(steps, best, "-o", label="best so far")
    points.set_ylabel("objective")
    points.legend()
    shown = np.isfinite(best) & (best > best[-1])
    gap.semilogy(steps[shown], best[shown] - best[-1], "-o")
    gap.set_ylabel("best so far - final best")
    for axes in (points, gap):
        axes.set_xlabel("run (a generation is one batched run)"
                        if tuned["method"] == "population" else "run")
    constrained = "".join(f", {c}" for c in tuned.get("subject_to", ()))
    figure.suptitle(f"{tuned['method']}: {tuned['minimize']}{constrained}", fontsize=9)
    figure.tight_layout()
    with atomic_path(path) as written:
        figure.savefig(written, dpi=100, format="png")
    plt.close(figure)
