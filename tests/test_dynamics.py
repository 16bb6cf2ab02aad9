"""Robot dynamics (blocksim.robotics.dynamics): M, C, g, inverse and forward dynamics against
roboticstoolbox-python (skipped without it), and the properties that need no reference:
M symmetric positive definite, Mdot - 2C skew symmetric, forward dynamics inverting inverse
dynamics, g the gradient of the potential energy, energy kept by a free arm; batch axes; the
fused mode's scalar code; the blocks; the messages of bad dynamic parameters."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import blocksim
from blocksim.backends.emit import Emitter
from blocksim.errors import ParameterError
from blocksim.library import CATALOGUE
from blocksim.robotics.dynamics import Inertials
from blocksim.robotics.serial import DH
from blocksim.robotics.entries import make_robot
from blocksim.robotics.rotations import transform

STATES = 100
RNG = np.random.default_rng(12)


def model(spec):
    return make_robot(spec, lambda value: np.asarray(value, dtype=float))


def random_arm(convention: str, joints: str = "RRPRRR"):
    """A 6-joint DH arm with random geometry, base, inertials, motors and friction, and the
    same arm as roboticstoolbox-python builds it."""
    rtb = pytest.importorskip("roboticstoolbox")
    from spatialmath import SE3
    n = len(joints)
    rows = RNG.uniform(-0.5, 0.5, (n, 3)) * [1, 1, 6]
    prismatic = np.array([j == "P" for j in joints])
    rows[prismatic, 0] = 0.0                     # rtb's prismatic joint has no fixed d
    theta, offsets = RNG.uniform(-1, 1, (2, n))
    theta[~prismatic] = 0.0                      # and its revolute joint no fixed theta
    A = RNG.normal(size=(n, 3, 3))
    inertia = A @ np.swapaxes(A, -1, -2) * 0.05  # symmetric positive definite
    parts = dict(m=RNG.uniform(0.2, 3, n), r=RNG.uniform(-0.2, 0.2, (n, 3)), I=inertia,
                 Jm=RNG.uniform(0, 1e-3, n), G=RNG.uniform(-60, 60, n), B=RNG.uniform(0, 1e-3, n),
                 Tc=np.stack((RNG.uniform(0, 0.1, n), -RNG.uniform(0, 0.1, n)), axis=-1))
    base = transform(RNG.uniform(-0.3, 0.3, 3), RNG.uniform(-0.5, 0.5, 3))
    ours = DH(rows, joints, offsets=offsets, theta=theta, convention=convention, base=base,
              inertials=Inertials.of(**parts))
    modified = convention == "modified"
    kinds = {("R", False): rtb.RevoluteDH, ("P", False): rtb.PrismaticDH,
             ("R", True): rtb.RevoluteMDH, ("P", True): rtb.PrismaticMDH}
    links = []
    for i, joint in enumerate(joints):
        d, a, alpha = rows[i]
        geometry = dict(a=a, alpha=alpha, offset=offsets[i], **({"theta": theta[i]} if joint == "P" else {"d": d}))
        links.append(kinds[joint, modified](**geometry, **{k: v[i] for k, v in parts.items()}))
    return ours, rtb.DHRobot(links, base=SE3(base, check=False))


def reference_pairs():
    rtb = pytest.importorskip("roboticstoolbox")
    pairs = {name: (model({"model": name}), getattr(rtb.models.DH, cls)())
             for name, cls in (("puma560", "Puma560"), ("ur5", "UR5"), ("panda", "Panda"))}
    pairs.update({f"random-{c}": random_arm(c) for c in ("standard", "modified")})
    return pairs


@pytest.fixture(scope="module")
def pairs():
    return reference_pairs()


@pytest.mark.parametrize("name", ["puma560", "ur5", "panda", "random-standard", "random-modified"])
def test_dynamics_equal_roboticstoolbox(pairs, name):
    """M, C, C qd, g and the inverse dynamics (rne: motors and friction too) at 100 states."""
    ours, theirs = pairs[name]
    q, qd, qdd = RNG.uniform(-math.pi, math.pi, (3, STATES, ours.n))
    scale = np.abs(theirs.rne(q, qd, qdd)).max()
    worst = {}
    for k in range(STATES):
        C = theirs.coriolis(q[k], qd[k])
        worst[k] = max(np.abs(ours.inertia(q[k]) - theirs.inertia(q[k])).max(),
                       np.abs(ours.coriolis(q[k], qd[k]) - C).max(),
                       np.abs(ours.coriolis_torque(q[k], qd[k]) - C @ qd[k]).max(),
                       np.abs(ours.gravity(q[k]) - theirs.gravload(q[k])).max(),
                       np.abs(ours.inverse_dynamics(q[k], qd[k], qdd[k]) - theirs.rne(q[k], qd[k], qdd[k])).max(),
                       np.abs(ours.friction(qd[k]) + theirs.friction(qd[k])).max())
    assert max(worst.values()) < 1e-10 * max(1.0, scale)
    # and at once, all 100 states as one batch axis
    np.testing.assert_allclose(ours.inverse_dynamics(q, qd, qdd), theirs.rne(q, qd, qdd), rtol=0,
                               atol=1e-10 * max(1.0, scale))
    if name != "ur5":  # its published links have no inertias: M(q) is singular, there is no qdd
        np.testing.assert_allclose(ours.forward_dynamics(q, qd, qdd), theirs.accel(q, qd, qdd),
                                   rtol=1e-9, atol=1e-9)


def test_jacobian_dot_equals_roboticstoolbox(pairs):
    for ours, theirs in pairs.values():
        q, qd = RNG.uniform(-math.pi, math.pi, (2, 20, ours.n))
        for k in range(20):
            np.testing.assert_allclose(ours.jacobian_dot(q[k], qd[k], "pose"),
                                       theirs.jacob0_dot(q[k], qd[k]) @ qd[k], rtol=0, atol=1e-12)


MODELS = {
    "planar-3": {"model": "planar", "links": [1.0, 0.7, 0.4], "masses": [2.0, 1.0, 0.5],
                 "com": [0.4, 0.3, 0.25], "inertias": [0.2, 0.05, 0.01], "gravity": [0.5, -9.81]},
    "puma560": {"model": "puma560"},
    "panda": {"model": "panda"},
    "dh-prismatic": {"model": "dh", "rows": [[0.3, 0.1, 1.2], [0.0, 0.4, -0.7], [0.2, 0.3, 0.4]],
                     "joints": "RPR", "convention": "modified", "base": {"xyz": [0.1, 0, 0.2], "rpy": [0.3, 0, 0]},
                     "dynamics": [{"m": 1.5, "r": [0.1, 0, 0.05], "I": [0.1, 0.08, 0.05, 0.01, 0, 0.02]},
                                  {"m": 1.0, "r": [0, 0.1, 0], "I": [0.02, 0.03, 0.04], "Jm": 1e-3, "G": 20},
                                  {"m": 0.5, "I": [0.01, 0.01, 0.01], "B": 1e-3, "Tc": 0.02}],
                     "gravity": [0.0, -1.0, -9.81]},
}


@pytest.fixture(scope="module", params=list(MODELS))
def arm(request):
    return model(MODELS[request.param])


def test_inertia_is_symmetric_positive_definite(arm):
    M = arm.inertia(RNG.uniform(-3, 3, (STATES, arm.n)))
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.linalg.eigvalsh(M).min() > 0


def test_mdot_minus_2c_is_skew_symmetric(arm):
    """Mdot (along qd, a fourth-order central difference) - 2 C(q, qd) is skew symmetric."""
    q, qd = RNG.uniform(-3, 3, (2, 20, arm.n))
    h = 1e-3
    Mdot = sum(w * arm.inertia(q + s * h * qd) for s, w in ((2, -1), (1, 8), (-1, -8), (-2, 1))) / (12 * h)
    N = Mdot - 2 * arm.coriolis(q, qd)
    assert np.abs(N + np.swapaxes(N, -1, -2)).max() < 1e-9 * max(1.0, np.abs(N).max())


def test_forward_dynamics_inverts_inverse_dynamics(arm):
    q, qd, qdd = RNG.uniform(-3, 3, (3, 5, 7, arm.n))                  # two batch axes
    tau = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, rtol=0, atol=1e-10)
    M, h = arm.inertia(q), arm.coriolis(q, qd) @ qd[..., None]
    np.testing.assert_allclose(tau, (M @ qdd[..., None] + h)[..., 0] + arm.gravity(q) + arm.friction(qd),
                               rtol=0, atol=1e-10 * np.abs(tau).max())


def test_batch_axes_give_each_state_its_own_value(arm):
    q, qd, qdd = RNG.uniform(-3, 3, (3, 2, 3, arm.n))
    for method, args in (("inertia", (q,)), ("coriolis", (q, qd)), ("gravity", (q,)),
                         ("inverse_dynamics", (q, qd, qdd)), ("forward_dynamics", (q, qd, qdd)),
                         ("jacobian_dot", (q, qd)), ("kinetic_energy", (q, qd)), ("potential_energy", (q,))):
        batched = getattr(arm, method)(*args)
        one = getattr(arm, method)(*(a[1, 2] for a in args))
        np.testing.assert_allclose(batched[1, 2], one, rtol=0, atol=1e-12 * max(1, np.abs(one).max()))


def test_gravity_is_the_gradient_of_the_potential_energy(arm):
    q = RNG.uniform(-3, 3, (10, arm.n))
    h = 1e-5
    gradient = np.stack([(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e)) / (2 * h)
                         for e in np.eye(arm.n)], axis=-1)
    np.testing.assert_allclose(arm.gravity(q), gradient, rtol=0, atol=1e-7)


FREE = {"planar-3": MODELS["planar-3"],
        "dh-prismatic": {**MODELS["dh-prismatic"], "dynamics": [
            {k: v for k, v in link.items() if k not in ("B", "Tc")} for link in MODELS["dh-prismatic"]["dynamics"]]}}


@pytest.mark.parametrize("name", list(FREE))
def test_a_free_arm_keeps_its_energy(name):
    """tau = 0, no friction: the total energy drifts by less than 1e-7 (rk45, rtol 1e-10)."""
    n = model(FREE[name]).n
    result = blocksim.load({
        "robots": {"arm": FREE[name]},
        "simulation": {"t_final": 3.0, "dt": 0.01, "solver": "rk45", "rtol": 1e-10, "atol": 1e-12},
        "blocks": {"zero": {"type": "Constant", "value": [0.0] * n},
                   "robot": {"type": "RobotDynamics", "robot": "arm", "q0": [0.6, -0.4, 0.3][:n],
                             "qdot0": [1.0, -2.0, 1.5][:n]}},
        "wires": ["zero -> robot"]}).run()
    arm = result.diagram.blocks["robot"].robot
    q, qd = result["robot.q"], result["robot.qdot"]
    energy = arm.kinetic_energy(q, qd) + arm.potential_energy(q)
    assert np.ptp(q, axis=0).min() > 0.1                               # it did move
    assert np.abs(energy - energy[0]).max() < 1e-7 * np.abs(arm.kinetic_energy(q, qd)).max()


def fused_values(method, arm, *args):
    """`method` of the fused mode on scalars, its lines run as plain Python."""
    e = Emitter(())
    names = [[f"a{k}_{i}" for i in range(arm.n)] for k in range(len(args))]
    out = getattr(arm, method)(e, *names)
    scope = {"math": math, "ok": True, "P": np.concatenate([np.zeros(0), *e.shared])}
    for given, values in zip(names, args):
        scope.update(zip(given, values))
    exec("\n".join(e.lines), scope)  # noqa: S102 (our generated code, as numba would run it)

    def value(name):
        return scope[name] if name in scope else float(name)
    return np.array([[value(a) for a in row] if isinstance(row, list) else value(row) for row in out])


def test_fused_forms_are_the_numpy_math(arm):
    for q, qd, qdd in RNG.uniform(-3, 3, (5, 3, arm.n)):
        for method, args, expected in (
                ("fused_inertia", (q,), arm.inertia(q)),
                ("fused_inverse_dynamics", (q, qd, qdd), arm.inverse_dynamics(q, qd, qdd)),
                ("fused_forward_dynamics", (q, qd, qdd), arm.forward_dynamics(q, qd, qdd)),
                ("fused_jacobian_dot", (q, qd), arm.jacobian_dot(q, qd))):
            np.testing.assert_allclose(fused_values(method, arm, *args), expected, rtol=0,
                                       atol=1e-12 * max(1, np.abs(expected).max()), err_msg=method)


def test_the_blocks_compute_the_models_math():
    arm = model(MODELS["puma560"])
    q, qd, qdd = RNG.uniform(-3, 3, (3, 4, 6))
    u = {"q": q, "qdot": qd, "qddot": qdd}
    cases = {"InverseDynamics": ("tau", arm.inverse_dynamics(q, qd, qdd)), "Gravity": ("tau", arm.gravity(q)),
             "Inertia": ("M", arm.inertia(q)), "Coriolis": ("out", (arm.coriolis(q, qd) @ qd[..., None])[..., 0]),
             "JacobianDot": ("out", arm.jacobian_dot(q, qd))}
    for name, (port, expected) in cases.items():
        block = CATALOGUE[name](arm)
        got = block.output(0.0, None, {p.name: u[p.name] for p in block.inputs})[port]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-11, err_msg=name)
        assert block.equation and block.label() != name
    plant = CATALOGUE["RobotDynamics"](arm, q0=q[0], qdot0=qd[0])
    x = plant.initial_state()
    np.testing.assert_array_equal(x, np.concatenate((q[0], qd[0])))
    np.testing.assert_allclose(plant.derivative(0.0, x, {"tau": qdd[0]}),
                               np.concatenate((qd[0], arm.forward_dynamics(q[0], qd[0], qdd[0]))), atol=1e-12)


PD = {
    "parameters": {"Kp": 60.0, "Kd": 15.0},
    "robots": {"arm": {"model": "planar", "links": [1.0, 0.8], "masses": [2.0, 1.2]}},
    "simulation": {"t_final": 1.0, "dt": 0.002, "solver": "rk4"},
    "blocks": {"target": {"type": "Constant", "value": [0.8, 0.6]},
               "error": {"type": "Sum", "signs": "+-"}, "kp": {"type": "Gain", "gain": "Kp"},
               "kd": {"type": "Gain", "gain": "Kd"}, "gravity": {"type": "Gravity", "robot": "arm"},
               "coriolis": {"type": "Coriolis", "robot": "arm"}, "inertia": {"type": "Inertia", "robot": "arm"},
               "torque": {"type": "Sum", "signs": "+-+"},
               "robot": {"type": "RobotDynamics", "robot": "arm", "q0": [-1.2, 0.3]}},
    "wires": ["target -> error.in1", "robot.q -> error.in2", "error -> kp", "robot.qdot -> kd",
              "kp -> torque.in1", "kd -> torque.in2", "robot.q -> gravity", "gravity -> torque.in3",
              "torque -> robot", "robot.q -> coriolis.q", "robot.qdot -> coriolis.qdot", "robot.q -> inertia"]}


def test_a_sweep_batches_the_robot_and_equals_single_runs():
    diagram = blocksim.load(PD)
    q0 = np.array([[-1.2, 0.3], [0.5, -0.5], [2.0, 1.0]])
    swept = diagram.run(set={"robot.q0": q0})
    assert type(swept.diagram.blocks["robot"]).__name__ == "RobotDynamics"   # batched, not looped
    for k in range(3):
        single = diagram.run(set={"robot.q0": q0[k]})
        for name in ("robot.q", "robot.qdot", "inertia.M", "coriolis.out"):
            np.testing.assert_allclose(swept[name][:, k], single[name], rtol=0, atol=1e-12, err_msg=name)


def test_the_fused_mode_runs_the_dynamics_blocks_as_numpy_does():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    diagram = blocksim.load(PD)
    plain, fused = diagram.run(), diagram.run(fused=True, set={"Kp": np.array([60.0, 30.0])})
    assert fused.fused
    for name in ("robot.q", "robot.qdot", "inertia.M", "coriolis.out", "gravity.tau"):
        np.testing.assert_allclose(fused[name][:, 0], plain[name], rtol=0, atol=1e-12, err_msg=name)


def test_friction_opposes_the_motion_as_rtb_sets_it():
    arm = model({"model": "dh", "rows": [[0, 1, 0]],
                 "dynamics": [{"m": 1.0, "Jm": 0.01, "G": -10, "B": 0.002, "Tc": [0.3, -0.5]}]})
    np.testing.assert_allclose(arm.friction(np.array([[2.0], [-2.0], [0.0]]))[:, 0],
                               [100 * 0.002 * 2 + 10 * 0.3, -100 * 0.002 * 2 - 10 * 0.5, 0.0])
    np.testing.assert_allclose(arm.inertia(np.zeros(1)), [[1.0 + 100 * 0.01]])   # m a² + G² Jm


def test_planar_defaults_are_rods_halfway_along_their_links():
    arm = model({"model": "planar", "links": [2.0], "masses": [3.0]})
    np.testing.assert_allclose(arm.inertia(np.zeros(1)), [[3.0 * 4 / 3]])   # m l²/3 about the end
    np.testing.assert_allclose(arm.gravity(np.zeros(1)), [3.0 * 9.81 * 1.0])
    np.testing.assert_allclose(arm.gravity(np.array([np.pi / 2])), [0.0], atol=1e-12)


def test_preset_dynamics_can_be_replaced_and_gravity_turned():
    puma = model({"model": "puma560", "gravity": [0, 0, 0]})
    np.testing.assert_array_equal(puma.gravity(puma.qn), np.zeros(6))
    light = model({"model": "puma560", "dynamics": [{"m": 1.0}] * 6})
    assert light.inertials.m.tolist() == [1.0] * 6 and light.inertials.Jm.tolist() == [0.0] * 6


def test_the_python_api_gives_the_model():
    puma = blocksim.robot("puma560")
    assert puma.inertia(puma.qz).shape == (6, 6) and puma.fkine(puma.qz).shape == (4, 4)
    assert replace(puma.inertials).m.shape == (6,)


ERRORS = [
    ({"model": "scara"}, "robot", "robot 'scara' has no dynamic parameters"),
    ({"model": "ur5"}, "robot",
     "robot 'ur5' has a singular inertia M(q) at q0: it cannot move under torques"),
    ({"model": "planar", "links": [1.0], "com": [0.5]}, "com", "com needs masses"),
    ({"model": "planar", "links": [1.0, 1.0], "masses": [1.0]}, "masses",
     "masses must be one value per link (2), got shape (1,)"),
    ({"model": "planar", "links": [1.0], "masses": [-1.0]}, "masses", "masses must be >= 0, got [-1.0]"),
    ({"model": "planar", "links": [1.0], "masses": [1.0], "gravity": [0, 0, -9.81]}, "gravity",
     "gravity must be [gx, gy], got shape (3,)"),
    ({"model": "dh", "rows": [[0, 1, 0]], "dynamics": [{"m": 1}, {"m": 2}]}, "dynamics",
     "dynamics must be a list of 1 entries, one per link"),
    ({"model": "dh", "rows": [[0, 1, 0]], "dynamics": [{"mass": 1}]}, "dynamics",
     "dynamics[0] has unknown key 'mass'"),
    ({"model": "dh", "rows": [[0, 1, 0]], "dynamics": [{"m": 1, "r": [0, 0]}]}, "dynamics",
     "dynamics[0].r must be [x, y, z], got shape (2,)"),
    ({"model": "dh", "rows": [[0, 1, 0]], "dynamics": [{"m": 1, "I": [1, 2]}]}, "dynamics",
     "dynamics[0].I must be [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], got [1.0, 2.0]"),
    ({"model": "dh", "rows": [[0, 1, 0]], "dynamics": [{"m": 1, "I": [1, 1, 1, 5, 0, 0]}]}, "dynamics",
     "dynamics[0] must have m >= 0 and I symmetric positive semi-definite"),
    ({"model": "dh", "rows": [[0, 1, 0]], "gravity": [0, 0, -9.81]}, "gravity",
     "gravity needs dynamic parameters"),
]


@pytest.mark.parametrize("spec, param, message", ERRORS, ids=[error[2] for error in ERRORS])
def test_bad_dynamic_parameters_are_named(spec, param, message):
    with pytest.raises(ParameterError) as caught:
        robot = model(spec)
        CATALOGUE["RobotDynamics"](robot)
    assert (caught.value.param, caught.value.message) == (param, message)
