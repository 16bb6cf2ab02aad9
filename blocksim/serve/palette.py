"""The editor's palette: every block type of `blocksim blocks` (plugins included), grouped by
family, each with its symbol as `blocksim draw` writes it in the box, its equation, ports and
parameters.

A family is the library module a type comes from (sources, math, robot, ...); a plugin's
types form the family of its distribution, registered ones the family "registered". The
symbol is the type's own `label()` drawn by matplotlib's mathtext, as a small SVG.
"""

from __future__ import annotations

import inspect
import io
import math
from functools import lru_cache

from ..framework.block import REQUIRED
from ..library import CATALOGUE
from ..present.catalogue import _names, _ports
from ..present.draw import INK, SIZES, _style

SUBSYSTEM_ENTRY = {"type": "Subsystem", "family": "subsystem", "equation":
                   "a diagram used as one block: its blocks named NAME.block", "symbol": "",
                   "inputs": "its Inports", "outputs": "its Outports", "origin": "blocksim",
                   "summary": "another diagram used as one block", "params": [
                       {"name": "diagram", "doc": "the inner diagram inline", "required": False,
                        "default": None, "kind": "any", "choices": []}]}


def _family(cls) -> str:
    if cls.origin == "register":
        return "registered"
    if cls.origin != "blocksim":
        return cls.origin
    return cls.__module__.rsplit(".", 1)[-1]


def _label(cls) -> str:
    """The type's box text where it does not depend on its parameters, else ""."""
    try:
        label = cls.label(cls.__new__(cls))
    except Exception:  # noqa: BLE001 (a label that reads a parameter: the type's name says it)
        return ""
    return "" if label == cls.type_name else label


@lru_cache(maxsize=512)
def symbol(text: str) -> str:
    """`text` (mathtext) as a small SVG, as the drawing's boxes show it ("" for none)."""
    if not text:
        return ""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    with _style():
        figure = Figure(figsize=(1.2, 0.5), dpi=72)
        FigureCanvasAgg(figure)
        figure.text(0.5, 0.5, text, ha="center", va="center", fontsize=SIZES["box"],
                    color=INK, linespacing=1.1)
        buffer = io.StringIO()
        try:
            figure.savefig(buffer, format="svg", metadata={"Date": None}, transparent=True)
        except ValueError:  # mathtext it cannot parse: the text as it is
            return ""
    svg = buffer.getvalue()
    return svg[svg.index("<svg"):]


def _default(value):
    if value is REQUIRED:
        return None
    if isinstance(value, float) and not math.isfinite(value) or \
            not isinstance(value, (int, float, str, bool, type(None))):
        return repr(value)  # inf, a tuple: as Python writes it
    return value


def entries() -> list[dict]:
    """Each block type as the palette shows it, in the catalogue's order."""
    found = []
    for name, cls in CATALOGUE.items():
        inputs, outputs = _ports(cls)
        found.append({"type": name, "family": _family(cls), "equation": cls.equation,
                      "symbol": symbol(_label(cls)), "inputs": _names(inputs),
                      "outputs": _names(outputs), "origin": cls.origin,
                      "summary": (inspect.getdoc(cls) or "").splitlines()[0] if inspect.getdoc(cls) else "",
                      "params": [{"name": p.name, "doc": p.doc, "required": p.required,
                                  "default": _default(p.default), "kind": p.kind,
                                  "choices": list(p.choices)} for p in cls.params]})
    found.append(SUBSYSTEM_ENTRY)
    return found
