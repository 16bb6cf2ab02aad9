"""The Sphinx extension that writes the generated pages before Sphinx reads any: the gallery
(gallery.py, render.py) and the block reference (blockref.py). A block type without
reference text stops the build."""

from __future__ import annotations

from pathlib import Path

from sphinx.errors import ExtensionError
from sphinx.util import logging

import blockref
import gallery
import render

LOG = logging.getLogger(__name__)


def _write(path: Path, text: str) -> None:
    """Write `text` unless the file holds it already (so Sphinx rereads only what changed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _stale(path: Path, images: Path, newest: float) -> bool:
    """Whether a diagram's pictures are older than the file or than blocksim's code."""
    note = images / path.parent.name / f"{path.stem}.md"
    return not note.exists() or note.stat().st_mtime < max(path.stat().st_mtime, newest)


def generate(app) -> None:
    source = Path(app.srcdir)
    lacking = blockref.incomplete()
    if lacking:
        raise ExtensionError("block types without reference text: " + "; ".join(
            f"{name} lacks {', '.join(lacks)}" for name, lacks in lacking.items()))
    _write(source / "reference" / "blocks.md", blockref.page())

    files = gallery.diagram_files()
    images = source / "_generated"
    newest = max(p.stat().st_mtime for p in (gallery.ROOT / "blocksim").rglob("*.py"))
    stale = [f for f in files if _stale(f, images, newest)]
    if stale:
        LOG.info(f"gallery: running {len(stale)} diagrams")
        for path, outcome in render.render_all(stale, images).items():
            (images / path.parent.name / f"{path.stem}.md").write_text(outcome)
    pages = source / "gallery"
    wanted = {pages / path.parent.name / f"{path.stem}.md" for path in files}
    for old in pages.glob("*/*.md"):  # a diagram removed since the last build
        if old not in wanted:
            old.unlink()
    for path in files:
        outcome = (images / path.parent.name / f"{path.stem}.md").read_text()
        _write(pages / path.parent.name / f"{path.stem}.md", gallery.page(path, outcome))
    _write(pages / "index.md", gallery.index(files))


def plain(lines: list[str]) -> None:
    """Docstrings and click's help are plain text with `code` in backticks (the conf's default
    role): escape what reStructuredText would read as markup, `*` and `|`, in place."""
    lines[:] = [line.replace("*", "\\*").replace("|", "\\|") for line in lines]


def _docstring(app, what, name, obj, options, lines) -> None:
    plain(lines)


def _click(app, ctx, lines) -> None:
    plain(lines)


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", _docstring)
    for part in ("description", "options", "arguments", "epilog"):
        app.connect(f"sphinx-click-process-{part}", _click)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
