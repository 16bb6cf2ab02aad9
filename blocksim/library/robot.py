"""Blocks around a robot model: ForwardKinematics, Jacobian, JacobianInverse."""

from __future__ import annotations

import copy

import numpy as np

from ..backends.emit import ROUNDING, dot, matmul, matvec, solve, transpose
from ..errors import ParameterError, ShapeError, SimulationError
from ..framework.block import Block, Param, Port
from ..robotics.robots import batched_robot

ROBOT = Param("robot", "name of a model in robots:", kind="robot")
TASK = Param("task", "position, or pose (adds orientation); default: the robot entry's task",
             None, kind="choice", choices=("position", "pose"))


def check_task(robot, task: str | None) -> tuple[str, int]:
    """The task (None: the robot entry's own) and m, its number of components."""
    task = robot.task if task is None else task
    if task not in robot.tasks:
        raise ParameterError("task", f"robot model '{robot.name}' cannot do task '{task}'",
                             hint=f"tasks it can do: {', '.join(robot.tasks)}")
    return task, robot.task_size(task)


def check_q(robot, inputs, port: str = "q") -> None:
    if inputs[port] != (robot.n,):
        raise ShapeError(port, f"the robot has {robot.n} joints: {port} must have shape "
                               f"({robot.n},), got {inputs[port]}")


def on_batched_robot(block: Block, variants: list[Block], batch: tuple[int, ...]) -> Block | None:
    """A copy of `block` on the one model of its variants' robots (batched_robot), or None."""
    robot = batched_robot([v.robot for v in variants], batch)
    if robot is None:
        return None
    block = copy.copy(block)
    block.robot = robot
    return block


def too_few_joints(robot, task: str, m: int, param: str, what: str) -> ParameterError:
    """The error for a task with more components than the robot has joints."""
    return ParameterError(param, f"robot '{robot.name}' has {robot.n} joints: it cannot do the "
                                 f"{m}-component task '{task}' {what}",
                          hint=f"use task: position ({robot.task_size('position')} components)"
                          if robot.task_size("position") <= robot.n else
                          "use a robot with more joints")


class ForwardKinematics(Block):
    """mu = k(q): the end-effector position (or pose) of the robot at joint positions q.

    Ports: q -> mu.
    """

    roles = frozenset({"forward_kinematics"})
    symbols = {"mu": "\\mu"}

    params = (ROBOT, TASK)
    equation = "mu = k(q)"

    def __init__(self, robot, task=None):
        self.robot = robot
        self.task, self.m = check_task(robot, task)
        self.inputs = (Port("q"),)
        self.outputs = (Port("mu"),)

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        return {"mu": (self.m,)}

    def output(self, t, x, u):
        return {"mu": self.robot.task_value(u["q"], self.task)}

    def fused(self, e, x, u):
        kinematics = self.robot.fused_kinematics(e, u["q"], self.task)
        return None if kinematics is None else {"mu": kinematics[0]}

    def batched(self, variants, batch):
        """On the one model of the variants' robots (a sweep of its links)."""
        return on_batched_robot(self, variants, batch)

    def label(self):
        return "FK\n$k(q)$"


class Jacobian(Block):
    """J = dk/dq (q): the robot's Jacobian, one row per component of mu.

    Ports: q -> J.
    """

    symbols = {"J": "J"}

    params = (ROBOT, TASK)
    equation = "J = ∂k/∂q (q)"

    def __init__(self, robot, task=None):
        self.robot = robot
        self.task, self.m = check_task(robot, task)
        self.inputs = (Port("q"),)
        self.outputs = (Port("J"),)

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        return {"J": (self.m, self.robot.n)}

    def output(self, t, x, u):
        return {"J": self.robot.jacobian(u["q"], self.task)}

    def fused(self, e, x, u):
        kinematics = self.robot.fused_kinematics(e, u["q"], self.task)
        return None if kinematics is None else {"J": [a for row in kinematics[1] for a in row]}

    def batched(self, variants, batch):
        """On the one model of the variants' robots (a sweep of its links)."""
        return on_batched_robot(self, variants, batch)

    def label(self):
        return "$J(q)$"




