"""The lecture's joint-space law as a digital controller against the continuous one.

    .venv/bin/python examples/digital_staircase.py [FIGURE.png]

Runs diagrams/discrete/joint_space_zoh.yaml (the command held at T = 0.1 s) for lambda T =
0.4, 1.5 and 2.1 and draws the first joint's error: each digital run follows
e_(k+1) = (1 - lambda T) e_k at its hits (the dots), where the continuous law would give
e(0) e^(-lambda t) (dashed, for lambda = 4). It prints each run's largest deviation from its law.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import blocksim  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
T = 0.1


def main(out="digital_staircase.png"):
    diagram = blocksim.load(ROOT / "diagrams" / "discrete" / "joint_space_zoh.yaml")
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for lam, color in ((4.0, "#2563eb"), (15.0, "#9a3412"), (21.0, "#6b7280")):
        result = diagram.run(set={"lambda": lam})
        e, t = result["error.out"][:, 0], result.t
        k = np.arange(0, len(t), round(T / result.settings.dt))
        law = e[0] * (1 - lam * T) ** np.arange(len(k))
        print(f"lambda T = {lam * T:g}: largest |e_k - (1 - lambda T)^k e_0| = "
              f"{np.abs(e[k] - law).max():.1e}")
        ax.plot(t, e, color=color, linewidth=1.4, label=f"held at T = {T:g} s, λT = {lam * T:g}")
        ax.plot(t[k], law, "o", color=color, markersize=3.5)
        if lam == 4.0:
            ax.plot(t, e[0] * np.exp(-lam * t), "--", color="#111827", linewidth=1.2,
                    label="the continuous law, λ = 4: e(0) e^(-λt)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("first joint's error [rad]")
    ax.set_ylim(-1.0, 1.0)
    ax.legend(loc="lower right", fontsize=8, frameon=False)
    ax.set_title("digital joint-space control: e_(k+1) = (1 - λT) e_k at the hits (dots)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"-> {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
