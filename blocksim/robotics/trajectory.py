"""Trajectory profiles: pos(t) and its exact time derivatives vel(t), acc(t), vectorised over t.

`make_profile(name, **values)` checks the values once and returns a `Profile`; calling it,
``pos, vel, acc = profile(t)``, does no checking (it runs in the simulator's hot loop). `t` is a
float or an array of any shape; each result has shape ``(*np.shape(t), profile.size)``.
`batched(profiles, batch)` makes one profile of many (a sweep): its values carry the batch
axes in front, and `t` then ends in one axis of 1 per batch axis.

Vector values are per component and a scalar applies to every component. Rest-to-rest
profiles hold `start` before t = 0 and `goal` from t = duration on; `via` holds its first
point before the first time and its last point after the last. The pose profiles (pose_line,
pose_quintic) move a spatial pose [x, y, z, theta r]; their vel is [p_dot, omega].
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError
from .rotations import quaternion_from_vector, quaternion_multiply, vector_from_quaternion
from .scalars import Expression, names_of


def _clip(x, low, high):
    """np.clip without its overhead (this runs in the hot loop)."""
    return np.minimum(np.maximum(x, low), high)


def _column(t) -> np.ndarray:
    """t with a trailing axis of 1, the axis of the profile's components."""
    return np.asarray(t, dtype=float)[..., None]


def _scalar(name: str, value, positive: bool = False) -> float:
    """The value as a float; a ParameterError unless it is a scalar (and positive, if asked)."""
    value = np.asarray(value, dtype=float)
    if value.ndim:
        raise ParameterError(name, f"'{name}' must be a scalar, got shape {value.shape}")
    if positive and not value > 0:
        raise ParameterError(name, f"'{name}' must be positive, got {float(value):g}")
    return float(value)


def _vectors(**values) -> list[np.ndarray]:
    """The values as vectors of one common length; a scalar is repeated to that length."""
    arrays = {name: np.asarray(value, dtype=float) for name, value in values.items()}
    for name, array in arrays.items():
        if array.ndim > 1:
            raise ParameterError(name, f"'{name}' must be a scalar or a vector, "
                                       f"got shape {array.shape}")
    lengths = {name: array.size for name, array in arrays.items() if array.ndim}
    first, size = next(iter(lengths.items()), (None, 1))
    for name, length in lengths.items():
        if length != size:
            raise ParameterError(name, f"'{name}' has length {length} but '{first}' has "
                                       f"length {size}",
                                 hint="vector values of a profile share one length; "
                                      "a scalar applies to every component")
    return [np.broadcast_to(array, (size,)).copy() for array in arrays.values()]


class Profile:
    """pos, vel, acc = profile(t), each (*np.shape(t), size); vel and acc are exact derivatives.

    `__call__` reads t with a trailing axis of 1, the components' axis, against which every
    value broadcasts: a float, or a vector along the components (a pose's quaternion too);
    so a batched profile's values, of shape (*batch, 1) or (*batch, k), give every variant at
    once (`batched`; Via, whose values are per interval, has its own).
    """

    required: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()
    size: int
    swept = False  # batched: its values have the sweep's axes in front

    def _names(self, e, value) -> list[str]:
        """A value's elements as the fused form reads them (per variant where swept)."""
        return names_of(e, self.swept, value)

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def breaks(self):
        """The times at which pos, vel or acc jump or kink (its segments' ends); a batched
        profile's, every variant's."""
        return np.ravel([getattr(self, name) for name in self.corners])

    corners: tuple[str, ...] = ()  # the attributes that hold those times

    def fused(self, e, t: str) -> tuple[list, list, list] | None:
        """pos, vel, acc at the time named `t` as scalar expressions (the fused engine's
        stage, for a swept planner), the same arithmetic as `__call__`; or None."""
        return None

    def batched(self, profiles: list["Profile"], batch: tuple[int, ...]) -> "Profile":
        """One profile of all `profiles` (this one's kind and size): each float and array
        value stacked over the batch axes, a float as (*batch, 1)."""
        combined = copy.copy(self)
        combined.swept = True
        for name, value in vars(self).items():
            if isinstance(value, (float, np.ndarray)):
                shape = np.shape(value) or (1,)
                setattr(combined, name, np.stack([np.reshape(getattr(p, name), shape)
                                                  for p in profiles]).reshape(batch + shape))
        return combined


