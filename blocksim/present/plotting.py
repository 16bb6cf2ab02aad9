"""Plots of a run: one PNG per signal, desired against actual for each Scope, the x-y path of
planar arms in task space, the error norm against its law, and an overview grid.

The PNGs are drawn in processes of their own (blocksim.present.painting). Making a figure,
its axes and their ticks costs more than drawing into them, so the signals' PNGs are drawn
in one figure, cleared for each; a long trace is drawn as the smallest and largest sample of
each pixel column."""

from __future__ import annotations

import io
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..analysis.laws import comparisons, recognise
from ..atomic import atomic_path
from ..simulation.traces import column_names
from .notation import Notation

STYLE = {"axes.spines.top": False, "axes.spines.right": False, "axes.grid": True,
         "grid.alpha": 0.3, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 7.5,
         "xtick.labelsize": 8, "ytick.labelsize": 8, "mathtext.fontset": "cm",
         "legend.frameon": False}
DESIRED = dict(color="#111827", linestyle="--", linewidth=1.2, zorder=3)
ACTUAL = dict(color="#2563eb", linewidth=1.6)
EVENT_INK = "#dc2626"  # the ticks of events on the time axis
MARGINS = dict(left=0.8, right=0.2, bottom=0.55, top=0.4)  # inches around the axes: room
                                                        # for tick labels, axis labels, a title
DPI = 110
PNG = {"compress_level": 1}  # zlib's fastest: the same pixels, a third of the encoding time


@contextmanager
def _style():
    import matplotlib
    with matplotlib.rc_context(STYLE):
        yield


def _thinned(t, y, columns: int):
    """(t, y) down to the first and last sample and the smallest and largest of each of
    `columns` runs of samples, in order: where a run spans at most a pixel column, the same
    line as every sample's, no peak lost, and far fewer points to draw."""
    if len(t) <= 4 * columns:
        return t, y
    size = math.ceil(len(t) / columns)
    rows = len(t) // size
    block = y[:rows * size].reshape(rows, size)
    starts = np.arange(rows) * size
    keep = np.concatenate(([0, len(t) - 1], starts + block.argmin(axis=1),
                           starts + block.argmax(axis=1), np.arange(rows * size, len(t))))
    keep = np.unique(keep)
    return t[keep], y[keep]


def _events(axes, result):
    """A tick on the time axis at each event of the run (SPEC 7.2), labelled once."""
    times = [e["t"] for e in getattr(result, "events", ())]
    if times:
        axes.plot(times, np.zeros(len(times)), linestyle="none", marker="|", markersize=9,
                  color=EVENT_INK, transform=axes.get_xaxis_transform(), clip_on=False,
                  label=f"events ({len(times)})", zorder=4)


def _columns(axes) -> int:
    """The axes' width in pixels, in the PNG (its position is set: see _fit)."""
    return max(1, round(axes.get_position().width * axes.figure.get_figwidth() * DPI))


def _line(axes, t, y, **style):
    """A trace over time, drawn through the extremes of each pixel column (see _thinned); its
    path, which the axes' limits and the legend's "best" place are reckoned from, keeps every
    sample, so that the legend stands where every sample's line would put it."""
    line, = axes.plot(t, y, **style)
    every = line.get_path()
    line.set_data(*_thinned(t, y, _columns(axes)))
    line.get_path = lambda: every
    return line


def _draw(axes, result, name, label_prefix=""):
    trace = result[name].reshape(len(result.t), -1)
    for column, label in zip(trace.T, column_names(name, result.shapes[name])):
        _line(axes, result.t, column, label=label_prefix + label, linewidth=1.4)
    _events(axes, result)
    axes.set_xlabel("t [s]")
    if trace.shape[1] <= 8:
        axes.legend(loc="best")


