"""The gallery: one page per shipped diagram (every diagrams/*/*.yaml), written at build time
from the file itself: its drawing, the law of its header comment, its key plots (each error
against its law, each Scope) and the command that runs it. A new folder or file appears by
itself; nothing is pasted in."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"
SHORT = 3.0  # seconds: the gallery runs each diagram this long at most, where its law shows
FOLDERS = {  # the order and titles of the folders known today; others follow by name
    "lecture38": "The lecture's schemes (lecture 38, kinematic control)",
    "toolbox": "The toolbox: what a student meets next",
    "discrete": "Sampled control",
    "control": "Digital controllers",
    "subsystems": "Subsystems",
    "dynamics": "Robot dynamics",
    "hybrid": "Hybrid time: breakpoints and events",
}


def diagram_files() -> list[Path]:
    """Every shipped diagram, in gallery order: the known folders first, then the rest."""
    files = sorted(DIAGRAMS.glob("*/*.yaml"))
    order = {name: i for i, name in enumerate(FOLDERS)}
    return sorted(files, key=lambda f: (order.get(f.parent.name, len(order)), f.parent.name, f.name))


def page_name(path: Path) -> str:
    """The gallery page's document name, e.g. 'gallery/lecture38/task_space_control'."""
    return f"gallery/{path.parent.name}/{path.stem}"


def header(path: Path) -> str:
    """The file's opening comment, its law, without the '# ' marks."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(re.sub(r"^# ?", "", line))
    return "\n".join(lines).strip()


def info(path: Path) -> dict:
    """The file's title, description and simulated time, read from its YAML."""
    data = yaml.safe_load(path.read_text()) or {}
    simulation = data.get("simulation") or {}
    return {"title": str(data.get("title") or path.stem.replace("_", " ")),
            "description": str(data.get("description") or ""),
            "t_final": simulation.get("t_final")}


def page(path: Path, outcome: str) -> str:
    """The page's MyST source; `outcome` says what the short run gave (its plots or error)."""
    relative = path.relative_to(ROOT).as_posix()
    meta = info(path)
    law = header(path) or "(the file has no header comment)"
    return f"""# {meta["title"]}

`{relative}`: {meta["description"]}

```{{image}} /_generated/{path.parent.name}/{path.stem}.svg
:alt: the drawing of {relative}
:class: diagram
```

## The law

```text
{law}
```

## Run it

```sh
blocksim run {relative}
blocksim draw {relative} -o {path.stem}.svg
blocksim serve {relative}
```

## Key plots

{outcome}

## The file

```{{literalinclude}} /../{relative}
:language: yaml
```
"""


def index(files: list[Path]) -> str:
    """The gallery's front page: each folder's diagrams, each a thumbnail of its drawing, its
    title and its description."""
    parts = ["# Gallery", "",
             "Every diagram shipped in `diagrams/`, one page each, made when the site is built "
             "from the file itself: its drawing, the law in its header comment, its key plots "
             f"(each run for its first {SHORT:g} s at most) and the commands that run it.", ""]
    for folder in dict.fromkeys(f.parent.name for f in files):
        members = [f for f in files if f.parent.name == folder]
        parts += [f"## {FOLDERS.get(folder, folder.replace('_', ' ').capitalize())}", "",
                  "```{toctree}", ":hidden:", ""]
        parts += [f"/{page_name(f)}" for f in members]
        parts += ["```", "", ":::{container} gallery-index", "| | |", "|---|---|"]
        for f in members:
            meta, link = info(f), f"/{page_name(f)}.md"
            description = meta["description"].replace("|", "\\|")
            parts.append(f"| [![{f.name}](/_generated/{folder}/{f.stem}.svg)]({link}) | "
                         f"[{meta['title']}]({link})<br>`{description}` |")
        parts += [":::", ""]
    return "\n".join(parts)


def short_time(t_final) -> float:
    """The gallery's run time: the file's t_final, at most SHORT."""
    return min(float(t_final), SHORT) if t_final else SHORT
