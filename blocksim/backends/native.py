"""The fused engine's generated module compiled to machine code by llvmlite alone.

Numba's start-up, type inference and lowering take most of a sweep's compile time (the
Gamma sweep's module: 0.5 s to import numba and compile its first function, 1.5 s more for
the module). The module is a small typed subset of Python (blocksim.backends.subset), so
it is translated straight to LLVM IR here, optimized by LLVM's O3 with its vectorizers (in a
worker process: blocksim.backends.optimizer), and called through ctypes, which releases the
GIL: the fused engine's threads run it at once.
What the subset has not raises Unsupported before any code is made, and numba compiles the
module instead, or the numpy engine runs the diagram (blocksim.backends.modules). The
arithmetic is IEEE, without fast-math, as numba's is.

Each function's machine code is linked by LLVM's ORC JIT into a library of its own, whose
outside symbols (libm's, libc's allocator, libmvec's) are bound by name here (RUNTIME): a
symbol found nowhere is a LinkError, never a jump to nowhere. The library is freed with the
last Function that calls it (blocksim.backends.modules keeps the modules in use), and the JIT
itself, which keeps a little of every library it has linked, is replaced after LINKS (freed
with the last library it linked). The object code is kept in the cache folder, whose size and
age cache.prune bounds.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import hashlib
import itertools
import os
import re
import threading
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..atomic import atomic_path
from . import lanes
from .cache import prune
from .optimizer import CompileError, Worker, target_machine
from .subset import F8, FAULTS, I8, INTRINSICS, LIBM, Array, Source, Unsupported, kind

if TYPE_CHECKING:
    from llvmlite import ir

_LOCK = threading.Lock()  # one compile at a time: the JIT is shared
LINKS = 64                # libraries a JIT links before another replaces it
RUNTIME = {"m": [*INTRINSICS, *LIBM, "floor", "ceil", "pow", "fmod", "sincos", "exp2",
                 "ldexp", "exp10", "log2"],
           "c": ["malloc", "calloc", "free", "memset", "memcpy", "memmove"]}
SONAMES = {"m": "libm.so.6", "c": "libc.so.6"}  # glibc's: found without find_library, which
                                                # runs ldconfig and gcc (30 ms of a start)


class LinkError(RuntimeError):
    """The machine code needs a symbol that is bound nowhere."""


class Module:
    """A generated module whose functions, called from Python, compile at their first call
    for the types of their arguments, their machine code kept in the folder `cache` (None:
    nowhere): Unsupported here when the source is outside the subset; a function that
    cannot be compiled for its arguments is `fallback(reason)`'s."""

    def __init__(self, text: str, fallback=None, cache: Path | None = None):
        self.text, self.fallback, self.cache = text, fallback, cache
        self.key = key(text)
        if cache is None or not any(cache.glob(f"native_{self.key}_*.o")):
            self.source  # noqa: B018 (checked now: Unsupported here)

    @functools.cached_property
    def source(self) -> Source:
        """The text parsed and checked against the subset: when the module is made, unless
        machine code of it is kept (it was checked then; a cached start parses nothing)."""
        return Source(self.text)

    def path(self, name: str, signature: tuple) -> Path | None:
        """Where the machine code of `name` for `signature` is kept."""
        return None if self.cache is None else (
            self.cache / f"native_{self.key}_{name}_{_hash(repr(signature))}.o")

    def __getattr__(self, name: str):
        if not re.search(rf"^def {re.escape(name)}\(", self.__dict__["text"], re.MULTILINE):
            raise AttributeError(name)  # (a function of the generated text, as Source reads it)
        function = Function(self, name)
        setattr(self, name, function)
        return function


