"""URDF robots (blocksim.robotics.urdf): the two shipped files against the planar and DH
models of the same arms and against Pinocchio (skipped without it), fixed joints merged,
prismatic joints, and the files refused: entities, size, encoding, paths outside the folder."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

import blocksim
from blocksim.errors import ParameterError
from blocksim.robotics.entries import make_robot
from blocksim.robotics.urdf import MAX_BYTES

FOLDER = ROOT / "diagrams" / "dynamics"
PLANAR = {"model": "urdf", "file": "planar_2r.urdf", "base": "base_link", "tip": "tip",
          "gravity": [0, -9.81, 0]}
PUMA = {"model": "urdf", "file": "puma560.urdf", "base": "base_link", "tip": "flange"}
RNG = np.random.default_rng(21)


def model(spec, folder=FOLDER):
    return make_robot(spec, lambda value: np.asarray(value, dtype=float), folder)


def rigid_puma():
    """The puma560 preset without its motors and friction, which URDF cannot hold."""
    puma = blocksim.robot("puma560")
    puma.inertials = replace(puma.inertials, Jm=np.zeros(6), B=np.zeros(6), Tc=np.zeros((6, 2)))
    return puma


def same(ours, theirs, methods, rows=slice(None)):
    q, qd, qdd = RNG.uniform(-3, 3, (3, 100, ours.n))
    args = {"q": (q,), "qd": (q, qd), "qdd": (q, qd, qdd)}
    for method, kind in methods:
        a, b = getattr(ours, method)(*args[kind]), getattr(theirs, method)(*args[kind])
        np.testing.assert_allclose(a[..., rows] if method == "task_value" else a,
                                   b, rtol=0, atol=1e-10 * max(1, np.abs(b).max()), err_msg=method)


def test_the_planar_urdf_is_the_planar_model():
    ours = model(PLANAR)
    assert (ours.n, ours.joint_types, ours.qlim) == (2, "RR", None)       # continuous joints
    planar = blocksim.robot({"model": "planar", "links": [1.0, 0.8], "masses": [2.0, 1.2]})
    same(ours, planar, [("task_value", "q"), ("inertia", "q"), ("coriolis", "qd"), ("gravity", "q"),
                        ("inverse_dynamics", "qdd"), ("forward_dynamics", "qdd")], rows=slice(0, 2))
    q = RNG.uniform(-3, 3, (10, 2))
    np.testing.assert_allclose(ours.jacobian(q)[..., :2, :], planar.jacobian(q), atol=1e-12)


def test_the_six_joint_urdf_is_the_puma560():
    ours, puma = model(PUMA), rigid_puma()
    assert ours.name == "puma560" and ours.joint_types == "RRRRRR"
    np.testing.assert_allclose(ours.qlim, puma.qlim, atol=1e-15)
    same(ours, puma, [("fkine", "q"), ("geometric_jacobian", "q"), ("inertia", "q"),
                      ("coriolis", "qd"), ("gravity", "q"), ("inverse_dynamics", "qdd"),
                      ("forward_dynamics", "qdd"), ("jacobian_dot", "qd")])


@pytest.mark.parametrize("spec", [PLANAR, PUMA], ids=["planar_2r", "puma560"])
def test_the_shipped_urdf_files_agree_with_pinocchio(spec):
    """M (CRBA), rnea, g, C qd and C (Pinocchio's is Christoffel's too) at 100 random states."""
    pin = pytest.importorskip("pinocchio")
    ours = model(spec)
    reference = pin.buildModelFromUrdf(str(FOLDER / spec["file"]))
    reference.gravity.linear = np.array(spec.get("gravity", [0, 0, -9.81]), dtype=float)
    data = reference.createData()
    for q, qd, qdd in RNG.uniform(-3, 3, (100, 3, ours.n)):
        # a continuous joint is (cos q, sin q) to Pinocchio
        Q = q if reference.nq == ours.n else np.ravel(np.stack((np.cos(q), np.sin(q)), axis=-1))
        M = pin.crba(reference, data, Q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(reference, data, Q, qd)
        for ours_value, theirs in ((ours.inertia(q), M), (ours.coriolis(q, qd), C),
                                   (ours.coriolis(q, qd) @ qd, C @ qd),
                                   (ours.gravity(q), pin.computeGeneralizedGravity(reference, data, Q)),
                                   (ours.inverse_dynamics(q, qd, qdd), pin.rnea(reference, data, Q, qd, qdd))):
            np.testing.assert_allclose(ours_value, theirs, rtol=0, atol=1e-10)


ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="world"/>
  <link name="base"><inertial><mass value="5"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.5" rpy="0 0 0.3"/></joint>
  <link name="upper"><inertial><origin xyz="0.2 0 0" rpy="0.1 0.2 0.3"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="1.5707963267948966 0 0"/><axis xyz="0 1 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/><dynamics damping="0.1" friction="0.2"/></joint>
  <link name="sensor"><inertial><origin xyz="0 0.05 0"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="mount_sensor" type="fixed"><parent link="upper"/><child link="sensor"/><origin xyz="0.4 0 0" rpy="0 0.5 0"/></joint>
  <link name="slide"><inertial><mass value="1"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <joint name="extend" type="prismatic"><parent link="sensor"/><child link="slide"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="10" velocity="1"/></joint>
  <link name="hand"/>
  <joint name="wrist" type="fixed"><parent link="slide"/><child link="hand"/><origin xyz="0.05 0 0" rpy="0 0 0.2"/></joint>
  <link name="elsewhere"/>
  <joint name="branch" type="fixed"><parent link="base"/><child link="elsewhere"/></joint>
</robot>
"""


