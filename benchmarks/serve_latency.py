"""The explorer's latency: from a slider move to the new error plot on the page, and the
editor's: from a gesture to its redrawn canvas.

    .venv/bin/python benchmarks/serve_latency.py [--moves 40] [--screenshot docs/explorer.png]
    .venv/bin/python benchmarks/serve_latency.py --gestures 8 [--chains 10 --length 20] [--typed 0.3]

Starts `blocksim serve` on the lecture's task-space diagram, opens the page in headless
Chromium (tests/chromium.py's DevTools client) and moves the Gamma slider `--moves` times,
each time waiting for the redrawn error plot. The page measures each turn itself, from
sending the change to plotly's promise of the drawn error plot (window.blocksim.latencies),
beside the run's own wall time on the server. Also the turns of a drag: 20 moves 16 ms
apart (a 60 Hz pointer), where the server coalesces and the page draws the newest.

With --gestures N: a diagram of `--chains` chains of `--length` blocks (a Constant, Gains, a
Scope: 200 blocks by default); N real pointer drags of one block to another cell released at
once, N more released after resting REST s on it (as a hand settles a block: the server
draws the cell it rests on ahead, so the release finds its drawing made), N moves
of another sent by the page without the pointer (no dragged block for the browser to
repaint meanwhile), then 2N renames of a block typed in the side panel (Enter at once, then
`--typed` s after the name, 0.3 by default: drawn ahead meanwhile). The page measures the
move of the block under the pointer (before the release), and each gesture to its redrawn
canvas with its port handles (the YAML edited; validated as `blocksim validate` does, or
for a move, which changes only a layout hint, not again; laid out as `blocksim draw` lays
it out; sent as a patch of the drawing the page shows: blocksim/serve/canvas.py). Then the
same gestures' parts on the server, in this process: the edit of the text, its validation,
the layout and label placement, the SVG pieces (a rename's with its new name typeset), the
geometry, the patch and the JSON of both. And what a frame
costs the page when something beside the canvas changes (the name field focused or left,
as before every rename's answer).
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
REST = 0.2  # s a rested drag holds the block on its cell before releasing it
TYPED = 0.3  # s between a name typed and its Enter, in the second half of the renames (--typed)
FRAMES = 9  # focus and blur frames measured


def chains(count: int, length: int) -> str:
    """`count` chains: a Constant, length - 2 Gains (each output labelled with its name, as a
    long chain is best read), a Scope."""
    blocks, wires = [], []
    for i in range(count):
        names = [f"c{i}"] + [f"g{i}_{k}" for k in range(1, length - 1)] + [f"s{i}"]
        blocks += [f"  c{i}: {{type: Constant, value: {i + 1}}}"]
        blocks += [f"  {name}: {{type: Gain, gain: 1.01, label: {name}}}" for name in names[1:-1]]
        blocks += [f"  s{i}: {{type: Scope, n: 1}}"]
        wires += [f"  - {a} -> {b}" + (".in1" if b.startswith("s") else "") for a, b in zip(names, names[1:])]
    return ("title: chains\nsimulation: {t_final: 1.0, dt: 0.01, solver: rk4}\nblocks:\n"
            + "\n".join(blocks) + "\nwires:\n" + "\n".join(wires) + "\n")


def gestures(args) -> None:
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "served").mkdir()
        path = folder / "served" / "chains.yaml"
        path.write_text(chains(args.chains, args.length))
        server = Server(path)
        chrome = DevTools(folder / "profile")
        ed = "window.blocksimEditor"
        try:
            chrome.open(server.url, 1400, 1050)
            chrome.wait(f"{ed} && {ed}.geometry && "
                        "!!document.querySelector('#diagram circle.port-handle')", timeout=600)
            home = chrome.center('#diagram g.block[data-block="g0_5"]')
            bottom = chrome.evaluate("document.querySelector('#diagram svg').getBoundingClientRect().bottom")

            def made(before):
                chrome.wait(f"{ed}.lastEdited && {ed}.lastEdited.seq > {before}"
                            f" && {ed}.drawnSeq >= {ed}.lastEdited.seq", timeout=300)
                time.sleep(0.3)  # as a user's next gesture comes: the page and server idle

            for rest in (0.0, REST):  # to the free row under the drawing, and back
                for k in range(args.gestures):
                    before = chrome.evaluate(f"{ed}.lastEdited ? {ed}.lastEdited.seq : 0")
                    start = chrome.center('#diagram g.block[data-block="g0_5"]')
                    chrome.drag(start, (home[0], bottom - 20) if k % 2 == 0 else home, rest=rest)
                    made(before)
            for k in range(args.gestures):  # the same moves sent without the pointer: no preview
                before = chrome.evaluate(f"{ed}.lastEdited ? {ed}.lastEdited.seq : 0")
                chrome.evaluate(f"""(() => {{ const t0 = performance.now(); const seq = window.blocksim.send(
                    {{type: "gesture", op: "move_block", args: {{block: "g0_6", column: 6,
                    row: {10 if k % 2 == 0 else 0}}}}}); {ed}.pending.set(seq, {{op: "sent", t0}}); }})()""")
                made(before)
            name = "g1_7"
            for k in range(2 * args.gestures):  # a rename in the side panel, its wires with it
                chrome.click(chrome.center(f'#diagram g.block[data-block="{name}"]'))
                chrome.wait(f"document.querySelector('#block-info').dataset.block === '{name}'")
                before = chrome.evaluate(f"{ed}.lastEdited.seq")
                field = '#block-info input[data-key="(name)"]'
                chrome.click(chrome.center(field))
                chrome.evaluate(f"document.querySelector({json.dumps(field)}).select()")
                name = f"renamed{k}"
                chrome.call("Input.insertText", text=name)
                time.sleep(0 if k < args.gestures else args.typed)  # Enter at once, then after a pause
                chrome.call("Input.dispatchKeyEvent", type="keyDown", key="Enter", code="Enter",
                            windowsVirtualKeyCode=13)
                made(before)
            timings = json.loads(chrome.evaluate(f"JSON.stringify({ed}.timings)"))
            frame = frames(chrome, name)
        finally:
            chrome.close()
            server.stop()
    blocks = args.chains * args.length
    preview = sorted(t["ms"] for t in timings if t["op"] == "preview")
    print(f"{blocks} blocks, {args.gestures} drags of a block to another cell (released at once, "
          f"then after resting {REST:g} s), {args.gestures} moves without the pointer and "
          f"{2 * args.gestures} renames (Enter at once, then after {args.typed:g} s):")
    print(f"  the block under the pointer moved: median {statistics.median(preview):.2f} ms, "
          f"worst {preview[-1]:.2f} ms")
    drags = [t for t in timings if t["op"] == "move_block"]
    renames = [t for t in timings if t["op"] == "rename_block"]
    for name, done in (("move_block, released at once", drags[:args.gestures]),
                       (f"move_block, released after {REST:g} s (drawn ahead)", drags[args.gestures:]),
                       ("move_block, no drag", [t for t in timings if t["op"] == "sent"]),
                       ("rename_block, Enter at once", renames[:args.gestures]),
                       (f"rename_block, Enter after {args.typed:g} s (drawn ahead)", renames[args.gestures:])):
        ms, server_part = sorted(t["ms"] for t in done), sorted(t["server"] for t in done)
        print(f"  {name}: gesture -> redrawn canvas: median {statistics.median(ms):.0f} ms, worst "
              f"{ms[-1]:.0f} ms (-> the edited text back: median {statistics.median(server_part):.0f} ms)")
    print("  a frame of the page beside the canvas (its main thread's work, median of "
          f"{FRAMES}): the name field focused {frame['focus']:.1f} ms, left {frame['blur']:.1f} ms")


def frames(chrome, block: str) -> dict:
    """The page's main-thread work (DevTools' TaskDuration) of a frame that changes the page
    beside the canvas: the side panel's name field of `block` focused, then left, each the
    median of FRAMES. Its own style and layout are a millisecond; the rest is painting and
    layering the page, the canvas with it unless the canvas is a layer of its own."""
    chrome.click(chrome.center(f'#diagram g.block[data-block="{block}"]'))
    chrome.wait(f"document.querySelector('#block-info').dataset.block === '{block}'")
    field = '#block-info input[data-key="(name)"]'
    chrome.call("Performance.enable")
    time.sleep(0.5)

    def busy():
        found = chrome.call("Performance.getMetrics")["metrics"]
        return next(m["value"] for m in found if m["name"] == "TaskDuration")
    spent = {"focus": [], "blur": []}
    for _ in range(FRAMES):
        for what in spent:
            before = busy()
            if what == "focus":
                chrome.click(chrome.center(field))
            else:
                chrome.evaluate(f"document.querySelector({json.dumps(field)}).blur()")
            time.sleep(0.25)
            spent[what].append(1000 * (busy() - before))
    return {what: statistics.median(ms) for what, ms in spent.items()}


def phases(args, repeats: int = 9) -> None:
    """The server's parts of a move and of a rename, each the median of `repeats`."""
    from blocksim.present import vector
    from blocksim.present.draw import Picture, _style
    from blocksim.serve import canvas, edits
    from blocksim.serve.draft import _geometry, examine, moved
    text, file = chains(args.chains, args.length), "chains.yaml"
    before = examine(text, file)
    with _style():
        shown = vector.draw(Picture(before.diagram))  # every label typeset once, as a server has them
        for gesture in ("move", "rename"):
            times = {"edit": [], "validate": [], "layout and labels": [], "SVG pieces": [],
                     "geometry": [], "patch": [], "JSON": []}
            for k in range(repeats):
                edits.prepare(text)  # the text composed, as after the gesture before
                t0 = time.perf_counter()
                if gesture == "move":
                    new = edits.move_block(text, "g0_5", 5, 10 + k % 2)
                    t1 = time.perf_counter()
                    examined = moved(before, new, "g0_5", 5, 10 + k % 2)
                else:
                    new = edits.rename_block(text, "g1_7", f"renamed{k}")  # a new text to typeset
                    t1 = time.perf_counter()
                    examined = examine(new, file)
                t2 = time.perf_counter()
                picture = Picture(examined.diagram)
                t3 = time.perf_counter()
                drawn = vector.draw(picture)
                t4 = time.perf_counter()
                geometry = _geometry(picture, drawn.meta)
                t5 = time.perf_counter()
                fields = canvas.update(shown, drawn)
                t6 = time.perf_counter()
                json.dumps({"geometry": geometry, **fields}, separators=(",", ":"))
                t7 = time.perf_counter()
                for key, ms in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5,
                                           t7 - t6)):
                    times[key].append(1000 * ms)
            print(f"  a {gesture} on the server, in this process: " + ", ".join(
                f"{key} {statistics.median(ms):.1f} ms" for key, ms in times.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=40)
    parser.add_argument("--screenshot", type=Path, help="also write a PNG of the page here")
    parser.add_argument("--gestures", type=int, help="measure N gestures on a large diagram instead")
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--length", type=int, default=20)
    parser.add_argument("--typed", type=float, default=TYPED,
                        help="s between a name typed and its Enter in the second half of the renames")
    args = parser.parse_args()
    if args.gestures:
        gestures(args)
        phases(args)
        return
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
