"""Test signals: Sine, Ramp, Pulse, Noise and FromFile, each a function of time alone.

Sine, Ramp and Pulse broadcast their numeric parameters to their output's shape (a vector
amplitude gives a vector signal) and stack them over the batch axes of a sweep; their fused
forms (rule 12) compute them from the time, as a step cut at an event needs. Noise is
held over its sample time; its k-th sample is drawn from (seed, k) alone, so any time gives
the same value on every run and machine. FromFile reads a CSV table once, when the diagram
is built.
"""

from __future__ import annotations

import copy
import csv
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SimulationError, suggest
from ..framework.block import Block, Param, Port, checked_rate
from .discrete import RATE
from .linear import SHAPE, signal_shape

MAX_BYTES = 1 << 24   # of a FromFile table: a diagram and its files are untrusted
SEEDS = 2 ** 53       # whole floats are exact below this


def _spread(t, shape):
    """t as (*t.shape, 1, ...), one axis per axis of the output's `shape`."""
    return np.asarray(t, dtype=float)[(...,) + (None,) * len(shape)]


def _fits(shape, into) -> bool:
    """Whether an array of `shape` broadcasts to `into` as it is."""
    try:
        return np.broadcast_shapes(shape, into) == into
    except ValueError:
        return False


class _Wave(Block):
    """A source whose numeric parameters (`values`) broadcast to its output's shape."""

    inputs = ()
    outputs = (Port("out"),)
    swept = False  # batched: the values have the sweep's axes in front

    def _set(self, **values):
        self.values = {name: np.asarray(value, dtype=float) for name, value in values.items()}
        for name, value in self.values.items():
            if not np.isfinite(value).all():
                raise ParameterError(name, f"{name} must be finite, got {value.tolist()}")
        try:
            self.shape = np.broadcast_shapes(*(v.shape for v in self.values.values()))
        except ValueError:
            shown = ", ".join(f"{n} {v.shape}" for n, v in self.values.items() if v.ndim)
            raise ParameterError(None, f"{self.type_name}'s parameters must have one shape or "
                                       f"be scalars: {shown}") from None
        self._shaped = {name: np.broadcast_to(value, self.shape)  # as the fused form reads
                        for name, value in self.values.items()}  # them, one array each

    def shapes(self, inputs):
        return {"out": self.shape}

    def batched(self, variants, batch):
        """The parameters stacked over the batch axes; None when the variants' sample times
        differ (their hits do too)."""
        if any((v.sample_time, v.offset) != (self.sample_time, self.offset) for v in variants):
            return None
        block = copy.copy(self)
        block.values = {name: np.stack([np.broadcast_to(v.values[name], self.shape)
                                        for v in variants]).reshape(batch + self.shape)
                        for name in self.values}
        block.swept, block._shaped = True, block.values
        return block

    def _elements(self, e) -> list[dict[str, str]]:
        """For each element of the output, each parameter's name there (rule 12)."""
        names = {name: e.param(value, self.shape) for name, value in self._shaped.items()}
        return [dict(zip(names, each)) for each in zip(*names.values())]


class Sine(_Wave):
    """out = offset + amplitude sin(omega t + phase).

    Ports: (none) -> out, the parameters' shape (a scalar when all are).
    """

    params = (Param("amplitude", "the amplitude", 1.0),
              Param("omega", "the angular frequency, rad/s", 1.0),
              Param("phase", "the phase at t = 0, rad", 0.0),
              Param("offset", "the mean value", 0.0))
    equation = "out = offset + amplitude sin(omega t + phase)"

    def __init__(self, amplitude=1.0, omega=1.0, phase=0.0, offset=0.0):
        self._set(amplitude=amplitude, omega=omega, phase=phase, offset=offset)

    def output(self, t, x, u):
        v = self.values
        return {"out": v["offset"] + v["amplitude"] * np.sin(v["omega"] * _spread(t, self.shape)
                                                             + v["phase"])}

    def fused(self, e, x, u):
        return {"out": [e.let(f"{v['offset']} + {v['amplitude']} * math.sin({v['omega']} * t + "
                              f"{v['phase']})") for v in self._elements(e)]}

    def label(self):
        return "$\\sin\\,\\omega t$"


