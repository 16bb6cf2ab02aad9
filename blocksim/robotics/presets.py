"""The preset robots: published DH tables, each the same as roboticstoolbox-python's
`models.DH` class of that robot, with the published dynamics of puma560, ur5 and panda."""

from __future__ import annotations

import numpy as np

from .dynamics import Inertials
from .rotations import transform
from .serial import DH

__all__ = ["PRESETS", "preset", "tensor"]

DEG = np.pi / 180
INCH = 0.0254


def tensor(values) -> np.ndarray:
    """The 3x3 inertia of [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] (roboticstoolbox-python's order),
    of [Ixx, Iyy, Izz] (principal axes), or of the matrix itself."""
    values = np.asarray(values, dtype=float)
    if values.shape == (3, 3):
        return values
    xx, yy, zz, xy, yz, xz = values if values.size == 6 else (*values, 0.0, 0.0, 0.0)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


PRESETS = {
    "puma560": dict(
        doc="Unimation Puma 560, standard DH: Corke, Robotics, Vision and Control (RVC), and "
            "roboticstoolbox-python models.DH.Puma560 (Paul's alpha signs, d3 = 150.05 mm).",
        rows=[[26.45 * INCH, 0, np.pi / 2], [0, 0.4318, 0], [0.15005, 0.0203, -np.pi / 2],
              [0.4318, 0, np.pi / 2], [0, 0, -np.pi / 2], [0, 0, 0]],
        joints="RRRRRR",
        qlim=np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266]]) * DEG,
        configurations={"qr": [0, np.pi / 2, -np.pi / 2, 0, 0, 0],     # ready: arm straight up
                        "qs": [0, 0, -np.pi / 2, 0, 0, 0],              # stretched out along x
                        "qn": [0, np.pi / 4, -np.pi, 0, np.pi / 4, 0]},  # nominal, non-singular
        inertials=Inertials.of(  # Corke and Armstrong-Helouvry, ICRA 1994 (motors, friction too)
            m=[0, 17.4, 4.8, 0.82, 0.34, 0.09],
            r=[[0, 0, 0], [-0.3638, 0.006, 0.2275], [-0.0203, -0.0141, 0.070], [0, 0.019, 0],
               [0, 0, 0], [0, 0, 0.032]],
            I=[np.diag(I) for I in ([0, 0.35, 0], [0.13, 0.524, 0.539], [0.066, 0.086, 0.0125],
                                    [1.8e-3, 1.3e-3, 1.8e-3], [0.3e-3, 0.4e-3, 0.3e-3],
                                    [0.15e-3, 0.15e-3, 0.04e-3])],
            Jm=[200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6],
            G=[-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686],
            B=[1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6],
            Tc=[[0.395, -0.435], [0.126, -0.071], [0.132, -0.105], [11.2e-3, -16.9e-3],
                [9.26e-3, -14.5e-3], [3.96e-3, -10.5e-3]])),
    "stanford": dict(
        doc="Stanford arm (Scheinman), standard DH, prismatic joint 3 at theta = -90 deg: "
            "Stanford AIM-177 fig. 2.3, as in roboticstoolbox-python models.DH.Stanford.",
        rows=[[0.412, 0, -np.pi / 2], [0.154, 0, np.pi / 2], [0, 0.0203, 0],
              [0, 0, -np.pi / 2], [0, 0, np.pi / 2], [0, 0, 0]],
        joints="RRPRRR", theta=[0, 0, -np.pi / 2, 0, 0, 0],
        qlim=np.array([[-170 * DEG, 170 * DEG], [-170 * DEG, 170 * DEG], [12 * INCH, 50 * INCH],
                       [-170 * DEG, 170 * DEG], [-90 * DEG, 90 * DEG], [-170 * DEG, 170 * DEG]]),
        configurations={"qr": [0, 0, 0, 0, 0, 0]}),
    "scara": dict(
        doc="Adept (Omron) Cobra 600 SCARA, standard DH, prismatic joint 3: "
            "roboticstoolbox-python models.DH.Cobra600.",
        rows=[[0.387, 0.325, 0], [0, 0.275, np.pi], [0, 0, 0], [0, 0, 0]],
        joints="RRPR",
        qlim=np.array([[-50 * DEG, 50 * DEG], [-88 * DEG, 88 * DEG], [0, 0.210], [-np.pi, np.pi]]),
        configurations={"qr": [0, 0, 0, 0]}),
    "ur5": dict(
        doc="Universal Robots UR5, standard DH: Universal Robots, 'Parameters for calculations "
            "of kinematics and dynamics', as in roboticstoolbox-python models.DH.UR5; qlim "
            "+-360 deg from the UR5 data sheet.",
        rows=[[0.089459, 0, np.pi / 2], [0, -0.42500, 0], [0, -0.39225, 0],
              [0.10915, 0, np.pi / 2], [0.09465, 0, -np.pi / 2], [0.0823, 0, 0]],
        joints="RRRRRR", qlim=np.tile([-2 * np.pi, 2 * np.pi], (6, 1)),
        configurations={"qr": [np.pi, 0, 0, 0, np.pi / 2, 0]},
        inertials=Inertials.of(  # the same page: masses and centres of mass (no inertias)
            m=[3.7, 8.393, 2.33, 1.219, 1.219, 0.1897],
            r=[[0, -0.02561, 0.00193], [0.2125, 0, 0.11336], [0.15, 0, 0.0265],
               [0, -0.0018, 0.01634], [0, -0.0018, 0.01634], [0, 0, -0.001159]])),
    "panda": dict(
        doc="Franka Emika Panda, modified DH: Franka control parameters documentation, as in "
            "roboticstoolbox-python models.DH.Panda: flange d7 = 0.107 m, tool = Tz(0.103) Rz(-pi/4).",
        rows=[[0.333, 0, 0], [0, 0, -np.pi / 2], [0.316, 0, np.pi / 2], [0, 0.0825, np.pi / 2],
              [0.384, -0.0825, -np.pi / 2], [0, 0, np.pi / 2], [0.107, 0.088, np.pi / 2]],
        joints="RRRRRRR", convention="modified",
        tool=transform(xyz=[0, 0, 0.103], rpy=[0, 0, -np.pi / 4]),
        qlim=np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                       [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]]),
        configurations={"qr": [0, -0.3, 0, -2.2, 0, 2.0, np.pi / 4]},
        inertials=Inertials.of(  # identified: Gaz, Cognetti et al., IEEE RA-L 4(4), 2019
            m=[4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522],
            r=[[3.875e-3, 2.081e-3, 0], [-3.141e-3, -2.872e-2, 3.495e-3],
               [2.7518e-2, 3.9252e-2, -6.6502e-2], [-5.317e-2, 1.04419e-1, 2.7454e-2],
               [-1.1953e-2, 4.1065e-2, -3.8437e-2], [6.0149e-2, -1.4117e-2, -1.0517e-2],
               [1.0517e-2, -4.252e-3, -4.5403e-2]],
            I=[tensor(I) for I in (  # Ixx, Iyy, Izz, Ixy, Iyz, Ixz
                [7.0337e-1, 7.0661e-1, 9.117e-3, -1.39e-4, 1.9169e-2, 6.772e-3],
                [7.962e-3, 2.811e-2, 2.5995e-2, -3.925e-3, 7.04e-4, 1.0254e-2],
                [3.7242e-2, 3.6155e-2, 1.083e-2, -4.761e-3, -1.2805e-2, -1.1396e-2],
                [2.5853e-2, 1.9552e-2, 2.8323e-2, 7.796e-3, 8.641e-3, -1.332e-3],
                [3.5549e-2, 2.9474e-2, 8.627e-3, -2.117e-3, 2.29e-4, -4.037e-3],
                [1.964e-3, 4.354e-3, 5.433e-3, 1.09e-4, 3.41e-4, -1.158e-3],
                [1.2516e-2, 1.0027e-2, 4.815e-3, -4.28e-4, -7.41e-4, -1.196e-3])])),
}


def preset(name: str, **overrides) -> DH:
    """The preset robot `name` of PRESETS, with `overrides` (base, tool, qlim, task, inertials)."""
    table = {key: value for key, value in PRESETS[name].items() if key != "doc"}
    configurations = {key: np.asarray(q, dtype=float) for key, q in table.pop("configurations").items()}
    return DH(name=name, configurations=configurations, **{**table, **overrides})
