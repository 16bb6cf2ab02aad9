"""Atomic output files: written beside their place under a temporary name, then renamed.

A reader (or a run stopped halfway) sees the old file or the new one, never part of one: the
new one is complete, flushed to disk and given the permissions a plain `open` would have given
it before one `os.replace` puts it in place. An error or an interrupt on the way leaves the old
file as it was and removes the temporary one.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import ExitStack, contextmanager
from pathlib import Path


def _umask() -> int:
    """The process's umask, read without changing it where Linux shows it."""
    try:
        with open("/proc/self/status") as status:
            return int(next(line for line in status if line.startswith("Umask:")).split()[1], 8)
    except (OSError, StopIteration, ValueError):
        mask = os.umask(0o022)
        os.umask(mask)
        return mask


def _settle(temporary: str, path: Path) -> None:
    """Give the temporary file the mode `path` has (or a new file would get), and flush it."""
    try:
        mode = os.stat(path).st_mode & 0o7777
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    os.chmod(temporary, mode)            # mkstemp makes it 0600
    handle = os.open(temporary, os.O_RDWR)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


@contextmanager
def atomic_path(path):
    """Yield a temporary path in the same folder; on success it replaces `path` in one rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        yield Path(temporary)
        _settle(temporary, path)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


@contextmanager
def atomic_paths(*paths):
    """Temporary paths for several files that are renamed into place together, in the order
    given, once all of them are written: a failure while writing any leaves all as they were."""
    with ExitStack() as stack:
        temporaries = [stack.enter_context(atomic_path(path)) for path in reversed(paths)]
        yield temporaries[::-1]


def write_text(path, text: str) -> None:
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
