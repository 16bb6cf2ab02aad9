"""The fused engine's generated modules, compiled: by llvmlite alone where the source is in
its subset (blocksim.backends.native, every module blocksim writes today), else by numba,
whose disk cache keeps their machine code.

$BLOCKSIM_COMPILER chooses: "native" (the default) or "numba". For numba a module is named
by the hash of its source and written once into the cache folder ($BLOCKSIM_CACHE, else
~/.cache/blocksim/fused, ours alone); numba caches each compiled function next to it
(`__pycache__/<module>.<function>-<line>.py<version>.nbi`), so a later process that
generates the same source loads the machine code instead of compiling it. The native
compiler keeps nothing on disk: it compiles a module in a tenth of a second or so.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

from ..atomic import atomic_path
from ..errors import DiagramError

COMPILERS = ("native", "numba")
_MODULES: dict[str, object] = {}


def name(source: str) -> str:
    return f"blocksim_fused_{hashlib.sha256(source.encode()).hexdigest()[:24]}"


def compiler() -> str:
    """$BLOCKSIM_COMPILER, checked: which compiler the fused engine uses."""
    chosen = os.environ.get("BLOCKSIM_COMPILER") or "native"
    if chosen not in COMPILERS:
        raise DiagramError(f"unknown compiler BLOCKSIM_COMPILER={chosen!r}",
                           hint=f"compilers: {', '.join(COMPILERS)}")
    return chosen


def load(source: str):
    """The module of `source`, whose functions compile at their first call (the native
    compiler's, falling back to numba for what it has not, or numba's)."""
    module = name(source)
    if module not in _MODULES:
        _MODULES[module] = _native(source) if compiler() == "native" else _numba(source)
    return _MODULES[module]


def _native(source: str):
    try:
        from .subset import Unsupported
        from .native import Module
    except ImportError:  # no llvmlite
        return _numba(source)
    try:
        return Module(source, fallback=lambda: _numba(source), cache=folder())
    except Unsupported:
        return _numba(source)


def _numba(source: str):
    """The module imported from the cache folder (numba compiles its functions at their
    first call, or loads them from its cache)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        raise DiagramError("the fused mode needs llvmlite or numba",
                           hint="pip install 'blocksim[fast]'") from None
    module = name(source)
    if module in sys.modules:
        return sys.modules[module]
    path = folder() / f"{module}.py"
    if not path.exists() or path.read_text() != source:
        with atomic_path(path) as temporary:
            temporary.write_text(source)
    spec = importlib.util.spec_from_file_location(module, path)
    loaded = importlib.util.module_from_spec(spec)
    sys.modules[module] = loaded  # numba's cache finds the module it compiled by its name
    spec.loader.exec_module(loaded)
    return loaded


def status(source: str) -> str:
    """"loaded" (in this process), "cached" (the compiler's machine code of it is on disk)
    or "new" (it would be compiled)."""
    module = name(source)
    if module in _MODULES:
        return "loaded"
    if native():
        from .native import cached
        return "cached" if cached(source, folder(create=False)) else "new"
    path = folder(create=False) / f"{module}.py"
    if (path.exists() and path.read_text() == source
            and any((path.parent / "__pycache__").glob(f"{module}.run-*.nbi"))):
        return "cached"
    return "new"


def available() -> bool:
    """Whether a compiler is installed (llvmlite, or numba, which brings it)."""
    return any(importlib.util.find_spec(name) is not None for name in ("llvmlite", "numba"))


def native() -> bool:
    """Whether the native compiler compiles (chosen, and llvmlite installed)."""
    return compiler() == "native" and importlib.util.find_spec("llvmlite") is not None


def used() -> str:
    """The compiler that compiles: "native" or "numba"."""
    return "native" if native() else "numba"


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
