"""The depth buffer's span loop on vectors, every lane of both buffers read and stored
whole.

`banded_depth_buffer._fill_span` had been left to Numba's loop vectoriser. That made its store of
`key if take else old` a masked store (vmaskmovpd), and its read of the old winner,
made only where the test failed, a masked load (vpmaskmovd); both are slow on AVX2
machines, as lanes.opaque found for the narrow pair test. Here a step tests SPAN_LANES
pixels at once, reads both buffers' lanes whole and stores select(take, new, old) whole
through lanes.opaque, so no masked instruction is made (docs/decisions/code-history.md).

Every lane is computed with `_fill_span`'s operations in its order: the pixel centre
(lo + 0.5) + u, q_row + qx * it, `depth_keys.depth_key`'s float64 key (rounded to float32
and back for DEPTH_FLOAT32), the strict `key < stored` (NaN never passes). So the
buffers and counts are `_fill_span`'s to the bit.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .lanes import lanes_at, opaque
from .lanes import splat as lanes_splat

SPAN_LANES = 8


def _step(context, builder, sig, buffers, rows, r, window, lo, q_row, qx, perspective, near, far, float32, part=None,
          u=None, counts=None):
    """One step: the lanes of pixels [window, window + SPAN_LANES) of a row (`rows`: its
    index in the depth buffer, then in the winner buffer), all in the
    span or (part = (first, hi)) those in [first, hi). Returns the writes (i64). The
    whole step carries no mask of the lanes: combining it with the depth test's took a
    dozen instructions of packing and widening. `float32`: the key rounded to float32
    and back. `u`: the lanes' offsets from lo, where the caller carries them; `counts`:
    where the caller keeps each lane's writes (int32 lanes), added to there instead of
    returned. Carried so, both spare each whole step a broadcast and a popcount
    (docs/decisions/code-history.md)."""
    i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
    lanes_count = SPAN_LANES

    def splat(value, element=f64):
        return lanes_splat(builder, value, lanes_count, element)

    def offset(value):  # from lo, as int32 lanes: AVX2 converts int32 lanes to doubles, not int64 ones
        return splat(builder.trunc(builder.sub(value, lo), i32), i32)

    if u is None:
        u = builder.add(offset(window), ir.Constant(ir.VectorType(i32, lanes_count), list(range(lanes_count))))
    # _fill_span's pixel centre: (lo + 0.5) + float64(int32(u))
    px = builder.fadd(splat(builder.fadd(builder.sitofp(lo, f64), ir.Constant(f64, 0.5))),
                      builder.sitofp(u, ir.VectorType(f64, lanes_count)))
    q = builder.fadd(splat(q_row), builder.fmul(splat(qx), px))
    far_minus_near = builder.fsub(far, near)
    one = ir.Constant(ir.VectorType(f64, lanes_count), [1.0] * lanes_count)
    key = builder.select(
        perspective,
        builder.fmul(splat(builder.fdiv(far, far_minus_near)), builder.fsub(one, builder.fmul(splat(near), q))),
        builder.fdiv(builder.fsub(q, splat(near)), splat(far_minus_near)),
    )
    if float32:  # depth_key's np.float64(np.float32(d))
        key = builder.fpext(builder.fptrunc(key, ir.VectorType(ir.FloatType(), lanes_count)), key.type)
    pointers = [lanes_at(context, builder, array, row, window, element, lanes_count)
                for array, row, element in zip(buffers, rows, (f64, i32))]
    stored = builder.load(pointers[0], align=8)
    take = builder.fcmp_ordered("<", key, stored)  # never where NaN
    if part is not None:
        first, hi = part
        take = builder.and_(take, builder.and_(builder.icmp_signed(">=", u, offset(first)),
                                               builder.icmp_signed("<", u, offset(hi))))
    surface = splat(builder.trunc(r, i32), i32)
    builder.store(opaque(builder, builder.select(take, key, stored)), pointers[0], align=8)
    builder.store(opaque(builder, builder.select(take, surface, builder.load(pointers[1], align=4))),
                  pointers[1], align=4)
    if counts is not None:  # each lane's writes, kept on a vector until the loop ends
        builder.store(builder.sub(builder.load(counts), builder.sext(take, counts.type.pointee)), counts)
        return None
    bits = ir.IntType(lanes_count)
    population = builder.module.declare_intrinsic("llvm.ctpop", [bits])
    return builder.zext(builder.call(population, [builder.bitcast(take, bits)]), i64)


def _span_depth_test(float32: bool):
    """The intrinsic for the float64 key, or (`float32`) for it rounded to float32."""

    def codegen(context, builder, sig, args):
        depth_value, winner_value, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far = args
        rows = (depth_j, j)
        i64 = ir.IntType(64)
        buffers = [context.make_array(aryty)(context, builder, value)
                   for value, aryty in zip((depth_value, winner_value), sig.args[:2])]
        constants = (q_row, qx, perspective, near, far, float32)
        step = ir.Constant(i64, SPAN_LANES)
        i32_lanes = ir.VectorType(ir.IntType(32), SPAN_LANES)
        counts = cgutils.alloca_once_value(builder, ir.Constant(i32_lanes, [0] * SPAN_LANES))
        # the steps' lane offsets from lo, carried from step to step rather than
        # broadcast from the window each time
        offsets = cgutils.alloca_once_value(builder, ir.Constant(i32_lanes, list(range(SPAN_LANES))))
        whole = builder.sdiv(builder.sub(hi, lo), step)
        with cgutils.for_range(builder, whole) as loop:
            window = builder.add(lo, builder.mul(loop.index, step))
            u = builder.load(offsets)
            _step(context, builder, sig, buffers, rows, r, window, lo, *constants, u=u, counts=counts)
            builder.store(builder.add(u, ir.Constant(i32_lanes, [SPAN_LANES] * SPAN_LANES)), offsets)
        lane_counts = builder.load(counts)
        total = ir.Constant(i64, 0)
        for k in range(SPAN_LANES):
            total = builder.add(total, builder.zext(builder.extract_element(lane_counts, ir.Constant(ir.IntType(32), k)),
                                                    i64))
        writes = cgutils.alloca_once_value(builder, total)
        first = builder.add(lo, builder.mul(whole, step))
        with builder.if_then(builder.icmp_signed("<", first, hi)):
            last = builder.sub(cgutils.unpack_tuple(builder, buffers[0].shape, 2)[1], step)
            window = builder.select(builder.icmp_signed("<", first, last), first, last)
            taken = _step(context, builder, sig, buffers, rows, r, window, lo, *constants, part=(first, hi))
            builder.store(builder.add(builder.load(writes), taken), writes)
        return builder.load(writes)

    @intrinsic
    def span_depth_test(typingctx, depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far):
        """Pixels [lo, hi) of row j, all inside raster triangle r, depth tested with the
        key against row depth_j of depth (rows, W) float64 (j itself, or j's row in a
        band's buffer), and written with r into row j of winner (H, W) int32 where
        nearer: `banded_depth_buffer._fill_span`'s outcome and count. Needs 0 <= lo <= hi <=
        the buffers' width, and that width at least SPAN_LANES. Steps of SPAN_LANES
        pixels; where the span is not a whole number of them, a last step of the
        SPAN_LANES pixels that end the span or, if they would run past the row, the
        row, reading and writing back unchanged the pixels outside the span. The whole
        loop is one intrinsic: through a loop of Numba's, each step had paid for
        reference counts on both buffers. Returns the writes."""
        return types.int64(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far), codegen

    return span_depth_test


span_depth_test = _span_depth_test(False)
span_depth_test_float32 = _span_depth_test(True)
