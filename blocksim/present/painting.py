"""Where a run's PNGs (blocksim.present.plotting) are drawn: a process of their own
(`Painter`), forked before the run (by `blocksim run` before the diagram is even read, so
that it imports matplotlib while the command imports its own). It warms matplotlib up (fonts,
mathtext's grammar) while the run goes on (the command itself never imports matplotlib),
receives the traces, then forks a process per core that share the figures out, while
`blocksim run` writes the traces; here, at once, where the machine cannot fork or has one core."""

from __future__ import annotations

import gc
import multiprocessing
import os
import signal
import threading
from pathlib import Path


def draw(result, out, names=None) -> Path:
    """Every PNG of the named signals (all by default) into `out`, once written:
    `block.port.png` per signal, `<scope>.png` per Scope, `<fk>.xy.png` per planar arm's
    task-space path, `<error>.norm.png` per error, and `overview.png`."""
    from .plotting import _matplotlib
    _matplotlib()  # here, once: forked, the drawing processes share it
    return start(result, out, names).wait()


class Drawing:
    """The PNGs of a run being drawn; `wait()` returns `out` once they are all written, or
    raises what stopped them (an OSError: a disk full)."""

    def __init__(self, out: Path, process=None, outcome=None, failure=None):
        self.out, self.process, self.outcome, self.failure = out, process, outcome, failure

    def wait(self) -> Path:
        if self.failure is not None:  # drawn here, and it failed: said here, as if forked
            raise self.failure
        if self.process is None:
            return self.out
        try:
            failure = self.outcome.recv()
        except EOFError:
            failure = RuntimeError(f"the plots' process ended with exit code "
                                   f"{self.process.exitcode}")
        finally:
            self.process.join()
            self.process = None
        if failure is not None:
            raise failure
        return self.out


def start(result, out, names=None) -> Drawing:
    """Begin drawing every PNG of `result` into `out` (see plot): in a forked process where
    the machine can fork, while the caller goes on (writing the traces); else here, now."""
    return Painter(result.diagram).draw(result, out, names)


class Painter:
    """Where the PNGs of a run of `diagram` will be drawn: a process forked now, before the
    run, that imports and warms matplotlib while the run goes on and draws once `draw` hands
    it the traces; here, at `draw`, where the machine cannot fork or has one core.

    Forked before there is a diagram (`blocksim run` forks it before reading the file), it
    is given `builder` instead: a function returning build(spec, overrides), the function
    that makes a run's diagram anew (a Diagram does not pickle), called in that process
    before the traces come, so that it imports what building needs meanwhile. `draw` sends
    the spec (it holds the text of every file read but the robots' URDF files) and the
    overrides."""

    def __init__(self, diagram=None, builder=None):
        self.process, self.diagram = None, diagram
        if (os.cpu_count() or 1) < 2 or not _can_fork():  # nothing to draw beside
            return
        context = multiprocessing.get_context("fork")
        orders, self.orders = context.Pipe(duplex=False)
        self.outcome, sender = context.Pipe(duplex=False)
        self.process = context.Process(target=_paint,
                                       args=(diagram, builder, orders, self.orders, sender))
        self.process.start()
        orders.close()
        sender.close()

    def draw(self, result, out, names=None) -> Drawing:
        """Begin drawing every PNG of `result` (a run of the diagram) into `out`."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if self.process is None:
            from .plotting import _work
            try:
                _render(_work(result, names, out), 1)
            except Exception as failure:  # noqa: BLE001: wait() raises it
                return Drawing(out, failure=failure)
            return Drawing(out)
        state = {k: v for k, v in vars(result).items() if k not in ("diagram", "error")}
        source = None if self.diagram is not None else (result.diagram.spec,
                                                        result.diagram.overrides)
        message = (type(result), state, out, names, source)  # else its own copy of the diagram
        threading.Thread(target=_hand, args=(self.orders, message)).start()
        process, self.process = self.process, None  # the drawing's now: cancel() leaves it
        return Drawing(out, process, self.outcome)

    def cancel(self) -> None:
        """End the process if it was handed nothing (the run failed or kept no sample)."""
        if self.process is not None:
            self.process.terminate()
            self.process.join()
            self.orders.close()
            self.process = None


def _hand(orders, message) -> None:
    """Send `message` down `orders`, then close it: in a thread, as the process at the other
    end may still be importing matplotlib (if it has ended, wait() says how)."""
    try:
        orders.send(message)
    except OSError:
        pass
    finally:
        orders.close()


def _can_fork() -> bool:
    return ("fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1)  # forking a process with threads may deadlock


def _paint(diagram, builder, orders, ours, sender) -> None:
    """The forked process: matplotlib warmed up, then every PNG of the traces handed over,
    then None (or the exception) down the pipe."""
    ours.close()  # the sending end is the caller's: its end (or exit) is our end of file
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the run, whose traces we draw
    try:
        from .plotting import _matplotlib, _warm, _work
        build = builder() if diagram is None else None
        _matplotlib()
        _warm()
        try:
            kind, state, out, names, source = orders.recv()
        except EOFError:  # cancelled
            return
        signal.signal(signal.SIGINT, signal.default_int_handler)  # now it stops the drawing
        if diagram is None:
            diagram = build(*source)
        result = kind.__new__(kind)
        vars(result).update(state, diagram=diagram, error=None)
        work = _work(result, names, out)
        gc.freeze()  # what is here lives to the end: no collection goes through it again
        _render(work, min(len(work), os.cpu_count() or 1))  # a process a core
        sender.send(None)
    except BaseException as failure:  # noqa: BLE001: the caller raises it
        try:
            sender.send(failure)
        except Exception:  # an exception that does not pickle
            sender.send(RuntimeError(f"{type(failure).__name__}: {failure}"))


def _render(work, workers: int) -> None:
    """Draw every figure: in `workers` processes (forked, so they share the traces and the
    imported matplotlib), or here, one after the other."""
    global _JOBS
    from .plotting import Canvas, _matplotlib, _style
    _matplotlib()
    if workers < 2 or not _can_fork():
        canvas = Canvas()
        with _style():
            for draw, args in work:
                draw(canvas, *args)
        return
    _JOBS = work
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            pool.map(_draw_job, range(len(work)), chunksize=1)
    finally:
        _JOBS = []


_JOBS: list = []  # the figures of one drawing, for the forked processes to draw
_CANVAS: list = []  # a worker process's canvas, made at its first job


def _draw_job(index: int) -> None:
    from .plotting import Canvas, _style
    if not _CANVAS:
        _CANVAS.append(Canvas())
    draw, args = _JOBS[index]
    with _style():
        draw(_CANVAS[0], *args)
