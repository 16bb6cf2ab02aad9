"""The cache folder of the fused engine's machine code ($BLOCKSIM_CACHE, else
~/.cache/blocksim/fused, ours alone): its files, what they take, and their pruning to
MAX_BYTES and MAX_AGE, least recently used first (a file's modification time is its last
use). Both compilers (blocksim.backends.native, and numba by blocksim.backends.modules)
keep their machine code here.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

MAX_BYTES = 256 * 2 ** 20     # the cache folder's machine code, at most
MAX_AGE = 30 * 86400          # seconds a file of it is kept unused


def folder(create: bool = True) -> Path:
    """$BLOCKSIM_CACHE, else ~/.cache/blocksim/fused: ours alone (mode 0700)."""
    path = Path(os.environ.get("BLOCKSIM_CACHE") or
                Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
                / "blocksim" / "fused")
    if create:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        if sys.platform != "win32" and path.stat().st_mode & 0o077:
            os.chmod(path, 0o700)
    return path


def files(path: Path) -> list[Path]:
    """The cache folder's files: the native compiler's, numba's modules and numba's own."""
    return [*path.glob("native_*.o"), *path.glob("blocksim_fused_*.py"),
            *path.glob("__pycache__/blocksim_fused_*")]


def info(path: Path) -> dict:
    """The cache folder and, for the native compiler's files and numba's, how many and their
    bytes."""
    kinds = {"native machine code": [*path.glob("native_*.o")],
             "numba modules": [*path.glob("blocksim_fused_*.py"),
                               *path.glob("__pycache__/blocksim_fused_*")]}
    return {"folder": str(path),
            "files": {kind: (len(found), sum(f.stat().st_size for f in found))
                      for kind, found in kinds.items()}}


def prune(path: Path, max_bytes: int = MAX_BYTES, max_age: float = MAX_AGE,
          now: float | None = None) -> list[Path]:
    """The cache folder's files unused (their modification time) for `max_age` seconds
    removed, then the least recently used until they take `max_bytes` at most; those
    removed."""
    now = time.time() if now is None else now
    kept = []
    for file in files(path):
        try:
            kept.append((file.stat().st_mtime, file.stat().st_size, file))
        except FileNotFoundError:  # removed by another process meanwhile
            continue
    kept.sort()
    total, removed = sum(size for _, size, _ in kept), []
    for used_at, size, file in kept:
        if now - used_at <= max_age and total <= max_bytes:
            break
        file.unlink(missing_ok=True)
        total -= size
        removed.append(file)
    return removed


def clear(path: Path) -> int:
    """Every file of the cache folder removed; how many."""
    removed = files(path)
    for file in removed:
        file.unlink(missing_ok=True)
    shutil.rmtree(path / "__pycache__", ignore_errors=True)
    return len(removed)
