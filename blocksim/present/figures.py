"""The report's plots as data: each error's norm against its law, each Scope's desired against
actual, and every wire's signal. report.html draws them with plotly in Python; the explorer
(`blocksim serve`) sends them to the page, whose plotly.js draws the same."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.laws import comparisons, recognise
from ..simulation.traces import column_names


@dataclass(frozen=True)
class Trace:
    """One line of a plot: `y` over the plot's times; `color`, an index into plotly's colour
    cycle (component k of every signal in colour k); `dash`, a desired or predicted value."""

    name: str
    y: np.ndarray
    color: int = 0
    dash: bool = False


@dataclass(frozen=True)
class Plot:
    """A plot of one `group`: "error" (a norm on a log axis), "scope" or "wire"."""

    id: str
    group: str
    title: str
    traces: list[Trace] = field(default_factory=list)
    log: bool = False
    signal: str | None = None


def stride(result, max_points: int) -> int:
    """Every how many samples the plots keep, for at most `max_points` of them."""
    return max(1, math.ceil(len(result.t) / max_points))


def _components(result, name, step, dash=False) -> list[Trace]:
    values = result[name].reshape(len(result.t), -1)[::step]
    return [Trace(column, values[:, k], k, dash)
            for k, column in enumerate(column_names(name, result.shapes[name]))]


def _gain(law, value=None) -> str:
    gain = np.asarray(law.gain if value is None else value, dtype=float)
    if gain.ndim == 0:
        return f"{float(gain):.4g}"
    return np.array2string(gain, precision=4, separator=", ")


def error_plots(result, step: int) -> list[Plot]:
    """|desired - actual| of each comparison of one shape (blocksim.analysis.laws), once per
    pair of signals, and the norm its law predicts, |expm(-K t) e(0)|, dashed."""
    laws = {law.error: law for law in recognise(result.diagram)}
    plots, seen = [], set()
    for block, desired, actual in comparisons(result.diagram):
        if (desired, actual) in seen or result.shapes[desired] != result.shapes[actual]:
            continue
        seen.add((desired, actual))
        e = (result[desired] - result[actual]).reshape(len(result.t), -1)
        traces = [Trace(f"|{desired} - {actual}|", np.linalg.norm(e, axis=1)[::step])]
        law = laws.get(f"{block}.out")
        title = f"{block}: |{desired} - {actual}|"
        expected = law.predicted(result, result.t[::step]) if law and len(result.t) else None
        if expected is not None and law.order == 1:
            traces.append(Trace("law |expm(-K t) e(0)|", np.linalg.norm(
                expected.reshape(len(expected), -1), axis=1), 1, True))
            title += f", law e(t) = expm(-K t) e(0), K = {_gain(law)}"
        elif law is not None and len(result.t):
            if expected is not None:
                traces.append(Trace(f"law |e|, {law.formula}", np.linalg.norm(
                    expected.reshape(len(expected), -1), axis=1), 1, True))
            title += (f", law {law.formula}, Kp = {_gain(law)}, "
                      f"Kd = {_gain(law, law.damping)}")
        plots.append(Plot(f"error-{block}", "error", title, traces, log=True))
    return plots


def scope_plots(result, step: int) -> list[Plot]:
    """Each Scope's signals together, its first (the desired one) dashed."""
    plots = []
    for scope, signals in result.scopes.items():
        traces = [trace for i, signal in enumerate(signals)
                  for trace in _components(result, signal, step, dash=i == 0)]
        plots.append(Plot(f"scope-{scope}", "scope",
                          f"{scope}: desired (dashed) against actual", traces))
    return plots


def wire_plots(result, step: int) -> list[Plot]:
    """Every signal's components, one plot a signal."""
    return [Plot(f"wire-{name}", "wire", name, _components(result, name, step), signal=name)
            for name in result.names]


def plots(result, step: int) -> list[Plot]:
    """Every plot of the result: the errors, the scopes, then the wires."""
    return error_plots(result, step) + scope_plots(result, step) + wire_plots(result, step)
