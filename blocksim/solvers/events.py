"""Events located in time: where event functions cross zero within a solver's step.

The solvers know no blocks, only a `Crossings` (blocksim.framework.events makes one from a
diagram's plan): `g(t, x)`, the event functions (*batch, m); `directions`, (m,) of RISING,
FALLING or EITHER; `fire(t, x, fired, sides)`, the state after the events `fired`, their
functions now on `sides` (which may raise Stopped); `tol`, the time to which a crossing is located. A crossing is a change of sign
against `ref`, the side each function was last seen on (a zero keeps the side it had), so an
event function that rests on zero, as a clamped state does, fires once.

`locate` brackets the first crossing of a step in the step's fraction theta, asking
`state_at(theta)` for the state there (a fixed-step solver re-integrates from the step's
start, an adaptive one reads its dense output): the Illinois method on the first crossing
function (a secant whose stalled end is halved, so the bracket closes in on both sides, and
a bisection where it still stalls), to within tol; then the root of that function's line
through the bracket's ends. Every variant of a batch has its own
theta: arrays of the batch's shape. There a function that fired is on its new side by
definition, whatever the sign of its value (a rounding away from zero): the sides it gives
are the bracket's crossed end's.
"""

from __future__ import annotations


import numpy as np

from ..errors import SimulationError

RISING, FALLING, EITHER = 1, -1, 0
MAX_PER_STEP = 1000  # events at one instant (or in one step) past which a run is Zeno
MAX_ITERATIONS = 200  # of the search for one crossing (bisection alone needs 60 for 1e-18)


class Stopped(Exception):
    """A terminal event: the run ends at `t` (a float) with the state `x`."""

    def __init__(self, t: float, x):
        super().__init__(t)
        self.t, self.x = t, x


def sides(g, ref):
    """The side (+1, -1) of each event function; a zero keeps the side `ref` it had."""
    side = np.sign(g)
    return side if side.all() else np.where(side == 0, ref, side)


def crossed(ref, g, directions):
    """(fired, sides): where g has crossed from `ref` in its function's direction."""
    side = sides(g, ref)
    turned = side != ref
    if not turned.any():  # most steps: nothing crossed
        return turned, side
    return turned & ((directions == EITHER) | ((side > ref) == (directions > 0))), side


def locate(state_at, g_at, times, h, x_end, g_end, g_start, ref, directions, tol: float):
    """The first crossing in a step of length h (a float or an array of the batch's shape)
    from `times(0)`: (theta, x, fired, sides) there, theta 1 (and x_end) for the variants
    that have none. g_start, g_end: the functions at the step's ends."""
    hit = crossed(ref, g_end, directions)[0].any(axis=-1)
    lo, hi = np.zeros(np.shape(hit)), np.ones(np.shape(hit))
    g_lo, g_hi = g_start, g_end
    width = tol / np.maximum(np.abs(np.broadcast_to(h, np.shape(hit))), tol)  # tol as a share
    stale = np.zeros((2,) + np.shape(hit), dtype=int)  # steps each end has stood still
    for _ in range(MAX_ITERATIONS):
        active = hit & (hi - lo > width)
        if not active.any():
            break
        # Illinois: the secant of the first crossing function, its value at an end that
        # stood still twice halved, so both ends close in; a bisection where it stalls
        first = np.argmax(crossed(ref, g_hi, directions)[0], axis=-1)[..., None]
        low, high = (np.take_along_axis(v, first, axis=-1)[..., 0] for v in (g_lo, g_hi))
        low, high = low / 2.0 ** (stale[0] > 1), high / 2.0 ** (stale[1] > 1)
        with np.errstate(all="ignore"):
            secant = lo + (hi - lo) * low / (low - high)
        inner = (secant > lo + width / 2) & (secant < hi - width / 2) & (np.maximum(*stale) < 4)
        mid = np.where(active, np.where(inner, secant, (lo + hi) / 2), 1.0)
        g_mid = g_at(times(mid), state_at(mid))
        inside = crossed(ref, g_mid, directions)[0].any(axis=-1) & active
        outside = active & ~inside
        hi, lo = np.where(inside, mid, hi), np.where(outside, mid, lo)
        g_hi = np.where(inside[..., None], g_mid, g_hi)
        g_lo = np.where(outside[..., None], g_mid, g_lo)
        stale = np.stack([np.where(inside, stale[0] + 1, np.where(outside, 0, stale[0])),
                          np.where(outside, stale[1] + 1, np.where(inside, 0, stale[1]))])
    fired, side = crossed(ref, g_hi, directions)
    first = np.argmax(fired, axis=-1)[..., None]
    low, high = (np.take_along_axis(v, first, axis=-1)[..., 0] for v in (g_lo, g_hi))
    with np.errstate(all="ignore"):
        share = np.clip(np.where(high != low, low / (low - high), 1.0), 0.0, 1.0)
    theta = np.where(hit, lo + (hi - lo) * share, 1.0)
    x = state_at(theta)
    if np.ndim(hit):
        x = np.where(hit[..., None], x, x_end)
    return theta, x, fired & hit[..., None], side


def zeno(why: str, t, block: str | None) -> SimulationError:
    """The error of a run whose events pile up at one instant: `why` says how."""
    where = f"block '{block}': " if block else ""
    return SimulationError(f"{where}Zeno behaviour: {why}", block=block, time=float(np.max(t)),
                           hint="its events pile up at one instant, as a bouncing ball's do "
                                "where it comes to rest: end the run before (a Stop, a shorter "
                                "t_final) or change the levels; the traces up to there are kept")
