"""Headless Chromium driven through its DevTools protocol on a pipe (no extra package), for
the tests of pages: report.html and the explorer of `blocksim serve`."""

import fcntl
import json
import os
import select
import shutil
import subprocess
import time

CHROMIUM = shutil.which("chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SKIP = "chromium is not installed (Debian package 'chromium'; .ci/run installs it)"


class DevTools:
    """A few DevTools protocol calls to Chromium over --remote-debugging-pipe (fds 3 and 4)."""

    def __init__(self, profile):
        to_chrome, self._in = os.pipe()
        self._out, from_chrome = os.pipe()

        def fds():  # in the child: the pipe ends as fds 3 and 4, open across exec
            high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_chrome, from_chrome)]
            for number, fd in zip((3, 4), high):
                os.dup2(fd, number)
        self.process = subprocess.Popen(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-pipe",
             "about:blank"], preexec_fn=fds, close_fds=False,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome)
        os.close(from_chrome)
        self.next_id, self.buffer, self.events = 0, b"", []
        self.session = None

    def call(self, method, timeout=30.0, **params):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params}
        if self.session and not method.startswith("Target."):
            message["sessionId"] = self.session
        os.write(self._in, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def _read(self, deadline):
        while b"\0" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._out], [], [], left)[0]:
                raise TimeoutError("Chromium did not answer in time")
            chunk = os.read(self._out, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed the pipe")
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def evaluate(self, expression):
        reply = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return reply["result"].get("value")

    def open(self, url: str, width: int, height: int) -> None:
        """A new tab of width x height pixels on `url`, its console and log recorded."""
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target,
                                 flatten=True)["sessionId"]
        for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
            self.call(domain)
        self.size(width, height)
        self.call("Page.navigate", url=url)

    def size(self, width: int, height: int) -> None:
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    def wait(self, condition: str, timeout: float = 60.0, poll: float = 0.05):
        """The value of the JS expression `condition` once it is truthy (an exception counts
        as false); TimeoutError after `timeout` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(f"(() => {{ try {{ return {condition}; }} "
                                  "catch (e) { return null; } })()")
            if value:
                return value
            time.sleep(poll)
        raise TimeoutError(f"the page never had {condition}")

    def center(self, selector: str) -> tuple[float, float]:
        """The page coordinates of the centre of the first element `selector` matches."""
        box = self.evaluate(f"(() => {{ const r = document.querySelector({json.dumps(selector)})"
                            ".getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()")
        if box is None:
            raise LookupError(f"nothing on the page matches {selector}")
        return tuple(box)

    def mouse(self, kind: str, x: float, y: float, buttons: int = 0) -> None:
        self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                  buttons=buttons, clickCount=1 if kind != "mouseMoved" else 0)

    def drag(self, start: tuple[float, float], end: tuple[float, float], steps: int = 6,
             rest: float = 0.0) -> None:
        """A real pointer drag, pressed at `start`, moved in `steps`, released at `end` after
        resting there `rest` s (as a hand settles what it carries)."""
        self.mouse("mousePressed", *start, buttons=1)
        for k in range(1, steps + 1):
            self.mouse("mouseMoved", start[0] + (end[0] - start[0]) * k / steps,
                       start[1] + (end[1] - start[1]) * k / steps, buttons=1)
        time.sleep(rest)
        self.mouse("mouseReleased", *end)

    def click(self, point: tuple[float, float]) -> None:
        self.mouse("mousePressed", *point, buttons=1)
        self.mouse("mouseReleased", *point)

    def key(self, key: str, code: str, modifiers: int = 0, keycode: int = 0) -> None:
        """A key pressed and released (modifiers: 2 Ctrl, 8 Shift)."""
        for kind in ("rawKeyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, code=code,
                      modifiers=modifiers, windowsVirtualKeyCode=keycode)

    def close(self):
        self.process.kill()
        self.process.wait(10)
        os.close(self._in)
        os.close(self._out)


def console_errors(chrome) -> list:
    """The page's console errors, uncaught exceptions and error log entries so far."""
    return [e for e in chrome.events if
            (e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] == "error")
            or e.get("method") == "Runtime.exceptionThrown"
            or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")]