class Ramp(_Wave):
    """out = offset + slope max(0, t - start).

    Ports: (none) -> out, the parameters' shape (a scalar when all are).
    """

    params = (Param("slope", "the rate of change from t = start on", 1.0),
              Param("start", "the time the ramp starts, s", 0.0),
              Param("offset", "the value until t = start", 0.0))
    equation = "out = offset + slope max(0, t - start)"

    def __init__(self, slope=1.0, start=0.0, offset=0.0):
        self._set(slope=slope, start=start, offset=offset)

    def breakpoints(self, t_final):
        """The kink at `start` (rule 14)."""
        return np.ravel(self.values["start"])

    def output(self, t, x, u):
        v = self.values
        late = np.maximum(0.0, _spread(t, self.shape) - v["start"])
        return {"out": v["offset"] + v["slope"] * late}

    def fused(self, e, x, u):
        return {"out": [e.let(f"{v['offset']} + {v['slope']} * max(0.0, t - {v['start']})")
                        for v in self._elements(e)]}

    def label(self):
        return "ramp"


class Pulse(_Wave):
    """out = amplitude for a fraction `width` of each period from t = delay on, else 0.

    Ports: (none) -> out, the parameters' shape (a scalar when all are).
    """

    params = (Param("amplitude", "the value while on", 1.0),
              Param("period", "the time from one pulse to the next, s"),
              Param("width", "the fraction of each period the pulse is on, 0 < width <= 1", 0.5),
              Param("delay", "the start of the first pulse, s", 0.0))
    equation = "out = amplitude if t >= delay and frac((t - delay)/period) < width else 0"

    def __init__(self, period, amplitude=1.0, width=0.5, delay=0.0):
        self._set(amplitude=amplitude, period=period, width=width, delay=delay)
        if np.any(self.values["period"] <= 0):
            raise ParameterError("period", "period must be > 0")
        if np.any(self.values["width"] <= 0) or np.any(self.values["width"] > 1):
            raise ParameterError("width", "width must be a fraction of the period, "
                                          "0 < width <= 1")

    def breakpoints(self, t_final):
        """Each pulse's rising and falling edge up to t_final (rule 14), as `output` computes
        them: delay + m period and delay + (m + width) period."""
        v = self.values
        count = int(np.max((t_final - v["delay"]) / v["period"])) + 1 if np.min(
            v["delay"]) < t_final else 0
        m = np.arange(max(count, 0), dtype=float).reshape((-1,) + (1,) * np.ndim(v["period"]))
        return np.concatenate([np.ravel(v["delay"] + m * v["period"]),
                               np.ravel(v["delay"] + (m + v["width"]) * v["period"])])

    def output(self, t, x, u):
        v = self.values
        t = _spread(t, self.shape)
        m = np.floor((t - v["delay"]) / v["period"])  # the pulse t is in, exactly on its edges:
        m = np.where(v["delay"] + (m + 1) * v["period"] <= t, m + 1, m)
        m = np.where(v["delay"] + m * v["period"] > t, m - 1, m)
        on = (m >= 0) & (t < v["delay"] + (m + v["width"]) * v["period"])
        return {"out": np.where(on, v["amplitude"], 0.0)}

    def fused(self, e, x, u):
        out = []
        for v in self._elements(e):
            delay, period = v["delay"], v["period"]
            m = e.let(f"float(math.floor((t - {delay}) / {period}))")
            m = e.let(f"({m} + 1.0 if {delay} + ({m} + 1.0) * {period} <= t else {m})")
            m = e.let(f"({m} - 1.0 if {delay} + {m} * {period} > t else {m})")
            on = f"{m} >= 0.0 and t < {delay} + ({m} + {v['width']}) * {period}"
            out.append(e.let(f"({v['amplitude']} if {on} else 0.0)"))
        return {"out": out}

    def label(self):
        return "pulse"


