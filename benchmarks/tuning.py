"""Sensitivities and tuning against plain runs, interleaved in one process: times and ratios.

    .venv/bin/python benchmarks/tuning.py [--rounds 5] [--plot docs/tune_convergence.png]

Each round runs every case once, in turn, so a busy machine slows all of them alike; the
figures are medians over the rounds. The cases:
- the task-space diagram (every wire logged), a plain numpy-engine run against a run with
  the sensitivity to Gamma, and to Gamma and robot.q0 (three directions);
- the computed-torque diagram, a plain numpy run against one with the sensitivity to Kd;
- a population tune of the lagged joint's PID over Kp, Ki and Kd (itae under a 5 %
  overshoot constraint, 20 generations of 60 points, each one batched run) against one
  numpy-engine run of that diagram, and against one run by the default engine;
- the gradient tune of the joint-space law (lambda* = 4) against one numpy-engine run.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import blocksim  # noqa: E402

DIAGRAMS = HERE.parent / "diagrams"
TASK = DIAGRAMS / "lecture38" / "task_space_control.yaml"
JOINT = DIAGRAMS / "lecture38" / "joint_space_control.yaml"
TORQUE = DIAGRAMS / "dynamics" / "computed_torque.yaml"
PID = DIAGRAMS / "control" / "joint_lag_pid.yaml"
PID_TUNE = dict(vary={"Kp": (1, 20), "Ki": (0, 10), "Kd": (0, 3)}, minimize="itae(error.out)",
                subject_to=["overshoot(joint.out, 1) <= 0.05"], method="population")
JOINT_TUNE = dict(vary={"lambda": (0.5, 20)}, minimize="ise(error.out) + 0.0625 * ise(gain.out)",
                  method="gradient")


def timed(action) -> tuple[float, object]:
    started = time.perf_counter()
    value = action()
    return time.perf_counter() - started, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--plot", type=Path, help="write the PID tune's convergence plot here")
    args = parser.parse_args()
    task, torque, pid, joint = (blocksim.load(p) for p in (TASK, TORQUE, PID, JOINT))
    cases = {
        "task-space, plain (numpy)": lambda: task.run(engine="numpy"),
        "task-space, d/dGamma": lambda: task.run(sensitivities=["Gamma"]),
        "task-space, d/dGamma, d/dq0": lambda: task.run(sensitivities=["Gamma", "robot.q0"]),
        "computed torque 2 s, plain (numpy)": lambda: torque.run(engine="numpy", t_final=2.0),
        "computed torque 2 s, d/dKd": lambda: torque.run(sensitivities=["Kd"], t_final=2.0),
        "PID, one run (numpy)": lambda: pid.run(engine="numpy"),
        "PID, one run (auto)": lambda: pid.run(),
        "PID, population tune of 3": lambda: pid.tune(**PID_TUNE),
        "joint-space, one run (numpy)": lambda: joint.run(engine="numpy"),
        "joint-space, gradient tune": lambda: joint.tune(**JOINT_TUNE),
    }
    times: dict[str, list[float]] = {name: [] for name in cases}
    kept: dict[str, object] = {}
    for _ in range(args.rounds):
        for name, action in cases.items():
            seconds, kept[name] = timed(action)
            times[name].append(seconds)
    median = {name: statistics.median(values) for name, values in times.items()}
    for name, seconds in median.items():
        print(f"{name:38s} {seconds:8.3f} s")
    ratios = [("d/dGamma / plain", "task-space, d/dGamma", "task-space, plain (numpy)"),
              ("d/dGamma, d/dq0 / plain", "task-space, d/dGamma, d/dq0",
               "task-space, plain (numpy)"),
              ("computed torque d/dKd / plain", "computed torque 2 s, d/dKd",
               "computed torque 2 s, plain (numpy)"),
              ("PID population tune / numpy run", "PID, population tune of 3",
               "PID, one run (numpy)"),
              ("PID population tune / auto run", "PID, population tune of 3",
               "PID, one run (auto)"),
              ("joint-space gradient tune / numpy run", "joint-space, gradient tune",
               "joint-space, one run (numpy)")]
    for label, top, bottom in ratios:
        print(f"{label:38s} {median[top] / median[bottom]:8.2f}x")
    tuned = kept["PID, population tune of 3"]
    print(f"PID tune: {tuned['best']}, itae {tuned['objective']:.6g}, {tuned['runs']} runs, "
          f"{tuned['variants']} points")
    tuned = kept["joint-space, gradient tune"]
    print(f"joint-space tune: {tuned['best']}, {tuned['runs']} runs")
    if args.plot:
        from blocksim.present.tuning import convergence
        convergence(kept["PID, population tune of 3"], args.plot)
        print(f"-> {args.plot}")


if __name__ == "__main__":
    main()
