"""A `blocksim serve` process on a free port, for the explorer's tests: its URL, token and a
websocket client that speaks the page's protocol."""

import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from contextlib import ExitStack
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="blocksim[serve] is not installed")
from websockets.sync.client import connect  # noqa: E402

BLOCKSIM = Path(sys.executable).with_name("blocksim")


class Server:
    """`blocksim serve DIAGRAM --port 0 --no-browser` (`--new DIAGRAM` with `new`), started
    and stopped."""

    def __init__(self, diagram: Path, *options: str, new: bool = False):
        self.diagram = diagram
        self.process = subprocess.Popen(
            [BLOCKSIM, "serve", *(["--new"] if new else []), diagram.name, "--port", "0",
             "--no-browser", *options], cwd=diagram.parent, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        line = self.process.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)", line)
        if not found:
            self.process.kill()
            raise RuntimeError(f"blocksim serve did not start: {line}{self.process.stderr.read()}")
        self.port, self.token = int(found.group(1)), found.group(2)
        self.origin = f"http://127.0.0.1:{self.port}"
        self.url = f"{self.origin}/?token={self.token}"

    def get(self, path: str, token: bool = True, **headers):
        """(status, headers, body) of GET path (the token added unless `token` is False)."""
        joiner = "&" if "?" in path else "?"
        url = f"{self.origin}{path}{joiner}token={self.token}" if token else self.origin + path
        request = urllib.request.Request(url, headers=headers)
        try:
            with urllib.request.urlopen(request, timeout=30) as reply:
                return reply.status, reply.headers, reply.read()
        except urllib.error.HTTPError as error:
            return error.code, error.headers, error.read()

    def socket(self, origin: str | None = None, token: str | None = None):
        opened = ExitStack()
        return Page(opened.enter_context(connect(
            f"ws://127.0.0.1:{self.port}/ws?token={token or self.token}",
            origin=origin or self.origin, max_size=None, open_timeout=30)), opened)

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(10)


class Page:
    """The page's side of the websocket: send requests, read replies."""

    def __init__(self, websocket, opened: ExitStack):
        self.websocket, self.opened = websocket, opened
        self.seq = 0

    def send(self, kind: str, **fields) -> int:
        self.seq += 1
        self.websocket.send(json.dumps({"type": kind, "seq": self.seq, **fields}))
        return self.seq

    def receive(self, timeout: float = 60) -> dict:
        return json.loads(self.websocket.recv(timeout))

    def until(self, kind: str, seq: int | None = None, timeout: float = 60) -> dict:
        """The next message of `kind` (for `seq`, or a later one), skipping the others."""
        deadline = time.monotonic() + timeout
        while True:
            message = self.receive(max(deadline - time.monotonic(), 0.01))
            if message["type"] == kind and (seq is None or (message["seq"] or 0) >= seq):
                return message

    def close(self):
        self.opened.close()


def count_aheads(chrome) -> None:
    """Count, in `window.aheads`, the "ahead" messages the page sends from now on (the
    gestures it asks the server to draw ahead)."""
    chrome.evaluate("""(() => { const socket = window.blocksim.socket, send = socket.send;
        window.aheads = 0;
        socket.send = (data) => { window.aheads += data.includes('"type":"ahead"'); send.call(socket, data); };
    })()""")


def served_copy(tmp_path: Path, source: Path) -> Path:
    """A copy of a shipped diagram in a folder of its own (saves must not touch the repo)."""
    folder = tmp_path / "served"
    folder.mkdir()
    return Path(shutil.copy(source, folder / source.name))
