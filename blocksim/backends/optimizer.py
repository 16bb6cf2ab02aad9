"""The native compiler's optimizing and code generation, in a process of their own.

LLVM's O3 pipeline, as llvmlite runs it, keeps memory of every module it optimizes for the
life of the process (about 0.4 MB a module of a small diagram; benchmarks/compile_rss.py),
and a long `blocksim serve` session compiles a module for each edit. So the pipeline runs in
a worker: a child process running this file, which reads a module's LLVM IR on its standard
input and writes its object code (or assembly) on its standard output, and which is replaced
after MODULES modules. The process that runs the code only links object code, and frees what
it links (blocksim.backends.native). A crash of LLVM ends the worker, not that process.

This file imports only llvmlite and the standard library, so that the worker starts in a
tenth of a second; both processes make their target machine with target_machine().
"""

from __future__ import annotations

import contextlib
import os
import signal
import struct
import sys
import threading

MODULES = 100  # modules a worker optimizes before another replaces it
_HEADER = struct.Struct("<cQ")  # a message: its kind (a byte), its length, its bytes
# the worker's own folder (blocksim/backends, whose numpy.py is not numpy) and the working
# directory are not searched for modules
_START = "import runpy, sys; del sys.path[0]; runpy.run_path(sys.argv[1], run_name='__main__')"


class CompileError(RuntimeError):
    """LLVM could not optimize or generate a module's code, or its worker ended."""


def target_machine(llvm):
    """This processor as LLVM's target: its CPU and features, O3, the JIT's code model."""
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    return llvm.Target.from_default_triple().create_target_machine(
        cpu=llvm.get_host_cpu_name(), features=llvm.get_host_cpu_features().flatten(),
        opt=3, jit=True)


class Worker:
    """The child process that optimizes modules (its IR in, object code out): started at the
    first module, replaced after MODULES, and a new one in a forked process."""

    def __init__(self):
        self.process, self.owner, self.done, self.lock = None, None, 0, threading.Lock()

    def start(self) -> None:
        """The worker started, if it is not: at once, so that it starts while the caller
        lowers its module."""
        with self.lock:
            self._start()

    def _start(self) -> None:
        if self.process is not None and self.owner == os.getpid() and \
                self.process.poll() is None:
            return
        import subprocess  # here: a start whose machine code is cached compiles nothing
        try:
            self.process = subprocess.Popen([sys.executable, "-c", _START, __file__],
                                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        except OSError as error:
            raise CompileError(f"the compiler's process does not start ({error})") from None
        self.owner, self.done = os.getpid(), 0

    def object(self, ir: str) -> bytes:
        """The object code of the module `ir` (LLVM IR, its triple and data layout set)."""
        return self._ask(b"o", ir)

    def assembly(self, ir: str) -> str:
        return self._ask(b"s", ir).decode()

    def _ask(self, kind: bytes, ir: str) -> bytes:
        with self.lock:
            self._start()
            process = self.process
            try:
                _send(process.stdin, kind, ir.encode())
                answer, data = _receive(process.stdout)
            except (OSError, EOFError):
                self.stop()
                raise CompileError(f"the compiler's process ended (exit status "
                                   f"{process.returncode})") from None
            self.done += 1
            if self.done >= MODULES:
                self.stop()  # the next module starts a new worker
        if answer == b"e":
            raise CompileError(data.decode())
        return data

    def stop(self) -> None:
        """The worker ended (it is idle between modules, and keeps nothing) and its pipes
        closed; in this process only, not in a forked one."""
        process, self.process = self.process, None
        if process is None or self.owner != os.getpid():
            return
        process.kill()
        process.wait()
        for pipe in (process.stdin, process.stdout):
            with contextlib.suppress(OSError):  # a pipe already broken
                pipe.close()


def _send(stream, kind: bytes, data: bytes) -> None:
    stream.write(_HEADER.pack(kind, len(data)) + data)
    stream.flush()


def _receive(stream) -> tuple[bytes, bytes]:
    header = stream.read(_HEADER.size)
    if len(header) < _HEADER.size:
        raise EOFError
    kind, size = _HEADER.unpack(header)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return kind, data


def serve(requests, answers) -> None:
    """The worker's loop: each module's IR parsed, optimized by LLVM's O3 with its loop and
    SLP vectorizers, its object code or assembly answered; an error's message answered as
    kind "e". It ends when its input does."""
    import llvmlite.binding as llvm
    target = target_machine(llvm)
    options = llvm.create_pipeline_tuning_options(speed_level=3)
    options.loop_vectorization = options.slp_vectorization = True
    passes = llvm.create_pass_builder(target, options)
    while True:
        try:
            kind, ir = _receive(requests)
        except EOFError:
            return
        try:
            module = llvm.parse_assembly(ir.decode())
            passes.getModulePassManager().run(module, passes)
            answer = (target.emit_object(module) if kind == b"o" else
                      target.emit_assembly(module).encode())
            _send(answers, kind, answer)
        except RuntimeError as error:
            _send(answers, b"e", " ".join(str(error).split()).encode())


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is the parent's: it closes the input
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what LLVM or Python would print goes to stderr, not into the answers
    serve(sys.stdin.buffer, answers)
