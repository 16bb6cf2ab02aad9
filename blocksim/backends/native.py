"""The fused engine's generated module compiled to machine code by llvmlite alone.

Numba's start-up, type inference and lowering take most of a sweep's compile time (the
Gamma sweep's module: 0.5 s to import numba and compile its first function, 1.5 s more for
the module). The module is a small typed subset of Python (blocksim.backends.subset), so
it is translated straight to LLVM IR here, optimized by LLVM's O3 with its vectorizers, and
called through ctypes, which releases the GIL: the fused engine's threads run it at once.
What the subset has not raises Unsupported, and numba compiles the module instead
(blocksim.backends.modules). The arithmetic is IEEE, without fast-math, as numba's is.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import itertools
import threading
from pathlib import Path

import numpy as np
from llvmlite import ir

from ..atomic import atomic_path
from . import lanes
from .lowering import BIT, DOUBLE, INT, STORAGE, Lowering
from .subset import F8, I8, Array, Source, Unsupported, kind

_LOCK = threading.Lock()  # one compile at a time: the JIT is shared


class Module:
    """A generated module whose functions, called from Python, compile at their first call
    for the types of their arguments, their machine code kept in the folder `cache` (None:
    nowhere): Unsupported here when the source is outside the subset; a function that
    cannot be lowered for its arguments is `fallback()`'s."""

    def __init__(self, text: str, fallback=None, cache: Path | None = None):
        self.source, self.fallback, self.cache = Source(text), fallback, cache
        self.key = key(text)

    def path(self, name: str, signature: tuple) -> Path | None:
        """Where the machine code of `name` for `signature` is kept."""
        return None if self.cache is None else (
            self.cache / f"native_{self.key}_{name}_{_hash(repr(signature))}.o")

    def __getattr__(self, name: str):
        if name not in self.__dict__["source"].functions:
            raise AttributeError(name)
        function = Function(self, name)
        setattr(self, name, function)
        return function


class Function:
    """One function of a Module, called with numpy arrays and Python scalars: each
    argument packed into 64-bit words (an array: its address and its shape)."""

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
        fallback's function where the lowering meets what it has not."""
        path = self.module.path(self.name, signature)
        entry = f"{self.name}_{self.module.key}_{_hash(repr(signature))}"
        code = checked(path.read_bytes()) if path is not None and path.exists() else None
        if code is None:
            try:
                code = machine().compile(self._lower(signature, entry))
            except Unsupported:
                if self.module.fallback is None:
                    raise
                return getattr(self.module.fallback(), self.name)
            if path is not None:
                with atomic_path(path) as temporary:
                    temporary.write_bytes(hashlib.sha256(code).digest() + code)
        function = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(machine().load(code, entry))
        return functools.partial(_packed, function, signature)

    def _lower(self, signature: tuple, name: str) -> ir.Module:
        """The function for `signature`, and an entry `name` that unpacks the words and
        calls it."""
        module = ir.Module(name=name)
        inner = Lowering(self.module.source, module).function(self.name, signature)
        entry = ir.Function(module, ir.FunctionType(ir.VoidType(), [INT.as_pointer()]), name)
        builder = ir.IRBuilder(entry.append_basic_block())
        at = itertools.count()

        def word():
            return builder.load(builder.gep(entry.args[0], [ir.Constant(INT, next(at))]))
        arguments = []
        for type_ in signature:
            if isinstance(type_, Array):
                arguments.append(builder.inttoptr(word(), STORAGE[type_.dtype].as_pointer()))
                arguments += [word() for _ in range(type_.ndim)]
            elif type_ == F8:
                arguments.append(builder.bitcast(word(), DOUBLE))
            else:
                arguments.append(word() if type_ == I8 else builder.trunc(word(), BIT))
        builder.call(inner, arguments)
        builder.ret_void()
        return module


class Machine:
    """This processor as LLVM's target, and the JIT each compiled module's object code
    joins."""

    def __init__(self):
        import llvmlite.binding as llvm
        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        self.llvm, self.loaded = llvm, {}
        self.target = llvm.Target.from_default_triple().create_target_machine(
            cpu=llvm.get_host_cpu_name(), features=llvm.get_host_cpu_features().flatten(),
            opt=3, jit=True)
        self.jit = llvm.create_mcjit_compiler(llvm.parse_assembly(""), self.target)
        if lanes.available():  # sin4/cos4 call libmvec
            llvm.load_library_permanently(lanes.LIBRARY)

    def optimized(self, module: ir.Module):
        """`module` parsed and optimized: LLVM's O3 with its loop and SLP vectorizers."""
        llvm = self.llvm
        module.triple = self.target.triple
        module.data_layout = str(self.target.target_data)
        parsed = llvm.parse_assembly(str(module))
        options = llvm.create_pipeline_tuning_options(speed_level=3)
        options.loop_vectorization = options.slp_vectorization = True
        passes = llvm.create_pass_builder(self.target, options)
        passes.getModulePassManager().run(parsed, passes)
        return parsed

    def compile(self, module: ir.Module) -> bytes:
        """`module`'s object code."""
        return self.target.emit_object(self.optimized(module))

    def assembly(self, module: ir.Module) -> str:
        return self.target.emit_assembly(self.optimized(module))

    def load(self, code: bytes, entry: str) -> int:
        """The address of `entry` in the object code `code`, loaded once a process."""
        if entry not in self.loaded:
            self.jit.add_object_file(self.llvm.ObjectFileRef.from_data(code))
            self.jit.finalize_object()
            self.loaded[entry] = self.jit.get_function_address(entry)
        return self.loaded[entry]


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
                                                    "subset.py", "lanes.py"))
    return "\n".join([code, llvmlite.__version__, llvm.get_host_cpu_name(),
                      llvm.get_host_cpu_features().flatten()])


def _packed(entry, signature: tuple, *args) -> None:
    """`entry` called with `args` as 64-bit words: an array's address and its shape, a
    float's bits, an int or a bool."""
    words = []
    for value, type_ in zip(args, signature):
        if isinstance(type_, Array):
            words += [value.ctypes.data, *value.shape]
        elif type_ == F8:
            words.append(int(np.float64(value).view(np.int64)))
        else:
            words.append(int(value))
    packed = np.array(words, dtype=np.int64)
    entry(packed.ctypes.data)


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
