"""The block catalogue as text for `blocksim blocks`: ports, parameters and equation of each type."""

from __future__ import annotations

import inspect
import re

from ..errors import DiagramError, suggest
from ..framework.block import REQUIRED
from ..library import CATALOGUE


def _ports(cls) -> tuple[str, str]:
    """Inputs and outputs of a type as its docstring's `Ports: inputs -> outputs` line says."""
    for line in inspect.getdoc(cls).splitlines():
        if line.strip().startswith("Ports:"):
            inputs, _, outputs = line.split(":", 1)[1].partition("->")
            return inputs.strip(), outputs.strip().rstrip(".")
    return "", ""


PORT = re.compile(r"\(none\)|[A-Za-z_]\w*( \.\.\. [A-Za-z_]\w*)?")


def _names(ports: str) -> str:
    """The port names alone: `pos, vel, acc, each a vector of n` -> `pos, vel, acc`."""
    names = []
    for item in ports.split(" (")[0].split(","):
        if not PORT.fullmatch(item.strip().rstrip(".")):
            break
        names.append(item.strip().rstrip("."))
    return ", ".join(names)


def overview() -> str:
    rows = [("type", "inputs", "outputs", "equation")]
    for name, cls in CATALOGUE.items():
        inputs, outputs = _ports(cls)
        rows.append((name, _names(inputs), _names(outputs), cls.equation))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    lines = [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]}" for r in rows]
    return "\n".join(lines) + "\n\n`blocksim blocks TYPE` shows one type's parameters."


def describe(name: str) -> str:
    cls = CATALOGUE.get(name)
    if cls is None:
        raise DiagramError(f"unknown block type '{name}'",
                           hint=suggest(name, CATALOGUE) or "run `blocksim blocks` for the list")
    inputs, outputs = _ports(cls)
    doc = inspect.getdoc(cls).splitlines()
    lines = [f"{name}: {doc[0]}", "", f"  inputs:   {inputs or '(none)'}",
             f"  outputs:  {outputs or '(none)'}", f"  equation: {cls.equation}", "",
             "  parameters:"]
    for param in cls.params:
        default = "required" if param.default is REQUIRED else f"default {param.default!r}"
        choices = f" [{', '.join(param.choices)}]" if param.choices else ""
        lines.append(f"    {param.name:<10} {param.doc}{choices} ({default})")
    if not cls.params:
        lines.append("    (none)")
    return "\n".join(lines)