class Setpoint(Profile):
    """pos = value; vel = acc = 0."""

    required = ("value",)

    def __init__(self, value):
        (self.value,) = _vectors(value=value)
        self.size = self.value.size

    def __call__(self, t):
        zero = np.zeros(np.shape(t) + (self.size,))
        return self.value + zero, zero, zero

    def fused(self, e, t):
        return self._names(e, self.value), ["0.0"] * self.size, ["0.0"] * self.size


class Sine(Profile):
    """pos = offset + amplitude sin(omega t + phase), per component; offset, phase default 0."""

    required = ("amplitude", "omega")
    optional = ("offset", "phase")

    def __init__(self, amplitude, omega, offset=0.0, phase=0.0):
        self.offset, self.amplitude, self.omega, self.phase = _vectors(
            offset=offset, amplitude=amplitude, omega=omega, phase=phase)
        self.size = self.offset.size
        self._velocity = self.amplitude * self.omega
        self._omega2 = self.omega ** 2

    def __call__(self, t):
        angle = self.omega * _column(t) + self.phase
        wave = self.amplitude * np.sin(angle)
        return self.offset + wave, self._velocity * np.cos(angle), -self._omega2 * wave

    def fused(self, e, t):
        pos, vel, acc = [], [], []
        for offset, amplitude, omega, phase, velocity, omega2 in zip(*(self._names(e, v) for v in (
                self.offset, self.amplitude, self.omega, self.phase, self._velocity,
                self._omega2))):
            angle = e.let(f"{omega} * {t} + {phase}")
            wave = e.let(f"{amplitude} * {e.let(f'math.sin({angle})')}")
            pos.append(e.let(f"{offset} + {wave}"))
            vel.append(e.let(f"{velocity} * {e.let(f'math.cos({angle})')}"))
            acc.append(e.let(f"-{omega2} * {wave}"))
        return pos, vel, acc


class Circle(Profile):
    """pos = center + radius [cos(w t + phase), sin(w t + phase), 0, ...], w = 2 pi / period."""

    required = ("center", "radius", "period")
    optional = ("phase",)

    def __init__(self, center, radius, period, phase=0.0):
        (self.center,) = _vectors(center=center)
        self.size = self.center.size
        if self.size < 2:
            raise ParameterError("center", f"'center' must have at least 2 components (x, y), "
                                           f"got {self.size}")
        self.radius = _scalar("radius", radius, positive=True)
        self.omega = 2 * np.pi / _scalar("period", period, positive=True)
        self.phase = _scalar("phase", phase)
        self._omega2 = self.omega ** 2

    def __call__(self, t):
        """The radial and tangent vectors made of their two moving components (a sweep's
        arrays are large: every pass over them counts)."""
        angle = self.omega * _column(t) + self.phase
        x, y = self.radius * np.cos(angle), self.radius * np.sin(angle)
        rest = np.zeros(x.shape[:-1] + (self.size - 2,))
        radial = np.concatenate((x, y, rest), axis=-1)
        tangent = np.concatenate((-y, x, rest), axis=-1)
        return self.center + radial, self.omega * tangent, -self._omega2 * radial

    def fused(self, e, t):
        center = self._names(e, self.center)
        (omega,), (phase,), (radius,), (omega2,) = (self._names(e, v) for v in (
            self.omega, self.phase, self.radius, self._omega2))
        angle = e.let(f"{omega} * {t} + {phase}")
        x = e.let(f"{radius} * {e.let(f'math.cos({angle})')}")
        y = e.let(f"{radius} * {e.let(f'math.sin({angle})')}")
        rest = ["0.0"] * (self.size - 2)
        return ([e.let(f"{center[0]} + {x}"), e.let(f"{center[1]} + {y}"), *center[2:]],
                [e.let(f"{omega} * -{y}"), e.let(f"{omega} * {x}"), *rest],
                [e.let(f"-{omega2} * {x}"), e.let(f"-{omega2} * {y}"), *rest])


