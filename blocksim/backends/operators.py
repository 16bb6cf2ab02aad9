"""Python's arithmetic on LLVM values, for blocksim.backends.lowering: +, -, *, /, //, %, &, |,
^ and the comparisons, where Python's differ from C's and LLVM's: floor division and modulo
as CPython computes them (numba too), an int divided by 0 giving 0 and a float floor-divided
by 0 giving x / 0 (numba's error model "numpy"; LLVM's is undefined), != true for NaN; and
the calls of Python's builtins and math's functions (`builtin`).
"""

from __future__ import annotations

import ast
import math

from llvmlite import ir

from .subset import B1, F8, I8, INTRINSICS, LIBM, SIGNS, Unsupported

DOUBLE, INT, BIT = ir.DoubleType(), ir.IntType(64), ir.IntType(1)


def arithmetic(b: ir.IRBuilder, intrinsic, op, x, y, type_: str):
    """x op y, both of `type_` (F8, or I8 for ints and bools); `intrinsic(name, *values)`
    calls LLVM's llvm.<name>.f64."""
    if type_ == F8:
        simple = {ast.Add: b.fadd, ast.Sub: b.fsub, ast.Mult: b.fmul, ast.Div: b.fdiv}.get(type(op))
        if simple:
            return simple(x, y)
        if isinstance(op, (ast.FloorDiv, ast.Mod)):
            return float_divmod(b, intrinsic, x, y)[isinstance(op, ast.Mod)]
        raise Unsupported(f"the operator {type(op).__name__} on floats")
    simple = {ast.Add: b.add, ast.Sub: b.sub, ast.Mult: b.mul, ast.BitAnd: b.and_,
              ast.BitOr: b.or_, ast.BitXor: b.xor}.get(type(op))
    if simple:
        return simple(x, y)
    if isinstance(op, (ast.FloorDiv, ast.Mod)):
        return int_divmod(b, x, y)[isinstance(op, ast.Mod)]
    raise Unsupported(f"the operator {type(op).__name__} on ints")


def float_divmod(b: ir.IRBuilder, intrinsic, x, y):
    """x // y and x % y of floats, as CPython's float_divmod computes them; where y is 0
    (CPython raises), x / y and NaN, as numpy's divmod and numba's error model "numpy"."""
    zero, one = ir.Constant(DOUBLE, 0.0), ir.Constant(DOUBLE, 1.0)
    mod = b.frem(x, y)
    div = b.fdiv(b.fsub(x, mod), y)
    nonzero = b.fcmp_unordered("!=", mod, zero)
    fix = b.and_(nonzero, b.icmp_unsigned("!=", b.fcmp_ordered("<", y, zero),
                                          b.fcmp_ordered("<", mod, zero)))
    mod = b.select(fix, b.fadd(mod, y), b.select(nonzero, mod, intrinsic("copysign", zero, y)))
    div = b.select(fix, b.fsub(div, one), div)
    floor = intrinsic("floor", div)
    floor = b.select(b.fcmp_ordered(">", b.fsub(div, floor), ir.Constant(DOUBLE, 0.5)),
                     b.fadd(floor, one), floor)
    quotient = b.select(b.fcmp_unordered("!=", div, zero), floor,
                        intrinsic("copysign", zero, b.fdiv(x, y)))
    return b.select(b.fcmp_ordered("==", y, zero), b.fdiv(x, y), quotient), mod


def int_divmod(b: ir.IRBuilder, x, y):
    """x // y and x % y of ints, Python's (rounding to minus infinity), both 0 where y is 0;
    by -1 without the processor's trap (the least int64 // -1 wraps to itself)."""
    zero, one = ir.Constant(INT, 0), ir.Constant(INT, 1)
    nonzero = b.icmp_signed("!=", y, zero)
    minus = b.icmp_signed("==", y, ir.Constant(INT, -1))
    safe = b.select(b.or_(b.not_(nonzero), minus), one, y)
    q, r = b.sdiv(x, safe), b.srem(x, safe)
    q = b.select(minus, b.sub(zero, x), q)
    fix = b.and_(b.icmp_signed("!=", r, zero),
                 b.icmp_unsigned("!=", b.icmp_signed("<", r, zero), b.icmp_signed("<", safe, zero)))
    return (b.select(nonzero, b.select(fix, b.sub(q, one), q), zero),
            b.select(nonzero, b.select(fix, b.add(r, safe), r), zero))


def comparison(b: ir.IRBuilder, op, x, y, type_: str):
    """x op y, both of `type_`: signed for ints, ordered for floats but !=, true for NaN."""
    sign = SIGNS.get(type(op))
    if sign is None:
        raise Unsupported(f"the comparison {type(op).__name__}")
    if type_ != F8:
        return b.icmp_signed(sign, x, y)
    return b.fcmp_unordered(sign, x, y) if sign == "!=" else b.fcmp_ordered(sign, x, y)


def builtin(body, node, type_: str):
    """A call in the subset, `type_` its result's: Python's builtins and math's functions as
    CPython computes them (min and max keep the first unless a later one is past it: a NaN
    first stays), else a call of a function of the module (Body.user)."""
    name, args = ast.unparse(node.func), node.args
    short = name.removeprefix("math.")
    if name in ("min", "max"):
        values = [body.value(a, type_) for a in args]
        result = values[0]
        for value in values[1:]:  # Python's: the first unless a later one is past it
            sign = "<" if name == "min" else ">"
            past = (body.b.icmp_signed(sign, value, result) if type_ == I8 else
                    body.b.icmp_unsigned(sign, value, result) if type_ == B1 else
                    body.b.fcmp_ordered(sign, value, result))
            result = body.b.select(past, value, result)
        return result
    if name == "abs":
        value = body.value(args[0], type_)
        if type_ == F8:
            return body.intrinsic("fabs", value)
        return body.b.select(body.b.icmp_signed("<", value, ir.Constant(INT, 0)),
                             body.b.neg(value), value)
    if name in ("math.isfinite", "math.isnan", "math.isinf"):
        value, have = body.expression(args[0])
        if have != F8:
            return ir.Constant(BIT, short == "isfinite")
        size = body.intrinsic("fabs", value)
        infinity = ir.Constant(DOUBLE, math.inf)
        return (body.b.fcmp_ordered("<", size, infinity) if short == "isfinite" else
                body.b.fcmp_unordered("uno", value, value) if short == "isnan" else
                body.b.fcmp_ordered("==", size, infinity))
    if name in ("math.floor", "math.ceil"):
        return _whole(body, body.intrinsic(short, body.value(args[0], F8)))
    if name == "int":
        value, have = body.expression(args[0])
        return _whole(body, value) if have == F8 else body.cast(value, have, I8)
    if name in ("float", "bool"):
        return body.value(args[0], type_)
    if name == "len":
        return body.array(args[0]).shape[0]
    if name.startswith("math.") and short in INTRINSICS:
        return body.intrinsic(short, *(body.value(a, F8) for a in args))
    if name.startswith("math.") and short in LIBM:
        function = body.lowering.declare(short, DOUBLE, [DOUBLE] * LIBM[short])
        return body.b.call(function, [body.value(a, F8) for a in args])
    if name.endswith(".any") and not args:
        return body.any(body.array(node.func.value))
    if name in body.source.functions:
        return body.user(name, args)
    raise Unsupported(f"a call of {name}")


def _whole(body, value):
    """A float's int, toward zero: NaN 0 and beyond int64 its end (CPython raises for
    those; C's conversion would be undefined)."""
    convert = body.lowering.declare("llvm.fptosi.sat.i64.f64", INT, [DOUBLE])
    return body.b.call(convert, [value])
