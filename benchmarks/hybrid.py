"""What events cost (SPEC 7), as ratios measured in one process, medians of five rounds.

- the bouncing ball (diagrams/hybrid/bouncing_ball.yaml, RK4 at 1 ms, 6 s, 11 bounces)
  against the same diagram without its reset (the velocity integrator plain: no events);
- a sweep of 1000 restitutions e in (0.80, 0.95) over 3 s, one batched pass, against one
  numpy-engine run of the ball over the same 3 s: by the numpy engine, and by the fused one
  (compiled once before the timings, as a second sweep finds it);
- the ball by the fused engine against the same diagram without its reset, fused.

    .venv/bin/python benchmarks/hybrid.py [--rounds 5] [--variants 1000]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import yaml

import blocksim

BALL = Path(__file__).resolve().parent.parent / "diagrams" / "hybrid" / "bouncing_ball.yaml"


def plain_ball() -> dict:
    """The ball's diagram with its velocity integrator plain: the same blocks, no events."""
    spec = yaml.safe_load(BALL.read_text())
    spec["blocks"]["velocity"] = {"type": "Integrator", "x0": 0.0}
    spec["wires"] = [w for w in spec["wires"] if "reset" not in w]
    return spec


def seconds(run) -> float:
    started = time.perf_counter()
    run()
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--variants", type=int, default=1000)
    args = parser.parse_args()
    ball, plain = blocksim.load(BALL), blocksim.load(plain_ball())
    es = np.linspace(0.80, 0.95, args.variants)
    ball.run(engine="numpy", t_final=0.1)  # imports and first calls out of the timings
    for diagram, swept in ((ball, {"e": es}), (ball, {}), (plain, {})):  # compiled once
        diagram.run(engine="fused", t_final=0.1, set=swept)
    rows = {"ball": [], "plain": [], "one 3 s": [], "sweep 3 s": [], "fused sweep 3 s": [],
            "fused ball": [], "fused plain": []}
    for _ in range(args.rounds):
        rows["ball"].append(seconds(lambda: ball.run(engine="numpy")))
        rows["plain"].append(seconds(lambda: plain.run(engine="numpy")))
        rows["one 3 s"].append(seconds(lambda: ball.run(engine="numpy", t_final=3.0)))
        rows["sweep 3 s"].append(seconds(lambda: ball.run(engine="numpy", t_final=3.0,
                                                          set={"e": es})))
        rows["fused sweep 3 s"].append(seconds(lambda: ball.run(engine="fused", t_final=3.0,
                                                                set={"e": es})))
        rows["fused ball"].append(seconds(lambda: ball.run(engine="fused")))
        rows["fused plain"].append(seconds(lambda: plain.run(engine="fused")))
    median = {name: statistics.median(times) for name, times in rows.items()}
    for name, value in median.items():
        print(f"{name:>15}: {value:.3f} s (median of {args.rounds})")
    print(f"events cost: the ball / without its reset = {median['ball'] / median['plain']:.2f}x")
    print(f"a sweep of {args.variants} e / one run = "
          f"{median['sweep 3 s'] / median['one 3 s']:.2f}x (numpy), "
          f"{median['fused sweep 3 s'] / median['one 3 s']:.2f}x (fused)")
    print(f"events cost, fused: {median['fused ball'] / median['fused plain']:.2f}x")


if __name__ == "__main__":
    main()
