"""Four variants of a sweep through the fused stage at once, for glibc's vector sin and cos.

A robot's stage spends most of its time in sin and cos, and numba calls libm for one value at
a time. glibc's vector math library (libmvec) has AVX2 forms that take four at once, about 4x
faster (benchmarks/run.py measures the sweep). `widen` rewrites a function of the stage's
straight-line code (blocksim.backends.emit) for the four variants j .. j+3: each made-up name
and j get the lane's suffix, and a line that is one sin or cos becomes one call of `sin4` or
`cos4` for the four lanes. A lane past the last variant repeats the last one: the same values
into the same places, so the last group of a sweep needs no code of its own.

Only where it is sure to work: x86-64 Linux whose processor has AVX2, with libmvec loaded.
The vector forms are within 4 units in the last place of libm's (glibc's documentation), so a
variant of a sweep agrees with its single run to 1e-12, not to the bit.
"""

from __future__ import annotations

import contextlib
import functools
import platform
import re
import sys

WIDTH = 4                     # lanes: libmvec's AVX2 forms take four doubles
LIBRARY = "libmvec.so.1"
SYMBOLS = {"sin": "_ZGVdN4v_sin", "cos": "_ZGVdN4v_cos"}  # the vector ABI's names (AVX2, 4)
_NAME = re.compile(r"\b([vh]\d+|j)\b")  # what differs from lane to lane
_TRIG = re.compile(r"(\s*)(v\d+) = math\.(sin|cos)\((.*)\)$")


@functools.cache
def available() -> bool:
    """Whether this machine runs the vector forms: x86-64 Linux, AVX2, libmvec loadable."""
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return False
    try:
        import llvmlite.binding as llvm
        if not llvm.get_host_cpu_features().get("avx2", False):
            return False
        llvm.load_library_permanently(LIBRARY)
    except (ImportError, RuntimeError):
        return False
    return True


def pays(lines: list[str]) -> bool:
    """Whether a stage of these lines gains by lanes (it has a sin or cos) and can have them
    (it branches on no lane's value)."""
    return available() and any(_TRIG.match(line) for line in lines) and not any(
        line.strip().startswith("if ") and _NAME.search(line) for line in lines)


def widen(lines: list[str], bound: str) -> list[str]:
    """The lines of a function's body for the lanes j .. j+WIDTH-1 (j + k at most `bound`,
    the last variant); their branches are on no lane's value (`pays`). A line that reads no
    lane's value (a parameter shared by all, a table of time) is written once."""
    out = [f"    j_{k} = min(j + {k}, {bound})" for k in range(WIDTH)]
    shared: set[str] = set()  # names whose value is the same in every lane

    def lane(code: str, k: int) -> str:
        return _NAME.sub(lambda m: m[1] if m[1] in shared else f"{m[1]}_{k}", code)

    for line in lines:
        trig = _TRIG.match(line)
        target, _, value = line.strip().partition(" = ")
        named = bool(value) and bool(_NAME.fullmatch(target)) and target != "j"
        if not any(m[1] not in shared for m in _NAME.finditer(value if named else line)):
            out.append(line)
            if named:
                shared.add(target)
        elif trig and _balanced(trig[4]):
            indent, name, function, argument = trig.groups()
            names = ", ".join(lane(name, k) for k in range(WIDTH))
            values = ", ".join(lane(argument, k) for k in range(WIDTH))
            out.append(f"{indent}{names} = {function}4({values})")
        else:
            out += [lane(line, k) for k in range(WIDTH)]
    return out


@contextlib.contextmanager
def vectorizing(wide: bool):
    """numba's SLP vectorizer on (it is off by default) while a module of four lanes
    compiles: it does the lanes' arithmetic as one vector's, 1.2x faster (measured on the
    1000-gain sweep); the setting is numba's global, put back after."""
    if not wide:
        yield
        return
    from numba.core import config
    was, config.SLP_VECTORIZE = config.SLP_VECTORIZE, 1
    try:
        yield
    finally:
        config.SLP_VECTORIZE = was


def _balanced(code: str) -> bool:
    """Whether `code` is one expression as to parentheses (math.sin(a) * math.cos(b) is not)."""
    depth = 0
    for c in code:
        depth += (c == "(") - (c == ")")
        if depth < 0:
            return False
    return depth == 0


def _vector(symbol: str):
    """A numba intrinsic: four float64s through libmvec's `symbol`, as a tuple of four."""
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def call(typingctx, a, b, c, d):  # WIDTH values
        def codegen(context, builder, signature, args):
            function = cgutils.get_or_insert_function(builder.module, vector_call_type(), symbol)
            return context.make_tuple(builder, signature.return_type,
                                      packed_call(builder, function, args))
        return types.UniTuple(types.float64, WIDTH)(*[types.float64] * WIDTH), codegen
    return call


def vector_call_type():
    """The LLVM type of libmvec's forms: WIDTH doubles in, WIDTH out."""
    from llvmlite import ir
    vector = ir.VectorType(ir.DoubleType(), WIDTH)
    return ir.FunctionType(vector, [vector])


def packed_call(builder, function, values) -> list:
    """`function` (a libmvec form) of the WIDTH double `values`, packed into one vector for
    the call (LLVM IR at `builder`, numba's or the native compiler's); its lanes."""
    from llvmlite import ir
    packed = ir.Constant(function.function_type.args[0], ir.Undefined)
    for lane, value in enumerate(values):
        packed = builder.insert_element(packed, value, ir.IntType(32)(lane))
    result = builder.call(function, [packed])
    return [builder.extract_element(result, ir.IntType(32)(lane)) for lane in range(WIDTH)]


def __getattr__(name: str):
    """sin4 and cos4, made at their first use (the generated modules import them; numba's
    cached machine code calls libmvec, so it is loaded first)."""
    function = {"sin4": "sin", "cos4": "cos"}.get(name)
    if function is None or not available():
        raise AttributeError(name)
    globals()[name] = made = _vector(SYMBOLS[function])
    return made
