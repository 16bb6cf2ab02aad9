"""What the divergence check costs the numpy engine: its runs with and without it, interleaved.

    .venv/bin/python benchmarks/divergence.py [--rounds 5]

Each round runs the lecture's joint-space diagram and computed torque on the 2R arm by the
numpy engine, once with the check (blocksim.simulation.divergence.Watch) and once with a
Watch that checks nothing, in turn, so a busy machine slows both alike; the figures are
medians over the rounds, and the ratio is with / without.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import blocksim
import blocksim.backends.numpy as numpy_engine
from blocksim.simulation.divergence import Watch

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
CASES = {"joint space (lecture 38)": DIAGRAMS / "lecture38" / "joint_space_control.yaml",
         "computed torque (2R)": DIAGRAMS / "dynamics" / "computed_torque.yaml"}


class Unwatched:
    """A Watch that checks nothing: the engine without the check."""

    def __init__(self, plan):
        pass

    def check(self, k, t, x):
        pass


def timed(diagram, watch) -> float:
    numpy_engine.Watch = watch
    started = time.perf_counter()
    diagram.run(engine="numpy", t_final=2.0)
    return time.perf_counter() - started


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    rounds = parser.parse_args(argv).rounds
    diagrams = {name: blocksim.load(path) for name, path in CASES.items()}
    times = {(name, kind): [] for name in CASES for kind in ("with", "without")}
    for _ in range(rounds):
        for name, diagram in diagrams.items():
            times[(name, "with")].append(timed(diagram, Watch))
            times[(name, "without")].append(timed(diagram, Unwatched))
    numpy_engine.Watch = Watch
    for name in CASES:
        with_, without = (statistics.median(times[(name, kind)]) for kind in ("with", "without"))
        print(f"{name:<26} with {with_:.3f} s, without {without:.3f} s, ratio {with_ / without:.3f}")


if __name__ == "__main__":
    main()