def _solve(J, v):
    """J^-1 v for a square J, batch axes first; raises when J is singular.

    A 2x2 system (a planar arm) is solved by Cramer's rule: one on Python floats, a batch of
    them (a sweep) in one numpy pass; at this size LAPACK's per-call cost is most of the time.
    A determinant within rounding of zero is singular, as LAPACK's exactly zero pivot is.
    """
    try:
        if J.shape[-1] != 2:
            qdot = np.linalg.solve(J, v[..., None])[..., 0]
        elif J.ndim == 2 and v.ndim == 1:
            (a, b), (c, d) = J.tolist()
            x, y = v.tolist()
            ad, bc = a * d, b * c
            det = 0.0 if abs(ad - bc) <= ROUNDING * (abs(ad) + abs(bc)) else ad - bc
            qdot = np.array(((d * x - b * y) / det, (a * y - c * x) / det))
        else:
            a, b, c, d = J[..., 0, 0], J[..., 0, 1], J[..., 1, 0], J[..., 1, 1]
            x, y = v[..., 0], v[..., 1]
            ad, bc = a * d, b * c
            det = np.where(np.abs(ad - bc) <= ROUNDING * (np.abs(ad) + np.abs(bc)), 0.0, ad - bc)
            qdot = np.empty(np.broadcast_shapes(det.shape, x.shape) + (2,),
                            np.result_type(det, x))  # complex for sensitivities
            np.divide(d * x - b * y, det, out=qdot[..., 0])
            np.divide(a * y - c * x, det, out=qdot[..., 1])
    except (np.linalg.LinAlgError, ZeroDivisionError):
        qdot = None
    if qdot is None or not np.isfinite(qdot).all():
        raise _singular()
    return qdot


def _fused_solve(e, A, b, singular: bool) -> list[str]:
    """A^-1 b on scalars: emit.solve's adjugate up to 3 rows, else _pivoted_solve."""
    return solve(e, A, b, singular) if len(A) <= 3 else _pivoted_solve(e, A, b, singular)


def _pivoted_solve(e, A, b, singular: bool) -> list[str]:
    """A^-1 b by Gaussian elimination with partial pivoting, as LAPACK's getrf and getrs: at
    column k the row of the largest |a_ik| (the first of equals, as idamax) is swapped up,
    chosen by conditional expressions (the code stays one straight line); with `singular`,
    the variant fails at a zero pivot, where LAPACK reports A singular."""
    rows = [list(row) + [x] for row, x in zip(A, b)]                   # [A | b]
    n = len(rows)
    for k in range(n):
        best, largest = str(k), e.let(f"abs({rows[k][k]})")
        for i in range(k + 1, n):
            size = e.let(f"abs({rows[i][k]})")
            best = e.let(f"{i} if {size} > {largest} else {best}")
            largest = e.let(f"max({largest}, {size})")
        if k + 1 < n:
            pivot_row = [e.let(" else ".join(f"{rows[i][c]} if {best} == {i}"
                                             for i in range(k + 1, n)) + f" else {rows[k][c]}")
                         for c in range(n + 1)]
            rows[k + 1:] = [[e.let(f"{rows[k][c]} if {best} == {i} else {rows[i][c]}")
                             for c in range(n + 1)] for i in range(k + 1, n)]
            rows[k] = pivot_row
        if singular:
            e.check(f"{rows[k][k]} == 0.0")
        for i in range(k + 1, n):
            factor = e.let(f"{rows[i][k]} / {rows[k][k]}")
            rows[i] = rows[i][:k + 1] + [e.let(f"{rows[i][c]} - {factor} * {rows[k][c]}")
                                         for c in range(k + 1, n + 1)]
    x = [""] * n
    for k in reversed(range(n)):
        known = " + ".join(f"{rows[k][c]} * {x[c]}" for c in range(k + 1, n))
        x[k] = e.let(f"({rows[k][n]} - ({known})) / {rows[k][k]}" if known else
                     f"{rows[k][n]} / {rows[k][k]}")
    return x


