"""`blocksim run --report`: report.html, one self-contained file that works offline.

It holds the diagram's picture (inline SVG), the parameters and solver settings, a table of
final values and errors, each error's norm against its law on a log axis, each arm moving
along its path (planar, or in 3D: a GIF), and an interactive plot of every wire's signal
(zoom, pan, click a legend entry to hide or show a signal): the plots of
blocksim.present.figures, drawn by plotly, with plotly.js embedded once in the page: no CDN,
no network.
"""

from __future__ import annotations

import base64
import html
import io
import json

import numpy as np

from ..analysis.laws import comparisons, recognise
from ..atomic import write_text
from ..errors import DiagramError
from .figures import error_plots, scope_plots, stride, wire_plots

MAX_POINTS = 4000     # samples per trace in the page; the traces files keep them all
CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True,
          "modeBarButtonsToRemove": ["lasso2d", "select2d"]}
CSS = """
body { font: 14px/1.45 system-ui, sans-serif; color: #1b2437; margin: 0 auto; max-width: 1200px;
       padding: 1.5em; }
h1 { font-size: 1.5em; margin-bottom: .2em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #dde3ee; }
.muted { color: #6b7280; } .failed { color: #b91c1c; font-weight: 600; }
figure.diagram { margin: 1em 0; overflow-x: auto; } figure.diagram svg { max-width: 100%; height: auto; }
table { border-collapse: collapse; margin: .5em 0; } td, th { padding: .25em .8em; text-align: left;
       border-bottom: 1px solid #eef1f6; vertical-align: top; } th { background: #f5f7fb; }
td.num { font-family: ui-monospace, monospace; white-space: pre; }
.plots { display: grid; grid-template-columns: repeat(auto-fill, minmax(520px, 1fr)); gap: 1em; }
.card { border: 1px solid #e3e8f0; border-radius: 6px; padding: .6em .8em; }
.card h3 { margin: 0; font-size: 1em; font-family: ui-monospace, monospace; }
.card p { margin: .1em 0 .3em; font-size: .85em; }
"""


def _number(value) -> str:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.6g}"
    return np.array2string(array, precision=6, separator=", ", suppress_small=False)


def _figure(t, plot):
    """A plotly figure of a Plot (blocksim.present.figures) against t."""
    import plotly.graph_objects as go
    from plotly.colors import qualitative
    figure = go.Figure()
    for trace in plot.traces:
        line = {"color": qualitative.Plotly[trace.color % len(qualitative.Plotly)]}
        figure.add_trace(go.Scatter(x=t, y=trace.y, name=trace.name, mode="lines",
                                    line=dict(line, dash="dash") if trace.dash else line))
    figure.update_layout(template="plotly_white", height=300,
                         title={"text": plot.title, "font": {"size": 12}},
                         margin={"l": 50, "r": 10, "t": 40, "b": 40}, hovermode="x unified",
                         legend={"orientation": "h", "y": -0.25}, xaxis_title="t [s]")
    if plot.log:
        figure.update_yaxes(type="log", exponentformat="power")
    return figure


def _plot_div(figure, div_id) -> str:
    import plotly.io as pio
    return pio.to_html(figure, full_html=False, include_plotlyjs=False, div_id=div_id,
                       config=CONFIG)


def _signal_cards(result, step) -> list[str]:
    wires = {}
    for wire in result.diagram.wires:
        wires.setdefault(wire.source_signal, []).append(wire.target_signal)
    t = result.t[::step]
    cards = []
    for index, plot in enumerate(wire_plots(result, step)):
        name = plot.signal
        into = wires.get(name, [])
        div = _plot_div(_figure(t, plot), f"plot-{index}")
        feeds = ", ".join(into) if into else "no wire (an unconnected output)"
        cards.append(f'<div class="card wire-plot" data-signal="{html.escape(name)}" '
                     f'data-wires="{html.escape(json.dumps(into))}"><h3>{html.escape(name)}</h3>'
                     f'<p class="muted">shape {result.shapes[name] or "scalar"} &rarr; '
                     f'{html.escape(feeds)}</p>{div}</div>')
    return cards


def _scope_cards(result, step) -> list[str]:
    t, cards = result.t[::step], []
    for plot in scope_plots(result, step):
        scope = plot.id.removeprefix("scope-")
        div = _plot_div(_figure(t, plot), plot.id)
        cards.append(f'<div class="card scope-plot" data-scope="{html.escape(scope)}">'
                     f'<h3>{html.escape(scope)}</h3><p class="muted">'
                     f'{html.escape(", ".join(result.scopes[scope]))}</p>{div}</div>')
    return cards


def _error_cards(result, step) -> list[str]:
    t = result.t[::step]
    return [f'<div class="card error-plot" data-plot="{html.escape(plot.id)}">'
            f'{_plot_div(_figure(t, plot), plot.id)}</div>' for plot in error_plots(result, step)]


def _table(rows, head) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f'<td class="{c}">{html.escape(str(v))}</td>' for v, c in row)
                   + "</tr>" for row in rows)
    return f"<table><tr>{cells}</tr>{body}</table>"