class _RestToRest(Profile):
    """pos = start + (goal - start) h(s), s = clip(t / duration, 0, 1); vel, acc by the chain rule."""

    corners = ("duration",)

    required = ("start", "goal", "duration")

    def __init__(self, start, goal, duration):
        self.start, self.goal = _vectors(start=start, goal=goal)
        self.duration = _scalar("duration", duration, positive=True)
        self.size = self.start.size
        self._delta = self.goal - self.start
        self._velocity = self._delta / self.duration
        self._acceleration = self._delta / self.duration ** 2

    @staticmethod
    def shape(s):
        """h(s), h'(s), h''(s), of an array s or, as expressions, of the name s."""
        raise NotImplementedError

    def __call__(self, t):
        t = _column(t)
        moving = (t >= 0) & (t < self.duration)
        h, h1, h2 = self.shape(_clip(t / self.duration, 0.0, 1.0))
        return (self.start + self._delta * h, self._velocity * (h1 * moving),
                self._acceleration * (h2 * moving))

    def fused(self, e, t):
        (duration,) = self._names(e, self.duration)
        moving = e.let(f"(1.0 if {t} >= 0.0 and {t} < {duration} else 0.0)")
        s = e.let(f"min(max({t} / {duration}, 0.0), 1.0)")
        h, h1, h2 = (e.let(str(f)) for f in self.shape(Expression(s)))
        return ([e.let(f"{a} + {d} * {h}") for a, d in zip(self._names(e, self.start),
                                                          self._names(e, self._delta))],
                [e.let(f"{v} * ({h1} * {moving})") for v in self._names(e, self._velocity)],
                [e.let(f"{a} * ({h2} * {moving})") for a in self._names(e, self._acceleration)])


class Line(_RestToRest):
    """pos = start + (goal - start) s, s = t / duration; constant velocity, then goal."""

    @staticmethod
    def shape(s):
        return s, 1.0, 0.0


class Cubic(_RestToRest):
    """pos = start + (goal - start) (3 s^2 - 2 s^3), s = t / duration; zero velocity at both ends."""

    @staticmethod
    def shape(s):
        return s * s * (3 - 2 * s), 6 * s * (1 - s), 6 - 12 * s


class Quintic(_RestToRest):
    """pos = start + (goal - start) (10 s^3 - 15 s^4 + 6 s^5); zero vel and acc at both ends."""

    @staticmethod
    def shape(s):
        return (s ** 3 * (10 + s * (6 * s - 15)), 30 * (s * (1 - s)) ** 2,
                60 * s * (1 - s) * (1 - 2 * s))


