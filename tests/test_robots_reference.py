"""The presets against roboticstoolbox-python's models of the same robots (skipped without it).

Install: pip install roboticstoolbox-python (1.5.0 works with numpy 2.4, scipy 1.17).
"""

from __future__ import annotations

import numpy as np
import pytest

from blocksim.robotics.entries import make_robot

rtb = pytest.importorskip("roboticstoolbox")

REFERENCE = {"puma560": "Puma560", "stanford": "Stanford", "scara": "Cobra600", "ur5": "UR5",
             "panda": "Panda"}


def models(name):
    """(our preset, rtb's model) of one robot."""
    ours = make_robot({"model": name}, lambda value: np.asarray(value, dtype=float))
    return ours, getattr(rtb.models.DH, REFERENCE[name])()


@pytest.mark.parametrize("name", REFERENCE)
def test_table_base_and_tool_equal_rtb(name):
    ours, theirs = models(name)
    links = theirs.links
    assert ours.n == theirs.n
    assert ours.convention == ("modified" if theirs.mdh else "standard")
    assert ours.joint_types == "".join("P" if link.isprismatic else "R" for link in links)
    np.testing.assert_allclose(ours.d, [link.d for link in links], atol=1e-15)
    np.testing.assert_allclose(ours.a, [link.a for link in links], atol=1e-15)
    np.testing.assert_allclose(ours.alpha, [link.alpha for link in links], atol=1e-15)
    np.testing.assert_allclose(ours.theta, [link.theta for link in links], atol=1e-15)
    np.testing.assert_allclose(ours.offsets, [link.offset for link in links], atol=1e-15)
    np.testing.assert_allclose(ours.base, theirs.base.A, atol=1e-15)
    np.testing.assert_allclose(ours.tool, theirs.tool.A, atol=1e-15)
    for key, q in ours.configurations.items():
        np.testing.assert_allclose(q, theirs.configs[key], atol=1e-15, err_msg=key)
    if name != "ur5":  # rtb gives the UR5 no limits (its qlim shows +-pi); ours are the data sheet's +-2 pi
        np.testing.assert_allclose(ours.qlim, theirs.qlim.T, atol=1e-15)


@pytest.mark.parametrize("name", REFERENCE)
def test_fkine_and_jacobian_equal_rtb(name):
    ours, theirs = models(name)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-np.pi, np.pi, (50, ours.n)):
        np.testing.assert_allclose(ours.fkine(q), theirs.fkine(q).A, atol=1e-12)
        np.testing.assert_allclose(ours.geometric_jacobian(q), theirs.jacob0(q), atol=1e-12)
        np.testing.assert_allclose(ours.jacobian(q, "pose"), theirs.jacob0(q), atol=1e-12)
