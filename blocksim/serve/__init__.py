"""`blocksim serve`: the live explorer, the diagram in the browser with a slider on every
parameter, the report's plots redrawn after each change, and the YAML in an editor checked
as you type (blocksim[serve]: Starlette, uvicorn, websockets)."""

from __future__ import annotations

import errno
import secrets
import socket
import threading
import webbrowser
from pathlib import Path

from ..atomic import write_text
from ..errors import DiagramError, suggest

MAX_SECONDS = 30.0  # of one run; the page says so when a run is stopped there
TEMPLATES = Path(__file__).resolve().parents[2] / "diagrams" / "lecture38"  # --template NAME
EMPTY = """title: {title}

parameters:

simulation: {{t_final: 10.0, dt: 0.001, solver: rk4}}

blocks:

wires:
"""


def templates() -> list[str]:
    """The names --template takes: the lecture's schemes shipped with blocksim."""
    return sorted(path.stem for path in TEMPLATES.glob("*.yaml"))


def new_diagram(path, template: str | None = None) -> Path:
    """Write a new diagram file at `path`: empty, or the lecture's scheme `template`."""
    path = Path(path)
    if path.exists():
        raise DiagramError("the file exists already", file=str(path),
                           hint=f"open it with blocksim serve {path.name}, or give --new another name")
    if path.suffix not in (".yaml", ".yml"):
        raise DiagramError("a diagram file ends in .yaml", file=str(path))
    if template is None:
        text = EMPTY.format(title=path.stem.replace("_", " "))
    elif template in templates():
        text = (TEMPLATES / f"{template}.yaml").read_text(encoding="utf-8")
    else:
        raise DiagramError(f"no template '{template}'", hint=suggest(template, templates())
                           or f"templates: {', '.join(templates()) or '(none installed)'}")
    if not path.parent.is_dir():
        raise DiagramError("no such folder", file=str(path.parent))
    write_text(path, text)
    return path


def serve(path, host: str = "127.0.0.1", port: int = 8765, open_browser: bool = True,
          max_seconds: float = MAX_SECONDS, echo=print) -> None:
    """Serve the diagram file `path` until interrupted; `echo(url)` once it listens."""
    try:
        import starlette  # noqa: F401
        import uvicorn
        import websockets  # noqa: F401
    except ImportError as missing:
        raise DiagramError(f"blocksim serve needs the serve extra ({missing.name} is not "
                           "installed)", hint="pip install 'blocksim[serve]'") from None
    from .app import MAX_MESSAGE, Explorer
    if not Path(path).is_file():
        raise DiagramError("no such file", file=str(path),
                           hint="check the path; shipped diagrams are under diagrams/")
    listener = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind((host, port))
        listener.listen(128)  # connections wait from now on, while uvicorn starts
    except OSError as error:
        listener.close()
        if error.errno == errno.EADDRINUSE:
            raise DiagramError(f"port {port} on {host} is in use",
                               hint="give another with --port, or --port 0 for a free one") from None
        raise DiagramError(f"cannot listen on {host}:{port}: {error.strerror or error}",
                           hint="--host 127.0.0.1 is this machine alone") from None
    explorer = Explorer(str(path), secrets.token_urlsafe(24), max_seconds)
    explorer.port = listener.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{explorer.port}/?token={explorer.token}"
    # the websocket's messages not compressed: deflating a gesture's answer (a patch of the
    # drawing) took 15 to 20 ms, for a page on this machine or on its network
    server = uvicorn.Server(uvicorn.Config(explorer.app(host), log_level="warning",
                                           ws_max_size=MAX_MESSAGE, lifespan="off",
                                           ws_per_message_deflate=False))
    echo(url)
    if open_browser:
        threading.Timer(0.5, webbrowser.open, [url]).start()
    try:
        server.run(sockets=[listener])
    finally:
        explorer.worker.stop()


__all__ = ["new_diagram", "serve", "templates"]
