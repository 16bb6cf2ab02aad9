"""The served diagram's folder, the only place the explorer reads or writes.

A path from the page is taken relative to the folder and refused when it leaves it, by `..`,
by an absolute path or through a symbolic link. Saving writes the diagram atomically and keeps
the file it replaces as FILE.bak, so a save is undone by hand.
"""

from __future__ import annotations

from pathlib import Path

from ..atomic import write_text

MAX_READ = 1_000_000  # bytes of a text file the page may read


class OutsideFolder(PermissionError):
    """A path that leaves the served folder."""


class Folder:
    """The folder of the served diagram `path`."""

    def __init__(self, path, root=None):
        self.diagram = Path(path).resolve()
        self.root = Path(root) if root is not None else self.diagram.parent

    def opened(self, relative: str) -> "Folder":
        """The folder with the diagram `relative` (a file subsystem's) served instead: read
        and saved in the same folder (OutsideFolder, FileNotFoundError when it is not one)."""
        path = self.inside(relative)
        if path.suffix.lower() not in (".yaml", ".yml") or not path.is_file():
            raise FileNotFoundError(f"no diagram file {relative!r} in {self.root.name}/")
        return Folder(path, self.root)

    def inside(self, relative: str) -> Path:
        """The real path of `relative` in the folder; OutsideFolder when it is not in it."""
        try:
            path = (self.root / relative).resolve()
        except (OSError, ValueError, RuntimeError):  # a NUL byte, a symlink loop
            raise OutsideFolder(f"not a path in {self.root.name}/: {relative!r}") from None
        if not path.is_relative_to(self.root):
            raise OutsideFolder(f"{relative!r} is outside {self.root.name}/")
        return path

    def read(self, relative: str) -> str:
        """The text of a file in the folder (FileNotFoundError, OutsideFolder, ValueError)."""
        path = self.inside(relative)
        with open(path, "rb") as handle:
            data = handle.read(MAX_READ + 1)
        if len(data) > MAX_READ:
            raise ValueError(f"{relative} is larger than {MAX_READ} bytes")
        return data.decode("utf-8")

    def save(self, text: str) -> Path:
        """Write `text` over the diagram, the old file kept beside it as FILE.bak; the backup's
        path."""
        backup = self.diagram.with_name(self.diagram.name + ".bak")
        if self.diagram.exists():
            write_text(backup, self.diagram.read_text(encoding="utf-8"))
        write_text(self.diagram, text)
        return backup