class Noise(Block):
    """out = mean + std z_k on [t_k, t_k+1), t_k = t0 + k T, z_k Gaussian, drawn from (seed, k).

    Ports: (none) -> out, of `shape` (a scalar by default).
    z_k is numpy's Generator(PCG64([seed, k])).standard_normal: the same for one seed on
    every run and machine, at any time asked, and independent from one k (or seed) to the next.
    """

    params = (Param("std", "the standard deviation (scalar or per component)", 1.0),
              Param("mean", "the mean (scalar or per component)", 0.0),
              Param("seed", "a whole number >= 0: one seed, one sequence", 0.0), SHAPE, *RATE)
    equation = "out = mean + std z_k, z_k ~ N(0, 1) from (seed, k), held over [t_k, t_k+1)"
    inputs = ()
    outputs = (Port("out"),)

    def __init__(self, sample_time, std=1.0, mean=0.0, seed=0, shape=(), offset=0.0):
        self.sample_time, self.offset = checked_rate(sample_time, offset)
        self.shape = signal_shape(shape)
        for name, value in (("std", std), ("mean", mean)):
            value = np.asarray(value, dtype=float)
            if not np.isfinite(value).all() or (name == "std" and np.any(value < 0)):
                raise ParameterError(name, f"{name} must be finite{' and >= 0' * (name == 'std')}")
            if not _fits(value.shape, self.shape):
                raise ParameterError(name, f"{name} of shape {value.shape} does not fit shape "
                                           f"{list(self.shape)}",
                                     hint="give a scalar, or one value per component")
            setattr(self, name, np.broadcast_to(value, self.shape))
        self.seed = np.asarray(seed, dtype=float)
        if self.seed.ndim or not 0 <= self.seed < SEEDS or self.seed != np.round(self.seed):
            raise ParameterError("seed", f"seed must be a whole number from 0 to 2^53, got "
                                         f"{self.seed.tolist()}")

    def shapes(self, inputs):
        return {"out": self.shape}

    def output(self, t, x, u):
        k = np.floor(np.round((np.asarray(t, dtype=float) - self.offset) / self.sample_time, 9))
        k, seed = np.broadcast_arrays(k, self.seed)
        pairs, where = np.unique(np.stack([seed.ravel(), k.ravel()], axis=-1), axis=0,
                                 return_inverse=True)
        draws = np.stack([np.random.Generator(np.random.PCG64([int(s), int(n)]))
                          .standard_normal(self.shape) for s, n in pairs])
        z = draws[where.ravel()].reshape(k.shape + self.shape)
        return {"out": self.mean + self.std * z}

    def batched(self, variants, batch):
        """std, mean and seed stacked over the batch axes; None when the variants' sample
        times differ (their hits do too)."""
        if any((v.sample_time, v.offset) != (self.sample_time, self.offset) for v in variants):
            return None
        block = copy.copy(self)
        for name in ("std", "mean", "seed"):
            value = getattr(self, name)
            setattr(block, name, np.stack([getattr(v, name) for v in variants])
                    .reshape(batch + value.shape))
        return block

    def label(self):
        return f"noise\nT = {self.sample_time:g}"


