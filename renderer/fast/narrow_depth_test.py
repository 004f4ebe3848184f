"""The depth buffer's narrow pair of rows on vectors: both rows of a box at most 8
pixels wide, inside test, depth key and strict depth test of all its pixels at once, on
2, 4 or 8 lanes a row, the fewest that hold the box (`pair_row_width`).

The depth buffer tests most triangles here: 90% of the 99k height field's boxes and 97%
of the bunny's are at most 8 wide (banded_depth_buffer._narrow_row_pair_spans). Through the Python
loops, each row found its run of inside pixels on vectors, then depth-tested the run's
two or three pixels one at a time, and the per-run cost dominated. Here the lanes are
tested at once and the buffers read and written as two rows of lanes, through a select
of old and new (what a lane does not take is written back unchanged). Every value is
computed with the operations, in the order, of the scalar path: raster.edge_value (but
for the sign of a zero, see lanes.folded_edge_values) and raster.covers for the inside
test, depth_keys.plane_q's row term then column term, depth_keys.depth_key's float64 key, and
the strict `key < stored` (NaN never passes). So the buffers and counters are the
scalar path's to the bit; the kernel tests hold them to the textbook loop
(docs/decisions/code-history.md).
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .lanes import folded_column_terms, folded_edge_values, lanes_at, opaque
from .lanes import splat as lanes_splat


def _pair_depth_test(row_width: int):
    """The intrinsic for boxes at most `row_width` pixels wide: two rows of row_width lanes."""
    bits = ir.IntType(row_width)

    @intrinsic
    def pair_depth_test(typingctx, depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j, second,
                        q0, qx, qy, r, perspective, near, far):
        """Rows j and j + 1 (the second only where `second`) of a box `count` <= row_width
        pixels wide from column i_lo, with i_lo + row_width <= the buffers' width: the
        float64 key (DEPTH_FLOAT64) of raster triangle r (its `triangle_edges` and depth
        plane q0, qx, qy) tested against rows depth_j and depth_j + 1 of depth (rows, W)
        float64 (j's own, or their rows in a band's buffer), and written with r into
        winner (H, W) int32 where nearer. Returns (fragments, writes), as the scalar path
        counts them. Row j + 1 is neither read nor written unless `second`."""
        signature = types.UniTuple(types.int64, 2)(depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j,
                                                   second, q0, qx, qy, r, perspective, near, far)

        def codegen(context, builder, sig, args):
            depth_value, winner_value, *edges = args[:5]
            i_lo, count, j, depth_j, second, q0, qx, qy, r, perspective, near, far = args[5:]
            i1, i32, i64, f64 = ir.IntType(1), ir.IntType(32), ir.IntType(64), ir.DoubleType()

            def splat(value, element=f64):
                return lanes_splat(builder, value, row_width, element)

            def constant(values, element=f64):
                return ir.Constant(ir.VectorType(element, len(values)), values)

            def covered(value, top_left):
                """raster.covers of every lane of value, for one edge's top_left (a
                scalar): value >= 0 where top_left, else value > 0. Ordered, so a NaN lane
                fails. LLVM makes it a branch on the flag, which costs less than both
                comparisons, an and and an or on every lane (docs/decisions/code-history.md)."""
                zero = constant([0.0] * row_width)
                return builder.select(top_left, builder.fcmp_ordered(">=", value, zero),
                                      builder.fcmp_ordered(">", value, zero))

            # Each row on lanes of its own, from one scalar term of the row and a vector
            # of column terms, the same in every pair of rows of the triangle (LLVM
            # takes them out of the loop), raster.edge_value with the sign folded into
            # the slopes (lanes.folded_edge_values), rather than one vector for both rows
            # with each lane computing both terms (docs/decisions/code-history.md).
            column = list(range(row_width))
            # pixel centres: (i_lo + u) + 0.5 of row j + 0.5, then of row j + 1.5
            px = builder.fadd(splat(builder.sitofp(i_lo, f64)), constant([u + 0.5 for u in column]))
            py_first = builder.fadd(builder.sitofp(j, f64), ir.Constant(f64, 0.5))
            column_terms = [folded_column_terms(builder, edge, px) for edge in edges]
            # zbuffer: q_row = q0 + qy * py, then q_row + qx * px; depth_key's float64 key
            column_q = builder.fmul(splat(qx), px)
            far_minus_near = builder.fsub(far, near)
            in_box = builder.icmp_signed("<", constant(column, i64), splat(count, i64))  # u < count
            rows_inside, rows_key = [], []
            for row, py in enumerate((py_first, builder.fadd(py_first, ir.Constant(f64, 1.0)))):
                inside = in_box if row == 0 else builder.and_(in_box, splat(second, i1))  # row 1 only where `second`
                for edge, column_term in zip(edges, column_terms):
                    value = folded_edge_values(builder, edge, column_term, py)
                    inside = builder.and_(inside, covered(value, builder.extract_value(edge, 5)))
                rows_inside.append(inside)
                q = builder.fadd(splat(builder.fadd(q0, builder.fmul(qy, py))), column_q)
                rows_key.append(builder.select(
                    perspective,
                    builder.fmul(splat(builder.fdiv(far, far_minus_near)),
                                 builder.fsub(constant([1.0] * row_width), builder.fmul(splat(near), q))),
                    builder.fdiv(builder.fsub(q, splat(near)), splat(far_minus_near)),
                ))
            depth_array = context.make_array(sig.args[0])(context, builder, depth_value)
            winner_array = context.make_array(sig.args[1])(context, builder, winner_value)
            population = builder.module.declare_intrinsic("llvm.ctpop", [bits])
            surface = splat(builder.trunc(r, i32), i32)
            fragments = ir.Constant(i64, 0)
            writes = cgutils.alloca_once_value(builder, ir.Constant(i64, 0))
            for row in (0, 1):
                row_inside, row_key = rows_inside[row], rows_key[row]
                inside_bits = builder.bitcast(row_inside, bits)
                fragments = builder.add(fragments, builder.zext(builder.call(population, [inside_bits]), i64))
                # Row 0 is always read and written, what no lane takes written back as it
                # was read: a branch on whether any lane lies inside is mispredicted at
                # the triangles' top and bottom rows
                # (docs/decisions/code-history.md). Row 1 is touched only where
                # `second`: past the last pair it may lie past the buffer.
                touch = ir.Constant(i1, 1) if row == 0 else second
                with builder.if_then(touch):
                    pointers = [lanes_at(context, builder, array, builder.add(first_row, ir.Constant(i64, row)), i_lo,
                                         element, row_width)
                                for array, first_row, element in ((depth_array, depth_j, f64), (winner_array, j, i32))]
                    stored = builder.load(pointers[0], align=8)
                    take = builder.and_(row_inside, builder.fcmp_ordered("<", row_key, stored))  # never where NaN
                    # stored whole, not as a masked store (lanes.opaque)
                    kept_key = opaque(builder, builder.select(take, row_key, stored))
                    kept_winner = opaque(builder, builder.select(take, surface, builder.load(pointers[1], align=4)))
                    builder.store(kept_key, pointers[0], align=8)
                    builder.store(kept_winner, pointers[1], align=4)
                    taken = builder.zext(builder.call(population, [builder.bitcast(take, bits)]), i64)
                    builder.store(builder.add(builder.load(writes), taken), writes)
            return context.make_tuple(builder, sig.return_type, [fragments, builder.load(writes)])

        return signature, codegen

    return pair_depth_test


_pair_depth_test_2 = _pair_depth_test(2)
_pair_depth_test_4 = _pair_depth_test(4)
_pair_depth_test_8 = _pair_depth_test(8)


@njit(cache=True, inline="always")
def pair_row_width(box):
    """The fewest lanes a row, of 2, 4 and 8, that hold a box `box` <= 8 pixels wide.
    Fewer lanes for a smaller box: most of the 1M height field's boxes are 1 or 2
    pixels wide, and 8 lanes a row spend most of their work outside them
    (docs/decisions/code-history.md)."""
    return 2 if box <= 2 else (4 if box <= 4 else 8)


@njit(cache=True, inline="always")
def narrow_pair_depth_test(row_width, depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j, second, q0, qx,
                           qy, r, perspective, near, far):
    """The pair of rows on `row_width` (2, 4 or 8, as pair_row_width gives) lanes each; see
    _pair_depth_test's intrinsic. Needs i_lo + row_width <= the buffers' width."""
    if row_width == 2:
        return _pair_depth_test_2(depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j, second, q0, qx, qy,
                                  r, perspective, near, far)
    if row_width == 4:
        return _pair_depth_test_4(depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j, second, q0, qx, qy,
                                  r, perspective, near, far)
    return _pair_depth_test_8(depth, winner, edge_a, edge_b, edge_c, i_lo, count, j, depth_j, second, q0, qx, qy, r,
                              perspective, near, far)