class Trapezoid(Profile):
    """LSPB: accelerate for `blend`, cruise at V = (goal - start) / (duration - blend), decelerate.

    pos = start + V ((a^2 - b^2) / (2 blend) + clip(t, blend, duration) - blend), with
    a = clip(t, 0, blend) and b = clip(t - duration + blend, 0, blend); vel = V (a - b) / blend.
    Every component shares the blend time, so all arrive together. `vmax` is the cruise speed
    of the component that moves farthest: blend = duration - max|goal - start| / vmax, which
    is feasible for max|goal - start| / duration < vmax <= 2 max|goal - start| / duration.
    """

    required = ("start", "goal", "duration")
    optional = ("vmax", "blend")

    def __init__(self, start, goal, duration, vmax=None, blend=None):
        self.start, self.goal = _vectors(start=start, goal=goal)
        self.duration = duration = _scalar("duration", duration, positive=True)
        self.size = self.start.size
        delta = self.goal - self.start
        hint = "give the cruise speed 'vmax' or the blend time 'blend'"
        if vmax is None and blend is None:
            raise ParameterError("vmax", "profile 'trapezoid' needs 'vmax' or 'blend'", hint=hint)
        if vmax is not None and blend is not None:
            raise ParameterError("blend", "profile 'trapezoid' takes 'vmax' or 'blend', not both",
                                 hint=hint)
        if vmax is not None:
            vmax = _scalar("vmax", vmax, positive=True)
            distance = float(np.abs(delta).max())
            low, high = distance / duration, 2 * distance / duration
            if distance and not low < vmax <= high:
                raise ParameterError("vmax", f"'vmax' = {vmax:g} cannot move {distance:g} in "
                                             f"duration {duration:g}",
                                     hint=f"choose 'vmax' in ({low:g}, {high:g}]: above "
                                          f"max|goal - start| / duration, at most twice that")
            blend = duration - distance / vmax if distance else duration / 2
        else:
            blend = _scalar("blend", blend)
            if not 0 < blend <= duration / 2:
                raise ParameterError("blend", f"'blend' = {blend:g} does not fit in duration "
                                              f"{duration:g}",
                                     hint=f"choose 'blend' in (0, {duration / 2:g}]: "
                                          f"positive, at most half the duration")
        self.blend = blend
        self._cruise = duration - blend
        self._velocity = delta / self._cruise
        self._acceleration = self._velocity / blend

    def __call__(self, t):
        t = _column(t)
        blend, end = self.blend, self.duration
        a = _clip(t, 0.0, blend)
        b = _clip(t - self._cruise, 0.0, blend)
        travel = (a * a - b * b) / (2 * blend) + _clip(t, blend, end) - blend
        speeding = ((t >= 0) & (t < blend)) * 1.0 - ((t >= self._cruise) & (t < end))
        return (self.start + self._velocity * travel, self._acceleration * (a - b),
                self._acceleration * speeding)

    def fused(self, e, t):
        (blend,), (end,), (cruise,) = (self._names(e, v) for v in (self.blend, self.duration,
                                                              self._cruise))
        a = e.let(f"min(max({t}, 0.0), {blend})")
        b = e.let(f"min(max({t} - {cruise}, 0.0), {blend})")
        travel = e.let(f"({a} * {a} - {b} * {b}) / (2 * {blend}) + min(max({t}, {blend}), "
                       f"{end}) - {blend}")
        speeding = e.let(f"(1.0 if {t} >= 0.0 and {t} < {blend} else 0.0) - "
                         f"(1.0 if {t} >= {cruise} and {t} < {end} else 0.0)")
        acceleration = self._names(e, self._acceleration)
        return ([e.let(f"{p} + {v} * {travel}") for p, v in zip(self._names(e, self.start),
                                                               self._names(e, self._velocity))],
                [e.let(f"{c} * ({a} - {b})") for c in acceleration],
                [e.let(f"{c} * {speeding}") for c in acceleration])


