"""One edge's coverage mask over a pixel's regular subsample grid, on vectors.

The A-buffer's mask of a pixel (L. Carpenter, "The A-buffer, an antialiased hidden
surface method", SIGGRAPH 1984) is the AND of its triangle's three edges' masks: bit
a + nx b set where subsample (i + (a + 0.5) / nx, j + (b + 0.5) / ny) passes the edge's
test (raster.edge_value and raster.covers, the top-left rule included). Here all of a
grid's subsamples are tested at once: the edge values of every lane are computed with
the same floating-point operations, in the same order, as raster.edge_value computes
one, and the lanes' outcomes become the mask's bits in one move, so the mask is the
scalar loop's to the bit (tests/renderer/test_abuffer.py holds every grid to it).

Written as LLVM IR because Numba's scalar code does not vectorise it: compiled from
Python, a 4x4 mask was sixteen chains of compare, set and merge, some 200 instructions;
as vectors it is one subtraction, multiplication and comparison per register of lanes
and a move of the comparison's bits. The A-buffer's fragment pass, interleaved with
the written-out scalar masks it replaces, the same lists: the 99k height field at 4x4
79 to 52 ms, at 8x8 212 to 88; the bunny at 4x4 117 to 78; cornell-box at 4x8 31 to 29.
The cold compile of every kernel went from 51 to 39 s with the scalar masks gone.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from scenes.sampling import GRIDS

from .lanes import covers, edge_values, splat


def _grid_edge_mask(nx: int, ny: int):
    """The mask intrinsic of the nx x ny grid: (ox, oy, dx, dy, sign, top_left) of an
    edge (raster.triangle_edges), and the pixel's corner (float(i), float(j))."""
    lanes = nx * ny
    columns = [(k % nx + 0.5) / nx for k in range(lanes)]
    rows = [(k // nx + 0.5) / ny for k in range(lanes)]

    @intrinsic
    def edge_mask(typingctx, ox, oy, dx, dy, sign, top_left, px, py):
        f64 = types.float64
        signature = types.uint64(f64, f64, f64, f64, f64, types.boolean, f64, f64)

        def codegen(context, builder, signature, args):
            ox, oy, dx, dy, sign, top_left, px, py = args
            doubles = ir.VectorType(ir.DoubleType(), lanes)
            edge = (splat(builder, value, lanes) for value in (ox, oy, dx, dy, sign))
            # px = i + offset and py = j + offset, as the scalar loop adds them
            value = edge_values(builder, *edge, builder.fadd(splat(builder, px, lanes), ir.Constant(doubles, columns)),
                                builder.fadd(splat(builder, py, lanes), ir.Constant(doubles, rows)))
            inside = covers(builder, value, splat(builder, top_left, lanes, ir.IntType(1)))
            # lane k is bit k of the integer (LLVM's order for a vector of bits)
            bits = builder.bitcast(inside, ir.IntType(lanes))
            return bits if lanes == 64 else builder.zext(bits, ir.IntType(64))

        return signature, codegen

    return edge_mask


EDGE_MASKS = {samples: _grid_edge_mask(nx, ny) for samples, (nx, ny) in GRIDS.items() if samples > 1}
edge_mask_2x2 = EDGE_MASKS[4]
edge_mask_4x4 = EDGE_MASKS[16]
edge_mask_8x4 = EDGE_MASKS[32]
edge_mask_8x8 = EDGE_MASKS[64]


@intrinsic
def corner_tests(typingctx, edge_a, edge_b, edge_c, x0, x1, y0, y1):
    """The three edges (raster.triangle_edges) at the four corners (x0 or x1, y0 or y1)
    of a box, on one vector of twelve lanes: bit 4 e + c (edge e, corner c = x + 2 y)
    of three masks, the edge value > 0 (bits 0-11), < 0 (bits 16-27), and passing
    raster.covers (bits 32-43)."""
    f64 = types.float64
    signature = types.uint64(edge_a, edge_b, edge_c, f64, f64, f64, f64)
    lanes = 16  # twelve used; the last four repeat edge c

    def codegen(context, builder, signature, args):
        edges = args[:3]
        x0, x1, y0, y1 = args[3:]
        i32 = ir.IntType(32)
        doubles = ir.VectorType(ir.DoubleType(), lanes)

        def gather(values, pattern, element=ir.DoubleType()):
            # four values into the lanes that `pattern` names
            four = ir.VectorType(element, 4)
            vector = ir.Constant(four, ir.Undefined)
            for k, value in enumerate(values):
                vector = builder.insert_element(vector, value, ir.Constant(i32, k))
            return builder.shuffle_vector(vector, ir.Constant(four, ir.Undefined),
                                          ir.Constant(ir.VectorType(i32, lanes), pattern))

        by_edge = [min(k // 4, 2) for k in range(lanes)]

        def field(index, element=ir.DoubleType()):
            return gather([builder.extract_value(edge, index) for edge in edges] + [builder.extract_value(edges[2], index)],
                          by_edge, element)

        ox, oy, dx, dy, sign = (field(k) for k in range(5))
        top_left = field(5, ir.IntType(1))
        px = gather([x0, x1, x0, x1], [k % 2 for k in range(lanes)])
        py = gather([y0, y0, y1, y1], [k % 4 for k in range(lanes)])
        value = edge_values(builder, ox, oy, dx, dy, sign, px, py)
        zero = ir.Constant(doubles, [0.0] * lanes)
        above = builder.fcmp_ordered(">", value, zero)
        below = builder.fcmp_ordered("<", value, zero)
        covered = covers(builder, value, top_left)
        i64 = ir.IntType(64)

        def bits(mask, shift):
            word = builder.zext(builder.bitcast(mask, ir.IntType(lanes)), i64)
            return builder.shl(builder.and_(word, ir.Constant(i64, 0xFFF)), ir.Constant(i64, shift))

        return builder.or_(bits(above, 0), builder.or_(bits(below, 16), bits(covered, 32)))

    return signature, codegen
