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
through the bracket's ends. A fixed-step solver gives a cheap guess too, its method's
dense output, on which the bracket is found first and then confirmed by two
re-integrations, so that locating costs about two steps. Every variant of a batch has its own
theta: arrays of the batch's shape. There a function that fired is on its new side by
definition, whatever the sign of its value (a rounding away from zero): its side is the
bracket's crossed end's; the others keep theirs, to be seen at the event itself (a function
that passes zero in the bracket the other way is not a crossing back at the event).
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


def locate(state_at, g_at, times, h, x_start, x_end, g_start, g_end, ref, directions,
           tol: float, guess=None):
    """The first crossing in a step of length h (a float or an array of the batch's shape)
    from `times(0)`: (theta, x, fired, sides) there, theta 1 (and x_end) for the variants
    that have none. g_start, g_end: the functions at the step's ends. `guess(theta)`, a cheap
    interpolant of the step (a fixed-step method's dense output), brackets the crossing
    first; two calls of `state_at` at its bracket's ends then confirm it (or narrow the
    search, which goes on from there). Once the bracket is within tol, the state there is the
    line between its ends' states (the error of that, ~ tol² x'', is far below rounding)."""
    hit = crossed(ref, g_end, directions)[0].any(axis=-1)
    width = tol / np.maximum(np.abs(np.broadcast_to(h, np.shape(hit))), tol)  # tol as a share
    bracket = (np.zeros(np.shape(hit)), np.ones(np.shape(hit)), g_start, g_end, x_start, x_end)
    if guess is not None:
        theta = _secant(guess, g_at, times, hit, g_start, g_end, ref, directions, width)
        for theta in (np.maximum(theta - 0.45 * width, 0.0), np.minimum(theta + 0.45 * width,
                                                                         1.0)):
            bracket = _narrowed(bracket, theta, state_at(theta), g_at, times, hit, ref,
                                directions)
    lo, hi, g_lo, g_hi, x_lo, x_hi = _illinois(state_at, g_at, times, hit, bracket, ref,
                                               directions, width)
    fired, side = crossed(ref, g_hi, directions)
    side = np.where(fired, side, ref)  # the rest are seen at the event itself (Crossings.at)
    low, high = _first(fired, g_lo, g_hi)
    with np.errstate(all="ignore"):
        share = np.clip(np.where(high != low, low / (low - high), 1.0), 0.0, 1.0)
    theta = np.where(hit, lo + (hi - lo) * share, 1.0)
    x = x_lo + share[..., None] * (x_hi - x_lo)
    if (hit & (hi - lo > width)).any():  # the search gave up short of tol (MAX_ITERATIONS)
        x = state_at(theta)
    if np.ndim(hit):
        x = np.where(hit[..., None], x, x_end)
    return theta, x, fired & hit[..., None], side


def _first(fired, *values):
    """Each of `values` (*batch, m) at the first column that `fired` (the only one, m = 1)."""
    if fired.shape[-1] == 1:
        return [v[..., 0] for v in values]
    first = np.argmax(fired, axis=-1)[..., None]
    return [np.take_along_axis(v, first, axis=-1)[..., 0] for v in values]


def _illinois(state_at, g_at, times, hit, bracket, ref, directions, width):
    """The bracket (lo, hi, g_lo, g_hi, x_lo, x_hi) of the first crossing closed to `width`
    where `hit`. Illinois: the secant of the first crossing function, its value at an end that
    stood still twice halved, so both ends close in; a bisection where it stalls."""
    lo, hi, g_lo, g_hi, x_lo, x_hi = bracket
    stale = np.zeros((2,) + np.shape(hit), dtype=int)  # steps each end has stood still
    for _ in range(MAX_ITERATIONS):
        active = hit & (hi - lo > width)
        if not active.any():
            break
        low, high = _first(crossed(ref, g_hi, directions)[0], g_lo, g_hi)
        low, high = low / 2.0 ** (stale[0] > 1), high / 2.0 ** (stale[1] > 1)
        with np.errstate(all="ignore"):
            secant = lo + (hi - lo) * low / (low - high)
        # a secant within width/2 of an end is taken width/2 in from it: where the root is
        # that near the end, the bracket closes to width at once
        secant = np.clip(secant, lo + width / 2, hi - width / 2)
        inner = np.isfinite(secant) & (np.maximum(*stale) < 4)
        mid = np.where(active, np.where(inner, secant, (lo + hi) / 2), 1.0)
        x_mid = state_at(mid)
        g_mid = g_at(times(mid), x_mid)
        inside = crossed(ref, g_mid, directions)[0].any(axis=-1) & active
        outside = active & ~inside
        lo, hi, g_lo, g_hi, x_lo, x_hi = _moved((lo, hi, g_lo, g_hi, x_lo, x_hi), mid, g_mid,
                                                x_mid, inside, outside)
        stale = np.stack([np.where(inside, stale[0] + 1, np.where(outside, 0, stale[0])),
                          np.where(outside, stale[1] + 1, np.where(inside, 0, stale[1]))])
    return lo, hi, g_lo, g_hi, x_lo, x_hi


def _secant(guess, g_at, times, hit, g_start, g_end, ref, directions, width):
    """Where the function that crossed by the step's end crosses on `guess`: the secant
    method through its last two points (superlinear, so a few calls), until it moves less
    than width/4; 0.5 where it does not settle so (a start for the search)."""
    fired = crossed(ref, g_end, directions)[0]
    (a, b), (g_a, g_b) = (np.zeros(np.shape(hit)), np.ones(np.shape(hit))), _first(
        fired, g_start, g_end)
    theta, done = np.full(np.shape(hit), 0.5), ~hit
    for _ in range(8):
        with np.errstate(all="ignore"):
            c = np.clip(b - g_b * (b - a) / (g_b - g_a), 0.0, 1.0)
        settled = ~done & (np.abs(c - b) < width / 4)
        theta, done = np.where(settled, c, theta), done | settled
        if done.all():
            break
        a, g_a, b = b, g_b, np.where(done | ~np.isfinite(c), b, c)
        g_b = _first(fired, g_at(times(b), guess(b)))[0]
    return theta


def _narrowed(bracket, theta, x, g_at, times, hit, ref, directions):
    """The bracket with (theta, x) for an end, where theta lies inside it."""
    lo, hi = bracket[:2]
    g = g_at(times(theta), x)
    within = hit & (theta > lo) & (theta < hi)
    inside = crossed(ref, g, directions)[0].any(axis=-1) & within
    return _moved(bracket, theta, g, x, inside, within & ~inside)


def _moved(bracket, theta, g, x, inside, outside):
    """The bracket with its upper end moved to (theta, g, x) where `inside`, its lower where
    `outside`."""
    lo, hi, g_lo, g_hi, x_lo, x_hi = bracket
    return (np.where(outside, theta, lo), np.where(inside, theta, hi),
            np.where(outside[..., None], g, g_lo), np.where(inside[..., None], g, g_hi),
            np.where(outside[..., None], x, x_lo), np.where(inside[..., None], x, x_hi))


def zeno(why: str, t, block: str | None) -> SimulationError:
    """The error of a run whose events pile up at one instant: `why` says how."""
    where = f"block '{block}': " if block else ""
    return SimulationError(f"{where}Zeno behaviour: {why}", block=block, time=float(np.max(t)),
                           hint="its events pile up at one instant, as a bouncing ball's do "
                                "where it comes to rest: end the run before (a Stop, a shorter "
                                "t_final) or change the levels; the traces up to there are kept")