class Via(Profile):
    """A cubic spline through the rows of `points` at `times`, zero velocity at both ends.

    scipy's CubicSpline(bc_type="clamped") gives each interval's polynomial; pos, vel and acc
    evaluate it and its derivatives. Held at the first point before times[0] and at the last
    after times[-1].
    """

    required = ("points", "times")
    corners = ("times",)

    def __init__(self, points, times):
        points = np.asarray(points, dtype=float)
        if points.ndim not in (1, 2):
            raise ParameterError("points", f"'points' must be a vector or a matrix (one row per "
                                           f"point), got shape {points.shape}")
        points = points.reshape(len(points), -1)
        (self.times,) = _vectors(times=times)
        count = self.times.size
        if count < 2:
            raise ParameterError("times", f"'times' must have at least 2 entries, got {count}")
        if len(points) != count:
            raise ParameterError("points", f"'points' has {len(points)} rows but 'times' has "
                                           f"{count} entries",
                                 hint="give one time per point")
        steps = np.diff(self.times)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0))
            raise ParameterError("times", f"'times' must be strictly increasing, but "
                                          f"times[{i + 1}] = {self.times[i + 1]:g} follows "
                                          f"times[{i}] = {self.times[i]:g}")
        self.points = points
        self.size = points.shape[1]
        from scipy.interpolate import CubicSpline  # here: importing scipy takes a third of a second
        c = CubicSpline(self.times, points, axis=0, bc_type="clamped").c  # (4, count - 1, size)
        derivatives = np.array([3.0, 2.0, 1.0, 6.0, 2.0])[:, None, None] * c[[0, 1, 2, 0, 1]]
        # one row per interval: its coefficients of pos, vel, acc (highest first), its start
        self._coefficients = np.moveaxis(np.concatenate([c, derivatives]), 0, 1)
        self._starts = self.times[:-1]
        self._first = 0  # the row of the first interval (a batch's variants follow one another)

    def __call__(self, t):
        times = self.times
        inside = ((t >= times[..., 0]) & (t < times[..., -1]))[..., None]
        t = _clip(t, times[..., 0], times[..., -1])
        if times.ndim == 1:
            i = np.minimum(np.searchsorted(times, t, side="right") - 1, times.size - 2)
        else:  # a batch whose variants have their own times
            i = (t[..., None] >= times[..., 1:-1]).sum(axis=-1)
        row = self._first + i
        dt = (t - self._starts[row])[..., None]
        p3, p2, p1, p0, v2, v1, v0, a1, a0 = np.moveaxis(self._coefficients[row], -2, 0)
        return (((p3 * dt + p2) * dt + p1) * dt + p0, ((v2 * dt + v1) * dt + v0) * inside,
                (a1 * dt + a0) * inside)

    def batched(self, profiles, batch):
        """The variants' intervals as rows one after another, each variant's from `_first`;
        the times stacked over the batch axes unless all variants share them."""
        combined = copy.copy(self)
        combined.swept = True
        if any(not np.array_equal(p.times, self.times) for p in profiles):
            combined.times = np.stack([p.times for p in profiles]).reshape(batch + (-1,))
        combined.points = np.stack([p.points for p in profiles]).reshape(batch + self.points.shape)
        combined._coefficients = np.concatenate([p._coefficients for p in profiles])
        combined._starts = np.concatenate([p._starts for p in profiles])
        combined._first = (np.arange(len(profiles)) * len(self._starts)).reshape(batch)
        return combined


