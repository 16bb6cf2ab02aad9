"""Sources: blocks with no inputs and no state, whose outputs are functions of t alone.

Each batches its numeric parameters (block rule 11): a sweep's values stacked with the batch
axes in front, and t, which then ends in one axis of 1 per batch axis, broadcast against them.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError
from ..framework.block import Block, Param, Port
from ..robotics.trajectory import POSE_PROFILES, PROFILES, make_profile

_PROFILE_VALUES = (
    ("value", "setpoint: the position held"),
    ("offset", "sine: the mean position, 0 if not given"),
    ("amplitude", "sine: the amplitude"),
    ("omega", "sine: the angular frequency, rad/s"),
    ("phase", "sine, circle: the angle at t = 0, rad, 0 if not given"),
    ("center", "circle: the centre; components after the first two stay constant"),
    ("radius", "circle: the radius"),
    ("period", "circle: the time of one turn, s"),
    ("start", "line, cubic, quintic, trapezoid, pose_*: the position (pose) until t = 0"),
    ("goal", "line, cubic, quintic, trapezoid, pose_*: the position (pose) from t = duration on"),
    ("duration", "line, cubic, quintic, trapezoid, pose_*: the time of the move, s"),
    ("vmax", "trapezoid: the cruise speed of the component that moves farthest (or blend); "
             "pose_*: [v, omega], the largest linear and angular speed (or duration)"),
    ("blend", "trapezoid: the time of each parabolic blend, s (or vmax)"),
    ("points", "via: the points, one row each"),
    ("times", "via: the strictly increasing times of the points, s"),
)


class TrajectoryPlanner(Block):
    """pos = profile(t), vel = d pos/dt, acc = d² pos/dt², exact (see blocksim.trajectory).

    Ports: (none) -> pos, vel, acc, each a vector of n, the length of the profile's vector values.
    The pose profiles (pose_line, pose_quintic) give pos = [x, y, z, theta r] and vel = [p_dot,
    omega], omega the angular velocity, as a pose task's Jacobian rows [v; omega] take it.
    """

    roles = frozenset({"planner"})

    params = (Param("profile", "the kind of path, see blocksim.trajectory", kind="choice",
                    choices=PROFILES + POSE_PROFILES),
              *(Param(name, doc, default=None) for name, doc in _PROFILE_VALUES))
    equation = "pos = profile(t); vel = d pos/dt; acc = d² pos/dt²"
    inputs = ()
    outputs = (Port("pos"), Port("vel"), Port("acc"))

    def __init__(self, profile: str, **values):
        self.profile = profile
        self.trajectory = make_profile(profile, **values)

    def shapes(self, inputs):
        n = (self.trajectory.size,)
        return {"pos": n, "vel": n, "acc": n}

    def breakpoints(self, t_final):
        """Where the profile's segments end (rule 14)."""
        return self.trajectory.breaks()

    def output(self, t, x, u):
        pos, vel, acc = self.trajectory(t)
        return {"pos": pos, "vel": vel, "acc": acc}

    def fused(self, e, x, u):
        """The profile's expressions of the stage time t (a swept planner: rule 12)."""
        values = self.trajectory.fused(e, "t")
        return None if values is None else dict(zip(("pos", "vel", "acc"), values))

    def batched(self, variants, batch):
        """The profile's values stacked over the batch axes (Profile.batched); its kind, a
        choice, is the same for all."""
        block = copy.copy(self)
        block.trajectory = self.trajectory.batched([v.trajectory for v in variants], batch)
        return block

    def label(self):
        return f"planner\n{self.profile}"


class Constant(Block):
    """out = value, a scalar, vector or matrix.

    Ports: (none) -> out, the shape of value.
    """

    params = (Param("value", "the output: scalar, vector or matrix"),)
    equation = "out = value"
    inputs = ()
    outputs = (Port("out"),)

    def __init__(self, value):
        self.value = np.asarray(value, dtype=float)
        self.shape = self.value.shape  # of the output; value has batch axes in front when batched

    def shapes(self, inputs):
        return {"out": self.shape}

    def output(self, t, x, u):
        if np.ndim(t) == 0:  # one instant: the value itself, read-only (every step asks)
            view = self.value.view()
            view.flags.writeable = False
            return {"out": view}
        spread = np.shape(t) + (1,) * len(self.shape)
        return {"out": np.broadcast_to(self.value, np.broadcast_shapes(spread, self.value.shape))}

    def fused(self, e, x, u):
        return {"out": e.param(self.value, self.shape)}

    def batched(self, variants, batch):
        """The values stacked over the batch axes."""
        block = copy.copy(self)
        block.value = np.stack([v.value for v in variants]).reshape(batch + self.shape)
        return block

    def label(self):
        return f"{float(self.value):g}" if self.value.ndim == 0 else "constant"


class Step(Block):
    """out = before for t < time, after for t >= time.

    Ports: (none) -> out, the shape of before and after (a scalar one applies to every component).
    """

    params = (Param("time", "the switching time, s"),
              Param("before", "the output before the switch", 0.0),
              Param("after", "the output from the switch on", 1.0))
    equation = "out = before if t < time else after"
    inputs = ()
    outputs = (Port("out"),)

    def __init__(self, time, before=0.0, after=1.0):
        time = np.asarray(time, dtype=float)
        if time.ndim:
            raise ParameterError("time", f"'time' must be a scalar, got shape {time.shape}")
        before, after = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
        if before.ndim and after.ndim and before.shape != after.shape:
            raise ParameterError("after", f"'after' has shape {after.shape} but 'before' has "
                                          f"shape {before.shape}",
                                 hint="give both one shape, or a scalar for one of them")
        self.before, self.after = np.broadcast_arrays(before, after)
        self.time = float(time)
        self._times = np.asarray(self.time)  # each variant's, as the fused form reads them
        self._index = (...,) + (None,) * self.before.ndim

    def shapes(self, inputs):
        return {"out": self.before.shape}

    def breakpoints(self, t_final):
        """The switching time (every variant's, batched): rule 14."""
        return np.ravel(self.time)

    def output(self, t, x, u):
        switched = np.asarray(t)[self._index] >= self.time
        return {"out": np.where(switched, self.after, self.before)}

    def fused(self, e, x, u):
        shape = self.before.shape[np.ndim(self.before) - self._index.count(None):]
        switched = f"t >= {e.param(self._times, ())[0]}"
        return {"out": [e.let(f"({a} if {switched} else {b})") for a, b in
                        zip(e.param(self.after, shape), e.param(self.before, shape))]}

    def batched(self, variants, batch):
        """before and after stacked over the batch axes, and time, spread over the output's."""
        block = copy.copy(self)
        shape = self.before.shape
        block.before, block.after = (np.stack([getattr(v, name) for v in variants])
                                     .reshape(batch + shape) for name in ("before", "after"))
        block.time = np.array([v.time for v in variants]).reshape(batch + (1,) * len(shape))
        block._times = block.time.reshape(batch)
        return block

    def label(self):
        return f"step\nt = {self.time:g}"


class Clock(Block):
    """out = t.

    Ports: (none) -> out, a scalar.
    """

    symbols = {"out": "t"}

    equation = "out = t"
    inputs = ()
    outputs = (Port("out"),)

    def shapes(self, inputs):
        return {"out": ()}

    def output(self, t, x, u):
        return {"out": np.asarray(t, dtype=float)}

    def fused(self, e, x, u):
        return {"out": [e.let("t")]}

    def label(self):
        return "t"
