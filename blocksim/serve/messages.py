"""What the explorer's server tells the page, as JSON-ready dicts: the diagram (its drawing,
parameters with slider ranges, blocks), a text's errors, and a run's plots.

The plots are blocksim.present.figures', thinned to MAX_POINTS samples. A trace on a linear
axis is rounded to DIGITS significant digits of its largest value (more than a screen shows,
half the bytes, a third of the time to write); one on a log axis keeps every digit. A value
that is not finite becomes null, which plotly.js draws as a gap.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import DiagramError, DiagramErrors
from ..present.figures import plots, stride
from ..solvers import SOLVERS
from .edits import param_texts

MAX_POINTS = 1000  # samples per trace on the page (about its width in pixels); export gives all
MAX_EVENTS = 1000  # event times marked on the page's time axes (run.json keeps 10,000)
DIGITS = 6
STEPS = 200        # positions of a slider between its ends


def _numbers(values, log: bool = False) -> list:
    array = np.asarray(values, dtype=float).ravel()
    finite = np.isfinite(array)
    largest = np.abs(array[finite]).max(initial=0.0)
    if not log and largest > 0:
        array = np.round(array, DIGITS - 1 - math.floor(math.log10(largest)))
    if finite.all():
        return array.tolist()
    return [v if ok else None for v, ok in zip(array.tolist(), finite.tolist())]


def slider(value: float) -> dict:
    """A slider's range from the value it starts at: 0 to 4x the value (so a gain can go to
    zero), or -1 to 1 around zero; the step a round number near 1/STEPS of the range."""
    low, high = (0.0, 4 * value) if value > 0 else (4 * value, 0.0) if value < 0 else (-1.0, 1.0)
    step = 10 ** math.floor(math.log10((high - low) / STEPS))
    return {"min": low, "max": high, "step": step}


def parameters(spec, diagram) -> list[dict]:
    """Each parameter of `parameters:`: a number literal gets a slider, an array a text box,
    an expression is shown with its value."""
    rows = []
    for name, raw in spec.parameters.items():
        value = diagram.parameters.get(name) if diagram is not None else None
        shown = np.asarray(value).tolist() if value is not None else None
        row = {"name": name, "value": shown, "text": str(raw), "line": spec.parameters.line_of(name)}
        if isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw):
            row.update(kind="number", **slider(float(raw)))
        elif isinstance(raw, list):
            row["kind"] = "array"
        else:
            row["kind"] = "expression"
        rows.append(row)
    return rows


def blocks(spec, diagram, text: str | None = None) -> dict:
    """Each block as the page shows it when clicked: type, equation, line, parameters (the
    text of each, as the file writes it; `text`: a subsystem's diagram, as its own file)."""
    shown, written = {}, param_texts(spec.text or "" if text is None else text)
    for name, block in spec.blocks.items():
        built = diagram.blocks.get(name) if diagram is not None else None
        texts = written.get(name, {})
        shown[name] = {"type": block.type, "line": block.line,
                       "equation": getattr(built, "equation", "") or "",
                       "params": {key: texts.get(key, str(value))
                                  for key, value in block.params.items()}}
    return shown


def diagram_message(spec, diagram, geometry: dict, text: str, client: str, seq: int) -> dict:
    """A valid diagram; its drawing is added by the session (blocksim/serve/canvas.py)."""
    settings = diagram.settings
    return {"type": "diagram", "seq": seq, "client": client, "file": Path(spec.file).name,
            "title": diagram.title or Path(spec.file).stem, "description": diagram.description,
            "text": text, "geometry": geometry, "draft": False, "to_do": [],
            "parameters": parameters(spec, diagram), "blocks": blocks(spec, diagram),
            "settings": {"t_final": settings.t_final, "dt": settings.dt,
                         "solver": settings.solver}, "solvers": list(SOLVERS)}


def draft_message(examined, geometry: dict, client: str, seq: int) -> dict:
    """A diagram still being drawn: drawn, with what is still to do (inputs to wire,
    parameters to set); not run."""
    spec = examined.spec
    return {"type": "diagram", "seq": seq, "client": client, "file": Path(spec.file).name,
            "title": spec.title or Path(spec.file).stem, "description": spec.description,
            "text": examined.text, "geometry": geometry, "draft": True,
            "to_do": [{"line": e.line, "message": str(e), "block": e.block}
                      for e in examined.to_do],
            "parameters": parameters(spec, None), "blocks": blocks(spec, None),
            "settings": {}, "solvers": list(SOLVERS)}


def errors_message(error: DiagramError, seq: int) -> dict:
    """The errors as the CLI prints them (without `error: `), each with its line."""
    each = error.errors if isinstance(error, DiagramErrors) else [error]
    return {"type": "errors", "seq": seq,
            "errors": [{"line": e.line, "message": str(e), "block": e.block} for e in each]}


def result_message(result, seq: int, status: str, message: str = "") -> dict:
    """A run's plots, all over one thinned time axis, and the times of its first MAX_EVENTS
    events (marked on the time axes)."""
    step = stride(result, MAX_POINTS)
    shown = [{"id": p.id, "group": p.group, "title": p.title, "log": p.log, "signal": p.signal,
              "traces": [{"name": t.name, "y": _numbers(t.y, p.log), "color": t.color, "dash": t.dash}
                         for t in p.traces]}
             for p in plots(result, step)] if len(result.t) else []
    return {"type": "result", "seq": seq, "status": status, "message": message,
            "engine": result.engine, "wall_time": result.wall_time, "samples": len(result.t),
            "t_end": float(result.t[-1]) if len(result.t) else None,
            "t": _numbers(result.t[::step]), "plots": shown,
            "events": [e["t"] for e in result.events[:MAX_EVENTS]]}
