"""The block contract (blocksim/framework/block.py): shapes passed in and never stored, rates
set on a copy, roles instead of type names."""

from pathlib import Path

import numpy as np
import pytest

import blocksim
from blocksim.errors import ParameterError
from blocksim.framework.block import ROLES, Signature, bound, wants_sig
from blocksim.library import CATALOGUE, Gain, Mux

DIAGRAMS = sorted((Path(__file__).resolve().parent.parent / "diagrams").rglob("*.yaml"))


def mixed_mux(**run):
    """Integrator [1, 2] and Integrator 3.0 into a Mux: a vector and a scalar joined."""
    return blocksim.load({
        "simulation": {"t_final": 0.5, "dt": 0.1},
        "blocks": {"a": {"type": "Integrator", "x0": [1, 2]}, "b": {"type": "Integrator", "x0": 3.0},
                   "m": {"type": "Mux", "n": 2}, "v": {"type": "Constant", "value": [0, 0]},
                   "s": {"type": "Constant", "value": 1.0}},
        "wires": ["v -> a", "s -> b", "a -> m.in1", "b -> m.in2"]}).run(**run)


def test_a_mux_of_a_vector_and_a_scalar_joins_them_in_the_numpy_loop():
    result = mixed_mux()
    np.testing.assert_allclose(result["m.out"][[0, -1]], [[1, 2, 3], [1, 2, 3.5]], atol=1e-15)


def test_a_mux_of_a_vector_and_a_scalar_joins_them_in_a_sweep():
    result = mixed_mux(set={"b.x0": np.array([3.0, 4.0])})
    assert result["m.out"].shape == (6, 2, 3)
    np.testing.assert_allclose(result["m.out"][-1], [[1, 2, 3.5], [1, 2, 4.5]], atol=1e-15)


def test_a_mux_of_a_vector_and_a_scalar_joins_them_fused():
    pytest.importorskip("llvmlite")  # the fused engine: the native compiler, numba or not
    result = mixed_mux(fused=True)
    assert result.fused
    np.testing.assert_allclose(result["m.out"][[0, -1]], [[1, 2, 3], [1, 2, 3.5]], atol=1e-15)


@pytest.mark.parametrize("path", DIAGRAMS, ids=lambda p: p.stem)
def test_shapes_store_nothing_on_a_block(path):
    """Rule 3: asking a block its shapes again leaves every attribute as it was."""
    diagram = blocksim.load(path)
    for name, block in diagram.blocks.items():
        before = {key: id(value) for key, value in vars(block).items()}
        block.shapes(diagram.signatures[name].inputs)
        assert {key: id(value) for key, value in vars(block).items()} == before, name


def test_one_block_serves_two_signatures():
    """A Mux of (scalar, vector) and of (vector, scalar): the Signature passed in decides."""
    mux = Mux(2)
    first = Signature({"in1": (), "in2": (2,)}, {"out": (3,)})
    second = Signature({"in1": (2,), "in2": ()}, {"out": (3,)})
    scalar, vector = np.array([7.0, 8.0]), np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(bound(mux.output, first)(0.0, None, {"in1": scalar, "in2": vector})["out"],
                                  [[7, 1, 2], [8, 3, 4]])
    np.testing.assert_array_equal(bound(mux.output, second)(0.0, None, {"in1": vector, "in2": scalar})["out"],
                                  [[1, 2, 7], [3, 4, 8]])


def test_methods_that_need_shapes_ask_for_them_by_keyword():
    assert wants_sig(Mux(2).output) and wants_sig(Gain(2.0).fused) and wants_sig(Gain(2.0).batched)
    assert not wants_sig(Gain(2.0).output)
    gain = Gain(2.0)
    assert bound(gain.output, Signature({"in": ()}, {"out": ()})) == gain.output


def test_with_rate_gives_a_copy_and_leaves_the_block_continuous():
    gain = Gain(2.0)
    held = gain.with_rate(0.01, 0.005)
    assert (held.sample_time, held.offset) == (0.01, 0.005)
    assert (gain.sample_time, gain.offset) == (None, 0.0) and held is not gain


@pytest.mark.parametrize("sample_time, offset, message", [
    (0, 0, "sample_time must be a number > 0, not 0"),
    (-0.1, 0, "sample_time must be a number > 0, not -0.1"),
    (float("inf"), 0, "sample_time must be a number > 0, not inf"),
    ([0.1, 0.2], 0, "sample_time must be a number > 0, not [0.1, 0.2]"),
    (0.1, -0.01, "offset must be a number >= 0, not -0.01"),
    (0.1, 0.1, "offset must be less than sample_time (0.1 >= 0.1)"),
])
def test_with_rate_refuses_what_is_not_a_rate(sample_time, offset, message):
    with pytest.raises(ParameterError) as caught:
        Gain(2.0).with_rate(sample_time, offset)
    assert caught.value.message == message


def test_every_declared_role_is_a_known_one():
    unknown = {(name, role) for name, cls in CATALOGUE.items() for role in cls.roles
               if role not in ROLES}
    assert unknown == set()


def test_no_module_asks_for_a_type_name():
    """Rule 13: analysis and pictures ask roles; a type name appears only in messages."""
    package = Path(blocksim.__file__).parent
    asked = [f"{path.relative_to(package)}:{n}" for path in package.rglob("*.py")
             for n, line in enumerate(path.read_text().splitlines(), 1)
             if "type_name ==" in line or "type_name !=" in line or "type_name in" in line]
    assert asked == []
