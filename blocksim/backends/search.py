"""The fixed text of the fused engine's event search (blocksim.backends.crossings): the
numpy engine's steps (blocksim.solvers.fixed._span, events.locate, and
blocksim.framework.events.Crossings' fire and at), in the same order of operations, on one
variant j, and run(), the solver's steps over a chunk of the grid variant by variant. It
calls the generated stage(), hit(), guard(), act() and begin(). Its step (advance) is the
tableau's, as blocksim.backends.fused writes it for a loop without events, but on one
variant and any length of step (a re-integration), where that loop steps BLOCK variants a
stage call on the grid.
"""

from __future__ import annotations

from ..solvers.events import MAX_ITERATIONS, MAX_PER_STEP


def search(program, m: int) -> list[str]:
    """The fixed text: the numpy engine's event search on one variant j (see the module's
    docstring), then run(), its steps over a chunk of the grid variant by variant."""
    tableau, n = program.tableau, program.size
    stages = len(tableau.c)
    weights = " + ".join(f"s[j, {i}, m]" if b == 1 else f"{b!r} * s[j, {i}, m]"
                         for b, i in tableau.weights())
    scale = "h" if tableau.scale == 1 else f"(h / {tableau.scale!r})"
    if stages == 1:
        dense = ["    for m in range(N):",
                 "        XW[j, 6, m] = XW[j, 0, m] + (th * h) * s[j, 0, m]"]
    else:  # the cubic Hermite interpolant through both ends and their slopes (s[j, NS])
        dense = ["    a = (1.0 + 2.0 * th) * ((1.0 - th) * (1.0 - th))",
                 "    b = th * th * (3.0 - 2.0 * th)",
                 "    c = th * (1.0 - th) * h",
                 "    for m in range(N):",
                 "        XW[j, 6, m] = (a * XW[j, 0, m] + b * XW[j, 1, m]",
                 "                       + c * ((1.0 - th) * s[j, 0, m] - th * s[j, NS, m]))"]
    text = f'''
N = {n}
M = {m}
NS = {stages}
MAXS = {MAX_PER_STEP}
MAXI = {MAX_ITERATIONS}


@njit(cache=True, nogil=True, error_model="numpy")
def side_of(g, ref):
    """The side of g, +1 or -1; a zero keeps the side it had."""
    return 1.0 if g > 0.0 else (-1.0 if g < 0.0 else ref)


@njit(cache=True, nogil=True, error_model="numpy")
def fires(g, ref, direction):
    side = side_of(g, ref)
    return side != ref and (direction == 0 or (direction > 0 and side > ref)
                            or (direction < 0 and side < ref))


@njit(cache=True, nogil=True, error_model="numpy")
def crossed(j, GR, GW, d):
    """Whether an event function of GW[j, d] crossed from the sides GR[j]."""
    for e in range(M):
        if fires(GW[j, d, e], GR[j, e], DIR[e]):
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def first(j, GR, GW, d):
    """The first event function of GW[j, d] that crossed, 0 if none."""
    for e in range(M):
        if fires(GW[j, d, e], GR[j, e], DIR[e]):
            return e
    return 0


@njit(cache=True, nogil=True, error_model="numpy")
def gof(j, t, XW, c, GW, d, xg, gg, W, Z, P, Q, T, U, S):
    """GW[j, d] = the event functions at (t, XW[j, c])."""
    for m in range(N):
        xg[j, m] = XW[j, c, m]
    ok = guard(j, 0, t, xg, W, Z, P, Q, T, U, S, gg)
    for e in range(M):
        GW[j, d, e] = gg[j, e]
        ok &= math.isfinite(gg[j, e])
    return ok


@njit(cache=True, nogil=True, error_model="numpy")
def advance(j, t, h, tend, XW, c, d, y, s, W, Z, P, Q, T, U, L, S):
    """XW[j, d] = the method's step of h from (t, XW[j, c]), f there in s[j, 0]; its stage
    at c = 1 at tend where that is a time (a breakpoint's left limit)."""
    ok = True
    for q in range(1, NS):
        for m in range(N):
            v = XW[j, c, m]
            for p in range(q):
                if D[q, p] != 0.0:
                    v = v + (D[q, p] * h) * s[j, p, m]
            y[j, m] = v
        tq = t + C[q] * h
        if C[q] == 1.0 and tend == tend:
            tq = tend
        ok &= stage(j, 0, 0, q, False, tq, y, W, Z, P, Q, T, U, L, S, s)
    for m in range(N):
        XW[j, d, m] = XW[j, c, m] + {scale} * ({weights})
    return ok


@njit(cache=True, nogil=True, error_model="numpy")
def dense(j, th, h, XW, s):
    """XW[j, 6] = the step's dense output at the share th of it."""
{chr(10).join(dense)}
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def locate(j, t0, h, tol, GR, XW, GW, F, y, s, xg, gg, W, Z, P, Q, T, U, L, S):
    """The share of the step (t0, XW[j, 0]) to (t0 + h, XW[j, 1]) at which its first event
    function crosses (its values at the ends in GW[j, 0], GW[j, 1]); XW[j, 5] the state
    there, GW[j, 5] the sides, F[j] what fired. NaN where a call failed."""
    width = tol / max(abs(h), tol)
    lo = 0.0
    hi = 1.0
    for m in range(N):
        XW[j, 2, m] = XW[j, 0, m]
        XW[j, 3, m] = XW[j, 1, m]
    for e in range(M):
        GW[j, 2, e] = GW[j, 0, e]
        GW[j, 3, e] = GW[j, 1, e]
    ok = True
    col = first(j, GR, GW, 1)
    a = 0.0
    b = 1.0
    ga = GW[j, 0, col]
    gb = GW[j, 1, col]
    theta = 0.5
    for it in range(8):
        c = b - gb * (b - a) / (gb - ga)
        if c < 0.0:
            c = 0.0
        if c > 1.0:
            c = 1.0
        if abs(c - b) < width / 4:
            theta = c
            break
        a = b
        ga = gb
        if math.isfinite(c):
            b = c
        ok &= dense(j, b, h, XW, s)
        ok &= gof(j, t0 + b * h, XW, 6, GW, 7, xg, gg, W, Z, P, Q, T, U, S)
        gb = GW[j, 7, col]
    for probe in range(2):
        p = max(theta - 0.45 * width, 0.0) if probe == 0 else min(theta + 0.45 * width, 1.0)
        ok &= advance(j, t0, p * h, math.nan, XW, 0, 4, y, s, W, Z, P, Q, T, U, L, S)
        ok &= gof(j, t0 + p * h, XW, 4, GW, 4, xg, gg, W, Z, P, Q, T, U, S)
        if p > lo and p < hi:
            inside = crossed(j, GR, GW, 4)
            if inside:
                hi = p
            else:
                lo = p
            for m in range(N):
                XW[j, 3 if inside else 2, m] = XW[j, 4, m]
            for e in range(M):
                GW[j, 3 if inside else 2, e] = GW[j, 4, e]
    low_stale = 0
    high_stale = 0
    for it in range(MAXI):
        if not hi - lo > width:
            break
        col = first(j, GR, GW, 3)
        low = GW[j, 2, col]
        high = GW[j, 3, col]
        if low_stale > 1:
            low = low / 2.0
        if high_stale > 1:
            high = high / 2.0
        secant = lo + (hi - lo) * low / (low - high)
        if secant < lo + width / 2:
            secant = lo + width / 2
        if secant > hi - width / 2:
            secant = hi - width / 2
        mid = (lo + hi) / 2
        if math.isfinite(secant) and max(low_stale, high_stale) < 4:
            mid = secant
        ok &= advance(j, t0, mid * h, math.nan, XW, 0, 4, y, s, W, Z, P, Q, T, U, L, S)
        ok &= gof(j, t0 + mid * h, XW, 4, GW, 4, xg, gg, W, Z, P, Q, T, U, S)
        inside = crossed(j, GR, GW, 4)
        if inside:
            hi = mid
            low_stale = low_stale + 1
            high_stale = 0
        else:
            lo = mid
            low_stale = 0
            high_stale = high_stale + 1
        for m in range(N):
            XW[j, 3 if inside else 2, m] = XW[j, 4, m]
        for e in range(M):
            GW[j, 3 if inside else 2, e] = GW[j, 4, e]
    col = first(j, GR, GW, 3)
    low = GW[j, 2, col]
    high = GW[j, 3, col]
    share = 1.0
    if high != low:
        share = low / (low - high)
    if share < 0.0:
        share = 0.0
    if share > 1.0:
        share = 1.0
    theta = lo + (hi - lo) * share
    for m in range(N):
        XW[j, 5, m] = XW[j, 2, m] + share * (XW[j, 3, m] - XW[j, 2, m])
    if hi - lo > width:  # the search gave up short of tol
        ok &= advance(j, t0, theta * h, math.nan, XW, 0, 5, y, s, W, Z, P, Q, T, U, L, S)
    for e in range(M):
        F[j, e] = 0.0
        GW[j, 5, e] = GR[j, e]
        if fires(GW[j, 3, e], GR[j, e], DIR[e]):
            F[j, e] = side_of(GW[j, 3, e], GR[j, e])
            GW[j, 5, e] = F[j, e]
    return theta if ok else math.nan


@njit(cache=True, nogil=True, error_model="numpy")
def fire(j, t, XW, c, F, LF, EV, NE, tol, xg, xn, W, Z, P, Q, T, U, S):
    """XW[j, c] = the state after the events F[j] at t, recorded: 0, 1 where one ends the
    run, -1 where it is Zeno (it fires again within tol) or the record is full."""
    for e in range(M):
        if F[j, e] != 0.0 and t - LF[j, e] <= tol:
            return -1
    for e in range(M):
        if F[j, e] != 0.0:
            LF[j, e] = t
    for m in range(N):
        xg[j, m] = XW[j, c, m]
        xn[j, m] = XW[j, c, m]
    ok = act(j, 0, t, xg, W, Z, P, Q, T, U, S, F, xn)
    for m in range(N):
        XW[j, c, m] = xn[j, m]
    stop = False
    for e in range(M):
        if F[j, e] != 0.0:
            if NE[j] >= EV.shape[1]:
                return -1
            EV[j, NE[j], 0] = t
            EV[j, NE[j], 1] = float(e)
            EV[j, NE[j], 2] = F[j, e]
            NE[j] = NE[j] + 1
            stop = stop or TERM[e] != 0
    if not ok:
        return -1
    return 1 if stop else 0


@njit(cache=True, nogil=True, error_model="numpy")
def at(j, t, XW, GR, GW, F, just, LF, EV, NE, tol, s, xg, gg, xn, W, Z, P, Q, T, U, S):
    """The events whose functions crossed at t itself fired until none does, on XW[j, 5];
    `just`: those located at t (GW[j, 7] nonzero), whose sides are where they head (a step
    of tol along s[j, 0]). 0, 2 where some fired, 1 where one ended the run, -1 failed."""
    more = 0
    for it in range(MAXS):
        if not gof(j, t, XW, 5, GW, 4, xg, gg, W, Z, P, Q, T, U, S):
            return -1
        for e in range(M):
            GW[j, 6, e] = side_of(GW[j, 4, e], GR[j, e])
            F[j, e] = GW[j, 6, e] if fires(GW[j, 4, e], GR[j, e], DIR[e]) else 0.0
        if just and it == 0:
            for m in range(N):
                XW[j, 4, m] = XW[j, 5, m] + tol * s[j, 0, m]
            if not gof(j, t + tol, XW, 4, GW, 3, xg, gg, W, Z, P, Q, T, U, S):
                return -1
            for e in range(M):
                if GW[j, 7, e] != 0.0:
                    GW[j, 6, e] = side_of(GW[j, 3, e] - GW[j, 4, e], GR[j, e])
                    F[j, e] = 0.0
        fired = False
        for e in range(M):
            fired = fired or F[j, e] != 0.0
            GR[j, e] = GW[j, 6, e]
        if not fired:
            return more
        done = fire(j, t, XW, 5, F, LF, EV, NE, tol, xg, xn, W, Z, P, Q, T, U, S)
        if done != 0:
            return done
        more = 2
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def span(j, t, end, tend, X, GR, LF, EV, NE, H, tol, XW, GW, F, y, s, xg, gg, xn, W, Z, P,
         Q, T, U, L, S):
    """X[j] one step on, from t to end (f at t in s[j, 0]), cut where an event function
    crosses, the events fired there, and on to end; GR[j] the sides there. 0, 1 where an
    event ended the run (H[j] its time, X[j] the state), -1 failed."""
    for m in range(N):
        XW[j, 0, m] = X[j, m]
    te = end if tend != tend else tend
    for it in range(MAXS):
        h = end - t
        ok = advance(j, t, h, tend, XW, 0, 1, y, s, W, Z, P, Q, T, U, L, S)
        ok &= gof(j, te, XW, 1, GW, 1, xg, gg, W, Z, P, Q, T, U, S)
        if not ok:
            return -1
        if not crossed(j, GR, GW, 1):
            for e in range(M):
                GR[j, e] = side_of(GW[j, 1, e], GR[j, e])
            for m in range(N):
                X[j, m] = XW[j, 1, m]
            return 0
        if NS > 1:  # the dense output's slope at the end
            for m in range(N):
                y[j, m] = XW[j, 1, m]
            ok &= stage(j, 0, 0, NS, False, te, y, W, Z, P, Q, T, U, L, S, s)
        ok &= gof(j, t, XW, 0, GW, 0, xg, gg, W, Z, P, Q, T, U, S)
        if not ok:
            return -1
        theta = locate(j, t, h, tol, GR, XW, GW, F, y, s, xg, gg, W, Z, P, Q, T, U, L, S)
        if theta != theta:
            return -1
        t = end if theta == 1.0 else t + theta * h
        for e in range(M):
            GR[j, e] = GW[j, 5, e]
            GW[j, 7, e] = F[j, e]
        done = fire(j, t, XW, 5, F, LF, EV, NE, tol, xg, xn, W, Z, P, Q, T, U, S)
        if done == 0:
            for m in range(N):
                y[j, m] = XW[j, 5, m]
            if not stage(j, 0, 0, 0, False, t, y, W, Z, P, Q, T, U, L, S, s):
                return -1
            done = at(j, t, XW, GR, GW, F, True, LF, EV, NE, tol, s, xg, gg, xn, W, Z, P, Q,
                      T, U, S)
        for m in range(N):
            X[j, m] = XW[j, 5, m]
            XW[j, 0, m] = XW[j, 5, m]
        if done == 1:
            H[j] = t
            return 1
        if done < 0:
            return -1
        if theta == 1.0:
            return 0
        if done == 2:  # more events fired at t: f anew
            for m in range(N):
                y[j, m] = XW[j, 5, m]
            if not stage(j, 0, 0, 0, False, t, y, W, Z, P, Q, T, U, L, S, s):
                return -1
    return -1
'''
    return text.split("\n") + _run(program)


