"""The generated module's Python (blocksim.backends.subset), translated to LLVM IR for
blocksim.backends.native.

Each function is lowered once for each set of argument types it is called with; every scalar
variable is a stack slot (LLVM's mem2reg makes registers of them), every array an element
pointer and its shape. Python's semantics hold where they differ from C's: its operators
(blocksim.backends.operators), and, or and a if c else b evaluated lazily, arrays made in a
function freed when replaced or at the return.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass

from llvmlite import ir

from . import lanes
from .operators import DOUBLE, INT, arithmetic, comparison
from .subset import (B1, CONSTANTS, DTYPES, F8, I8, INTRINSICS, LIBM, Array, Source, Typing,
                     Unsupported, typing)

BIT, BYTE = ir.IntType(1), ir.IntType(8)
SCALAR = {F8: DOUBLE, I8: INT, B1: BIT}
STORAGE = {F8: DOUBLE, I8: INT, B1: BYTE}  # numpy's bool is a byte


@dataclass
class Value:
    """An array as the code sees it: where its elements are, and its shape (i64 values)."""
    dtype: str
    data: ir.Value
    shape: list


class Lowering:
    """The LLVM functions of one module, each function lowered once per signature."""

    def __init__(self, source: Source, module: ir.Module):
        self.source, self.module, self.lowered, self.declared = source, module, {}, {}

    def function(self, name: str, signature: tuple) -> ir.Function:
        key = (name, signature)
        if key not in self.lowered:
            types = typing(self.source, name, signature)
            parameters = []
            for type_ in signature:
                parameters += ([STORAGE[type_.dtype].as_pointer()] + [INT] * type_.ndim
                               if isinstance(type_, Array) else [SCALAR[type_]])
            result = SCALAR[types.returns] if types.returns else ir.VoidType()
            function = ir.Function(self.module, ir.FunctionType(result, parameters),
                                   f"{name}_{len(self.lowered)}")
            function.linkage = "internal"
            self.lowered[key] = function
            Body(self, function, types, signature).lower()
        return self.lowered[key]

    def declare(self, name: str, result, arguments) -> ir.Function:
        """An external function (libm, libc, libmvec) or an LLVM intrinsic."""
        if name not in self.declared:
            self.declared[name] = ir.Function(self.module, ir.FunctionType(result, arguments),
                                              name)
        return self.declared[name]

    def constant(self, name: str) -> tuple:
        value = self.source.constants[name]
        key = ("constant", name)
        if key not in self.declared:
            storage = STORAGE[DTYPES[value.dtype]]
            flat = [ir.Constant(storage, int(v) if storage is not DOUBLE else float(v))
                    for v in value.ravel()]
            array = ir.ArrayType(storage, len(flat))
            variable = ir.GlobalVariable(self.module, array, f"{name}_constant")
            variable.global_constant, variable.linkage = True, "internal"
            variable.initializer = ir.Constant(array, flat)
            self.declared[key] = variable
        return self.declared[key], value


class Body:
    """One function's statements as LLVM IR: every scalar variable a stack slot (LLVM's
    mem2reg makes registers of them), every array an element pointer and its shape."""

    def __init__(self, lowering: Lowering, function: ir.Function, types: Typing,
                 signature: tuple):
        self.lowering, self.typing, self.function = lowering, types, function
        self.types = types.types
        self.source = lowering.source
        self.slots = ir.IRBuilder(function.append_basic_block("slots"))
        self.b = ir.IRBuilder(function.append_basic_block("body"))
        self.variables, self.arrays, self.owned, self.loops = {}, {}, {}, []
        parameters = iter(function.args)
        for argument, type_ in zip(types.function.args.args, signature):
            if isinstance(type_, Array):
                data = next(parameters)
                self.arrays[argument.arg] = Value(type_.dtype, data,
                                                  [next(parameters) for _ in range(type_.ndim)])
            else:
                self.b.store(self.cast(next(parameters), type_, self.types[argument.arg]),
                             self.slot(argument.arg))
        self.node = types.function

    def lower(self):
        self.block(self.node.body)
        if not self.b.block.is_terminated:
            if self.function.function_type.return_type != ir.VoidType():
                raise Unsupported(f"{self.node.name}() may end without a return")
            self.release()
            self.b.ret_void()
        self.slots.branch(self.function.blocks[1])

    # statements

    def block(self, body):
        for node in body:
            if self.b.block.is_terminated:
                return
            getattr(self, "_" + type(node).__name__)(node)

    def _Assign(self, node):
        target, value = node.targets[0], node.value
        if isinstance(target, ast.Name) and isinstance(self.types[target.id], Array):
            self.allocate(target.id, value)
        elif isinstance(target, ast.Name):
            self.b.store(self.value(value, self.types[target.id]), self.slot(target.id))
        elif isinstance(target, ast.Subscript):
            pointer, dtype = self.element(target)
            self.store(pointer, dtype, value)
        else:
            self.vector(target, value)

    def _AugAssign(self, node):
        target = node.target
        load = (ast.Name(target.id, ast.Load()) if isinstance(target, ast.Name) else
                ast.Subscript(target.value, target.slice, ast.Load()))
        self._Assign(ast.Assign([target], ast.BinOp(load, node.op, node.value)))

    def _For(self, node):
        call = node.iter
        if not (isinstance(call, ast.Call) and ast.unparse(call.func) == "range"
                and 1 <= len(call.args) <= 3 and not call.keywords):
            raise Unsupported(f"for over {ast.unparse(call)}")
        step = 1 if len(call.args) < 3 else _integer(call.args[2])
        start = self.value(call.args[0], I8) if len(call.args) > 1 else ir.Constant(INT, 0)
        stop = self.value(call.args[-1 if len(call.args) < 3 else 1], I8)
        counter = self.slots.alloca(INT)
        self.b.store(start, counter)
        test, body, latch, done = (self.function.append_basic_block(n)
                                   for n in ("test", "loop", "latch", "done"))
        self.b.branch(test)
        self.b.position_at_end(test)
        index = self.b.load(counter)
        going = self.b.icmp_signed("<" if step > 0 else ">", index, stop)
        self.b.cbranch(going, body, done)
        self.b.position_at_end(body)
        self.b.store(index, self.slot(node.target.id))
        self.loops.append((latch, done))
        self.block(node.body)
        self.loops.pop()
        if not self.b.block.is_terminated:
            self.b.branch(latch)
        self.b.position_at_end(latch)
        self.b.store(self.b.add(self.b.load(counter), ir.Constant(INT, step)), counter)
        self.b.branch(test)
        self.b.position_at_end(done)

    def _If(self, node):
        then, other, done = (self.function.append_basic_block(n)
                             for n in ("then", "else", "endif"))
        self.b.cbranch(self.truth(node.test), then, other)
        for block, body in ((then, node.body), (other, node.orelse)):
            self.b.position_at_end(block)
            self.block(body)
            if not self.b.block.is_terminated:
                self.b.branch(done)
        self.b.position_at_end(done)

    def _Break(self, node):
        self.b.branch(self.loops[-1][1])

    def _Continue(self, node):
        self.b.branch(self.loops[-1][0])

    def _Return(self, node):
        result = self.function.function_type.return_type
        value = None if node.value is None else self.value(
            node.value, next(t for t, s in SCALAR.items() if s == result))
        self.release()
        self.b.ret(value) if value is not None else self.b.ret_void()

    def _Expr(self, node):
        if not isinstance(node.value, ast.Constant):  # a docstring does nothing
            self.expression(node.value)

    def _Pass(self, node):
        pass

    # variables and arrays

    def slot(self, name: str):
        if name not in self.variables:
            self.variables[name] = self.slots.alloca(SCALAR[self.types[name]], name=name)
        return self.variables[name]

    def array(self, node) -> Value:
        if not isinstance(node, ast.Name):
            raise Unsupported(f"an array {ast.unparse(node)}")
        name = node.id
        if name in self.arrays:
            return self.arrays[name]
        if name in self.owned:
            dtype, data, shape = self.owned[name]
            return Value(dtype, self.b.load(data), [self.b.load(s) for s in shape])
        variable, value = self.lowering.constant(name)
        data = self.b.gep(variable, [ir.Constant(INT, 0), ir.Constant(INT, 0)])
        return Value(DTYPES[value.dtype], data, [ir.Constant(INT, n) for n in value.shape])

    def allocate(self, name: str, call):
        """`name = np.empty(shape)` (or np.zeros): new memory, the old freed."""
        if not (isinstance(call, ast.Call) and ast.unparse(call.func) in ("np.empty",
                                                                          "np.zeros")):
            raise Unsupported(f"an array assigned {ast.unparse(call)}")
        type_ = self.types[name]
        if name not in self.owned:
            pointer = STORAGE[type_.dtype].as_pointer()
            data = self.slots.alloca(pointer)
            self.slots.store(ir.Constant(pointer, None), data)
            self.owned[name] = (type_.dtype, data, [self.slots.alloca(INT)
                                                   for _ in range(type_.ndim)])
        dtype, data, shape = self.owned[name]
        sizes = call.args[0].elts if isinstance(call.args[0], ast.Tuple) else [call.args[0]]
        sizes = [self.value(size, I8) for size in sizes]
        count = ir.Constant(INT, 1)
        for size, slot in zip(sizes, shape):
            self.b.store(size, slot)
            count = self.b.mul(count, size)
        self.free(data)
        width = ir.Constant(INT, 1 if dtype == B1 else 8)
        byte = BYTE.as_pointer()
        memory = (self.b.call(self.lowering.declare("calloc", byte, [INT, INT]), [count, width])
                  if ast.unparse(call.func) == "np.zeros" else
                  self.b.call(self.lowering.declare("malloc", byte, [INT]),
                              [self.b.mul(count, width)]))
        self.b.store(self.b.bitcast(memory, STORAGE[dtype].as_pointer()), data)

    def free(self, data):
        free = self.lowering.declare("free", ir.VoidType(), [BYTE.as_pointer()])
        self.b.call(free, [self.b.bitcast(self.b.load(data), BYTE.as_pointer())])

    def release(self):
        for _, data, _ in self.owned.values():
            self.free(data)

    def element(self, node):
        """The pointer to the element `a[i, j, ...]` and its dtype."""
        array = self.array(node.value)
        indices = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if len(indices) != len(array.shape):
            raise Unsupported(f"{ast.unparse(node)}: {len(array.shape)} axes")
        flat = None
        for index, size in zip(indices, array.shape):
            value = self.value(index, I8)
            if isinstance(index, ast.UnaryOp) and isinstance(index.op, ast.USub):
                value = self.b.add(value, size)  # a[-1]
            flat = value if flat is None else self.b.add(self.b.mul(flat, size), value)
        return self.b.gep(array.data, [flat]), array.dtype

    def store(self, pointer, dtype: str, node):
        value = self.value(node, dtype)
        self.b.store(self.b.zext(value, BYTE) if dtype == B1 else value, pointer)

    def vector(self, target, call):
        """`a, b, c, d = sin4(w, x, y, z)`: libmvec's four-wide form."""
        name = ast.unparse(call.func) if isinstance(call, ast.Call) else None
        if name not in ("sin4", "cos4") or len(target.elts) != lanes.WIDTH:
            raise Unsupported(f"an assignment of {ast.unparse(call)} to a tuple")
        kind = lanes.vector_call_type()
        function = self.lowering.declare(lanes.SYMBOLS[name[:3]], kind.return_type, kind.args)
        values = lanes.packed_call(self.b, function, [self.value(a, F8) for a in call.args])
        for value, name_ in zip(values, target.elts):
            self.b.store(value, self.slot(name_.id))

    # expressions

    def value(self, node, type_: str):
        """The expression's value as a `type_`."""
        value, have = self.expression(node)
        return self.cast(value, have, type_)

    def cast(self, value, have: str, want: str):
        if have == want:
            return value
        if want == F8:
            return (self.b.sitofp if have == I8 else self.b.uitofp)(value, DOUBLE)
        if want == I8 and have == B1:
            return self.b.zext(value, INT)
        if want == B1:
            return self.bit(value, have)
        raise Unsupported(f"a {have} where a {want} is wanted")

    def bit(self, value, have: str):
        """Python's truth of a value."""
        if have == B1:
            return value
        if have == I8:
            return self.b.icmp_signed("!=", value, ir.Constant(INT, 0))
        return self.b.fcmp_unordered("!=", value, ir.Constant(DOUBLE, 0.0))

    def truth(self, node):
        return self.bit(*self.expression(node))

    def expression(self, node):
        """(LLVM value, type) of an expression."""
        type_ = self.typing.type_of(node)
        if isinstance(node, ast.Constant):
            value = node.value
            return ir.Constant(SCALAR[type_], int(value) if type_ != F8 else value), type_
        if isinstance(node, ast.Name):
            if node.id in self.types:
                return self.b.load(self.slot(node.id)), type_
            return ir.Constant(SCALAR[type_], self.source.constants[node.id]), type_
        if isinstance(node, ast.Attribute):
            return ir.Constant(DOUBLE, CONSTANTS[ast.unparse(node)]), F8
        if isinstance(node, ast.Subscript):
            if isinstance(node.value, ast.Attribute):  # a.shape[k]
                return self.array(node.value.value).shape[_integer(node.slice)], I8
            pointer, dtype = self.element(node)
            value = self.b.load(pointer)
            return (self.b.icmp_unsigned("!=", value, ir.Constant(BYTE, 0)) if dtype == B1
                    else value), dtype
        if isinstance(node, ast.BinOp):
            return self.binary(node.op, node.left, node.right, type_), type_
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                return self.b.not_(self.truth(node.operand)), B1
            value = self.value(node.operand, type_)
            if isinstance(node.op, ast.UAdd):
                return value, type_
            return (self.b.fneg(value) if type_ == F8 else self.b.neg(value)), type_
        if isinstance(node, ast.BoolOp):
            return self.lazy(node), B1
        if isinstance(node, ast.Compare):
            return self.compare(node), B1
        if isinstance(node, ast.IfExp):
            return self.choose(node, type_), type_
        return self.call(node, type_), type_

    def binary(self, op, left, right, type_: str):
        if isinstance(op, ast.Pow):
            base, exponent = self.value(left, F8), self.expression(right)
            if exponent[1] == F8:
                return self.intrinsic("pow", base, exponent[0])
            power = self.lowering.declare("llvm.powi.f64.i32", DOUBLE, [DOUBLE, ir.IntType(32)])
            return self.b.call(power, [base, self.b.trunc(self.cast(*exponent, I8),
                                                          ir.IntType(32))])
        operand = F8 if isinstance(op, ast.Div) else type_
        return arithmetic(self.b, self.intrinsic, op, self.value(left, operand),
                          self.value(right, operand), operand)

    def compare(self, node):
        result, left = None, node.left
        for op, right in zip(node.ops, node.comparators):
            a, b = self.typing.type_of(left), self.typing.type_of(right)
            type_ = F8 if F8 in (a, b) else I8
            test = comparison(self.b, op, self.value(left, type_), self.value(right, type_),
                              type_)
            result = test if result is None else self.b.and_(result, test)
            left = right
        return result

    def lazy(self, node):
        """`a and b`, `a or b`: b evaluated only when a does not decide."""
        done = self.function.append_basic_block("decided")
        arrivals = []
        for operand in node.values[:-1]:
            value = self.truth(operand)
            arrivals.append((value, self.b.block))
            more = self.function.append_basic_block("more")
            if isinstance(node.op, ast.And):
                self.b.cbranch(value, more, done)
            else:
                self.b.cbranch(value, done, more)
            self.b.position_at_end(more)
        arrivals.append((self.truth(node.values[-1]), self.b.block))
        self.b.branch(done)
        self.b.position_at_end(done)
        return self.merge(BIT, arrivals)

    def choose(self, node, type_: str):
        """`a if c else b`: only the branch taken evaluated."""
        then, other, done = (self.function.append_basic_block(n)
                             for n in ("when", "otherwise", "chosen"))
        self.b.cbranch(self.truth(node.test), then, other)
        arrivals = []
        for block, branch in ((then, node.body), (other, node.orelse)):
            self.b.position_at_end(block)
            arrivals.append((self.value(branch, type_), self.b.block))
            self.b.branch(done)
        self.b.position_at_end(done)
        return self.merge(SCALAR[type_], arrivals)

    def merge(self, type_, arrivals):
        """The value of the (value, block) arrival the control came from."""
        phi = self.b.phi(type_)
        for value, block in arrivals:
            phi.add_incoming(value, block)
        return phi

    def intrinsic(self, name: str, *values):
        function = self.lowering.declare(f"llvm.{name}.f64", DOUBLE, [DOUBLE] * len(values))
        return self.b.call(function, list(values))

    def call(self, node, type_: str):
        name, args = ast.unparse(node.func), node.args
        short = name.removeprefix("math.")
        if name in ("min", "max"):
            values = [self.value(a, type_) for a in args]
            result = values[0]
            for value in values[1:]:  # Python's: the first unless a later one is past it
                sign = "<" if name == "min" else ">"
                past = (self.b.icmp_signed(sign, value, result) if type_ == I8 else
                        self.b.fcmp_ordered(sign, value, result))
                result = self.b.select(past, value, result)
            return result
        if name == "abs":
            value = self.value(args[0], type_)
            if type_ == F8:
                return self.intrinsic("fabs", value)
            return self.b.select(self.b.icmp_signed("<", value, ir.Constant(INT, 0)),
                                 self.b.neg(value), value)
        if name in ("math.isfinite", "math.isnan", "math.isinf"):
            value, have = self.expression(args[0])
            if have != F8:
                return ir.Constant(BIT, short == "isfinite")
            size = self.intrinsic("fabs", value)
            infinity = ir.Constant(DOUBLE, math.inf)
            return (self.b.fcmp_ordered("<", size, infinity) if short == "isfinite" else
                    self.b.fcmp_unordered("uno", value, value) if short == "isnan" else
                    self.b.fcmp_ordered("==", size, infinity))
        if name in ("math.floor", "math.ceil"):
            return self.b.fptosi(self.intrinsic(short, self.value(args[0], F8)), INT)
        if name == "int":
            value, have = self.expression(args[0])
            return self.b.fptosi(value, INT) if have == F8 else self.cast(value, have, I8)
        if name in ("float", "bool"):
            return self.value(args[0], type_)
        if name == "len":
            return self.array(args[0]).shape[0]
        if name.startswith("math.") and short in INTRINSICS:
            return self.intrinsic(short, *(self.value(a, F8) for a in args))
        if name.startswith("math.") and short in LIBM:
            function = self.lowering.declare(short, DOUBLE, [DOUBLE] * LIBM[short])
            return self.b.call(function, [self.value(a, F8) for a in args])
        if name.endswith(".any") and not args:
            return self.any(self.array(node.func.value))
        if name in self.source.functions:
            return self.user(name, args)
        raise Unsupported(f"a call of {name}")

    def any(self, array: Value):
        if len(array.shape) != 1:
            raise Unsupported("any() of an array of more than one axis")
        counter, found = self.slots.alloca(INT), self.slots.alloca(BIT)
        self.b.store(ir.Constant(INT, 0), counter)
        self.b.store(ir.Constant(BIT, 0), found)
        test, body, done = (self.function.append_basic_block(n) for n in ("any", "each", "anyd"))
        self.b.branch(test)
        self.b.position_at_end(test)
        index = self.b.load(counter)
        self.b.cbranch(self.b.icmp_signed("<", index, array.shape[0]), body, done)
        self.b.position_at_end(body)
        element = self.b.load(self.b.gep(array.data, [index]))
        self.b.store(self.b.or_(self.b.load(found), self.bit(element, I8) if array.dtype != B1
                                else self.b.icmp_unsigned("!=", element, ir.Constant(BYTE, 0))),
                     found)
        self.b.store(self.b.add(index, ir.Constant(INT, 1)), counter)
        self.b.branch(test)
        self.b.position_at_end(done)
        return self.b.load(found)

    def user(self, name: str, args):
        signature, values = [], []
        for argument in args:
            type_ = self.typing.type_of(argument)
            signature.append(type_)
            if isinstance(type_, Array):
                array = self.array(argument)
                values += [array.data, *array.shape]
            else:
                values.append(self.expression(argument)[0])
        return self.b.call(self.lowering.function(name, tuple(signature)), values)


def _integer(node) -> int:
    """A literal int, negative ones too."""
    try:
        value = ast.literal_eval(node)
    except ValueError:
        value = None
    if not isinstance(value, int) or isinstance(value, bool):
        raise Unsupported(f"{ast.unparse(node)} is not a literal int")
    return value
