"""The explorer's latency: from a slider move to the new error plot on the page.

    .venv/bin/python benchmarks/serve_latency.py [--moves 40] [--screenshot docs/explorer.png]

Starts `blocksim serve` on the lecture's task-space diagram, opens the page in headless
Chromium (tests/chromium.py's DevTools client) and moves the Gamma slider `--moves` times,
each time waiting for the redrawn error plot. The page measures each turn itself, from
sending the change to plotly's promise of the drawn error plot (window.blocksim.latencies),
beside the run's own wall time on the server. Also the turns of a drag: 20 moves 16 ms
apart (a 60 Hz pointer), where the server coalesces and the page draws the newest.
"""

from __future__ import annotations

import argparse
import base64
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from chromium import DevTools  # noqa: E402
from serve_helpers import Server  # noqa: E402

TASK = HERE.parent / "diagrams" / "lecture38" / "task_space_control.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=40)
    parser.add_argument("--screenshot", type=Path, help="also write a PNG of the page here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "served").mkdir()
        server = Server(Path(shutil.copy(TASK, folder / "served" / TASK.name)))
        chrome = DevTools(folder / "profile")
        try:
            chrome.open(server.url, 1400, 1050)
            chrome.wait("window.blocksim && window.blocksim.ready === true", poll=0.005)
            for k in range(args.moves):
                drawn = chrome.evaluate("window.blocksim.latencies.length")
                chrome.evaluate(f"window.blocksim.setParam('Gamma', {2 + (k % 15)})")
                chrome.wait(f"window.blocksim.latencies.length > {drawn}", poll=0.005)
                time.sleep(0.05)
            turns = json.loads(chrome.evaluate("JSON.stringify(window.blocksim.latencies)"))
            turns = turns[-args.moves:]
            before = len(json.loads(chrome.evaluate("JSON.stringify(window.blocksim.latencies)")))
            for k in range(20):
                chrome.evaluate(f"window.blocksim.setParam('Gamma', {3 + k * 0.5})")
                time.sleep(0.016)
            last = chrome.evaluate("window.blocksim.socket && Math.max(...Object.keys(window.blocksim.sent).map(Number))")
            chrome.wait(f"window.blocksim.lastDrawn >= {last}")
            dragged = json.loads(chrome.evaluate("JSON.stringify(window.blocksim.latencies)"))[before:]
            if args.screenshot:
                chrome.size(1400, 1500)
                seq = chrome.evaluate("window.blocksim.setParam('Gamma', 8)")
                chrome.wait(f"window.blocksim.lastDrawn >= {seq}")
                time.sleep(0.5)
                shot = chrome.call("Page.captureScreenshot", format="png")["data"]
                args.screenshot.parent.mkdir(parents=True, exist_ok=True)
                args.screenshot.write_bytes(base64.b64decode(shot))
        finally:
            chrome.close()
            server.stop()
    page = sorted(turn["ms"] for turn in turns)
    runs = sorted(turn["server_ms"] for turn in turns)
    print(f"slider move -> error plot drawn, {len(page)} moves: median {statistics.median(page):.1f} "
          f"ms, 90th percentile {page[int(0.9 * len(page)) - 1]:.1f} ms, worst {page[-1]:.1f} ms")
    print(f"  of which the run on the server: median {statistics.median(runs):.1f} ms")
    print(f"a drag of 20 moves 16 ms apart: {len(dragged)} redraws, the last drawn "
          f"{dragged[-1]['ms']:.1f} ms after its move" if dragged else "a drag: no redraw")
    if args.screenshot:
        print(f"-> {args.screenshot}")


if __name__ == "__main__":
    main()
