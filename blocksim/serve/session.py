"""A page's session with the served diagram, and the one worker thread that computes for all.

The server's event loop only passes messages: checking a text, building, drawing and running
happen on the worker, one task at a time (matplotlib and numba's thread pool are not for
concurrent use). A page's newest request replaces what it asked before: the worker brings its
session up to date with the latest text, values and settings, and a run whose request has
been replaced stops at its next progress call, so a flood of slider moves leaves one run
going. A run is bounded in steps (MAX_STEPS) and in wall time (`max_seconds`).
"""

from __future__ import annotations

import gc
import io
import tempfile
import threading
import time
import zipfile
from collections import deque
from concurrent.futures import Future
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import DiagramError, DiagramErrors, SimulationError
from ..files.batch import single_run
from ..files.parts import number
from ..present.report import write_report
from . import canvas, nested
from .draft import drawing, examine, moved
from .edits import GESTURES, Refused, arguments, free_name
from .group import group
from .messages import diagram_message, draft_message, errors_message, result_message

MAX_STEPS = 2_000_000  # of one run in the explorer; longer ones belong to `blocksim run`
SETTINGS = ("t_final", "dt", "solver")
OPS = {**GESTURES, "group": group}  # the gestures a page may ask for
AHEAD = ("move_block", "add_wire", "rename_block")  # those a page may ask to be drawn ahead
ANSWERED = 0.1  # s at most that the worker waits for a gesture's answer to be written by the
               # event loop before it goes on (with the GIL, it would keep the loop waiting)


@contextmanager
def _uncollected():
    """Python's cycle collector paused: a gesture's drawing makes a hundred thousand small
    objects, freed as it goes, and the collections they set off in a server that holds runs
    and compiled diagrams took a third of its time (20 ms of a move on 200 blocks). It runs
    again after: no cycle is left for long."""
    paused = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()


class Worker:
    """One thread running tasks in the order they were scheduled; a task already waiting is
    not queued twice (a session's `refresh` catches up with everything asked meanwhile)."""

    def __init__(self):
        self._ready: deque = deque()
        self._condition = threading.Condition()
        self._stopped = False
        self.runs_started = 0
        self.running = 0
        self._thread = threading.Thread(target=self._loop, name="blocksim-serve", daemon=True)
        self._thread.start()

    def schedule(self, task) -> None:
        with self._condition:
            if task not in self._ready:
                self._ready.append(task)
                self._condition.notify()

    def call(self, function) -> Future:
        """`function()` run on the worker; its result (or exception) in the future."""
        future: Future = Future()

        def task():
            if future.set_running_or_notify_cancel():
                try:
                    future.set_result(function())
                except BaseException as error:  # handed to whoever waits on the future
                    future.set_exception(error)
        self.schedule(task)
        return future

    def status(self) -> dict:
        return {"runs_started": self.runs_started, "running": self.running,
                "pending": len(self._ready)}

    def stop(self) -> None:
        with self._condition:
            self._stopped = True
            self._condition.notify()

    def _loop(self) -> None:
        while True:
            with self._condition:
                while not self._ready and not self._stopped:
                    self._condition.wait()
                if self._stopped:
                    return
                task = self._ready.popleft()
            task()


def _settings(given: dict, file: str) -> dict:
    """t_final, dt and solver as typed on the page ("" for the file's own)."""
    settings = {}
    for key in SETTINGS:
        raw = str(given.get(key, "")).strip()
        if not raw:
            continue
        if key == "solver":
            settings[key] = raw
            continue
        value = np.asarray(number(raw, {}), dtype=float)
        if value.ndim or not np.isfinite(value):
            raise DiagramError(f"{key} = {raw!r} is not a number", file=file,
                               hint=f"e.g. {key} = {'10' if key == 't_final' else '0.001'}")
        settings[key] = float(value)
    return settings


def _run(diagram, progress, settings):
    """The run by the fused engine where it can run the diagram (its compilation pays over
    the many runs of a session), else by the engine `auto` picks."""
    try:
        return diagram.run(progress=progress, engine="fused", **settings)
    except DiagramError:  # a block without a fused form, an adaptive solver
        return diagram.run(progress=progress, **settings)


