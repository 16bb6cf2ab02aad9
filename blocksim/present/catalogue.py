"""The block catalogue as text for `blocksim blocks`: ports, parameters, equation and origin
(blocksim, `register`, or the plugin's distribution) of each type."""

from __future__ import annotations

import inspect
import itertools
import re
import textwrap

from ..errors import DiagramError, suggest
from ..files.spec import SUBSYSTEM
from ..framework.block import REQUIRED
from ..library import CATALOGUE


WIDTH = 100  # columns of `blocksim blocks TYPE`; longer entries wrap between words


def _ports(cls) -> tuple[str, str]:
    """Inputs and outputs of a type as its docstring's `Ports: inputs -> outputs` paragraph
    says (it may run over several lines)."""
    lines = (inspect.getdoc(cls) or "").splitlines()
    for n, line in enumerate(lines):
        if line.strip().startswith("Ports:"):
            paragraph = list(itertools.takewhile(str.strip, lines[n:]))
            text = " ".join(part.strip() for part in paragraph)
            inputs, _, outputs = text.split(":", 1)[1].partition("->")
            return inputs.strip(), outputs.strip().rstrip(".")
    return "", ""


def _default(param) -> str:
    """The parameter's default as the file would write it, or what leaving it out means."""
    value = param.default
    if value is REQUIRED:
        return " (required)"
    if "default" in param.doc or "if not given" in param.doc:
        return ""  # the text says it
    if value is None:
        return " (optional)"
    if isinstance(value, bool):
        return f" (default {str(value).lower()})"
    if isinstance(value, str):
        return f' (default "{value}")'
    if isinstance(value, float):
        return f" (default {value:g})"
    if isinstance(value, tuple):
        return f" (default {list(value)})"
    return f" (default {value!r})"


def _wrapped(head: str, text: str, indent: int) -> list[str]:
    """`head` then `text`, wrapped between words within WIDTH columns."""
    return textwrap.wrap(text, WIDTH, initial_indent=head, subsequent_indent=" " * indent,
                         break_long_words=False, break_on_hyphens=False) or [head.rstrip()]


PORT = re.compile(r"\(none\)|[A-Za-z_]\w*( \.\.\. [A-Za-z_]\w*)?")


def _names(ports: str) -> str:
    """The port names alone: `pos, vel, acc, each a vector of n` -> `pos, vel, acc`."""
    names = []
    for item in ports.split(" (")[0].split(","):
        if not PORT.fullmatch(item.strip().rstrip(".")):
            break
        names.append(item.strip().rstrip("."))
    return ", ".join(names)


SUBSYSTEM_ROW = (SUBSYSTEM, "its Inports", "its Outports", "blocksim",
                 "a diagram used as one block: its blocks named NAME.block")
SUBSYSTEM_TEXT = f"""{SUBSYSTEM}: another diagram used as one block, flattened when the diagram is built.

  inputs:   the inner diagram's Inport blocks, by their names (NAME.port)
  outputs:  the inner diagram's Outport blocks, by their names
  equation: the inner diagram's; its blocks are named NAME.block in traces, --set and errors
  origin:   blocksim

  parameters:
    file       the inner diagram's file, relative to this one and inside its folder
    diagram    the inner diagram inline, instead of file
    set        overrides inside it, e.g. {{arm.links: [1.0, 0.8]}} (default none)"""


def overview() -> str:
    rows = [("type", "inputs", "outputs", "origin", "equation")]
    for name, cls in CATALOGUE.items():
        inputs, outputs = _ports(cls)
        rows.append((name, _names(inputs), _names(outputs), cls.origin, cls.equation))
    rows.append(SUBSYSTEM_ROW)
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = ["  ".join(f"{cell:<{width}}" for cell, width in zip(row, widths)) + f"  {row[4]}"
             for row in rows]
    return "\n".join(lines) + "\n\n`blocksim blocks TYPE` shows one type's parameters."


def describe(name: str) -> str:
    if name == SUBSYSTEM:
        return SUBSYSTEM_TEXT
    cls = CATALOGUE.get(name)
    if cls is None:
        raise DiagramError(f"unknown block type '{name}'", hint=suggest(name, [*CATALOGUE, SUBSYSTEM])
                           or "run `blocksim blocks` for the list")
    inputs, outputs = _ports(cls)
    doc = (inspect.getdoc(cls) or "").split("\n\n")[0]
    lines = [*_wrapped(f"{name}: ", " ".join(doc.split()), 2), "",
             *_wrapped("  inputs:   ", inputs or "(none)", 12),
             *_wrapped("  outputs:  ", outputs or "(none)", 12),
             *_wrapped("  equation: ", cls.equation, 12),
             f"  origin:   {cls.origin}", "", "  parameters:"]
    for param in cls.params:
        choices = f" [{', '.join(param.choices)}]" if param.choices else ""
        lines += _wrapped(f"    {param.name:<10} ", f"{param.doc}{choices}{_default(param)}", 15)
    if not cls.params:
        lines.append("    (none)")
    return "\n".join(lines)