def _fit(fig, top=MARGINS["top"], hspace=0.0, wspace=0.0):
    """Fixed margins in inches, as tight_layout would leave them for our labels (it costs a
    whole extra drawing of the figure, a third of the time of a run's plots)."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=MARGINS["left"] / width, right=1 - MARGINS["right"] / width,
                        bottom=MARGINS["bottom"] / height, top=1 - top / height,
                        hspace=hspace, wspace=wspace)


def _matplotlib() -> None:
    """matplotlib, imported where it is not yet (forked processes share what is)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def _warm() -> None:
    """What the first figure of a process costs, paid once before the drawing processes fork
    (they share it): the fonts loaded, mathtext's grammar built, PIL's PNG encoder imported."""
    with _style():
        fig, axes = Canvas().figure((2, 1))
        axes.plot([0, 1], [0, 1], label="$\\dot{q}$")
        axes.legend()
        axes.set_title("$\\tilde{\\mu}_d$")
        _png(fig, io.BytesIO())


class Canvas:
    """Where the PNGs of one process are drawn: figures without pyplot (nothing to close),
    and the signals' one figure, kept and cleared for each (`reused`)."""

    def __init__(self):
        self.kept = {}

    def figure(self, figsize, rows=1, columns=1, **grid):
        """A new figure of rows x columns axes (an array of them, as plt.subplots gives)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=figsize, dpi=DPI)
        FigureCanvasAgg(fig)
        return fig, fig.subplots(rows, columns, **grid)

    def reused(self, figsize):
        """The figure of one axes of this size, with nothing drawn in it (margins from _fit)."""
        if figsize not in self.kept:
            fig, axes = self.figure(figsize)
            _fit(fig)
            self.kept[figsize] = fig, axes
        fig, axes = self.kept[figsize]
        for artist in [*axes.lines, *axes.collections, *axes.patches, *axes.texts]:
            artist.remove()
        if axes.get_legend() is not None:
            axes.get_legend().remove()
        axes.set_prop_cycle(None)
        axes.relim()  # the limits of what is drawn next alone
        return fig, axes

    def save(self, fig, path):
        with atomic_path(path) as temporary:
            _png(fig, temporary)


def _png(fig, file) -> None:
    """`fig` into `file` as the PNG savefig writes: drawn, then encoded (see _encode)."""
    fig.canvas.draw()
    _encode(fig, file)


def _encode(fig, file) -> None:
    """The pixels `fig` was drawn into as a PNG, without the alpha channel (the figure is
    opaque): two fifths less to filter and compress. PIL drops the channel from the canvas's
    buffer itself (a tenth of the time numpy's strided copy takes)."""
    from PIL import Image
    size = fig.canvas.get_width_height()
    rgba = Image.frombuffer("RGBA", size, fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    rgba.convert("RGB").save(file, format="png", dpi=(DPI, DPI), **PNG)


def _title(notation, name) -> str:
    block, port = name.rsplit(".", 1)
    return f"{name}   ${notation.signal(block, port)}$"


def plot(result, names=None):
    """One figure of the named signals (all by default); blocksim.present.painting.draw
    writes every PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(names or result.names)
    notation = Notation(result.diagram)
    with _style():
        fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names)), squeeze=False)
        _fit(fig, hspace=0.75)
        for ax, name in zip(axes[:, 0], names):
            _draw(ax, result, name)
            ax.set_title(_title(notation, name))
    return fig


def jobs(result, names, out: Path) -> list:
    """(draw, arguments) of every PNG into `out`, the longest first (the overview, then each
    Scope's, path's and norm's, then the signals'), so that the processes drawing them share
    the last ones out evenly."""
    names = list(names or result.names)
    diagram = result.diagram
    found = [(_overview, (names, out / "overview.png"))]
    paths = {}
    for block, desired, actual in comparisons(diagram):
        if "scope" in diagram.blocks[block].roles:
            found.append((_scope, (block, out / f"{block}.png")))
        if _planar_path(result, actual):
            paths.setdefault(actual, desired)
    found += [(_path, (desired, actual, out / f"{actual.rsplit('.', 1)[0]}.xy.png"))
              for actual, desired in paths.items()]
    laws = {law.error: law for law in recognise(diagram)}
    found += [(_norm, (f"{block}.out", laws.get(f"{block}.out"), out / f"{block}.norm.png"))
              for block, _, _ in comparisons(diagram) if "sum" in diagram.blocks[block].roles]
    return found + [(_signal, (name, out / f"{name}.png")) for name in names]


def _work(result, names, out: Path) -> list:
    return [(draw, (result, Notation(result.diagram), *args))
            for draw, args in jobs(result, names, out)]


def _signal(canvas, result, notation, name, path):
    fig, ax = canvas.reused((7, 3.2))
    _draw(ax, result, name)
    ax.set_title(_title(notation, name))
    canvas.save(fig, path)


def _scope(canvas, result, notation, scope, path):
    """Desired (in1, dashed) against actual (in2, ...), one panel per component."""
    signals = result.scopes[scope]
    shape = result.shapes[signals[0]]
    comps = int(np.prod(shape)) if all(result.shapes[s] == shape for s in signals) else 0
    if not comps:
        fig, ax = canvas.figure((7, 3.6))
        _fit(fig)
        for signal in signals:
            _draw(ax, result, signal)
        ax.set_title(f"{scope}: {', '.join(signals)}")
        canvas.save(fig, path)
        return
    fig, axes = canvas.figure((7, 1.2 + 1.9 * comps), comps, 1, sharex=True, squeeze=False)
    _fit(fig, top=0.45, hspace=0.12)
    for k, ax in enumerate(axes[:, 0]):
        for i, signal in enumerate(signals):
            symbol = notation.signal(*signal.rsplit(".", 1))
            style = DESIRED if i == 0 else ACTUAL if i == 1 else {}
            column = result[signal].reshape(len(result.t), -1)[:, k]
            label = column_names(signal, shape)[k]
            _line(ax, result.t, column, label=f"{label}  ${symbol}$", **style)
        _events(ax, result)
        ax.legend(loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{scope}: desired {signals[0]} against actual {', '.join(signals[1:])}", fontsize=10)
    canvas.save(fig, path)


def _planar_path(result, actual) -> bool:
    """`actual` is a ForwardKinematics output of a planar arm, at least x and y."""
    from ..robotics.robots import Planar
    block = result.diagram.blocks[actual.rsplit(".", 1)[0]]
    return ("forward_kinematics" in block.roles and isinstance(block.robot, Planar)
            and result.shapes[actual][0] >= 2)


def arm_points(robot, q) -> np.ndarray:
    """The base, each joint and the end effector of a planar arm: (..., n + 1, 2)."""
    angles = np.cumsum(q, axis=-1)
    steps = np.stack([robot.links * np.cos(angles), robot.links * np.sin(angles)], axis=-1)
    points = np.cumsum(steps, axis=-2)
    return np.concatenate([np.zeros(points.shape[:-2] + (1, 2)), points], axis=-2)


def _path(canvas, result, notation, desired, actual, path):
    """The x-y path, desired and actual, with the arm drawn at the start and at the end."""
    fk = result.diagram.blocks[actual.rsplit(".", 1)[0]]
    feeds = {(w.target, w.target_port): w.source_signal for w in result.diagram.wires}
    q = result[feeds[(actual.rsplit(".", 1)[0], "q")]]
    fig, ax = canvas.figure((5.6, 5.2))
    _fit(fig)
    for name, kind, style in ((desired, "desired", DESIRED), (actual, "actual", ACTUAL)):
        values = result[name]
        ax.plot(values[:, 0], values[:, 1], **style,
                label=f"{kind} {name}  ${notation.signal(*name.rsplit('.', 1))}$")
    for index, alpha, when in ((0, 0.35, "start"), (-1, 0.9, "end")):
        arm = arm_points(fk.robot, q[index])
        ax.plot(arm[:, 0], arm[:, 1], "-o", color="#9a3412", alpha=alpha, markersize=4,
                linewidth=2.2, label=f"arm at the {when} (t = {result.t[index]:g} s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="best")
    ax.set_title(f"{result.diagram.title or 'path'}: the x-y path")
    canvas.save(fig, path)


def _norm(canvas, result, notation, error, law, path):
    """|e(t)| on a log scale, and the law's |expm(-K t) e(0)| beside it when it is known."""
    e = result[error].reshape(len(result.t), -1)
    norm = np.linalg.norm(e, axis=1)
    fig, ax = canvas.figure((7, 3.4))
    _fit(fig)
    ax.set_yscale("log")
    symbol = notation.signal(*error.rsplit(".", 1))
    floor = np.finfo(float).tiny
    _line(ax, result.t, np.maximum(norm, floor), label=f"$\\|{symbol}\\|$ simulated ({error})",
          **ACTUAL)
    if law is not None and law.order != 1 and norm[0] > 0:
        _second_order(ax, result, law, norm, floor)
    elif law is not None and norm[0] > 0:
        expected = np.linalg.norm(law.expected(result.t, result[error][0]).reshape(len(result.t), -1),
                                  axis=1)
        gain = notation.box(law.gain_block).strip("$") if law.gain_block else "0"
        value = (f"{float(law.gain):g}" if np.ndim(law.gain) == 0 else
                 np.array2string(np.asarray(law.gain), precision=4, separator=", "))
        _line(ax, result.t, np.maximum(expected, floor), label=f"expected $\\|e^{{-{gain}\\,t}}"
              f"\\,{symbol}(0)\\|$, ${gain}$ = {value}", **DESIRED)
        deviation = np.max(np.abs(norm - expected))
        ax.set_title(f"error norm |{error}| against its law: largest difference {deviation:.2e}")
    else:
        ax.set_title(f"error norm |{error}|" + ("" if law is None else " (zero at t = 0)"))
    positive = norm[norm > 0]
    if positive.size:
        ax.set_ylim(bottom=max(positive.min() / 3, 1e-16 * positive.max()))
    _events(ax, result)
    ax.set_xlabel("t [s]")
    ax.legend(loc="best")
    canvas.save(fig, path)


def _second_order(ax, result, law, norm, floor) -> None:
    """The law of a scheme on the robot's dynamics beside |e|: its closed form, or e -> 0."""
    predicted = law.predicted(result)
    gains = f"Kp = {_value(law.gain)}, Kd = {_value(law.damping)}"
    if predicted is None:
        ax.set_title(f"error norm |{law.error}|, law {law.formula}: final {norm[-1]:.2e}")
        return
    expected = np.linalg.norm(predicted.reshape(len(result.t), -1), axis=1)
    _line(ax, result.t, np.maximum(expected, floor), label=f"expected: {law.formula}, {gains}",
          **DESIRED)
    ax.set_title(f"error norm |{law.error}| against its law: largest difference "
                 f"{np.max(np.abs(norm - expected)):.2e}")


def _value(gain) -> str:
    return (f"{float(gain):g}" if np.ndim(gain) == 0 else
            np.array2string(np.asarray(gain), precision=4, separator=", "))


def _overview(canvas, result, notation, names, path):
    columns = min(3, len(names)) or 1
    rows = math.ceil(len(names) / columns) or 1
    fig, axes = canvas.figure((4.5 * columns, 2.6 * rows), rows, columns, squeeze=False)
    _fit(fig, top=0.75, hspace=0.6, wspace=0.3)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        _draw(ax, result, name)
        ax.set_title(_title(notation, name), fontsize=9)
    fig.suptitle(result.diagram.title or Path(result.diagram.file).stem)
    canvas.save(fig, path)