def _singular() -> SimulationError:
    return SimulationError("J(q) is singular", port="qdot",
                           hint="near singular configurations use method: dls (damped) or pinv")


def _shown(value: np.ndarray) -> str:
    return f"{float(value):g}" if value.ndim == 0 else str(value.tolist())


def _dot(a, b):
    """a . b over the last axis; with batch axes, one matrix-vector product (einsum is slower)."""
    return a.dot(b) if a.ndim == 1 else (a * b) @ np.ones(a.shape[-1])


class JacobianInverse(Block):
    """qdot = J(q)^-1 v (or J+ v, Jᵀ(JJᵀ + k²I)^-1 v, Jᵀ v), plus (I - J# J) qdot0 with nullspace.

    Ports: q, v, qdot0 (only with nullspace: true) -> qdot.

    - inverse, pinv: since |J# v| <= |v| / sigma_min(J), a speed |qdot| > |v| / singular_tol
      proves sigma_min < singular_tol: the run stops there with "J(q) is singular" (two norms
      per step; a nearly singular J passes while v does not excite its weak direction).
    - dls with fixed damping k: each singular direction gets sigma / (sigma² + k²) <= 1 / (2k),
      so |qdot| <= |v| / (2k) everywhere, singular or not.
    - dls with threshold eps (Nakamura, Chiaverini): k² = (1 - (sigma_min/eps)²) k_max² when
      sigma_min < eps, else 0 (k_max = damping); then |qdot| <= |v| / (2 k_max
      sqrt(1 - k_max²/eps²)) if k_max < eps/sqrt 2, else |v| / eps. One eigvalsh per step.
    - nullspace: qdot = qdot0 + J# (v - J qdot0) = J# v + (I - J# J) qdot0, J# = J+ (pinv) or
      the DLS inverse; with pinv, J qdot = v whatever qdot0 is, so the task is untouched.
    """

    roles = frozenset({"inverse_jacobian", "task_space"})
    symbols = {"qdot": "\\dot{q}"}

    METHODS = ("inverse", "pinv", "dls", "transpose")
    params = (ROBOT,
              Param("method", "inverse (J square), pinv, dls or transpose", "inverse",
                    kind="choice", choices=METHODS),
              Param("damping", "k of the damped least squares (method dls); k_max with threshold",
                    0.01),
              Param("threshold", "dls: damp only while sigma_min(J) < threshold, "
                                 "k² = (1 - (sigma_min/threshold)²) damping²", None),
              Param("singular_tol", "inverse, pinv: stop when |qdot| > |v| / singular_tol, "
                                    "i.e. sigma_min(J) < singular_tol", 1e-4),
              Param("nullspace", "add the input qdot0, projected into the null space of J",
                    False, kind="flag"),
              TASK)
    equation = "qdot = J# v + (I - J# J) qdot0, J# = J^-1 | J+ | Jᵀ(JJᵀ + k²I)^-1 | Jᵀ"

    def __init__(self, robot, method="inverse", damping=0.01, threshold=None, singular_tol=1e-4,
                 nullspace=False, task=None):
        self.robot, self.method, self.nullspace = robot, method, nullspace
        self.task, self.m = check_task(robot, task)
        m, n = self.m, robot.n
        self.damping = np.asarray(damping, dtype=float)
        if method == "inverse" and m > n:
            raise too_few_joints(robot, self.task, m, "method", "with method 'inverse': J is "
                                 f"{m}x{n}")
        if method == "inverse" and m < n:
            raise ParameterError("method", f"method 'inverse' needs a square Jacobian; this one is "
                                           f"{m}x{n}",
                                 hint="use method: pinv (or dls) for a redundant robot")
        if method == "dls" and np.any(self.damping <= 0):
            raise ParameterError("damping", f"damping must be > 0, not {_shown(self.damping)}")
        if threshold is not None:
            self.threshold = np.asarray(threshold, dtype=float)
            if method != "dls":
                raise ParameterError("threshold", f"threshold is for method dls, not '{method}'",
                                     hint="use method: dls to damp near singularities")
            if np.any(self.threshold <= 0):
                raise ParameterError("threshold", f"threshold must be > 0, not {_shown(self.threshold)}")
        self.singular_tol = float(singular_tol)
        if self.singular_tol < 0:
            raise ParameterError("singular_tol", f"singular_tol must be >= 0, not "
                                                 f"{self.singular_tol:g}")
        if nullspace and method not in ("pinv", "dls"):
            raise ParameterError("nullspace", f"nullspace needs method pinv or dls, not '{method}'",
                                 hint="(I - J# J) projects into the null space for J# = J+ or the "
                                      "damped inverse")
        if nullspace and m >= n:
            raise ParameterError("nullspace", f"nullspace needs a redundant robot: robot "
                                              f"'{robot.name}' has {n} joints for the {m}-component "
                                              f"task '{self.task}', so J has no null space",
                                 hint="the null space is where joints move without moving mu: "
                                      "it needs more joints than task components")
        self._k2 = self.damping[..., None, None] ** 2 * np.eye(m)
        self._apply = {"inverse": self._inverse, "pinv": self._pinv, "transpose": self._transpose,
                       "dls": self._dls if threshold is None else self._dls_variable}[method]
        self.inputs = (Port("q"), Port("v")) + ((Port("qdot0"),) if nullspace else ())
        self.outputs = (Port("qdot"),)

    def shapes(self, inputs):
        check_q(self.robot, inputs)
        if inputs["v"] != (self.m,):
            raise ShapeError("v", f"v must have shape ({self.m},) for task '{self.task}', "
                                  f"got {inputs['v']}")
        if self.nullspace:
            check_q(self.robot, inputs, "qdot0")
        return {"qdot": (self.robot.n,)}

    def output(self, t, x, u):
        J, v = self.robot.jacobian(u["q"], self.task), u["v"]
        if not self.nullspace:
            return {"qdot": self._apply(J, v)}
        qdot0 = u["qdot0"]
        return {"qdot": qdot0 + self._apply(J, v - (J @ qdot0[..., None])[..., 0])}

    def fused(self, e, x, u):
        """The same math on scalars: for m <= 3 the adjugate, for more rows elimination with
        partial pivoting (_pivoted_solve), stands in for LAPACK's solve. With more rows than
        joints pinv and the variable damping solve (Jᵀ J + k² I) qdot = Jᵀ v, as the numpy
        form does (pinv by its SVD); the variable damping finds sigma_min² in closed form, on
        a Gram matrix of at most 3 rows (_fused_damping). A failed check, or a solve numpy
        would take otherwise, sends the run to the numpy loop."""
        kinematics = self.robot.fused_kinematics(e, u["q"], self.task)
        if kinematics is None or hasattr(self, "threshold") and min(self.m, self.robot.n) > 3:
            return None
        J, v = kinematics[1], u["v"]
        if self.nullspace:
            qdot0 = u["qdot0"]
            v = [e.let(f"{a} - {b}") for a, b in zip(v, matvec(e, J, qdot0))]
        JT = transpose(J)
        if self.method == "transpose":
            qdot = matvec(e, JT, v)
        elif self.method == "inverse":
            qdot = _fused_solve(e, J, v, singular=True)
        else:
            tall = self._tall()
            gram = matmul(e, JT, J) if tall else matmul(e, J, JT)
            if self.method == "dls":
                k2 = self._fused_damping(e, gram)
                gram = [[e.let(f"{g} + {k2}") if i == j else g for j, g in enumerate(row)]
                        for i, row in enumerate(gram)]
            solved = _fused_solve(e, gram, matvec(e, JT, v) if tall else v,
                                  singular=self.method == "pinv")
            qdot = solved if tall else matvec(e, JT, solved)
        if self.method in ("inverse", "pinv"):
            tol = e.param(np.asarray(self.singular_tol), ())[0]
            e.check(f"{tol} * {tol} * ({dot(qdot, qdot)}) > {dot(v, v)}")
        if self.nullspace:
            qdot = [e.let(f"{a} + {b}") for a, b in zip(qdot0, qdot)]
        return {"qdot": qdot}

    def _tall(self) -> bool:
        """Whether J# v is (Jᵀ J + k² I)^-1 Jᵀ v (more rows than joints: pinv, the variable
        damping), rather than Jᵀ (J Jᵀ + k² I)^-1 v."""
        return self.m > self.robot.n and (self.method == "pinv" or hasattr(self, "threshold"))

    def _fused_damping(self, e, gram) -> str:
        """k² on scalars: damping², or with a threshold eps _dls_variable's (1 - sigma_min² /
        eps²) damping² while sigma_min < eps, sigma_min² the smallest eigenvalue of `gram`
        (the smaller of J Jᵀ and Jᵀ J), as there."""
        k = e.param(self.damping, ())[0]
        if not hasattr(self, "threshold"):
            return e.let(f"{k} * {k}")
        sigma2 = e.let(f"max({_smallest_eigenvalue(e, gram)}, 0.0)")
        eps = e.param(self.threshold, ())[0]
        eps2 = e.let(f"{eps} * {eps}")
        return e.let(f"(1.0 - {sigma2} / {eps2}) * ({k} * {k}) if {sigma2} < {eps2} else 0.0")

    def _checked(self, J, v, qdot):
        """qdot, unless |qdot| > |v| / singular_tol, which proves sigma_min(J) < singular_tol.

        The SVD runs only then, for the message: a sigma_min within rounding of zero is the
        plain singular J that a solver reports.
        """
        tol = self.singular_tol  # a float, or one per variant of a batch
        too_fast = tol * tol * _dot(qdot, qdot) > _dot(v, v)
        if not (too_fast.any() if too_fast.ndim else too_fast):  # .any() of one: 2 us
            return qdot
        first = np.unravel_index(np.argmax(too_fast), too_fast.shape)
        J, v, qdot = (np.broadcast_to(x, too_fast.shape + x.shape[x.ndim - k:])[first]
                      for x, k in ((J, 2), (v, 1), (qdot, 1)))
        tol = float(np.broadcast_to(tol, too_fast.shape)[first])
        sigma = np.linalg.svd(J, compute_uv=False)
        if sigma[-1] <= max(J.shape) * np.finfo(float).eps * sigma[0]:
            raise _singular()
        raise SimulationError(
            f"J(q) is singular (sigma_min = {sigma[-1]:.3g} < singular_tol = {tol:g}, |qdot| = "
            f"{np.linalg.norm(qdot):.3g} for |v| = {np.linalg.norm(v):.3g})", port="qdot",
            hint="near singular configurations use method: dls (|qdot| <= |v| / 2k), "
                 "or lower singular_tol")

    def _inverse(self, J, v):
        return self._checked(J, v, _solve(J, v))

    def _pinv(self, J, v):
        """J+ v = Jᵀ (J Jᵀ)^-1 v for a full-rank J with m <= n; np.linalg.pinv (an SVD) otherwise."""
        if self.m <= self.robot.n:
            JT = np.swapaxes(J, -1, -2)
            try:
                qdot = (JT @ np.linalg.solve(J @ JT, v[..., None]))[..., 0]
            except np.linalg.LinAlgError:
                qdot = None
            if qdot is not None and np.all(np.isfinite(qdot)):
                return self._checked(J, v, qdot)
        return self._checked(J, v, (np.linalg.pinv(J) @ v[..., None])[..., 0])

    def _dls(self, J, v):
        JT = np.swapaxes(J, -1, -2)
        return (JT @ np.linalg.solve(J @ JT + self._k2, v[..., None]))[..., 0]

    def _dls_variable(self, J, v):
        """k² from sigma_min², the smallest eigenvalue of the smaller of J Jᵀ and Jᵀ J; with
        more rows than joints (Jᵀ J + k² I)^-1 Jᵀ v, the same J# v, which stays solvable
        where k² = 0 (J Jᵀ is singular there: J+ v)."""
        JT = np.swapaxes(J, -1, -2)
        tall = self._tall()
        gram = JT @ J if tall else J @ JT
        sigma2 = np.maximum(np.linalg.eigvalsh(gram)[..., 0], 0.0)
        eps2 = self.threshold ** 2
        k2 = np.where(sigma2 < eps2, (1.0 - sigma2 / eps2) * self.damping ** 2, 0.0)
        damped = gram + k2[..., None, None] * np.eye(gram.shape[-1])
        if tall:
            return np.linalg.solve(damped, JT @ v[..., None])[..., 0]
        return (JT @ np.linalg.solve(damped, v[..., None]))[..., 0]

    def _transpose(self, J, v):
        return (np.swapaxes(J, -1, -2) @ v[..., None])[..., 0]

    def batched(self, variants, batch):
        """The dampings, thresholds and singular_tol stacked over the batch axes, on the one
        model of the variants' robots."""
        robot = batched_robot([v.robot for v in variants], batch)
        if robot is None:
            return None

        def stacked(key):
            if not hasattr(self, key):
                return None
            return np.stack([getattr(v, key) for v in variants]).reshape(batch + getattr(self, key).shape)

        block = JacobianInverse(robot, self.method, stacked("damping"), stacked("threshold"),
                                self.singular_tol, self.nullspace, self.task)
        block.singular_tol = np.array([v.singular_tol for v in variants]).reshape(batch)
        return block

    def label(self):
        return {"inverse": "$J^{-1}(q)$", "pinv": "$J^{+}(q)$", "dls": "$J^{*}(q)$\ndamped",
                "transpose": "$J^{T}(q)$"}[self.method]


