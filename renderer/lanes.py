"""raster.edge_value and raster.covers on LLVM vectors, for the Numba intrinsics that
test many samples at once (subsample_masks.py, narrow_depth_test.py).

Each lane is computed with the scalar functions' operations in their order, so a
lane's outcome is the scalar test's to the bit.
"""

from __future__ import annotations

from llvmlite import ir


def splat(builder, value, lanes: int, element=ir.DoubleType()):
    """`value` in every one of `lanes` lanes."""
    vector = ir.VectorType(element, lanes)
    undefined = ir.Constant(vector, ir.Undefined)
    first = builder.insert_element(undefined, value, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(first, undefined, ir.Constant(ir.VectorType(ir.IntType(32), lanes), [0] * lanes))


def edge_values(builder, ox, oy, dx, dy, sign, px, py):
    """raster.edge_value, lane by lane: sign * (dx * (py - oy) - dy * (px - ox))."""
    return builder.fmul(sign, builder.fsub(builder.fmul(dx, builder.fsub(py, oy)),
                                           builder.fmul(dy, builder.fsub(px, ox))))


def covers(builder, value, top_left):
    """raster.covers, lane by lane: e > 0 or (e == 0 and top_left); the comparisons are
    ordered, so a NaN lane fails both."""
    zero = ir.Constant(value.type, [0.0] * value.type.count)
    return builder.or_(builder.fcmp_ordered(">", value, zero),
                       builder.and_(builder.fcmp_ordered("==", value, zero), top_left))