class Function:
    """One function of a Module, called with numpy arrays and Python scalars: each
    argument packed into 64-bit words (an array: its address and its shape), then the
    status word, which says whether the call went out of bounds (subset.FAULTS), and the
    scratch words an index out of bounds reads and writes instead (blocksim.backends.lowering)."""

    def __init__(self, module: Module, name: str):
        self.module, self.name, self.compiled = module, name, {}

    def __call__(self, *args) -> None:
        signature = tuple(kind(a) for a in args)
        compiled = self.compiled.get(signature)
        if compiled is None:
            with _LOCK:
                compiled = self.compiled.get(signature) or self._compile(signature)
                self.compiled[signature] = compiled
        compiled(*args)

    def _compile(self, signature: tuple):
        """The entry's machine code, loaded from the cache or compiled (and kept there); the
        fallback's function where the subset or the linking fails."""
        path = self.module.path(self.name, signature)
        entry = f"{self.name}_{self.module.key}_{_hash(repr(signature))}"
        code = checked(path.read_bytes()) if path is not None and path.exists() else None
        try:
            if code is None:
                machine().worker.start()  # while the module is lowered
                code = machine().compile(machine().bound(self._lower(signature, entry)))
                if path is not None:
                    with atomic_path(path) as temporary:
                        temporary.write_bytes(hashlib.sha256(code).digest() + code)
                    prune(path.parent)
            elif path is not None:
                os.utime(path)  # used: the cache is pruned least recently used first
            return Entry(machine().link(code, entry), entry, signature)
        except (Unsupported, LinkError, CompileError) as error:
            if self.module.fallback is None:
                raise
            return getattr(self.module.fallback(f"{type(error).__name__}: {error}"), self.name)

    def _lower(self, signature: tuple, name: str) -> ir.Module:
        """The function for `signature`, and an entry `name` that unpacks the words and
        calls it, the status word last (the scratch words after it, as many as the global
        `name`_scratch says). (The compiler's front end is imported here: a start
        whose machine code is on disk needs none of it.)"""
        from llvmlite import ir

        from .lowering import BIT, DOUBLE, INT, STORAGE, Lowering
        module = ir.Module(name=name)
        lowering = Lowering(self.module.source, module)
        inner = lowering.function(self.name, signature)
        scratch = ir.GlobalVariable(module, INT, f"{name}_scratch")
        scratch.global_constant, scratch.initializer = True, ir.Constant(
            INT, lowering.scratch_words)
        entry = ir.Function(module, ir.FunctionType(ir.VoidType(), [INT.as_pointer()]), name)
        builder = ir.IRBuilder(entry.append_basic_block())
        at = itertools.count()

        def address():
            return builder.gep(entry.args[0], [ir.Constant(INT, next(at))])

        def word():
            return builder.load(address())
        arguments = []
        for type_ in signature:
            if isinstance(type_, Array):
                arguments.append(builder.inttoptr(word(), STORAGE[type_.dtype].as_pointer()))
                arguments += [word() for _ in range(type_.ndim)]
            elif type_ == F8:
                arguments.append(builder.bitcast(word(), DOUBLE))
            else:
                arguments.append(word() if type_ == I8 else builder.trunc(word(), BIT))
        builder.call(inner, arguments + [address()])
        builder.ret_void()
        return module


class Entry:
    """A function's compiled entry, called with its arguments as 64-bit words; it holds the
    JIT library its code is in, which is freed with it."""

    def __init__(self, library, name: str, signature: tuple):
        self.library, self.signature = library, signature
        self.call = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(library[name])
        self.scratch = ctypes.c_int64.from_address(library[f"{name}_scratch"]).value

    def __call__(self, *args) -> None:
        """An array's address and its shape, a float's bits, an int or a bool; then the
        status word and the scratch words: what went wrong raised as Python would have."""
        words = []
        for value, type_ in zip(args, self.signature):
            if isinstance(type_, Array):
                words += [value.ctypes.data, *value.shape]
            elif type_ == F8:
                words.append(int(np.float64(value).view(np.int64)))
            else:
                words.append(int(value))
        packed = np.zeros(len(words) + 1 + self.scratch, dtype=np.int64)
        packed[:len(words)] = words
        self.call(packed.ctypes.data)
        status = int(packed[len(words)])
        if status:
            error, message = FAULTS[min(code for code in FAULTS if status & code)]
            raise error(f"{message} in compiled code")


