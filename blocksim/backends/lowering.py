"""The generated module's Python (blocksim.backends.subset), translated to LLVM IR for
blocksim.backends.native.

Each function is lowered once for each set of argument types it is called with; every scalar
variable is a stack slot (LLVM's mem2reg makes registers of them), every array an element
pointer and its shape. Python's semantics hold where they differ from C's: its operators
(blocksim.backends.operators), and, or, a if c else b and chained comparisons evaluated
lazily, arrays made in a function freed when replaced or at the return, a negative index
counted from the end. An index out of bounds (or a negative size) reads and writes a scratch
element instead and marks the call's status word (subset.FAULTS), which the caller raises as
Python would: the compiled code never touches memory that is not its own. Each indexing has
its scratch element of its own, a word of the caller's after the status word: not a stack slot
(one never written reads as undefined, and LLVM may then drop the fault; one written first has
O3 split every indexed read into branches, three times slower), and not one for all (a store
through any indexing might then be any other's, and LLVM's instruction selection took 50 s
for the stage of a loop of 500 Gains, which now compiles in 2 s).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

from llvmlite import ir

from . import lanes
from .operators import BIT, DOUBLE, INT, arithmetic, builtin, comparison
from .inference import Typing, typing
from .subset import B1, CONSTANTS, DTYPES, F8, I8, Array, Source, Unsupported, literal_int

BYTE = ir.IntType(8)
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
        self.scratch_words = 0  # the indexings' scratch elements (Body.element)

    def function(self, name: str, signature: tuple) -> ir.Function:
        key = (name, signature)
        if key not in self.lowered:
            types = typing(self.source, name, signature)
            parameters = []
            for type_ in signature:
                parameters += ([STORAGE[type_.dtype].as_pointer()] + [INT] * type_.ndim
                               if isinstance(type_, Array) else [SCALAR[type_]])
            parameters.append(INT.as_pointer())  # the status word (FAULTS)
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
            variable.global_constant, variable.linkage = True, "internal"  # never written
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
        self.status = function.args[-1]
        self.fault = self.slots.alloca(INT, name="fault")
        self.slots.store(ir.Constant(INT, 0), self.fault)
        parameters = iter(function.args[:-1])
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
            self.leave()
            self.b.ret_void()
        self.slots.branch(self.function.blocks[1])

    def leave(self):
        """What a return does first: the arrays made here freed, the faults reported."""
        self.release()
        self.b.store(self.b.or_(self.b.load(self.status), self.b.load(self.fault)), self.status)

    def flag(self, bad, code: int):
        """The status word gets `code` where the bit `bad` is set."""
        self.b.store(self.b.or_(self.b.load(self.fault), self.b.select(
            bad, ir.Constant(INT, code), ir.Constant(INT, 0))), self.fault)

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
        step = 1 if len(call.args) < 3 else literal_int(call.args[2])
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
        self.leave()
        self.b.ret(value) if value is not None else self.b.ret_void()

    def _Expr(self, node):
        if not isinstance(node.value, ast.Constant):  # a docstring does nothing
            self.expression(node.value)

    def _Pass(self, node):
        pass

    # variables and arrays

    def slot(self, name: str):
        if name not in self.variables:  # 0 first: a read before Python would have a value
            type_ = SCALAR[self.types[name]]  # is defined (undefined, LLVM may drop a fault)
            self.variables[name] = self.slots.alloca(type_, name=name)
            self.slots.store(ir.Constant(type_, 0), self.variables[name])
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
            shape = [self.slots.alloca(INT) for _ in range(type_.ndim)]
            for slot in shape:  # an array read before it is made has no elements
                self.slots.store(ir.Constant(INT, 0), slot)
            self.owned[name] = (type_.dtype, data, shape)
        dtype, data, shape = self.owned[name]
        sizes = call.args[0].elts if isinstance(call.args[0], ast.Tuple) else [call.args[0]]
        sizes = [self.value(size, I8) for size in sizes]
        count, zero = ir.Constant(INT, 1), ir.Constant(INT, 0)
        for size, slot in zip(sizes, shape):
            negative = self.b.icmp_signed("<", size, zero)
            self.flag(negative, 2)
            size = self.b.select(negative, zero, size)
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
        """The pointer to the element `a[i, j, ...]` and its dtype: an index below 0 counts
        from the end, as in Python; one out of bounds points at a scratch element and marks
        the status."""
        array = self.array(node.value)
        indices = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        flat, inside, zero = None, None, ir.Constant(INT, 0)
        for index, size in zip(indices, array.shape):
            value = self.value(index, I8)
            value = self.b.select(self.b.icmp_signed("<", value, zero), self.b.add(value, size),
                                  value)
            within = self.b.icmp_unsigned("<", value, size)
            inside = within if inside is None else self.b.and_(inside, within)
            flat = value if flat is None else self.b.add(self.b.mul(flat, size), value)
        self.flag(self.b.not_(inside), 1)
        self.lowering.scratch_words += 1
        scratch = self.b.bitcast(self.b.gep(self.status, [
            ir.Constant(INT, self.lowering.scratch_words)]), STORAGE[array.dtype].as_pointer())
        return self.b.select(inside, self.b.gep(array.data, [flat]), scratch), array.dtype

    def store(self, pointer, dtype: str, node):
        value = self.value(node, dtype)
        self.b.store(self.b.zext(value, BYTE) if dtype == B1 else value, pointer)

    def vector(self, target, call):
        """`a, b, c, d = sin4(w, x, y, z)`: libmvec's four-wide form."""
        name = ast.unparse(call.func)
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
                return self.array(node.value.value).shape[literal_int(node.slice)], I8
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
            if isinstance(node.op, ast.Invert):  # of an int (inference.Typing): -x - 1
                return self.b.not_(value), type_
            return (self.b.fneg(value) if type_ == F8 else self.b.neg(value)), type_
        if isinstance(node, ast.BoolOp):
            return self.lazy(node), B1
        if isinstance(node, ast.Compare):
            return self.compare(node), B1
        if isinstance(node, ast.IfExp):
            return self.choose(node, type_), type_
        return builtin(self, node, type_), type_

    def binary(self, op, left, right, type_: str):
        if isinstance(op, ast.Pow) and type_ == I8:  # to a literal int >= 0 (inference.Typing)
            return self.power(self.value(left, I8), literal_int(right))
        if isinstance(op, ast.Pow):  # C's pow, as CPython's float ** float calls it
            return self.intrinsic("pow", self.value(left, F8), self.value(right, F8))
        operand = F8 if isinstance(op, ast.Div) else type_
        return arithmetic(self.b, self.intrinsic, op, self.value(left, operand),
                          self.value(right, operand), operand)

    def power(self, base, exponent: int):
        """base ** exponent of ints, by squaring: what int64 multiplication gives."""
        result = ir.Constant(INT, 1)
        while exponent:
            if exponent & 1:
                result = self.b.mul(result, base)
            exponent >>= 1
            if exponent:
                base = self.b.mul(base, base)
        return result

    def compare(self, node):
        """`a < b <= c`: each operand evaluated once, the next only while the tests hold."""
        left, have = self.expression(node.left)
        arrivals, done = [], None
        for n, (op, right) in enumerate(zip(node.ops, node.comparators)):
            value, kind = self.expression(right)
            type_ = F8 if F8 in (have, kind) else I8
            test = comparison(self.b, op, self.cast(left, have, type_),
                              self.cast(value, kind, type_), type_)
            if n == len(node.ops) - 1:
                break
            done = done or self.function.append_basic_block("compared")
            more = self.function.append_basic_block("more")
            arrivals.append((test, self.b.block))
            self.b.cbranch(test, more, done)
            self.b.position_at_end(more)
            left, have = value, kind
        if done is None:
            return test
        arrivals.append((test, self.b.block))
        self.b.branch(done)
        self.b.position_at_end(done)
        return self.merge(BIT, arrivals)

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

    def any(self, array: Value):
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
        return self.b.call(self.lowering.function(name, tuple(signature)), values + [self.status])