# --- the smallest eigenvalue on scalars, for the fused variable damping -------------------

def _smallest_eigenvalue(e, A) -> str:
    """The smallest eigenvalue of a symmetric A of at most 3 rows, in closed form and without
    branches, for eigvalsh's: 2 x 2 the mean of the diagonal less sqrt(((a - c) / 2)² + b²)
    (trace and determinant, tr²/4 - det written as that sum of squares: no cancellation);
    3 x 3 by Smith's trigonometric formula (1961), acos's argument clamped to [-1, 1]."""
    if len(A) == 1:
        return A[0][0]
    if len(A) == 2:
        (a, b), (_, c) = A
        half = e.let(f"({a} - {c}) / 2")
        return e.let(f"({a} + {c}) / 2 - math.sqrt({half} * {half} + {b} * {b})")
    mean = e.let(f"({A[0][0]} + {A[1][1]} + {A[2][2]}) / 3")
    B = [[e.let(f"{a} - {mean}") if i == j else a for j, a in enumerate(row)]
         for i, row in enumerate(A)]                                     # A - mean I
    squares = " + ".join(f"{B[i][j]} * {B[i][j]}" for i in range(3) for j in range(3))
    p = e.let(f"math.sqrt(({squares}) / 6)")                             # |B|_F / sqrt 6
    det = e.let(f"{B[0][0]} * ({B[1][1]} * {B[2][2]} - {B[1][2]} * {B[2][1]}) - "
                f"{B[0][1]} * ({B[1][0]} * {B[2][2]} - {B[1][2]} * {B[2][0]}) + "
                f"{B[0][2]} * ({B[1][0]} * {B[2][1]} - {B[1][1]} * {B[2][0]})")
    cube = e.let(f"{p} * {p} * {p}")
    r = e.let(f"min(max({det} / (2 * {cube}), -1.0), 1.0) if {cube} > 0.0 else 0.0")
    cosine = e.let(f"math.cos(math.acos({r}) / 3 + 2 * math.pi / 3)")   # of the smallest
    return e.let(f"{mean} + 2 * {p} * {cosine}")
