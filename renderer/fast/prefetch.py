"""Software prefetch for the Numba kernels: a hint to the core to start loading a row
of an array that a loop will read a few iterations later.

The depth buffer's drawing loop reads each listed triangle's records (its screen
corners, depth values, depth plane and pixel bounds: four arrays) in the order its band
lists them. Where a mesh's triangles are not in screen order, as the bunny's are not,
consecutive entries lie far apart in those arrays, and the first load of each record
missed the cache
(docs/decisions/code-history.md). The hardware prefetcher cannot guess such addresses; the loop
knows them from its list.

A prefetch changes no value and cannot fault (x86 drops one to a bad address), so it
can only cost time.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, array, r):
    """Prefetch array[r] for reading: its first and its last element, so a record of up
    to two cache lines comes whole (`array` of any layout and number of dimensions;
    `r` a valid index along the first)."""

    def codegen(context, builder, sig, args):
        array_type = sig.args[0]
        array_value = context.make_array(array_type)(context, builder, args[0])
        shape = cgutils.unpack_tuple(builder, array_value.shape, array_type.ndim)
        strides = cgutils.unpack_tuple(builder, array_value.strides, array_type.ndim)
        i8_pointer, i32, i64 = ir.PointerType(ir.IntType(8)), ir.IntType(32), ir.IntType(64)
        prefetch = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8_pointer, i32, i32, i32]), "llvm.prefetch.p0")
        first = [args[1]] + [ir.Constant(i64, 0)] * (array_type.ndim - 1)
        last = [args[1]] + [builder.sub(extent, ir.Constant(i64, 1)) for extent in shape[1:]]
        for index in (first, last) if array_type.ndim > 1 else (first,):
            item = cgutils.get_item_pointer2(context, builder, array_value.data, shape, strides, array_type.layout, index)
            # read, keep in every cache level, data
            builder.call(prefetch, [builder.bitcast(item, i8_pointer), ir.Constant(i32, 0), ir.Constant(i32, 3),
                                    ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.none(array, r), codegen
