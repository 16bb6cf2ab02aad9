"""The pictures of docs/topics/hybrid.md: the bouncing ball with its events marked, and the
lecture's joint-space scheme with a joint on its limit, P against PI (and anti-windup).

    .venv/bin/python examples/hybrid_figures.py [OUT_FOLDER]   # default docs/topics
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import blocksim  # noqa: E402

HYBRID = Path(__file__).resolve().parent.parent / "diagrams" / "hybrid"


def ball(out: Path) -> None:
    result = blocksim.load(HYBRID / "bouncing_ball.yaml").run()
    g, e, h0 = 9.81, 0.9, 1.0
    bounces = np.cumsum([np.sqrt(2 * h0 / g), *(2 * e ** k * np.sqrt(2 * g * h0) / g
                                                for k in range(1, 11))])
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(result.t, result["position.out"], color="#2563eb", linewidth=1.6, label="h(t), RK4")
    ax.plot([r["t"] for r in result.events], np.zeros(len(result.events)), "|", color="#dc2626",
            markersize=14, label=f"events ({len(result.events)}), located to 1e-10 s")
    gap = np.max(np.abs([r["t"] for r in result.events] - bounces))
    ax.set_title(f"bouncing ball: bounce times against t_(k+1) = t_k + 2 e^k sqrt(2 g h0)/g, "
                 f"largest difference {gap:.1e} s", fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("height [m]")
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(out / "hybrid_ball.png", dpi=110)


def windup(out: Path) -> None:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    runs = [("joint_space_pi_limits.yaml", {"Ki": 0.0}, "P (Ki = 0)", "#16a34a"),
            ("joint_space_pi_limits.yaml", {}, "PI", "#dc2626"),
            ("joint_space_pi_antiwindup.yaml", {}, "PI, integral within +-0.02", "#2563eb")]
    for file, values, label, color in runs:
        result = blocksim.load(HYBRID / file).run(set=values, t_final=6.0)
        top.plot(result.t, result["robot.q"][:, 0], color=color, linewidth=1.5, label=label)
        if values.get("Ki") != 0.0:  # P's integral is computed, and read by no one
            bottom.plot(result.t, result["integral.out"][:, 0], color=color, linewidth=1.5)
        left = [r["t"] for r in result.events if r["block"] == "robot"
                and r["kind"] == "leaves upper"]
        top.plot(left[:1], [0.6], "v", color=color, markersize=7)
    top.plot(result.t, result["planner.pos"][:, 0], "k--", linewidth=1.0, label="q_d1")
    top.axhline(0.6, color="#6b7280", linewidth=0.8)
    top.set_ylabel("q1 [rad]")
    top.set_title("joint 1 against its stop at 0.6 rad: P leaves it where q_d1 falls through "
                  "0.6, PI winds up", fontsize=9)
    top.legend(loc="lower left", fontsize=7.5, frameon=False)
    bottom.set_ylabel("integral of e1")
    bottom.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "hybrid_windup.png", dpi=110)


if __name__ == "__main__":
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "docs" / "topics"
    folder.mkdir(parents=True, exist_ok=True)
    ball(folder)
    windup(folder)