class Machine:
    """This processor as LLVM's target, the worker that optimizes modules for it, and the
    ORC JIT each function's library joins."""

    def __init__(self):
        import llvmlite.binding as llvm
        self.llvm, self.names = llvm, itertools.count()
        self.target = target_machine(llvm)
        self.jit = None
        self.symbols = runtime()
        self.worker = Worker()
        atexit.register(self.worker.stop)

    def text(self, module: ir.Module) -> str:
        """`module`'s IR for this target."""
        module.triple = self.target.triple
        module.data_layout = str(self.target.target_data)
        return str(module)

    def compile(self, module: ir.Module) -> bytes:
        """`module`'s object code, optimized by LLVM's O3 with its loop and SLP vectorizers
        (in the worker); CompileError where LLVM fails."""
        return self.worker.object(self.text(module))

    def assembly(self, module: ir.Module) -> str:
        return self.worker.assembly(self.text(module))

    def bound(self, module: ir.Module) -> ir.Module:
        """`module`, whose outside functions are all bound (RUNTIME); else LinkError."""
        missing = sorted(f.name for f in module.functions if f.is_declaration and not
                         f.name.startswith("llvm.") and f.name not in self.symbols)
        if missing:
            raise LinkError(f"the machine code of {module.name.split('_')[0]}() calls "
                            f"{', '.join(missing)}, found in no library")
        return module

    def link(self, code: bytes, entry: str):
        """The object code `code` linked into a library of its own, with the runtime's
        symbols; its `entry` exported. LinkError for a symbol bound nowhere."""
        number = next(self.names)
        if number % LINKS == 0:  # the JIT before lives while a library it linked does
            self.jit = self.llvm.create_lljit_compiler(self.target, suppress_errors=True)
        builder = (self.llvm.JITLibraryBuilder().add_object_img(code).export_symbol(entry)
                   .export_symbol(f"{entry}_scratch"))
        for name, address in self.symbols.items():
            builder.import_symbol(name, address)
        try:
            return builder.link(self.jit, f"{entry}_{number}")
        except RuntimeError as error:
            raise LinkError(f"the machine code of {entry.split('_')[0]}() does not link "
                            f"({' '.join(str(error).split())})") from None


def runtime() -> dict[str, int]:
    """The addresses of the symbols compiled code may call (RUNTIME, and libmvec's where
    lanes run): found by name in libm, libc and libmvec; one a library has not is left
    out, and code that calls it fails to link."""
    symbols = {}
    libraries = dict(RUNTIME)
    if lanes.available():
        libraries[lanes.LIBRARY] = list(lanes.SYMBOLS.values())
    for library, names in libraries.items():
        loaded = _loaded(SONAMES.get(library, library)) or _found(library)
        if loaded is None:
            continue
        for name in names:
            function = getattr(loaded, name, None)
            if function is not None:
                symbols[name] = ctypes.cast(function, ctypes.c_void_p).value
    return symbols


def _loaded(name: str):
    """The shared library `name`, or None where the system has none by that name."""
    try:
        return ctypes.CDLL(name)
    except OSError:
        return None


def _found(library: str):
    """The shared library `library` (libm: "m") as the system's linker finds it, or None."""
    import ctypes.util
    return _loaded(ctypes.util.find_library(library) or library)


@functools.cache
def machine() -> Machine:
    return Machine()


@functools.cache
def compiler() -> str:
    """What the machine code depends on besides the source: this compiler's own code,
    llvmlite's version and the processor."""
    import llvmlite
    import llvmlite.binding as llvm
    here = Path(__file__).parent
    code = "".join((here / f).read_text() for f in ("native.py", "lowering.py", "operators.py",
                                                    "subset.py", "lanes.py", "optimizer.py"))
    return "\n".join([code, llvmlite.__version__, llvm.get_host_cpu_name(),
                      llvm.get_host_cpu_features().flatten()])


def key(text: str) -> str:
    """The name of a module's machine code: its source's hash and the compiler's."""
    return _hash(text, compiler())


def cached(text: str, cache: Path) -> bool:
    """Whether machine code of the module `text` is kept in the folder `cache`."""
    return any(cache.glob(f"native_{key(text)}_*.o"))


def checked(kept: bytes) -> bytes | None:
    """The object code of a cache file (its SHA-256, then the code), None if they differ."""
    digest, code = kept[:32], kept[32:]
    return code if hashlib.sha256(code).digest() == digest else None


def _hash(*texts: str) -> str:
    return hashlib.sha256("\0".join(texts).encode()).hexdigest()[:16]
