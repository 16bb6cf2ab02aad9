"""`blocksim run --animate`: each planar arm moving along its path, as a GIF.

Frames are blitted (the axes drawn once, then only the arm, its trail, the target and the
time) and handed to Pillow, which matplotlib depends on: ten times faster than redrawing the
figure for each frame as matplotlib's PillowWriter does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.laws import comparisons
from ..atomic import atomic_path
from ..errors import DiagramError
from .plotting import ACTUAL, DESIRED, arm_points

FPS = 20
MAX_FRAMES = 120


def arms(diagram) -> list[str]:
    """The RobotKinematics blocks of planar arms; DiagramError when there are none."""
    from ..robotics.robots import Planar
    found = [name for name, block in diagram.blocks.items()
             if "robot" in block.roles and isinstance(block.robot, Planar)]
    if not found:
        raise DiagramError("--animate: the diagram has no planar arm to animate",
                           file=diagram.file, hint="--animate draws RobotKinematics blocks whose "
                           "robot is {model: planar}; leave the flag out for this diagram")
    return found


def _desired_path(result, name):
    """The desired end-effector path of arm `name` (x, y per sample), or None: the planner's
    pos compared with FK of its q (task space) or with its q itself (joint space, through FK)."""
    robot = result.diagram.blocks[name].robot
    feeds = {(w.target, w.target_port): w.source_signal for w in result.diagram.wires}
    for _, desired, actual in comparisons(result.diagram):
        block, port = actual.split(".", 1)
        if actual == f"{name}.q":
            return arm_points(robot, result[desired])[:, -1]
        if ("forward_kinematics" in result.diagram.blocks[block].roles
                and feeds.get((block, "q")) == f"{name}.q"):
            return result[desired][:, :2]
    return None


def animate(result, out) -> list[Path]:
    """`<arm>.gif` in `out` for each planar arm: the arm, its path so far, the desired path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    frames = np.unique(np.linspace(0, len(result.t) - 1, min(MAX_FRAMES, len(result.t))).astype(int))
    for name in arms(result.diagram):
        robot = result.diagram.blocks[name].robot
        points = arm_points(robot, result[f"{name}.q"])
        tip = points[:, -1]
        desired = _desired_path(result, name)
        reach = float(np.sum(robot.links)) * 1.08
        fig, ax = plt.subplots(figsize=(4.8, 4.8), dpi=80)
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        if desired is not None:
            ax.plot(desired[:, 0], desired[:, 1], label="desired path", **DESIRED)
        trail, = ax.plot([], [], label="end effector", animated=True, **ACTUAL)
        arm, = ax.plot([], [], "-o", color="#9a3412", linewidth=3, markersize=5, animated=True)
        target, = ax.plot([], [], "x", color="#111827", markersize=8, animated=True)
        ax.legend(loc="upper right", fontsize=8, frameon=False)
        title = ax.set_title(" ", animated=True)
        fig.canvas.draw()
        background = fig.canvas.copy_from_bbox(fig.bbox)
        images = []
        for k in frames:
            fig.canvas.restore_region(background)
            arm.set_data(points[k, :, 0], points[k, :, 1])
            trail.set_data(tip[:k + 1, 0], tip[:k + 1, 1])
            if desired is not None:
                target.set_data([desired[k, 0]], [desired[k, 1]])
            title.set_text(f"{name}: t = {result.t[k]:.2f} s")
            for artist in (trail, arm, target, title):
                ax.draw_artist(artist)
            images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()))
        plt.close(fig)
        path = out / f"{name}.gif"
        with atomic_path(path) as temporary:
            images[0].save(temporary, format="GIF", save_all=True, append_images=images[1:],
                           duration=round(1000 / FPS), loop=0)
        written.append(path)
    return written