def _errors(result) -> str:
    """A row per error Sum (a Scope's pair is drawn, not an error): |e| and its law's."""
    laws = {law.error: law for law in recognise(result.diagram)}
    rows = []
    for block, desired, actual in comparisons(result.diagram):
        if ("scope" in result.diagram.blocks[block].roles
                or result.shapes[desired] != result.shapes[actual]):
            continue
        e = result[desired] - result[actual]
        norm = np.linalg.norm(e.reshape(len(result.t), -1), axis=1)
        law = laws.get(f"{block}.out")
        deviation = "no known law" if law is None else _deviation(result, law, norm)
        rows.append([(f"|{desired} - {actual}| ({block})", ""), (f"{norm[0]:.6g}", "num"),
                     (f"{norm[-1]:.6g}", "num"), (f"{norm.max():.6g}", "num"), (deviation, "")])
    if not rows:
        return '<p class="muted">The diagram compares no desired signal with an actual one.</p>'
    return _table(rows, ["error", "at t = 0", "final", "largest", "largest difference from its law"])


def _deviation(result, law, norm) -> str:
    """How far |e| is from its law: the largest difference, or for e -> 0 the final |e|."""
    gains = (f"K = {_number(law.gain)}" if law.order == 1 else
             f"Kp = {_number(law.gain)}, Kd = {_number(law.damping)}")
    predicted = law.predicted(result)
    if predicted is None:
        return f"final |e| = {norm[-1]:.3e} ({law.formula}, {gains})"
    expected = np.linalg.norm(predicted.reshape(len(result.t), -1), axis=1)
    return f"{np.max(np.abs(norm - expected)):.3e} ({law.formula}, {gains})"


def _events(result, shown: int = 200) -> str:
    """The run's events (SPEC 7.2), the first `shown` of them, as a table."""
    if not result.events:
        return ""
    rows = [[(f"{e['t']:.10g}", "num"), (e["block"], ""), (e["kind"], ""),
             *([(str(e["variant"]), "num")] if "variant" in e else [])]
            for e in result.events[:shown]]
    head = ["t [s]", "block", "kind", *(["variant"] if "variant" in result.events[0] else [])]
    more = (f'<p class="muted">the first {shown} of {len(result.events)} events</p>'
            if len(result.events) > shown else "")
    return f"<h2>Events ({len(result.events)})</h2>\n{_table(rows, head)}{more}"


def _arm_cards(result) -> list[str]:
    """Each arm moving along its path (planar, or in 3D), as an embedded GIF."""
    from .animate import FPS, arms, frames
    try:
        names = arms(result.diagram) if len(result.t) else []
    except DiagramError:  # no arm to draw
        return []
    cards = []
    for name in names:
        images, buffer = frames(result, name), io.BytesIO()
        images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                       duration=round(1000 / FPS), loop=0)
        data = base64.b64encode(buffer.getvalue()).decode()
        cards.append(f'<figure><img alt="{html.escape(name)} moving" '
                     f'src="data:image/gif;base64,{data}"><figcaption>{html.escape(name)}'
                     '</figcaption></figure>')
    return cards


def render(result) -> str:
    """The report's HTML text."""
    from plotly.offline import get_plotlyjs

    from .draw import svg
    diagram, info = result.diagram, result.info()
    title = diagram.title or diagram.file
    step = stride(result, MAX_POINTS)
    status = (f'<p class="failed">The run failed: {html.escape(str(result.error))}; the traces '
              f'end at t = {result.t[-1]:g} s.</p>' if result.error is not None and len(result.t) else "")
    settings = [("solver", info["solver"]), ("dt [s]", info["dt"]), ("t_final [s]", info["t_final"]),
                ("steps", info["steps"]), ("samples", info["samples"]),
                ("wall time [s]", f"{info['wall_time']:.3f}"), ("blocksim", info["blocksim_version"])]
    if info["solver"] not in ("euler", "rk4"):
        settings[3:3] = [("rtol", info["rtol"]), ("atol", info["atol"])]
    parameters = [[(name, ""), (_number(value) if not isinstance(value, str) else value, "num")]
                  for name, value in info["parameters"].items()]
    finals = [[(name, ""), (str(result.shapes[name] or "scalar"), ""),
               (_number(result[name][-1]) if len(result.t) else "-", "num")] for name in result.names]
    note = (f"one sample in {step} of {len(result.t)} is plotted" if step > 1
            else f"all {len(result.t)} samples are plotted")
    moving = _arm_cards(result)
    arms = (f'<h2>The arm moving</h2>\n<div class="plots">{"".join(moving)}</div>' if moving
            else "")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)} - blocksim report</title>
<style>{CSS}</style>
<script>{get_plotlyjs()}</script>
</head><body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(diagram.description)}</p>
<p class="muted">{html.escape(info['diagram'])} (sha256 {info['sha256'][:12]}), status {info['status']}</p>
{status}
<h2>Diagram</h2>
<figure class="diagram">{svg(diagram)}</figure>
<h2>Parameters and solver</h2>
<div class="plots"><div>{_table(parameters, ["parameter", "value"]) if parameters else '<p class="muted">No parameters.</p>'}</div>
<div>{_table([[(k, ""), (str(v), "num")] for k, v in settings], ["setting", "value"])}</div></div>
{_events(result)}
<h2>Final values and errors</h2>
{_errors(result)}
<div class="plots">{''.join(_error_cards(result, step))}</div>
{_table(finals, ["signal", "shape", f"at t = {result.t[-1]:g} s" if len(result.t) else "final"])}
<h2>Desired against actual</h2>
<div class="plots">{''.join(_scope_cards(result, step)) or '<p class="muted">No Scope blocks.</p>'}</div>
{arms}
<h2>Every wire's signal</h2>
<p class="muted">Drag to zoom, shift-drag or the toolbar to pan, double-click to reset, click a
legend entry to hide or show that signal; {note}.</p>
<div class="plots">{''.join(_signal_cards(result, step))}</div>
</body></html>
"""


def write_report(result, path):
    """Write the report to `path` (atomically) and return it."""
    write_text(path, render(result))
    return path
