"""The explorer's web server: a Starlette app on uvicorn, one websocket per page.

Every request and websocket must carry the token the server printed in its URL, and come from
a page of this server: a foreign Origin, or a Host that is not this server's name (DNS
rebinding), is refused with 403 before any route runs, as Jupyter does. The page gets a
Content-Security-Policy that allows nothing beyond the server itself, and is never framed.
"""

from __future__ import annotations

import asyncio
import html
import json
import secrets
import threading
from importlib.resources import files
from pathlib import Path
from urllib.parse import parse_qs

from starlette.applications import Starlette
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from .folder import Folder, OutsideFolder
from .nested import checked
from .session import AHEAD, OPS, SETTINGS, Session, Worker

STATIC = {"explorer.js": "text/javascript", "explorer.css": "text/css",
          "editor.js": "text/javascript", "editor.css": "text/css",
          "plotly.min.js": "text/javascript"}
LOOPBACK = ("127.0.0.1", "localhost", "[::1]")
POLICY = ("default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
          "img-src 'self' data:; connect-src 'self'; base-uri 'none'; form-action 'none'; "
          "frame-ancestors 'none'")
MAX_MESSAGE = 1 << 21   # bytes of one websocket message: a diagram text is at most 1 MB
MAX_VALUES = 1000       # overrides in one message
MAX_VALUE = 10_000      # characters of one value


class Guard:
    """ASGI middleware: the token, the Origin and the Host of every request and websocket."""

    def __init__(self, app, token: str, hosts):
        self.app, self.token, self.hosts = app, token.encode(), hosts

    def refusal(self, scope) -> str | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if self.hosts is not None and host not in self.hosts():
            return f"Host {host!r} is not this server"
        origin = headers.get("origin")
        if origin is not None and origin != f"http://{host}":
            return f"Origin {origin!r} is not this server"
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        given = (query.get("token", [""])[0] or headers.get("x-blocksim-token", "")).encode()
        if not secrets.compare_digest(given, self.token):
            return "no token, or a wrong one: open the URL blocksim serve printed"
        return None

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        reason = self.refusal(scope)
        if reason is None:
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            await receive()  # websocket.connect; a close before accepting it is an HTTP 403
            await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
            return
        await PlainTextResponse(f"forbidden: {reason}\n", status_code=403)(scope, receive, send)


class Explorer:
    """The served diagram `path` (as given on the command line), its sessions and routes."""

    def __init__(self, path: str, token: str, max_seconds: float):
        self.path, self.token, self.max_seconds = path, token, max_seconds
        self.folder = Folder(path)
        self.worker = Worker()
        self.sessions: dict[str, Session] = {}
        self.port = None
        self._plotly = None
        self._palette = None

    def app(self, host: str) -> Guard:
        routes = [Route("/", self.page), Route("/static/{name}", self.static),
                  Route("/export", self.export), Route("/file", self.file),
                  Route("/status", self.status), Route("/palette", self.palette),
                  WebSocketRoute("/ws", self.socket)]
        loopback = host in LOOPBACK or host == "::1"
        hosts = (lambda: {f"{name}:{self.port}" for name in LOOPBACK}) if loopback else None
        return Guard(Starlette(routes=routes), self.token, hosts)

    async def page(self, request):
        text = (files(__package__) / "static" / "explorer.html").read_text(encoding="utf-8")
        title = html.escape(self.folder.diagram.name)
        return Response(text.replace("{{TOKEN}}", self.token).replace("{{TITLE}}", title),
                        media_type="text/html", headers={
                            "Content-Security-Policy": POLICY, "X-Frame-Options": "DENY",
                            "Referrer-Policy": "no-referrer", "Cache-Control": "no-store",
                            "X-Content-Type-Options": "nosniff"})

    async def static(self, request):
        name = request.path_params["name"]
        if name not in STATIC:
            return PlainTextResponse("not found\n", status_code=404)
        if name == "plotly.min.js":
            if self._plotly is None:
                from plotly.offline import get_plotlyjs
                self._plotly = get_plotlyjs()
            body = self._plotly
        else:
            body = (files(__package__) / "static" / name).read_text(encoding="utf-8")
        return Response(body, media_type=STATIC[name], headers={
            "Cache-Control": "private, max-age=3600", "X-Content-Type-Options": "nosniff"})

    async def palette(self, request):
        """Every block type for the editor's palette (drawn on the worker, once)."""
        if self._palette is None:
            from .palette import entries
            self._palette = await asyncio.wrap_future(self.worker.call(entries))
        return JSONResponse(self._palette, headers={"Cache-Control": "private, max-age=3600"})

    async def status(self, request):
        return JSONResponse({**self.worker.status(), "sessions": len(self.sessions)})

    async def file(self, request):
        """The text of a file in the diagram's folder (a subsystem's, a data file)."""
        try:
            text = self.folder.read(request.query_params.get("path", ""))
        except OutsideFolder as error:
            return PlainTextResponse(f"forbidden: {error}\n", status_code=403)
        except (FileNotFoundError, IsADirectoryError):
            return PlainTextResponse("not found\n", status_code=404)
        except (OSError, ValueError) as error:
            return PlainTextResponse(f"cannot read it: {error}\n", status_code=400)
        return PlainTextResponse(text)

    async def export(self, request):
        """The zip of a session's last run."""
        session = self.sessions.get(request.query_params.get("client", ""))
        if session is None:
            return PlainTextResponse("no such page: reload it\n", status_code=404)
        data = await asyncio.wrap_future(self.worker.call(session.export))
        if data is None:
            return PlainTextResponse("nothing has run yet\n", status_code=404)
        name = f"{self.folder.diagram.stem}-run.zip"
        return Response(data, media_type="application/zip", headers={
            "Content-Disposition": f'attachment; filename="{name}"'})

    async def socket(self, websocket: WebSocket):
        """A page's session on the served diagram, or on the file of a subsystem of it in the
        same folder (`file=` in the URL: the canvas opened on a file subsystem)."""
        await websocket.accept()
        folder, path = self.folder, self.path
        if websocket.query_params.get("file"):  # closed with the reason, which the page shows
            relative = websocket.query_params["file"]
            try:
                folder = self.folder.opened(relative)
            except (OutsideFolder, FileNotFoundError) as error:
                await websocket.close(code=1008, reason=str(error)[:120])
                return
            path = str(Path(self.path).parent / folder.diagram.relative_to(folder.root))
        loop, outbox = asyncio.get_running_loop(), asyncio.Queue()
        latest = {"result": -1}

        def send(message) -> threading.Event:
            """On the worker: the message written as JSON there, sent by the pump, which sets
            the event returned once it has sent it (or skipped it)."""
            if message["type"] == "result":
                latest["result"] = message["seq"]
            text = json.dumps(message, separators=(",", ":"), allow_nan=False)
            written = threading.Event()
            loop.call_soon_threadsafe(outbox.put_nowait,
                                      (message["type"], message["seq"], text, written))
            return written

        async def pump():
            while True:
                kind, seq, text, written = await outbox.get()
                try:
                    if kind != "result" or seq >= latest["result"]:  # skip a result outrun
                        await websocket.send_text(text)
                finally:
                    written.set()

        client = secrets.token_hex(6)
        session = Session(folder, path, client, self.worker, send, self.max_seconds)
        self.sessions[client] = session
        sender = asyncio.create_task(pump())
        session.want()
        try:
            while True:
                seq, request = _request(await websocket.receive_text())
                if isinstance(request, str):
                    send({"type": "errors", "seq": seq,
                          "errors": [{"line": None, "message": request, "block": None}]})
                else:
                    session.want(**request)
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            session.close()
            self.sessions.pop(client, None)


