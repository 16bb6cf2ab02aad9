"""Hand-written RK4 loops of the lecture's task-space and joint-space diagrams, the yardsticks.

Each loop integrates the same equations as the diagram file with classic RK4 at the same dt
and logs every wire at every sample, as blocksim does: once on numpy arrays (what a user
writes first) and once on Python floats (the fastest plain Python there is for 2 joints).
Each returns (t, {signal: trace}) with blocksim's signal names, so the benchmark can check
that it measures the same computation.
"""

from __future__ import annotations

import math

import numpy as np

LINKS = (1.0, 0.8)


def _grid(t_final, dt):
    steps = round(t_final / dt)
    return np.arange(steps + 1) * dt, steps


def task_space_numpy(t_final=10.0, dt=1e-3, gamma=5.0, q0=(0.3, 1.2)):
    """qdot = J(q)^-1 (mu_d_dot + Gamma (mu_d - k(q))), mu_d on a circle; numpy arrays."""
    links = np.array(LINKS)
    center, radius, w = np.array([1.0, 0.5]), 0.3, 2 * np.pi / 5

    def signals(t, q):
        c, s = np.cos(w * t), np.sin(w * t)
        pos = center + radius * np.array([c, s])
        vel = radius * w * np.array([-s, c])
        acc = -w * w * radius * np.array([c, s])
        angles = np.cumsum(q)
        lc, ls = links * np.cos(angles), links * np.sin(angles)
        mu = np.array([lc.sum(), ls.sum()])
        jac = np.array([[-ls.sum(), -ls[1]], [lc.sum(), lc[1]]])
        error = pos - mu
        gain = gamma * error
        command = vel + gain
        qdot = np.linalg.solve(jac, command)
        return pos, vel, acc, mu, error, gain, command, qdot

    return _rk4_numpy(signals, np.array(q0, dtype=float), t_final, dt,
                      ("planner.pos", "planner.vel", "planner.acc", "fk.mu", "error.out",
                       "gamma.out", "command.out", "jinv.qdot"))


def joint_space_numpy(t_final=5.0, dt=1e-3, lam=4.0, q0=(0.0, 0.0)):
    """qdot = qdot_d + lambda (q_d - q), q_d a sine per joint; numpy arrays."""
    offset, amplitude, w = np.array([0.5, 1.0]), np.array([0.4, 0.3]), 2 * np.pi / 5

    def signals(t, q):
        angle = w * t
        pos = offset + amplitude * np.sin(angle)
        vel = amplitude * w * np.cos(angle)
        acc = -w * w * amplitude * np.sin(angle)
        error = pos - q
        gain = lam * error
        command = vel + gain
        return pos, vel, acc, error, gain, command, command

    names = ("planner.pos", "planner.vel", "planner.acc", "error.out", "gain.out", "command.out")
    t, traces = _rk4_numpy(signals, np.array(q0, dtype=float), t_final, dt, names + ("",))
    del traces[""]
    return t, traces


def _rk4_numpy(signals, q, t_final, dt, names):
    t, steps = _grid(t_final, dt)
    logs = {name: np.empty((steps + 1, 2)) for name in names}
    logs["robot.q"] = np.empty((steps + 1, 2))
    arrays = [logs[name] for name in names]
    h, half = dt, dt / 2
    for k in range(steps + 1):
        values = signals(t[k], q)
        for array, value in zip(arrays, values):
            array[k] = value
        logs["robot.q"][k] = q
        if k == steps:
            break
        k1 = values[-1]
        k2 = signals(t[k] + half, q + half * k1)[-1]
        k3 = signals(t[k] + half, q + half * k2)[-1]
        k4 = signals(t[k] + h, q + h * k3)[-1]
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t, logs


def task_space_scalar(t_final=10.0, dt=1e-3, gamma=5.0, q0=(0.3, 1.2)):
    """The task-space loop on Python floats: every signal component a float."""
    l1, l2 = LINKS
    cx, cy, radius, w = 1.0, 0.5, 0.3, 2 * math.pi / 5
    cos, sin = math.cos, math.sin

    def signals(t, q1, q2):
        c, s = cos(w * t), sin(w * t)
        px, py = cx + radius * c, cy + radius * s
        vx, vy = -radius * w * s, radius * w * c
        ax, ay = -w * w * radius * c, -w * w * radius * s
        a12 = q1 + q2
        c1, s1, c12, s12 = l1 * cos(q1), l1 * sin(q1), l2 * cos(a12), l2 * sin(a12)
        mx, my = c1 + c12, s1 + s12
        j11, j12, j21, j22 = -s1 - s12, -s12, c1 + c12, c12
        ex, ey = px - mx, py - my
        gx, gy = gamma * ex, gamma * ey
        ux, uy = vx + gx, vy + gy
        det = j11 * j22 - j12 * j21
        d1, d2 = (j22 * ux - j12 * uy) / det, (j11 * uy - j21 * ux) / det
        return px, py, vx, vy, ax, ay, mx, my, ex, ey, gx, gy, ux, uy, d1, d2

    names = ("planner.pos", "planner.vel", "planner.acc", "fk.mu", "error.out", "gamma.out",
             "command.out", "jinv.qdot")
    return _rk4_scalar(signals, q0, t_final, dt, names)


def joint_space_scalar(t_final=5.0, dt=1e-3, lam=4.0, q0=(0.0, 0.0)):
    """The joint-space loop on Python floats."""
    o1, o2, a1, a2, w = 0.5, 1.0, 0.4, 0.3, 2 * math.pi / 5
    cos, sin = math.cos, math.sin

    def signals(t, q1, q2):
        c, s = cos(w * t), sin(w * t)
        p1, p2 = o1 + a1 * s, o2 + a2 * s
        v1, v2 = a1 * w * c, a2 * w * c
        acc1, acc2 = -w * w * a1 * s, -w * w * a2 * s
        e1, e2 = p1 - q1, p2 - q2
        g1, g2 = lam * e1, lam * e2
        u1, u2 = v1 + g1, v2 + g2
        return p1, p2, v1, v2, acc1, acc2, e1, e2, g1, g2, u1, u2

    names = ("planner.pos", "planner.vel", "planner.acc", "error.out", "gain.out", "command.out")
    return _rk4_scalar(signals, q0, t_final, dt, names)


def _rk4_scalar(signals, q0, t_final, dt, names):
    t, steps = _grid(t_final, dt)
    rows = []
    q1, q2 = float(q0[0]), float(q0[1])
    h, half, sixth = dt, dt / 2, dt / 6
    times = t.tolist()
    for k in range(steps + 1):
        tk = times[k]
        values = signals(tk, q1, q2)
        rows.append(values + (q1, q2))
        if k == steps:
            break
        a1, a2 = values[-2], values[-1]
        b1, b2 = signals(tk + half, q1 + half * a1, q2 + half * a2)[-2:]
        c1, c2 = signals(tk + half, q1 + half * b1, q2 + half * b2)[-2:]
        d1, d2 = signals(tk + h, q1 + h * c1, q2 + h * c2)[-2:]
        q1 += sixth * (a1 + 2 * b1 + 2 * c1 + d1)
        q2 += sixth * (a2 + 2 * b2 + 2 * c2 + d2)
    table = np.array(rows)
    logs = {name: table[:, 2 * i:2 * i + 2] for i, name in enumerate(names)}
    logs["robot.q"] = table[:, -2:]
    return t, logs