class PoseLine(Profile):
    """A spatial pose [x, y, z, theta r] moved along a straight line, its orientation by slerp.

    With s = t / duration (then 1): p = p_0 + (p_g - p_0) s and R = exp(s theta S(k)) R_0, where
    theta k is the rotation vector of R_g R_0ᵀ (theta <= pi: the shorter way round), so pos =
    [p, rotation vector of R]; vel = s_dot [p_g - p_0, theta k] = [p_dot, omega], omega the
    angular velocity in the base frame (what JacobianInverse's pose rows take, not the
    derivative of the rotation vector); acc = s_ddot [p_g - p_0, theta k]. `vmax` = [v, omega]
    (or one value for both) sets duration = max(|p_g - p_0| / v, theta / omega) / max h'(s).
    """

    required = ("start", "goal")
    optional = ("duration", "vmax")
    corners = ("duration",)
    shape = staticmethod(Line.shape)
    peak = 1.0                                                    # max of h'(s)

    def __init__(self, start, goal, duration=None, vmax=None):
        self.start, self.goal = _vectors(start=start, goal=goal)
        if self.start.size != 6:
            raise ParameterError("start", f"a pose profile moves a spatial pose [x, y, z, rx, ry, "
                                          f"rz]: 'start' has {self.start.size} components, not 6",
                                 hint="for a planar pose [x, y, phi] use profile line or quintic")
        self.size = 6
        self._Q0 = quaternion_from_vector(self.start[3:])
        relative = quaternion_multiply(quaternion_from_vector(self.goal[3:]),
                                       self._Q0 * [1.0, -1.0, -1.0, -1.0])
        self._delta = np.concatenate((self.goal[:3] - self.start[:3],
                                      vector_from_quaternion(relative)))
        hint = "give duration, or vmax: [v, omega], the largest linear and angular speed"
        if duration is not None and vmax is not None:
            raise ParameterError("vmax", "a pose profile takes 'duration' or 'vmax', not both",
                                 hint=hint)
        if duration is None and vmax is None:
            raise ParameterError("duration", "a pose profile needs 'duration' or 'vmax'", hint=hint)
        if duration is None:
            (speeds,) = _vectors(vmax=vmax)
            speeds = np.broadcast_to(speeds, (2,)) if speeds.size == 1 else speeds
            if speeds.size != 2 or np.any(speeds <= 0):
                raise ParameterError("vmax", f"'vmax' must be [v, omega], both positive, got "
                                             f"{speeds.tolist()}")
            distances = np.linalg.norm(self._delta[:3]), np.linalg.norm(self._delta[3:])
            duration = self.peak * max(distances[0] / speeds[0], distances[1] / speeds[1])
            if duration == 0:
                raise ParameterError("goal", "'goal' is the same pose as 'start'",
                                     hint="use profile setpoint to hold a pose")
        self.duration = _scalar("duration", duration, positive=True)

    def __call__(self, t):
        t = _column(t)
        moving = (t >= 0) & (t < self.duration)
        h, h1, h2 = self.shape(_clip(t / self.duration, 0.0, 1.0))
        turn = quaternion_from_vector(h * self._delta[..., 3:])
        position = self.start[..., :3] + h * self._delta[..., :3]
        pos = np.concatenate((position, vector_from_quaternion(quaternion_multiply(turn, self._Q0))),
                             axis=-1)
        return (pos, self._delta * ((h1 * moving) / self.duration),
                self._delta * ((h2 * moving) / self.duration ** 2))


class PoseQuintic(PoseLine):
    """As pose_line, with s = 10 u³ - 15 u⁴ + 6 u⁵, u = t / duration: at rest at both ends."""

    shape = staticmethod(Quintic.shape)
    peak = 15.0 / 8.0


_VECTOR_PROFILES = {"setpoint": Setpoint, "sine": Sine, "circle": Circle, "line": Line,
                    "cubic": Cubic, "quintic": Quintic, "trapezoid": Trapezoid, "via": Via}
_POSE_PROFILES = {"pose_line": PoseLine, "pose_quintic": PoseQuintic}
PROFILES = tuple(_VECTOR_PROFILES)              # vel and acc are the derivatives of pos
POSE_PROFILES = tuple(_POSE_PROFILES)           # spatial poses: vel = [p_dot, omega]
_PROFILES = {**_VECTOR_PROFILES, **_POSE_PROFILES}


def make_profile(profile: str, **values) -> Profile:
    """The named profile built from `values` (arrays, or None for a value not given)."""
    if profile not in _PROFILES:
        raise ParameterError("profile", f"unknown profile '{profile}'",
                             hint="choose one of: " + ", ".join(PROFILES))
    kind = _PROFILES[profile]
    takes = kind.required + kind.optional
    hint = f"profile '{profile}' takes: " + ", ".join(takes)
    given = {name: value for name, value in values.items() if value is not None}
    for name in given:
        if name not in takes:
            raise ParameterError(name, f"profile '{profile}' takes no '{name}'", hint=hint)
    for name in kind.required:
        if name not in given:
            raise ParameterError(name, f"profile '{profile}' needs '{name}'", hint=hint)
    return kind(**given)
