"""`blocksim run --animate`: each arm moving along its path, as a GIF.

A planar arm is drawn in its plane, a spatial one (DH, URDF) in 3D: its links through the
joints' frames to the tool, the end effector's trail and the desired path. Frames are blitted
(the axes drawn once, then only the arm, its trail, the target and the time) and handed to
Pillow, which matplotlib depends on: ten times faster than redrawing the figure for each
frame as matplotlib's PillowWriter does.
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
ROLES = ("robot", "robot_dynamics")   # the robot blocks: their output q is the arm's motion


def arms(diagram) -> list[str]:
    """The robot blocks of planar and spatial arms; DiagramError when there are none."""
    from ..robotics.robots import Planar
    from ..robotics.serial import Serial
    found = [name for name, block in diagram.blocks.items()
             if any(role in block.roles for role in ROLES)
             and isinstance(block.robot, (Planar, Serial))]
    if not found:
        raise DiagramError("--animate: the diagram has no planar arm to animate, nor a spatial "
                           "(DH, URDF) one", file=diagram.file,
                           hint="--animate draws RobotKinematics and RobotDynamics blocks of "
                                "planar, DH and URDF robots; leave the flag out for this diagram")
    return found


def points(robot, q) -> np.ndarray:
    """The base, each joint and the end effector of an arm: (..., k, 2) planar, (..., k, 3)."""
    from ..robotics.robots import Planar
    if isinstance(robot, Planar):
        return arm_points(robot, q)
    frames = robot.frames(q)
    tool = (frames[..., -1, :, :] @ robot.tool)[..., None, :3, 3]
    return np.concatenate((frames[..., :3, 3], tool), axis=-2)


def _desired_path(result, name):
    """The desired end-effector path of arm `name` (per sample), or None: the planner's pos
    compared with FK of its q (task space) or with its q itself (joint space, through FK)."""
    robot = result.diagram.blocks[name].robot
    feeds = {(w.target, w.target_port): w.source_signal for w in result.diagram.wires}
    size = points(robot, np.zeros(robot.n)).shape[-1]
    for _, desired, actual in comparisons(result.diagram):
        block = actual.rsplit(".", 1)[0]
        if actual == f"{name}.q":
            return points(robot, result[desired])[:, -1]
        if ("forward_kinematics" in result.diagram.blocks[block].roles
                and feeds.get((block, "q")) == f"{name}.q" and result[desired].shape[1] >= size):
            return result[desired][:, :size]
    return None


def animate(result, out) -> list[Path]:
    """`<arm>.gif` in `out` for each arm: the arm, its path so far, the desired path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in arms(result.diagram):
        images = frames(result, name)
        path = out / f"{name}.gif"
        with atomic_path(path) as temporary:
            images[0].save(temporary, format="GIF", save_all=True, append_images=images[1:],
                           duration=round(1000 / FPS), loop=0)
        written.append(path)
    return written


def frames(result, name) -> list:
    """The animation of arm `name` as Pillow images, at most MAX_FRAMES of them."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    robot = result.diagram.blocks[name].robot
    arm = points(robot, result[f"{name}.q"])
    tip, desired = arm[:, -1], _desired_path(result, name)
    spatial = arm.shape[-1] == 3
    fig = plt.figure(figsize=(4.8, 4.8), dpi=80)
    ax = fig.add_subplot(projection="3d" if spatial else None)
    _frame(ax, arm, desired, spatial)
    if desired is not None:
        ax.plot(*desired.T, label="desired path", **DESIRED)
    trail, = ax.plot(*tip[:1].T, label="end effector", animated=True, **ACTUAL)
    links, = ax.plot(*arm[0].T, "-o", color="#9a3412", linewidth=3, markersize=5, animated=True)
    target, = ax.plot(*tip[:1].T, "x", color="#111827", markersize=8, animated=True)
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    title = ax.set_title(" ", animated=True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in np.unique(np.linspace(0, len(result.t) - 1, min(MAX_FRAMES, len(result.t))).astype(int)):
        fig.canvas.restore_region(background)
        _place(links, arm[k], spatial)
        _place(trail, tip[:k + 1], spatial)
        if desired is not None:
            _place(target, desired[k:k + 1], spatial)
        title.set_text(f"{name}: t = {result.t[k]:.2f} s")
        for artist in (trail, links, target, title):
            ax.draw_artist(artist)
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()))
    plt.close(fig)
    return images


def _frame(ax, arm, desired, spatial) -> None:
    """Axes that hold the whole motion and the desired path, equal on every axis."""
    every = arm.reshape(-1, arm.shape[-1])
    if desired is not None:
        every = np.concatenate((every, desired))
    centre = (every.max(axis=0) + every.min(axis=0)) / 2
    half = max(float(np.max(every.max(axis=0) - every.min(axis=0))) / 2, 1e-3) * 1.08
    for axis, middle in zip("xyz", centre):
        getattr(ax, f"set_{axis}lim")(middle - half, middle + half)
        getattr(ax, f"set_{axis}label")(axis)
    if spatial:
        ax.set_box_aspect((1, 1, 1))
    else:
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)


def _place(line, xyz, spatial) -> None:
    line.set_data(xyz[:, 0], xyz[:, 1])
    if spatial:
        line.set_3d_properties(xyz[:, 2])
