"""The fused engine's generated modules on disk, where numba's cache keeps their machine code.

A module is named by the hash of its source and written once into the cache folder
($BLOCKSIM_CACHE, else ~/.cache/blocksim/fused, ours alone); numba caches each compiled
function next to it (`__pycache__/<module>.<function>-<line>.py<version>.nbi`), so a later
process that generates the same source loads the machine code instead of compiling it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

from ..atomic import atomic_path
from ..errors import DiagramError

_MODULES: dict[str, object] = {}


def name(source: str) -> str:
    return f"blocksim_fused_{hashlib.sha256(source.encode()).hexdigest()[:24]}"


def load(source: str):
    """The module of `source`, imported from the cache folder (numba compiles its functions
    at their first call, or loads them from its cache)."""
    module = name(source)
    if module in _MODULES:
        return _MODULES[module]
    try:
        import numba  # noqa: F401
    except ImportError:
        raise DiagramError("the fused mode needs numba",
                           hint="pip install 'blocksim[fast]'") from None
    path = folder() / f"{module}.py"
    if not path.exists() or path.read_text() != source:
        with atomic_path(path) as temporary:
            temporary.write_text(source)
    spec = importlib.util.spec_from_file_location(module, path)
    loaded = importlib.util.module_from_spec(spec)
    sys.modules[module] = loaded  # numba's cache finds the module it compiled by its name
    spec.loader.exec_module(loaded)
    _MODULES[module] = loaded
    return loaded


def status(source: str) -> str:
    """"loaded" (in this process), "cached" (numba's disk cache holds its machine code) or
    "new" (it would be compiled)."""
    module = name(source)
    if module in _MODULES:
        return "loaded"
    path = folder(create=False) / f"{module}.py"
    if (path.exists() and path.read_text() == source
            and any((path.parent / "__pycache__").glob(f"{module}.run-*.nbi"))):
        return "cached"
    return "new"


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
