"""URDF files: the serial chain between two links, read with the standard library's parser.

A URDF file is untrusted input. xml.etree resolves no external entities, but it expands the
internal ones (the "billion laughs"), so a file that declares a DOCTYPE or an ENTITY is
refused unread, as is one of more than MAX_BYTES.

`read(path, base, tip)` walks the joints from link `base` to link `tip`: revolute (and
continuous) and prismatic joints become the chain's joints, with their origins, axes and
limits; a fixed joint's origin joins the next joint's (or the tool, after the last); each
link's <inertial> joins the moving link it is fixed to (masses, centres of mass and
inertias combined by the parallel axis theorem). Links before the first moving joint do not
move and add nothing; links off the path are not read. A joint's <dynamics damping
friction> is its viscous and Coulomb friction (roboticstoolbox-python's B and Tc, G = 1).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .dynamics import Inertials, merged
from .rotations import transform

MAX_BYTES = 1 << 20
JOINTS = {"revolute": "R", "continuous": "R", "prismatic": "P", "fixed": ""}
_DECLARATION = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


@dataclass(frozen=True)
class Description:
    """The chain from `base` to `tip`: as blocksim.robotics.serial.Chain takes it."""

    name: str
    joints: str
    origins: np.ndarray          # (n, 4, 4)
    axes: np.ndarray             # (n, 3), unit
    tool: np.ndarray             # (4, 4): the fixed joints after the last moving one
    qlim: np.ndarray | None      # (n, 2), None when a joint is continuous
    inertials: Inertials | None  # None when no link on the chain has an <inertial>


def read(path, base: str, tip: str) -> Description:
    """The chain of the URDF file `path` from link `base` to link `tip`; ParameterError (naming
    the key `file`, `base` or `tip`) when it cannot be read."""
    root = _parse(Path(path))
    links = {}
    for link in root.iter("link"):
        name = link.get("name")
        if name in links:
            raise ParameterError("file", f"{Path(path).name}: link '{name}' is defined twice")
        links[name] = link
    for key, name in (("base", base), ("tip", tip)):
        if name not in links:
            raise ParameterError(key, f"{Path(path).name} has no link '{name}'",
                                 hint=f"its links: {', '.join(map(str, links))}")
    parents = {}
    for joint in root.iter("joint"):
        parents[_link(joint, "child")] = joint
    path_joints, link = [], tip
    while link != base:
        joint = parents.get(link)
        if joint is None or len(path_joints) > len(parents):
            raise ParameterError("tip", f"link '{tip}' is not below link '{base}' in "
                                        f"{Path(path).name}", hint="give base and tip in the "
                                        "order parent to child")
        path_joints.append(joint)
        link = _link(joint, "parent")
    return _chain(root.get("name") or Path(path).stem, path_joints[::-1], links)


def _parse(path: Path) -> ET.Element:
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise ParameterError("file", f"{path.name} has {size} bytes; a URDF file may have "
                                         f"at most {MAX_BYTES}")
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as error:
        raise ParameterError("file", f"cannot read URDF file '{path.name}': "
                                     f"{error.strerror or error}") from None
    except UnicodeDecodeError:
        raise ParameterError("file", f"{path.name} is not UTF-8 text") from None
    if _DECLARATION.search(text):
        raise ParameterError("file", f"{path.name} declares a DOCTYPE or ENTITY, which a URDF "
                                     "file has no need of", hint="remove the declaration")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise ParameterError("file", f"{path.name} is not well-formed XML (line "
                                     f"{error.position[0]})") from None
    if root.tag != "robot":
        raise ParameterError("file", f"{path.name} is not a URDF file: its root is "
                                     f"<{root.tag}>, not <robot>")
    return root


def _link(joint: ET.Element, role: str) -> str:
    element = joint.find(role)
    if element is None or element.get("link") is None:
        raise ParameterError("file", f"joint '{joint.get('name')}' has no <{role} link=...>")
    return element.get("link")


def _numbers(element, key: str, count: int, default: str, where: str) -> np.ndarray:
    text = default if element is None else element.get(key, default)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        values = np.zeros(0)
    if values.size != count or not np.all(np.isfinite(values)):
        raise ParameterError("file", f"{where}: {key}=\"{text}\" must be {count} finite numbers")
    return values


def _origin(element, where: str) -> np.ndarray:
    origin = None if element is None else element.find("origin")
    return transform(_numbers(origin, "xyz", 3, "0 0 0", where),
                     _numbers(origin, "rpy", 3, "0 0 0", where))


def _inertial(link: ET.Element):
    """(m, c, I about c) in the link's frame, or None without an <inertial>."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    where = f"link '{link.get('name')}'"
    m = float(_numbers(inertial.find("mass"), "value", 1, "0", where)[0])
    if m < 0:
        raise ParameterError("file", f"{where} has mass {m:g}; a mass is >= 0")
    xx, xy, xz, yy, yz, zz = (float(_numbers(inertial.find("inertia"), key, 1, "0", where)[0])
                              for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    least = float(np.linalg.eigvalsh(inertia)[0])
    if least < -1e-12 * max(1.0, float(np.abs(inertia).max())):
        raise ParameterError("file", f"{where} has an inertia that is not positive semi-definite "
                                     f"(its least eigenvalue is {least:.3g})",
                             hint="an inertia tensor has principal moments >= 0: check the "
                                  "signs of ixy, ixz, iyz")
    frame = _origin(inertial, where)
    R = frame[:3, :3]
    return m, frame[:3, 3], R @ inertia @ R.T


def _chain(name: str, joints: list, links: dict) -> Description:
    kinds, origins, axes, limits, friction, parts = "", [], [], [], [], []
    pending = np.eye(4)           # from the last moving link's frame to the current link's
    for joint in joints:
        where = f"joint '{joint.get('name')}'"
        kind = joint.get("type")
        if kind not in JOINTS:
            raise ParameterError("file", f"{where} is of type '{kind}'; the chain takes "
                                         "revolute, continuous, prismatic and fixed joints")
        if joint.find("mimic") is not None:
            raise ParameterError("file", f"{where} mimics another joint, which a chain of "
                                         "independent joints cannot do")
        pending = pending @ _origin(joint, where)
        if JOINTS[kind]:
            axis = _numbers(joint.find("axis"), "xyz", 3, "1 0 0", where)
            if not np.linalg.norm(axis) > 0:
                raise ParameterError("file", f"{where} has the zero axis")
            kinds += JOINTS[kind]
            origins.append(pending)
            axes.append(axis / np.linalg.norm(axis))
            limit = joint.find("limit")
            limits.append(None if kind == "continuous" else
                          [float(_numbers(limit, key, 1, "0", where)[0]) for key in ("lower", "upper")])
            dynamics = joint.find("dynamics")
            friction.append([float(_numbers(dynamics, key, 1, "0", where)[0])
                             for key in ("damping", "friction")])
            parts.append([])
            pending = np.eye(4)
        inertial = _inertial(links[_link(joint, "child")]) if _link(joint, "child") in links else None
        if parts and inertial is not None:
            m, c, I = inertial
            parts[-1].append((m, pending[:3, :3] @ c + pending[:3, 3],
                              pending[:3, :3] @ I @ pending[:3, :3].T))
    if not kinds:
        raise ParameterError("tip", "no revolute or prismatic joint between base and tip")
    bodies = [merged(each) for each in parts]
    B, Tc = np.array(friction).T
    inertials = None if not any(parts) else Inertials.of(
        [m for m, _, _ in bodies], [r for _, r, _ in bodies], [I for _, _, I in bodies],
        B=B, Tc=np.stack((Tc, -Tc), axis=-1))
    qlim = None if any(limit is None for limit in limits) else np.array(limits)
    return Description(name, kinds, np.array(origins), np.array(axes), pending, qlim, inertials)