class FromFile(Block):
    """out(t) = the table's columns at t, between its rows linear, held (zoh) or a cubic spline.

    Ports: (none) -> out, a vector of the columns taken (a scalar for one).
    The file is CSV: a header row naming its columns, one of them `t` (strictly increasing,
    s), then rows of numbers. Outside its times the first and last rows hold, or the run
    stops (`extrapolation: error`).
    """

    params = (Param("file", "a CSV file with a column t, relative to the diagram's folder",
                    kind="file"),
              Param("columns", "the columns to output, comma separated; none: all but t", None,
                    kind="text"),
              Param("interpolation", "between rows", "linear", kind="choice",
                    choices=("linear", "zoh", "spline")),
              Param("extrapolation", "outside the file's times: hold the end rows, or stop the "
                                     "run", "hold", kind="choice", choices=("hold", "error")))
    equation = "out(t) = interpolation of the file's rows at t"
    inputs = ()
    outputs = (Port("out"),)

    def __init__(self, file, columns=None, interpolation="linear", extrapolation="hold"):
        self.file = Path(file)
        names, table = _read_table(self.file)
        wanted = [c for c in names if c != "t"] if columns is None else [
            c.strip() for c in columns.split(",")]
        for name in wanted:
            if name not in names or name == "t":
                raise ParameterError("columns", f"{self.file.name} has no column '{name}'",
                                     hint=suggest(name, names) or
                                     f"its columns: {', '.join(c for c in names if c != 't')}")
        self.times = table[:, names.index("t")]
        self.table = table[:, [names.index(c) for c in wanted]]
        self.columns, self.interpolation, self.extrapolation = wanted, interpolation, extrapolation
        self._spline = _spline(self.times, self.table) if interpolation == "spline" else None

    def shapes(self, inputs):
        return {"out": (len(self.columns),) if len(self.columns) > 1 else ()}

    def breakpoints(self, t_final):
        """The rows' times, where a zoh or linear table jumps or kinks (rule 14)."""
        return () if self.interpolation == "spline" else self.times

    def output(self, t, x, u):
        t = np.asarray(t, dtype=float)
        first, last = self.times[0], self.times[-1]
        if self.extrapolation == "error" and (np.min(t) < first or np.max(t) > last):
            outside = float(np.min(t)) if np.min(t) < first else float(np.max(t))
            raise SimulationError(f"t = {outside:g} s is outside the times of {self.file.name} "
                                  f"({first:g} to {last:g} s)",
                                  hint="give extrapolation: hold, or rows that cover the run")
        if self.interpolation == "linear":
            out = np.stack([np.interp(t, self.times, column) for column in self.table.T], axis=-1)
        elif self.interpolation == "zoh":
            row = np.searchsorted(self.times, t, side="right") - 1
            out = self.table[np.clip(row, 0, len(self.times) - 1)]
        else:
            out = self._spline(np.clip(t, first, last))
        return {"out": out if len(self.columns) > 1 else out[..., 0]}

    def label(self):
        return f"{self.file.name}"


def _spline(times, table):
    from scipy.interpolate import CubicSpline  # here: scipy is imported only where it is used
    return CubicSpline(times, table, axis=0)


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the rows of a CSV table with a strictly increasing column t;
    ParameterError naming the file and line of what is wrong."""
    name = path.name
    try:
        if path.stat().st_size > MAX_BYTES:
            raise ParameterError("file", f"{name} is larger than {MAX_BYTES >> 20} MB")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not UTF-8 text"
        raise ParameterError("file", f"cannot read {name}: {reason}") from None
    rows = [(line, row) for line, row in enumerate(csv.reader(text.splitlines()), 1) if row]
    if not rows:
        raise ParameterError("file", f"{name} is empty", hint="a header row naming t, then rows")
    (_, header), *body = rows
    names = [cell.strip() for cell in header]
    if "t" not in names or len(set(names)) != len(names) or len(names) < 2:
        raise ParameterError("file", f"{name}:1: the header must name a column t and at least "
                                     f"one more, each once, got {', '.join(names)[:80]}",
                             hint="e.g. t,x,y")
    if len(body) < 2:
        raise ParameterError("file", f"{name} has {len(body)} rows of values; at least 2 are "
                                     "needed")
    table = np.empty((len(body), len(names)))
    for i, (line, row) in enumerate(body):
        if len(row) != len(names):
            raise ParameterError("file", f"{name}:{line}: {len(row)} values, but the header "
                                         f"names {len(names)} columns")
        for j, cell in enumerate(row):
            try:
                table[i, j] = float(cell)
            except ValueError:
                table[i, j] = np.nan
            if not np.isfinite(table[i, j]):
                raise ParameterError("file", f"{name}:{line}: column {names[j]}: "
                                             f"{cell.strip()[:20]!r} is not a finite number")
    t = table[:, names.index("t")]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = back[0]
        raise ParameterError("file", f"{name}:{body[i + 1][0]}: t = {t[i + 1]:g} does not "
                                     f"increase (the row before has t = {t[i]:g})",
                             hint="the rows must be in strictly increasing time")
    return names, table
