"""Memoryless math blocks: Sum, Gain, Saturation, Mux, Demux."""

from __future__ import annotations

import copy

import numpy as np

from ..backends.emit import matvec, reshaped
from ..errors import ParameterError, ShapeError
from ..framework.block import Block, Event, Param, Port, numbered_ports


def _same_shape(inputs: dict[str, tuple], block: str) -> tuple:
    """The one shape all inputs share, or a ShapeError naming the first that differs."""
    names = list(inputs)
    first = inputs[names[0]]
    for name in names[1:]:
        if inputs[name] != first:
            raise ShapeError(name, f"{block} inputs must have one shape: '{names[0]}' is {first}, "
                                   f"'{name}' is {inputs[name]}")
    return first


class Sum(Block):
    """out = ±in1 ± in2 ± ... ± inN, one sign per input.

    Ports: in1 ... inN (N = len(signs)) -> out, all of one shape.
    """

    roles = frozenset({"sum", "keeps_space"})

    params = (Param("signs", "one '+' or '-' per input, e.g. \"+-\"", "++", kind="text"),)
    equation = "out = s1*in1 + s2*in2 + ... (s = signs)"

    def __init__(self, signs: str = "++"):
        if not signs or set(signs) - {"+", "-"}:
            raise ParameterError("signs", f"signs must be a string of '+' and '-', not {signs!r}",
                                 hint='e.g. signs: "+-" for in1 - in2')
        self.signs = signs
        self.inputs = numbered_ports("in", len(signs))
        self.outputs = (Port("out"),)
        self._terms = tuple((port.name, sign == "+") for port, sign in zip(self.inputs, signs))

    def shapes(self, inputs):
        return {"out": _same_shape(inputs, "Sum")}

    def output(self, t, x, u):
        (first, positive), *rest = self._terms
        total = u[first] if positive else -u[first]
        for name, positive in rest:
            total = total + u[name] if positive else total - u[name]
        return {"out": total}

    def fused(self, e, x, u):
        (first, plus), *rest = self._terms
        out = []
        for i, value in enumerate(u[first]):
            total = value if plus else f"-{value}"
            for name, positive in rest:
                total += f" {'+' if positive else '-'} {u[name][i]}"
            out.append(e.let(total))
        return {"out": out}

    def label(self):
        return "Σ"


class Gain(Block):
    """out = K in, K a scalar, a vector (the diagonal of K) or a matrix.

    Ports: in -> out.
    """

    roles = frozenset({"gain", "keeps_space"})

    params = (Param("gain", "scalar, vector (diagonal) or matrix"),)
    equation = "out = K @ in (K scalar, diagonal vector or matrix)"

    def __init__(self, gain):
        self.gain = np.asarray(gain, dtype=float)
        if self.gain.ndim > 2:
            raise ParameterError("gain", f"gain must be a scalar, a vector or a matrix, "
                                         f"not an array of shape {self.gain.shape}")
        self.is_matrix = self.gain.ndim == 2
        self.inputs = (Port("in"),)
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        shape = inputs["in"]
        if self.gain.ndim == 0:
            return {"out": shape}
        n = self.gain.shape[-1]
        if len(shape) != 1 or shape[0] != n:
            kind = "matrix" if self.is_matrix else "diagonal"
            raise ShapeError("in", f"a {kind} gain of shape {self.gain.shape} takes a vector of "
                                   f"{n}, got shape {shape}")
        return {"out": self.gain.shape[:1]}

    def output(self, t, x, u):
        if self.is_matrix:
            if self.gain.ndim > 2:  # a batch of matrices (a sweep)
                return {"out": (self.gain @ u["in"][..., None])[..., 0]}
            return {"out": u["in"] @ self.gain.T}
        return {"out": self.gain * u["in"]}

    def fused(self, e, x, u, sig):
        v = u["in"]
        if self.is_matrix:
            shape = self.gain.shape[-2:]
            return {"out": matvec(e, reshaped(e.param(self.gain, shape), shape), v)}
        gain = e.param(self.gain, () if self.gain.ndim == 0 else sig.inputs["in"])
        return {"out": [e.let(f"{gain[i % len(gain)]} * {value}") for i, value in enumerate(v)]}

    def batched(self, variants, batch, sig):
        """The gains stacked over the batch axes; scalar ones spread over the signal's shape
        (numpy multiplies arrays of one shape fastest)."""
        gains = np.stack([v.gain for v in variants]).reshape(batch + self.gain.shape)
        block = copy.copy(self)
        signal = sig.inputs["in"]
        block.gain = gains if self.gain.ndim else np.ascontiguousarray(np.broadcast_to(
            gains.reshape(batch + (1,) * len(signal)), batch + signal))
        return block

    def label(self):
        if self.gain.ndim == 0:
            return f"{float(self.gain):g}"
        return "K"