def write(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_fixed_joints_join_their_neighbours(tmp_path):
    """The mount moves nothing; the sensor's mass joins the upper arm; the wrist is the tool;
    the limits and the joint's damping and friction are read."""
    write(tmp_path, ARM)
    arm = model({"model": "urdf", "file": "arm.urdf", "base": "world", "tip": "hand"}, tmp_path)
    assert (arm.n, arm.joint_types) == (2, "RP")
    np.testing.assert_allclose(arm.qlim, [[-2, 2], [0, 0.3]])
    np.testing.assert_allclose(arm.inertials.m, [2.5, 1.0])
    np.testing.assert_allclose(arm.inertials.B, [0.1, 0.0])
    np.testing.assert_allclose(arm.inertials.Tc, [[0.2, -0.2], [0.0, 0.0]])
    # the same arm with the sensor a link of its own, fixed by a joint that never moves
    split = ARM.replace('type="fixed"><parent link="upper"', 'type="prismatic"><parent link="upper"').replace(
        'rpy="0 0.5 0"/></joint>', 'rpy="0 0.5 0"/><axis xyz="0 0 1"/><limit lower="0" upper="0" effort="1" '
                                   'velocity="1"/></joint>')
    write(tmp_path, split, "split.urdf")
    three = model({"model": "urdf", "file": "split.urdf", "base": "world", "tip": "hand"}, tmp_path)
    q, qd, qdd = RNG.uniform(-1, 1, (3, 2))
    lift = lambda v: np.array([v[0], 0.0, v[1]])  # noqa: E731 (the split joint held at 0)
    np.testing.assert_allclose(arm.fkine(q), three.fkine(lift(q)), atol=1e-14)
    np.testing.assert_allclose(arm.inertia(q), three.inertia(lift(q))[np.ix_([0, 2], [0, 2])], atol=1e-13)
    np.testing.assert_allclose(arm.gravity(q), three.gravity(lift(q))[[0, 2]], atol=1e-13)
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd),
                               three.inverse_dynamics(lift(q), lift(qd), lift(qdd))[[0, 2]], atol=1e-13)


def test_the_python_api_reads_a_urdf_file_anywhere(tmp_path):
    path = write(tmp_path, ARM)
    arm = blocksim.robot({"model": "urdf", "file": str(path), "base": "world", "tip": "hand"})
    assert arm.n == 2 and arm.inertia(np.zeros(2)).shape == (2, 2)


def bad(tmp_path, text, **spec):
    if text is not None:
        write(tmp_path, text)
    with pytest.raises(ParameterError) as caught:
        model({"model": "urdf", "file": "arm.urdf", "base": "world", "tip": "hand", **spec}, tmp_path)
    return caught.value.param, caught.value.message


LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>
<robot name="&b;"/>
"""


@pytest.mark.parametrize("text, param, message", [
    (LAUGHS, "file", "arm.urdf declares a DOCTYPE or ENTITY, which a URDF file has no need of"),
    ("<robot><link", "file", "arm.urdf is not well-formed XML (line 1)"),
    ("<sdf/>", "file", "arm.urdf is not a URDF file: its root is <sdf>, not <robot>"),
    (ARM.replace('name="hand"/>', 'name="palm"/>'), "tip", "arm.urdf has no link 'hand'"),
    (ARM.replace('type="prismatic"', 'type="floating"'), "file",
     "joint 'extend' is of type 'floating'; the chain takes revolute, continuous, prismatic and fixed joints"),
    (ARM.replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>'), "file", "joint 'extend' has the zero axis"),
    (ARM.replace('<axis xyz="1 0 0"/>', '<axis xyz="1 0"/>'), "file",
     'joint \'extend\': xyz="1 0" must be 3 finite numbers'),
    (ARM.replace('<mass value="2"/>', '<mass value="-2"/>'), "file", "link 'upper' has mass -2; a mass is >= 0"),
    (ARM.replace('ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"',
                 'ixx="1" ixy="5" ixz="0" iyy="1" iyz="0" izz="1"', 1), "file",
     "link 'base' has an inertia that is not positive semi-definite (its least eigenvalue is -4)"),
])
def test_bad_urdf_files_are_refused(tmp_path, text, param, message):
    assert bad(tmp_path, text) == (param, message)


def test_the_tip_must_be_below_the_base(tmp_path):
    write(tmp_path, ARM)
    assert bad(tmp_path, None, base="hand", tip="world") == (
        "tip", "link 'world' is not below link 'hand' in arm.urdf")
    assert bad(tmp_path, None, base="world", tip="base") == (
        "tip", "no revolute or prismatic joint between base and tip")


def test_a_file_too_big_or_not_utf8_is_refused_unread(tmp_path):
    (tmp_path / "arm.urdf").write_bytes(b" " * (MAX_BYTES + 1))
    too_big = f"arm.urdf has {MAX_BYTES + 1} bytes; a URDF file may have at most {MAX_BYTES}"
    assert bad(tmp_path, None) == ("file", too_big)
    (tmp_path / "arm.urdf").write_bytes(b"<robot name='\xff'/>")
    assert bad(tmp_path, None) == ("file", "arm.urdf is not UTF-8 text")


def test_the_file_must_be_inside_the_diagrams_folder(tmp_path):
    inner = tmp_path / "diagram"
    inner.mkdir()
    write(tmp_path, ARM)
    for name in ("../arm.urdf", str(tmp_path / "arm.urdf")):
        assert bad(inner, None, file=name) == ("file", f"file '{name}' is outside the diagram's folder")
    (inner / "link.urdf").symlink_to(tmp_path / "arm.urdf")
    assert bad(inner, None, file="link.urdf")[1] == "file 'link.urdf' is outside the diagram's folder"
    with pytest.raises(ParameterError, match="read from its diagram's folder"):
        model({"model": "urdf", "file": "arm.urdf", "base": "world", "tip": "hand"}, None)
    missing = "cannot read URDF file 'missing.urdf': No such file or directory"
    assert bad(inner, None, file="missing.urdf") == ("file", missing)


def test_a_diagram_reads_its_urdf_next_to_it(tmp_path):
    """The file layer passes the diagram's folder: a urdf robot's file is read next to it."""
    write(tmp_path, ARM)
    path = tmp_path / "diagram.yaml"
    path.write_text("""
robots:
  arm: {model: urdf, file: arm.urdf, base: world, tip: hand}
simulation: {t_final: 0.1, dt: 0.01}
blocks:
  hold: {type: Gravity, robot: arm}
  robot: {type: RobotDynamics, robot: arm}
wires:
  - robot.q -> hold
  - hold -> robot
""", encoding="utf-8")
    result = blocksim.load(path).run()
    np.testing.assert_allclose(result["robot.q"][-1], 0.0, atol=1e-12)   # held still against gravity
    assert Path(result.diagram.file).parent == tmp_path
