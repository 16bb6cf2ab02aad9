"""Python's arithmetic on LLVM values, for blocksim.backends.lowering: +, -, *, /, //, %,
&, |, ^ and the comparisons, where Python's differ from C's and LLVM's: floor division and
modulo as CPython computes them (numba too), an int divided by 0 giving 0 (numba's error
model "numpy"; LLVM's is undefined), != true for NaN.
"""

from __future__ import annotations

import ast

from llvmlite import ir

from .subset import F8, SIGNS, Unsupported

DOUBLE, INT = ir.DoubleType(), ir.IntType(64)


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
    """x // y and x % y of floats, as CPython's float_divmod computes them."""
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
    return (b.select(b.fcmp_unordered("!=", div, zero), floor,
                     intrinsic("copysign", zero, b.fdiv(x, y))), mod)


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
