"""The block reference: one entry per type in the catalogue `blocksim blocks` prints, grouped
by family (the library module, or the plugin's origin), written at build time from each type's
own text: its docstring, ports, equation and parameters. A type without that text is a missing
entry, which fails the build (and tests/test_docs.py)."""

from __future__ import annotations

import inspect
import sys


def _catalogue():
    from blocksim.library import CATALOGUE
    return CATALOGUE


def _ports(cls) -> tuple[str, str]:
    from blocksim.present.catalogue import _ports
    return _ports(cls)


def missing(cls) -> list[str]:
    """What reference text the type lacks: its summary, Ports line, equation, parameter docs."""
    lacks = []
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")  # its own, not Block's
    if not doc.strip():
        lacks.append("a docstring")
    if not any(line.strip().startswith("Ports:") for line in doc.splitlines()):
        lacks.append("a 'Ports: inputs -> outputs' line in its docstring")
    if not (getattr(cls, "equation", "") or "").strip():
        lacks.append("an equation")
    lacks += [f"a doc for parameter '{p.name}'" for p in cls.params if not p.doc.strip()]
    return lacks


def incomplete() -> dict[str, list[str]]:
    """Every catalogue type that lacks reference text, with what it lacks."""
    return {name: lacks for name, cls in _catalogue().items() if (lacks := missing(cls))}


def family(cls) -> str:
    """The family heading of a type: its library module's summary (before any colon), or its
    origin."""
    if cls.origin != "blocksim":
        return f"From {cls.origin}"
    module = sys.modules[cls.__module__]
    summary = (inspect.getdoc(module) or cls.__module__).splitlines()[0]
    return summary.split(":")[0].rstrip(".")


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def entry(name: str, cls) -> str:
    """One type's reference entry in MyST markdown."""
    from blocksim.framework.block import REQUIRED
    doc = (inspect.getdoc(cls) or "").splitlines()
    body = [line for line in doc[1:] if not line.strip().startswith("Ports:")]
    inputs, outputs = _ports(cls)
    lines = [f"(block-{name.lower()})=", f"### {name}", "", doc[0], "",
             "| | |", "|---|---|",
             f"| inputs | {_cell(inputs) or '(none)'} |",
             f"| outputs | {_cell(outputs) or '(none)'} |",
             f"| equation | `{_cell(cls.equation)}` |",
             f"| origin | {cls.origin} |", ""]
    if "\n".join(body).strip():
        lines += ["\n".join(body).strip(), ""]
    if cls.params:
        lines += ["| parameter | meaning | default |", "|---|---|---|"]
        for p in cls.params:
            choices = f" (one of {', '.join(f'`{c}`' for c in p.choices)})" if p.choices else ""
            default = "required" if p.default is REQUIRED else f"`{p.default!r}`"
            lines.append(f"| `{p.name}` | {_cell(p.doc)}{choices} | {default} |")
        lines.append("")
    else:
        lines += ["No parameters.", ""]
    lines += [f"`blocksim blocks {name}` prints the same.", ""]
    return "\n".join(lines)


def page() -> str:
    """The whole reference page: every type, by family, then Subsystem."""
    from blocksim.present.catalogue import SUBSYSTEM_TEXT
    catalogue = _catalogue()
    families: dict[str, list[str]] = {}
    for name, cls in catalogue.items():
        families.setdefault(family(cls), []).append(name)
    parts = ["# Block types", "",
             f"Every type `blocksim blocks` lists ({len(catalogue) + 1} here, Subsystem "
             "included), from each type's own text: this page is written when the site is "
             "built, so a type of a new family, or of an installed plugin, appears by itself. "
             "Each block also takes `label:` and `layout:` (for pictures) and, for a sampled "
             "block, `sample_time:` and `offset:` (see [the format](format.md)).", ""]
    for heading, names in families.items():
        parts += [f"## {heading}", ""]
        parts += [entry(name, catalogue[name]) for name in names]
    parts += ["## Subsystems", "", "(block-subsystem)=", "### Subsystem", "", "```text",
              SUBSYSTEM_TEXT, "```", "", "See [subsystems in the format](format.md#subsystems).", ""]
    return "\n".join(parts)
