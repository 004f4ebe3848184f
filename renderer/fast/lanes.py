"""raster.edge_value and raster.covers on LLVM vectors, for the Numba intrinsics that
test many samples at once (subsample_masks.py, narrow_depth_test.py).

Each lane is computed with the scalar functions' operations in their order, so a
lane's outcome is the scalar test's to the bit. Also what the depth buffer's
intrinsics share (narrow_depth_test.py, span_depth_test.py, farthest_in_chunk.py): a
row of lanes' address, and the whole-row store.
"""

from __future__ import annotations

from llvmlite import binding, ir
from numba.core import cgutils


def splat(builder, value, lanes: int, element=ir.DoubleType()):
    """`value` in every one of `lanes` lanes."""
    vector = ir.VectorType(element, lanes)
    undefined = ir.Constant(vector, ir.Undefined)
    first = builder.insert_element(undefined, value, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(first, undefined, ir.Constant(ir.VectorType(ir.IntType(32), lanes), [0] * lanes))


def lanes_at(context, builder, array, j, i, element, lanes: int):
    """A pointer to `lanes` elements of `element` type from [j, i] of `array`, a 2-D C
    array (Numba's array structure, as context.make_array gives it)."""
    item = cgutils.get_item_pointer2(context, builder, array.data, cgutils.unpack_tuple(builder, array.shape, 2),
                                     cgutils.unpack_tuple(builder, array.strides, 2), "C", [j, i])
    return builder.bitcast(item, ir.VectorType(element, lanes).as_pointer())


def edge_values(builder, ox, oy, dx, dy, sign, px, py):
    """raster.edge_value, lane by lane: sign * (dx * (py - oy) - dy * (px - ox))."""
    return builder.fmul(sign, builder.fsub(builder.fmul(dx, builder.fsub(py, oy)),
                                           builder.fmul(dy, builder.fsub(px, ox))))


def folded_column_terms(builder, edge, px):
    """(sign * dy) * (px - ox) of an edge (raster.triangle_edges' tuple) at the lanes px:
    the part of folded_edge_values that depends on the column, the same for every row."""
    sign_dy = builder.fmul(builder.extract_value(edge, 4), builder.extract_value(edge, 3))
    count = px.type.count
    return builder.fmul(splat(builder, sign_dy, count), builder.fsub(px, splat(builder, builder.extract_value(edge, 0), count)))


def folded_edge_values(builder, edge, column_terms, py):
    """raster.edge_value of an edge on the row py (a scalar), at the lanes whose
    folded_column_terms are given: (sign * dx) * (py - oy) - (sign * dy) * (px - ox),
    the row's term one scalar. That is sign * (dx * (py - oy) - dy * (px - ox)) but for
    the sign of a zero (rounding to nearest is symmetric, and sign is +-1), which none
    of > 0, < 0 and raster.covers sees."""
    sign_dx = builder.fmul(builder.extract_value(edge, 4), builder.extract_value(edge, 2))
    row_term = builder.fmul(sign_dx, builder.fsub(py, builder.extract_value(edge, 1)))
    return builder.fsub(splat(builder, row_term, column_terms.type.count), column_terms)


def covers(builder, value, top_left):
    """raster.covers, lane by lane: e > 0 or (e == 0 and top_left); the comparisons are
    ordered, so a NaN lane fails both."""
    zero = ir.Constant(value.type, [0.0] * value.type.count)
    return builder.or_(builder.fcmp_ordered(">", value, zero),
                       builder.and_(builder.fcmp_ordered("==", value, zero), top_left))


# The inline assembly below names x86's vector registers ("x"), so on other targets
# the blend is stored as LLVM makes it. Without AVX a register holds 128 bits, and a
# wider vector goes through in pieces.
_X86 = binding.get_process_triple().startswith(("x86_64", "i686", "i386"))
_REGISTER_BITS = 256 if _X86 and binding.get_host_cpu_features().get("avx", False) else 128


def _register_copy(builder, value):
    """`value` through an empty inline assembly statement that keeps it in a vector
    register: LLVM sees a value it cannot look into."""
    element = value.type.element
    bits = value.type.count * (element.width if isinstance(element, ir.IntType) else 64)
    # a 64-bit vector is no register type of its own: carry it as one double
    carrier = ir.DoubleType() if bits == 64 else value.type
    carried = builder.bitcast(value, carrier) if bits == 64 else value
    copied = builder.asm(ir.FunctionType(carrier, [carrier]), "", "=x,0", [carried], False)
    return builder.bitcast(copied, value.type) if bits == 64 else copied


def opaque(builder, value):
    """`value`, unchanged, in a form LLVM cannot see through, for a row of lanes that is
    read, blended with new values and stored back whole.

    LLVM's instruction selection turns store(select(mask, new, load(p)), p) into a
    masked store, vmaskmovpd on AVX2, slower there than a blend and a full store
    (docs/decisions/code-history.md).
    Vectors wider than a register (256 bits with AVX, 128 without) are split in halves."""
    if not _X86:
        return value
    count = value.type.count
    element = value.type.element
    if count * (element.width if isinstance(element, ir.IntType) else 64) <= _REGISTER_BITS:
        return _register_copy(builder, value)
    half = count // 2
    index = ir.IntType(32)
    low = builder.shuffle_vector(value, value, ir.Constant(ir.VectorType(index, half), list(range(half))))
    high = builder.shuffle_vector(value, value, ir.Constant(ir.VectorType(index, half), list(range(half, count))))
    return builder.shuffle_vector(opaque(builder, low), opaque(builder, high),
                                  ir.Constant(ir.VectorType(index, count), list(range(count))))