class Saturation(Block):
    """out = min(max(in, lower), upper), elementwise.

    Ports: in -> out.
    """

    roles = frozenset({"keeps_space"})

    params = (Param("lower", "lower bound (scalar or per component)", -np.inf),
              Param("upper", "upper bound (scalar or per component)", np.inf))
    equation = "out = clip(in, lower, upper)"

    def __init__(self, lower=-np.inf, upper=np.inf):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if np.any(self.lower > self.upper):
            raise ParameterError("lower", "lower must not exceed upper")
        self.inputs = (Port("in"),)
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        shape = inputs["in"]
        for name, bound in (("lower", self.lower), ("upper", self.upper)):
            if np.broadcast_shapes(bound.shape, shape) != shape:
                raise ShapeError("in", f"{name} of shape {bound.shape} does not fit an input of "
                                       f"shape {shape}")
        return {"out": shape}

    def output(self, t, x, u):
        return {"out": np.clip(u["in"], self.lower, self.upper)}

    def events(self, sig):
        """Reaching or leaving a bound: adaptive solvers end their step there (rule 15);
        fixed-step ones take the kink inside a step, as the fused engine does."""
        if np.all(np.isinf(self.lower)) and np.all(np.isinf(self.upper)):
            return ()
        size = int(np.prod(sig.inputs["in"]))
        return tuple(Event(kind, "either", fixed_step=False)
                     for kind in ("lower", "upper") for _ in range(size))

    def guards(self, t, x, u, sig):
        shape = sig.inputs["in"]
        batch = np.shape(u["in"])[:np.ndim(u["in"]) - len(shape)]
        flat = np.reshape(u["in"], batch + (-1,))
        bounds = (np.reshape(b, np.shape(b)[:-len(shape) or None] + (-1,))
                  if np.ndim(b) > len(shape) else np.broadcast_to(b, shape).reshape(-1)
                  for b in (self.lower, self.upper))  # batched: (*batch, *shape)
        return np.concatenate(np.broadcast_arrays(*(flat - b for b in bounds)), axis=-1)

    def fused(self, e, x, u, sig):
        shape = sig.inputs["in"]
        lower, upper = (e.param(b if b.shape == e.batch + shape else np.broadcast_to(b, shape),
                                shape) for b in (self.lower, self.upper))
        return {"out": [e.let(f"min(max({v}, {lo}), {hi})")
                        for v, lo, hi in zip(u["in"], lower, upper)]}

    def batched(self, variants, batch, sig):
        """The bounds stacked over the batch axes, each spread over the signal's shape."""
        shape = sig.inputs["in"]
        block = copy.copy(self)
        block.lower, block.upper = (
            np.stack([np.broadcast_to(getattr(v, name), shape) for v in variants])
            .reshape(batch + shape) for name in ("lower", "upper"))
        return block

    def label(self):
        return "sat"


class Mux(Block):
    """out = [in1, in2, ..., inN]: scalars and vectors concatenated into one vector.

    Ports: in1 ... inN -> out.
    """

    params = (Param("n", "number of inputs", 2),)
    equation = "out = concatenate(in1, ..., inN)"

    def __init__(self, n=2):
        count = int(n)
        if count != n or count < 1:
            raise ParameterError("n", f"n must be a whole number >= 1, not {float(n):g}")
        self.inputs = numbered_ports("in", count)
        self.outputs = (Port("out"),)

    def shapes(self, inputs):
        sizes = []
        for name, shape in inputs.items():
            if len(shape) > 1:
                raise ShapeError(name, f"Mux takes scalars and vectors, got shape {shape}")
            sizes.append(shape[0] if shape else 1)
        return {"out": (sum(sizes),)}

    def output(self, t, x, u, sig):
        """The inputs' batch axes broadcast (not their own axis), then joined."""
        parts = [u[p.name] if sig.inputs[p.name] else u[p.name][..., None] for p in self.inputs]
        batch = np.broadcast_shapes(*(np.shape(part)[:-1] for part in parts))
        return {"out": np.concatenate([np.broadcast_to(part, batch + np.shape(part)[-1:])
                                       for part in parts], axis=-1)}

    def fused(self, e, x, u):
        return {"out": [value for p in self.inputs for value in u[p.name]]}


class Demux(Block):
    """[out1, ..., outN] = in split into consecutive pieces of the given sizes.

    Ports: in -> out1 ... outN.
    """

    params = (Param("sizes", "length of each output, e.g. [2, 1]"),)
    equation = "out_k = in[offset_k : offset_k + sizes_k]"

    def __init__(self, sizes):
        sizes = np.atleast_1d(np.asarray(sizes, dtype=float))
        if sizes.ndim != 1 or np.any(sizes < 1) or np.any(sizes != np.round(sizes)):
            raise ParameterError("sizes", "sizes must be a list of whole numbers >= 1")
        self.sizes = tuple(int(s) for s in sizes)
        self.inputs = (Port("in"),)
        self.outputs = numbered_ports("out", len(self.sizes))
        ends = np.cumsum(self.sizes)
        self._slices = tuple((p.name, slice(int(e - s), int(e)))
                             for p, s, e in zip(self.outputs, self.sizes, ends))

    def shapes(self, inputs):
        shape = inputs["in"]
        if shape != (sum(self.sizes),):
            raise ShapeError("in", f"Demux with sizes {list(self.sizes)} takes a vector of "
                                   f"{sum(self.sizes)}, got shape {shape}")
        return {p.name: (s,) for p, s in zip(self.outputs, self.sizes)}

    def output(self, t, x, u):
        signal = u["in"]
        return {name: signal[..., piece] for name, piece in self._slices}

    def fused(self, e, x, u):
        return {name: u["in"][piece] for name, piece in self._slices}
