"""Run the toolbox diagrams and print how closely each follows the law its comment states.

Run: .venv/bin/python examples/check_toolbox_laws.py
"""

from pathlib import Path

import numpy as np

import blocksim
from blocksim.robotics.robots import Planar

ROOT = Path(__file__).resolve().parent.parent / "diagrams"


def run(name, **kw):
    return blocksim.load(ROOT / name).run(**kw)


def exponential_deviation(result, rate=5.0):
    """max |e(t) - e(0) e^(-rate t)| of the position part, and of the orientation angle."""
    t, error = result.t, result["error.out"]
    position = np.abs(error[:, :3] - error[0, :3] * np.exp(-rate * t)[:, None]).max()
    if error.shape[1] < 6:
        return position, None
    theta = np.linalg.norm(error[:, 3:], axis=1)
    return position, np.abs(theta - theta[0] * np.exp(-rate * t)).max()


def main():
    pose = run("toolbox/puma560_pose_control.yaml")
    position, angle = exponential_deviation(pose)
    theta = np.linalg.norm(pose["error.out"][:, 3:], axis=1)
    print(f"puma560 pose: position law {position:.1e}, angle law {angle:.1e}, angle decreasing "
          f"{bool(np.all(np.diff(theta) < 0))}, final angle {theta[-1]:.1e} rad")
    for name in ("ur5", "panda"):
        deviation = exponential_deviation(run(f"toolbox/{name}_position_control.yaml"))[0]
        print(f"{name} position: law {deviation:.1e}")
    null = run("toolbox/redundant_3r_manipulability.yaml")
    plain = run("lecture38/task_space_redundant_3r.yaml")
    J = Planar([0.8, 0.6, 0.4]).jacobian(plain["robot.q"][-1])
    print(f"3R null space: task error vs pinv only "
          f"{np.abs(null['error.out'] - plain['error.out']).max():.1e}, final w "
          f"{null['manip.w'][-1]:.4f} vs {np.sqrt(np.linalg.det(J @ J.T)):.4f}")
    for label, settings, bound in (("dls k = 0.05", {}, 10.0),
                                   ("dls k_max = 0.05, eps = 0.1", {"jinv.threshold": 0.1},
                                    1 / (2 * 0.05 * np.sqrt(0.75)))):
        dls = run("toolbox/near_singularity_dls.yaml", set=settings)
        ratio = np.linalg.norm(dls["jinv.qdot"], axis=1) / np.linalg.norm(dls["command.out"], axis=1)
        print(f"{label}: max |qdot|/|v| {ratio.max():.3f} <= {bound:.3f}, final |e| "
              f"{np.linalg.norm(dls['error.out'][-1]):.1e}")
    try:
        run("toolbox/near_singularity_inverse.yaml")
    except blocksim.BlocksimError as error:
        print(f"inverse: stopped at t = {error.time:.4g} s: {error.message}")


if __name__ == "__main__":
    main()
