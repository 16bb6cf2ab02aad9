"""Product: the inputs multiplied and divided elementwise, or as matrices."""

from __future__ import annotations

from ..backends.emit import matmul, reshaped
from ..errors import ParameterError, ShapeError
from ..framework.block import Block, Param, Port, numbered_ports


def _chained(left: tuple, right: tuple, name: str) -> tuple:
    """The shape of left @ right, numpy's rule for vectors and matrices; ShapeError naming the
    input `name` when the sizes do not chain."""
    inner = left[-1]
    if right[0] != inner:
        raise ShapeError(name, f"Product (matrix) cannot multiply shape {left} by {right} "
                               f"('{name}'): {inner} columns against {right[0]} rows",
                         hint="the columns of each factor must match the rows of the next")
    return left[:-1] + right[1:]


def _matmul(a, left: tuple, b, right: tuple):
    """a @ b over leading axes: a of its own shape `left`, b of `right` (1 or 2 axes each)."""
    out = (a[..., None, :] if len(left) == 1 else a) @ (b[..., :, None] if len(right) == 1 else b)
    if len(right) == 1:
        out = out[..., 0]
    if len(left) == 1:
        out = out[..., 0, :] if len(right) == 2 else out[..., 0]
    return out


class Product(Block):
    """out = in1 op in2 op ... elementwise, op '*' or '/' (one per input), or in1 @ in2 @ ...

    Ports: in1 ... inN (N = len(ops)) -> out. Elementwise, the inputs share one shape, or are
    scalars that scale the rest; a leading '/' takes 1/in1. With `matrix: true`, the inputs
    are matrices and vectors whose sizes chain, multiplied as numpy's @ does.
    """

    params = (Param("ops", "one '*' or '/' per input, e.g. \"**/\" for in1 * in2 / in3", "**",
                    kind="text"),
              Param("matrix", "true: the matrix product in1 @ in2 @ ... (ops all '*')", False,
                    kind="flag"))
    equation = "out = in1 op2 in2 op3 ... elementwise (op '*' or '/'), or in1 @ in2 @ ... (matrix)"

    def __init__(self, ops: str = "**", matrix: bool = False):
        if not ops or set(ops) - {"*", "/"}:
            raise ParameterError("ops", f"ops must be a string of '*' and '/', not {ops!r}",
                                 hint='e.g. ops: "*/" for in1 / in2')
        if matrix and "/" in ops:
            raise ParameterError("ops", f"a matrix product multiplies only: ops must be all '*', "
                                        f"not {ops!r}", hint="invert a matrix before it")
        self.ops, self.matrix = ops, bool(matrix)
        self.inputs = numbered_ports("in", len(ops))
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        names = [p.name for p in self.inputs]
        if self.matrix:
            for name in names:
                if len(inputs[name]) not in (1, 2):
                    raise ShapeError(name, f"Product (matrix) takes vectors and matrices, got "
                                           f"shape {inputs[name]} at '{name}'")
            shape = inputs[names[0]]
            for name in names[1:]:
                shape = _chained(shape, inputs[name], name)
            return {"out": shape}
        shaped = [(name, inputs[name]) for name in names if inputs[name]]
        for name, shape in shaped[1:]:
            if shape != shaped[0][1]:
                raise ShapeError(name, f"Product inputs must have one shape or be scalars: "
                                       f"'{shaped[0][0]}' is {shaped[0][1]}, '{name}' is {shape}")
        return {"out": shaped[0][1] if shaped else ()}

    def output(self, t, x, u, sig):
        if self.matrix:
            first, *rest = self.inputs
            total, shape = u[first.name], sig.inputs[first.name]
            for port in rest:
                right = sig.inputs[port.name]
                total, shape = _matmul(total, shape, u[port.name], right), shape[:-1] + right[1:]
            return {"out": total}
        spread = (...,) + (None,) * len(sig.outputs["out"])
        total = None
        for port, op in zip(self.inputs, self.ops):
            value = u[port.name] if sig.inputs[port.name] else u[port.name][spread]
            if total is None:
                total = value if op == "*" else 1.0 / value
            else:
                total = total * value if op == "*" else total / value
        return {"out": total}

    def fused(self, e, x, u, sig):
        if self.matrix:
            first, *rest = self.inputs
            total, shape = u[first.name], sig.inputs[first.name]
            for port in rest:
                right = sig.inputs[port.name]
                left = [total] if len(shape) == 1 else reshaped(total, shape)
                factor = [[v] for v in u[port.name]] if len(right) == 1 else reshaped(
                    u[port.name], right)
                total = [name for row in matmul(e, left, factor) for name in row]
                shape = shape[:-1] + right[1:]
            return {"out": total}
        out = []
        for i in range(max(len(u[p.name]) for p in self.inputs)):
            total = None
            for port, op in zip(self.inputs, self.ops):
                names = u[port.name]
                value = names[i if len(names) > 1 else 0]
                if op == "*":
                    total = value if total is None else e.let(f"{total} * {value}")
                else:
                    e.check(f"{value} == 0.0")  # numpy's inf, reported by the numpy loop
                    total = e.let(f"{total or 1.0} / ({value} if {value} != 0.0 else math.nan)")
            out.append(total)
        return {"out": out}

    def label(self):
        return "$\\times\\div$" if "/" in self.ops else "$\\times$"
