"""Jupyter's rich display: a Diagram shows its drawing, a Result a short summary table."""

from __future__ import annotations

from html import escape

import numpy as np

from .draw import svg

SHOWN = 4  # values of a signal's final value shown before "..."


def diagram_svg(diagram) -> str:
    """The diagram's picture, as `blocksim draw` makes it, for Diagram._repr_svg_."""
    return svg(diagram)


def result_html(result) -> str:
    """What a run computed, for Result._repr_html_: its settings, then each signal's shape,
    final value and range."""
    settings = result.settings
    title = escape(result.diagram.title or str(result.diagram.file))
    batch = f", {' x '.join(map(str, result.batch))} variants" if result.batch else ""
    head = (f"<p><b>{title}</b>: {escape(result.status)}, {len(result.t)} samples to t = "
            f"{result.t[-1] if len(result.t) else 0:g} s ({escape(settings.solver)}, dt = "
            f"{settings.dt:g} s{batch}) in {result.wall_time:.3g} s</p>")
    rows = ["<tr><th>signal</th><th>shape</th><th>final</th><th>min</th><th>max</th></tr>"]
    for name in result.names:
        trace = result[name]
        if not len(trace):
            cells = ["", "", ""]
        else:
            cells = [_values(trace[-1]), f"{trace.min() + 0.0:.6g}", f"{trace.max() + 0.0:.6g}"]
        rows.append(f"<tr><td><code>{escape(name)}</code></td><td>{result.shapes[name]}</td>"
                    + "".join(f"<td>{cell}</td>" for cell in cells) + "</tr>")
    return head + "<table>" + "".join(rows) + "</table>"


def _values(value) -> str:
    flat = np.ravel(value)
    if flat.size == 1:
        return f"{flat[0] + 0.0:.6g}"
    shown = ", ".join(f"{v + 0.0:.6g}" for v in flat[:SHOWN])  # no -0
    return f"[{shown}{', ...' if flat.size > SHOWN else ''}]"