def _request(text: str):
    """A page's message as its seq and a Session request, or what is wrong with it."""
    try:
        message = json.loads(text)
    except ValueError:
        return None, "a message that is not JSON"
    if not isinstance(message, dict) or not isinstance(message.get("seq"), int):
        return None, "a message needs a type and a whole-number seq"
    return message["seq"], _fields(message)


def _fields(message: dict):
    kind, seq = message.get("type"), message["seq"]
    if kind == "edit" and isinstance(message.get("text"), str):
        return {"seq": seq, "text": message["text"]}
    if kind == "save":
        return {"seq": seq, "save": seq}
    if kind == "redraw":  # the page could not patch its canvas: the whole drawing again
        return {"seq": seq, "redraw": True}
    if kind == "open":
        try:
            return {"seq": seq, "scope": checked(message.get("scope"))}
        except ValueError as error:
            return str(error)
    if kind == "gesture":
        op, args = message.get("op"), message.get("args", {})
        if op not in OPS or not isinstance(args, dict) or len(args) > 10 or "diagram" in args or any(
                not isinstance(k, str) or len(k) > 100 or len(str(v)) > MAX_VALUE
                or not isinstance(v, (str, int, float, list, type(None))) for k, v in args.items()):
            return f"a gesture is one of {', '.join(OPS)} with its arguments"
        if isinstance(args.get("cell"), list):
            args = {**args, "cell": tuple(args["cell"])}
        return {"seq": seq, "gesture": (op, args)}
    if kind == "ahead":  # a gesture the page is about to make: drawn ahead, nothing changed
        fields = _fields({**message, "type": "gesture"})
        if isinstance(fields, str) or fields["gesture"][0] not in AHEAD:
            return f"ahead is a gesture of {', '.join(AHEAD)} with its arguments"
        return {"ahead": fields["gesture"]}
    if kind == "set":
        values, settings = message.get("values", {}), message.get("settings", {})
        if not (isinstance(values, dict) and isinstance(settings, dict)):
            return "values and settings are mappings of names to values"
        shown = {**values, **settings}
        if len(values) > MAX_VALUES or any(
                not isinstance(v, (str, int, float)) or isinstance(v, bool)
                or len(str(v)) > MAX_VALUE or len(k) > 200 for k, v in shown.items()):
            return "each value is a number or a text of a number"
        if set(settings) - set(SETTINGS):
            return f"settings are {', '.join(SETTINGS)}"
        return {"seq": seq, "values": {k: str(v) for k, v in values.items()},
                "settings": {k: str(v) for k, v in settings.items()}}
    return f"unknown message type {kind!r}: set, edit, gesture, ahead, open, save or redraw"