def _run(program) -> list[str]:
    """run() with events: each variant's steps over the chunk k0 .. k1-1 in turn."""
    rates, rows = len(program.hits.rates), len(program.tableau.times)
    hit = ([f"            for g in range({rates}):",
            "                G[g] = k <= K and k >= A[g] and (k - A[g]) % B[g] == 0",
            "            if G.any():",
            f"                ok &= hit(j, {rows} * (k - k0), t, X, W, Z, G, P, Q, T, U, S)",
            "                jumped = True"] if rates else [])
    return f'''

@njit(cache=True, nogil=True, error_model="numpy")
def after_stop(j, k, k0, k1, last, every, grid, X, H, y, s, W, Z, P, Q, T, U, L, S):
    """The samples of a stopped variant from step k on: its state at its stop's instant,
    NaN after."""
    for kk in range(k, k1 + last):
        if kk == k1 or kk % every == 0:
            i = (kk + every - 1) // every - (k0 + every - 1) // every
            if grid[kk] == H[j]:
                for m in range(N):
                    y[j, m] = X[j, m]
                stage(j, {rows} * (kk - k0), i, 0, True, grid[kk], y, W, Z, P, Q, T, U, L, S, s)
            else:
                for e in range(L.shape[2]):
                    L[j, i, e] = math.nan
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def run(X, W, Z, grid, E, k0, k1, every, i0, rows, last, failed, A, B, K, P, Q, T, U, L, O,
        v0, GR, LF, EV, NE, H, tol):
    V = X.shape[0]
    y = np.empty((V, N))
    s = np.empty((V, NS + 1, N))
    S = np.empty((V, {program.scratch}))
    XW = np.empty((V, 7, N))
    GW = np.empty((V, 8, M))
    xg = np.empty((V, N))
    xn = np.empty((V, N))
    gg = np.empty((V, M))
    F = np.zeros((V, M))
    G = np.zeros({rates}, dtype=np.bool_)
    for j in range(V):
        if H[j] < math.inf:
            after_stop(j, k0, k0, k1, last, every, grid, X, H, y, s, W, Z, P, Q, T, U, L, S)
            continue
        ok = True
        if k0 == 0:  # the blocks' states at the start, and the functions' sides there
            for m in range(N):
                xg[j, m] = X[j, m]
                xn[j, m] = X[j, m]
            ok &= begin(j, 0, grid[0], xg, W, Z, P, Q, T, U, S, xn)
            for m in range(N):
                X[j, m] = xn[j, m]
                XW[j, 0, m] = X[j, m]
            ok &= gof(j, grid[0], XW, 0, GW, 0, xg, gg, W, Z, P, Q, T, U, S)
            for e in range(M):
                GR[j, e] = 1.0 if GW[j, 0, e] > 0.0 else -1.0
        k = k0
        for k in range(k0, k1 + last):
            i = (k + every - 1) // every - (k0 + every - 1) // every
            t = grid[k]
            final = k == k1
            jumped = False
{chr(10).join(hit)}
            if ok and (jumped or (not final and k > 0 and E[k - 1] == E[k - 1])):
                for m in range(N):
                    XW[j, 5, m] = X[j, m]
                done = at(j, t, XW, GR, GW, F, False, LF, EV, NE, tol, s, xg, gg, xn, W, Z,
                          P, Q, T, U, S)
                for m in range(N):
                    X[j, m] = XW[j, 5, m]
                if done == 1:
                    H[j] = t
                    after_stop(j, k, k0, k1, last, every, grid, X, H, y, s, W, Z, P, Q, T, U,
                               L, S)
                    break
                ok &= done >= 0
            for m in range(N):
                y[j, m] = X[j, m]
            ok &= stage(j, {rows} * (k - k0), i, 0, final or k % every == 0, t, y, W, Z, P,
                        Q, T, U, L, S, s)
            if final or not ok:
                break
            done = span(j, t, grid[k + 1], E[k], X, GR, LF, EV, NE, H, tol, XW, GW, F, y, s,
                        xg, gg, xn, W, Z, P, Q, T, U, L, S)
            if done == 1:
                after_stop(j, k + 1, k0, k1, last, every, grid, X, H, y, s, W, Z, P, Q, T,
                           U, L, S)
                break
            ok &= done == 0
            for m in range(N):
                ok &= math.isfinite(X[j, m])
            if not ok:
                break
        if not ok:
            failed[j] = k
    for b in range((rows + 15) // 16):
        for j in range(X.shape[0]):
            for i in range(16 * b, min(rows, 16 * b + 16)):
                for e in range(L.shape[2]):
                    O[i0 + i, v0 + j, e] = L[j, i, e]
'''.split("\n")


__all__ = ["search"]
