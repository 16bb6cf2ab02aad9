"""The fused engine's generated modules, compiled: by llvmlite alone where the source is in
its subset (blocksim.backends.native, every module blocksim writes today), else by numba.

$BLOCKSIM_COMPILER chooses: "native" (the default) or "numba". Both keep machine code in the
cache folder ($BLOCKSIM_CACHE, else ~/.cache/blocksim/fused, ours alone): the native
compiler an object file for each function and argument types (`native_<hash>_<name>_<hash>.o`,
its SHA-256 first); numba the module, named by the hash of its source, and each compiled
function next to it (`__pycache__/<module>.<function>-<line>.py<version>.nbi`). A later
process that generates the same source loads the machine code instead of compiling it. The
folder is pruned to its size and age limits, least recently used first
(blocksim.backends.cache); `blocksim cache info|clear` shows and empties it.

The modules of this process are kept for LOADED modules at most, least recently used first:
a long `blocksim serve` session compiles a module for each edit, and the native compiler's
machine code is freed with its module.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import warnings

from ..atomic import atomic_path
from ..errors import DiagramError
from .cache import folder, prune

COMPILERS = ("native", "numba")
LOADED = 32                   # modules kept loaded in a process
_MODULES: dict[tuple[str, str], object] = {}  # (compiler, module name) -> module, by last use


class EngineWarning(UserWarning):
    """The fused engine could not run this diagram as asked: another compiler or the numpy
    engine ran it instead."""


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
    key = (used(), name(source))
    module = _MODULES.pop(key, None)
    if module is None:
        module = _native(source) if key[0] == "native" else _numba(source)
    _MODULES[key] = module  # the most recently used last
    while len(_MODULES) > LOADED:
        del _MODULES[next(iter(_MODULES))]
    return module


def _native(source: str):
    try:
        from .native import Module
        from .subset import Unsupported
    except ImportError:  # no llvmlite
        return _numba(source)
    try:
        return Module(source, fallback=lambda reason: _instead(source, reason), cache=folder())
    except Unsupported as error:
        return _instead(source, f"Unsupported: {error}")


def _instead(source: str, reason: str):
    """numba's module, where the native compiler cannot compile `source` (`reason`), said
    in an EngineWarning; DiagramError without numba (the caller runs the numpy engine)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        raise DiagramError(f"the native compiler cannot compile this diagram ({reason}) and "
                           "numba is not installed", hint="pip install 'blocksim[fast]', or "
                                                          "run it with --engine numpy") \
            from None
    warnings.warn(EngineWarning(f"the native compiler cannot compile this diagram ({reason}); "
                                "numba compiles it"), stacklevel=2)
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
        prune(path.parent)
    else:
        os.utime(path)
    spec = importlib.util.spec_from_file_location(module, path)
    loaded = importlib.util.module_from_spec(spec)
    sys.modules[module] = loaded  # numba's cache finds the module it compiled by its name
    spec.loader.exec_module(loaded)
    return loaded


def status(source: str) -> str:
    """"loaded" (in this process), "cached" (the compiler's machine code of it is on disk)
    or "new" (it would be compiled)."""
    module = name(source)
    if (used(), module) in _MODULES:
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