class Session:
    """One page's view of the served diagram: the text it edits, the values it sets, its runs.

    `want` (on the event loop) records the page's newest request and schedules `refresh` (on
    the worker), which checks a new text, draws it, saves when asked, and runs; `send(message)`
    (called on the worker) hands each message to the page, and returns a threading.Event set
    once it is written (or None: not known).
    """

    def __init__(self, folder, file: str, client: str, worker: Worker, send,
                 max_seconds: float):
        self.folder, self.file, self.client = folder, file, client
        self.worker, self.send, self.max_seconds = worker, send, max_seconds
        self._wanted = {"seq": 0, "text": folder.diagram.read_text(encoding="utf-8"),
                        "values": {}, "settings": {}, "scope": ()}
        self._save_asked = self._save_done = -1  # the seqs of save requests: the loop's, ours
        self._gestures = deque()  # (seq, op, args) of the page's gestures not yet made
        self._lock = threading.Lock()  # _wanted is replaced by the loop and by gestures
        self._examined = None  # the Examined of the last text checked
        self._drawn = None     # (text, scope, Drawing, geometry, scope drawn) of the last drawn
        self._ahead = None     # (op, args) of the gesture the page is about to make
        self._ahead_drawn = None  # (Examined, _drawn's tuple) of it, drawn ahead
        self._page = None      # the Drawing the page shows (None: not known)
        self._redraw = False   # the page asks for its whole drawing again
        self._checked = None   # the last text checked
        self._scope = ()       # the subsystem the page has open, as of the last drawing
        self._good = None      # (text, spec, diagram, the text it runs as) of the last valid text
        self._ran = None       # the request of the last run
        self._shown = None     # the last result message
        self._named = set()    # every parameter of a valid text so far
        self._closed = False   # the page has gone: stop, do nothing more
        self.result = None     # the last run's

    def want(self, **request) -> None:
        """A request from the page: text, values or settings, a save (its seq); `seq`."""
        if "save" in request:
            self._save_asked = request.pop("save")
        if "gesture" in request:
            self._gestures.append((request["seq"], *request.pop("gesture")))
        if "ahead" in request:  # the newest only
            self._ahead = request.pop("ahead")
        if request.pop("redraw", False):  # the page could not patch its drawing
            self._redraw = True
        with self._lock:
            self._wanted = {**self._wanted, **request}
        self.worker.schedule(self.refresh)

    def close(self) -> None:
        """The page has gone: its run stops at its next progress call, nothing more runs."""
        self._closed = True

    def refresh(self) -> None:
        """Catch up with the page's newest request (on the worker); a bug of blocksim's is
        one message, as the CLI gives it."""
        try:
            self._catch_up()
            self._look_ahead()
        except Exception as error:  # noqa: BLE001 (the page gets one line, never a traceback)
            self.send(errors_message(DiagramError(
                f"internal error: {type(error).__name__}: {error}", file=self.file,
                hint="please report it with the diagram file"), self._wanted["seq"]))

    def _catch_up(self) -> None:
        if self._closed:
            return
        if self._redraw:
            self._redraw, self._page, self._checked = False, None, None
        with _uncollected():
            while self._gestures:
                self._gesture(*self._gestures.popleft())
            wanted, save = self._wanted, self._save_asked
            self._show(wanted)
        seq = wanted["seq"]
        if save > self._save_done:
            self._save_done = save
            self._save(wanted["text"], save)
        if self._good is None:
            return
        request = (self._good[3], self._values(wanted["values"]), wanted["settings"])
        if request != self._ran:
            self._ran = request
            self._run(request, seq, wanted)
        elif (self._shown is not None and seq > self._shown["seq"]
              and wanted["text"] == self._good[0]):  # nothing new: the same result again
            self._shown = {**self._shown, "seq": seq}
            self.send(self._shown)

    def _look_ahead(self) -> None:
        """Check and draw the gesture the page is about to make (its "ahead": a block
        dragged resting on a cell, a wire's end on an input, a name typed), once nothing
        else is asked: made, its answer is ready. Nothing changes, nothing is sent; a
        gesture that cannot be made or brings an error is left to be refused when made, and
        one the page has asked past while it was checked is not drawn."""
        ahead, self._ahead = self._ahead, None
        if ahead is None or self._gestures or self._closed or self._wanted["scope"] or (
                self._drawn is not None and self._drawn[4]["scope"]):
            return
        (op, args), text = ahead, self._wanted["text"]
        try:
            new = OPS[op](text, **args)
            before = self._examine(text)
            after = self._after(before, new, op, args)
        except (Refused, KeyError, TypeError, ValueError):
            return
        if after.brings(before) or (after.diagram is None and not after.draft) \
                or self._overtaken(ahead, text):
            return
        with _uncollected():
            try:
                self._ahead_drawn = (after, (new, (), *drawing(after, ())))
            except DiagramError:  # a layout: hint the drawing cannot take: the gesture says so
                return

    def _overtaken(self, ahead, text: str) -> bool:
        """Whether the page has asked for anything but `ahead` on `text` while it was checked
        (another name typed, another gesture, another text): its drawing, half the work,
        would keep the worker from that; the gesture itself finds it drawn."""
        return (self._ahead is not None and self._ahead != ahead) \
            or self._wanted["text"] != text \
            or any((op, args) != ahead for _, op, args in list(self._gestures))

    def _after(self, before, new: str, op: str, args: dict):
        """The Examined of `new`, the text of `before` after the gesture op(**args) at the top
        of the diagram: a move known without validating again (`moved`), else checked."""
        found = moved(before, new, str(args["block"]), int(args["column"]), int(args["row"])) \
            if op == "move_block" else None
        return found or examine(new, self.file)

    def _show(self, wanted: dict) -> None:
        """Check the text the page wants and send what it is, drawn, when it is new."""
        seq = wanted["seq"]
        if wanted["text"] != self._checked or wanted["scope"] != self._scope:
            self._checked, self._scope = wanted["text"], wanted["scope"]
            examined = self._examine(wanted["text"])
            spec, diagram = examined.spec, examined.diagram
            try:
                drawn = self._draw(examined) if diagram is not None or examined.draft else None
            except DiagramError as error:  # a layout: hint that cannot be drawn
                examined, diagram, drawn = examined, None, None
                self.send(errors_message(error, seq))
            if drawn is None:
                if not examined.draft and examined.errors:
                    self.send(errors_message(DiagramErrors(examined.errors), seq))
            elif diagram is not None:
                self._good = (wanted["text"], spec, diagram, examined.runs_as or wanted["text"])
                self._named |= set(spec.parameters)
                self.send({**diagram_message(spec, diagram, drawn[1], wanted["text"],
                                             self.client, seq), **drawn[2], **self._canvas(drawn[0])})
            else:
                self.send({**draft_message(examined, drawn[1], self.client, seq), **drawn[2],
                           **self._canvas(drawn[0])})

    def _examine(self, text: str):
        if self._examined is None or self._examined.text != text:
            self._examined = examine(text, self.file)
        return self._examined

    def _canvas(self, drawing) -> dict:
        """The message's fields that bring the page's canvas to `drawing` (see canvas.py)."""
        fields, self._page = canvas.update(self._page, drawing), drawing
        return fields

    def _draw(self, examined) -> tuple[object, dict, dict]:
        """The drawing of a complete or draft text (of the page's scope), its geometry and
        the scope shown, drawn once a text and scope."""
        scope = self._wanted["scope"]
        if self._drawn is None or self._drawn[:2] != (examined.text, scope):
            ahead = self._ahead_drawn[1] if self._ahead_drawn else None
            self._ahead_drawn = None
            self._drawn = ahead if ahead is not None and ahead[:2] == (examined.text, scope) \
                else (examined.text, scope, *drawing(examined, scope))
        return self._drawn[2:]

    def _gesture(self, seq: int, op: str, args: dict) -> None:
        """Make the gesture `op` on the newest text, or refuse it: when it cannot be made, or
        brings an error (other than an input to wire) the text did not have."""
        text = self._wanted["text"]
        try:
            scope = tuple(self._drawn[4]["scope"]) if self._drawn else ()  # as the page sees it
            if op == "add_block" and not args.get("name"):
                args = {**args, "name": free_name(nested.inner_text(text, scope),
                                                  str(args.get("type_name", "")))}
            if op == "group":
                if scope:
                    raise Refused("blocks are grouped at the top of the diagram")
                args = {**args, "diagram": self._examine(text).diagram}
            new = nested.inside(text, scope, lambda inner: OPS[op](inner, **args))
        except Refused as why:
            self.send({"type": "refused", "seq": seq, "op": op,
                       "errors": [{"line": None, "message": str(why), "block": None}]})
            return
        except (TypeError, ValueError):  # arguments missing, or not of their kind
            self.send({"type": "refused", "seq": seq, "op": op, "errors": [{
                "line": None, "message": f"{op} takes {arguments(OPS[op])}",
                "block": None}]})
            return
        before = self._examine(text)
        if scope:
            after = examine(new, self.file)
        elif self._ahead_drawn and self._ahead_drawn[0].text == new:
            after = self._ahead_drawn[0]  # checked ahead
        else:
            after = self._after(before, new, op, args)
        brought = after.brings(before)
        if not brought and (after.diagram is not None or after.draft):
            try:
                self._examined = after
                self._draw(after)
            except DiagramError as error:  # a layout: hint the drawing cannot take
                brought = [error]
        if brought:
            self.send({**errors_message(DiagramErrors(brought), seq), "type": "refused", "op": op})
            return
        self._examined = after
        with self._lock:
            self._wanted = {**self._wanted, "text": new, "seq": max(seq, self._wanted["seq"])}
        if after.runs_as is not None and self._shown is not None and self._good is not None \
                and self._good[3] == after.runs_as:
            self._shown = {**self._shown, "seq": seq}  # a move: the traces shown are its own
        drawn = self._drawn[2:] if self._drawn and self._drawn[0] == new else None
        written = self.send({"type": "edited", "seq": seq, "op": op, "text": new,  # drawn at once
                             "name": args.get("name") or args.get("new"),
                             **({"geometry": drawn[1], **drawn[2], **self._canvas(drawn[0])}
                                if drawn else {})})
        if written is not None:  # the answer on its way before the worker goes on
            written.wait(ANSWERED)

    def _values(self, values: dict) -> dict:
        """The page's values without those of parameters an edit has taken out of the text."""
        current = self._good[1].parameters
        return {k: v for k, v in values.items() if k in current or k not in self._named}

    def _save(self, text: str, seq: int) -> None:
        """Save the text when it is valid: a text reached by moves checked whole first."""
        if self._good is None or text != self._good[0] or (
                self._good[3] != text and examine(text, self.file).diagram is None):
            self.send(errors_message(DiagramError(
                "not saved: the text has errors", file=self.file,
                hint="fix the errors shown first; the file on disk is unchanged"), seq))
            return
        backup = self.folder.save(text)
        self.send({"type": "saved", "seq": seq, "path": self.folder.diagram.name,
                   "backup": backup.name})

    def _replaced(self, request) -> bool:
        """Whether the page has asked for something else since `request` began (or gone)."""
        wanted = self._wanted
        changed = (self._values(wanted["values"]), wanted["settings"]) != request[1:]
        edited = wanted["text"] != request[0] and wanted["text"] != self._checked
        return self._closed or changed or edited

    def _run(self, request, seq: int, asked: dict) -> None:
        """Run `request`, made from the page's request `asked`."""
        _, values, given = request
        spec = self._good[1]
        try:
            diagram = single_run(spec, values)
            settings = _settings(given, self.file)
            t_final = settings.get("t_final", diagram.settings.t_final)
            dt = settings.get("dt", diagram.settings.dt)
            if t_final / dt > MAX_STEPS:
                raise DiagramError(f"the explorer runs at most {MAX_STEPS:,} steps, and "
                                   f"t_final / dt = {t_final / dt:,.0f}", file=self.file,
                                   hint="raise dt or shorten t_final, or use blocksim run")
        except DiagramError as error:
            self.send(errors_message(error, seq))
            return
        deadline = time.monotonic() + self.max_seconds
        stopped = []

        def progress(k, total):  # each step of a numpy run: compare only once the page asks anew
            if (self._wanted is not asked or self._closed) and self._replaced(request):
                stopped.append("replaced")
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                stopped.append("timed out")
                raise KeyboardInterrupt

        self.send({"type": "running", "seq": seq})
        self.worker.runs_started += 1
        self.worker.running = 1
        try:
            result, status, message = _run(diagram, progress, settings), "ok", ""
        except DiagramError as error:
            self.send(errors_message(error, seq))
            return
        except SimulationError as error:
            result, status, message = error.partial, "failed", str(error)
            if stopped == ["replaced"]:
                status = "cancelled"
            elif stopped:
                message = (f"stopped after {self.max_seconds:g} s, the explorer's bound for a "
                           "run (blocksim serve --max-seconds); the traces end there")
        finally:
            self.worker.running = 0
        if status == "cancelled" or result is None:  # nothing to draw
            self.send({"type": "result", "seq": seq, "status": status, "message": message,
                       "plots": [], "t": [], "samples": 0})
            return
        self.result = result
        self._shown = result_message(result, seq, status, message)
        self.send(self._shown)

    def export(self) -> bytes | None:
        """The last run as a zip: traces.csv, traces.npz, run.json and report.html."""
        result = self.result
        if result is None:
            return None
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder)
            result.save(out)
            write_report(result, out / "report.html")
            buffer = io.BytesIO()
            with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
                for path in sorted(out.iterdir()):
                    archive.write(path, path.name)
        return buffer.getvalue()
