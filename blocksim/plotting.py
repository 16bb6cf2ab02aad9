"""Plots of a run: one PNG per signal, each Scope's signals overlaid, and an overview grid."""

from __future__ import annotations

import math
from pathlib import Path

from .files import atomic_path
from .result import column_names


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _draw(axes, result, name, label_prefix=""):
    trace = result[name].reshape(len(result.t), -1)
    for column, label in zip(trace.T, column_names(name, result.shapes[name])):
        axes.plot(result.t, column, label=label_prefix + label, linewidth=1.4)
    axes.set_xlabel("t [s]")
    axes.grid(True, alpha=0.3)
    if trace.shape[1] <= 8:
        axes.legend(fontsize=7, loc="best")


def _save(fig, path):
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format="png", dpi=110)


def plot(result, names=None, out=None):
    """One figure of the named signals (all by default), or, with `out`, every PNG into it."""
    plt = _pyplot()
    names = list(names or result.names)
    if out is None:
        fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names)), squeeze=False)
        for ax, name in zip(axes[:, 0], names):
            _draw(ax, result, name)
            ax.set_title(name, fontsize=9)
        fig.tight_layout()
        return fig
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        _draw(ax, result, name)
        ax.set_title(name)
        fig.tight_layout()
        _save(fig, out / f"{name}.png")
        plt.close(fig)
    for scope, inputs in result.scopes.items():
        fig, ax = plt.subplots(figsize=(7, 3.6))
        for signal in inputs:
            _draw(ax, result, signal)
        ax.set_title(f"{scope}: {', '.join(inputs)}")
        fig.tight_layout()
        _save(fig, out / f"{scope}.png")
        plt.close(fig)
    columns = min(3, len(names)) or 1
    rows = math.ceil(len(names) / columns) or 1
    fig, axes = plt.subplots(rows, columns, figsize=(4.5 * columns, 2.6 * rows), squeeze=False)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        _draw(ax, result, name)
        ax.set_title(name, fontsize=9)
    fig.suptitle(result.diagram.title or Path(result.diagram.file).stem)
    fig.tight_layout()
    _save(fig, out / "overview.png")
    plt.close(fig)
    return out
