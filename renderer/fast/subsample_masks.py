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
and a move of the comparison's bits (docs/decisions/code-history.md).

Before any mask, the A-buffer's passes ask each pixel's corners which edges it lies
wholly inside or outside of. row_corner_states and row_whole_pixels ask it of a row's
pixels at once, neighbouring pixels sharing their corners' columns.
"""

from __future__ import annotations

from crossrender.scenes.sampling import GRIDS
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .lanes import covers, edge_values, folded_column_terms, folded_edge_values, splat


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


# The pixels of a row that row_corner_states and row_whole_pixels test at once: eight
# lanes of columns, which are the corners of seven pixels, or the grid corners of eight.
# Most of the A-buffer's rows are narrower: the 99k height field's and the bunny's boxes
# are 4 to 6 pixels wide.
STATE_ROW_PIXELS = 7
WHOLE_ROW_PIXELS = 8
_ROW_LANES = 8


def _row_columns(builder, x0, offset=None):
    """The lanes x0 + u (u < _ROW_LANES), each then + offset where one is given: float(i)
    exactly for a column i, and float(i) + offset as Numba adds an int and a float."""
    doubles = ir.VectorType(ir.DoubleType(), _ROW_LANES)
    columns = builder.fadd(splat(builder, x0, _ROW_LANES), ir.Constant(doubles, [float(u) for u in range(_ROW_LANES)]))
    return columns if offset is None else builder.fadd(columns, splat(builder, offset, _ROW_LANES))


def _lane_bits(builder, flags):
    """A vector of booleans as the low bits of an int64, lane u bit u."""
    return builder.zext(builder.bitcast(flags, ir.IntType(flags.type.count)), ir.IntType(64))


@intrinsic
def row_corner_states(typingctx, edge_a, edge_b, edge_c, x0, y0):
    """corner_tests' pixel states for the STATE_ROW_PIXELS pixels (x0 + k, y0) of a row at
    once (x0 and y0 whole numbers, as floats), from the three edges (raster.triangle_edges)
    at the row's corners x0 + u and y0 or y0 + 1, which neighbouring pixels share. Bit k:
    some edge's value is < 0 at all four corners of pixel k (none of its subsamples pass
    that edge); bit 8 + 8 e + k: edge e's value is > 0 at all four (all of them pass it).
    Where corner_tests computed twelve values per pixel, this computes six per column."""
    f64 = types.float64
    signature = types.int64(edge_a, edge_b, edge_c, f64, f64)

    def codegen(context, builder, signature, args):
        edges, (x0, y0) = args[:3], args[3:]
        i64 = ir.IntType(64)
        px = _row_columns(builder, x0)
        zero = ir.Constant(px.type, [0.0] * _ROW_LANES)
        rows = (y0, builder.fadd(y0, ir.Constant(ir.DoubleType(), 1.0)))
        one = ir.Constant(i64, 1)
        dead = ir.Constant(i64, 0)
        states = ir.Constant(i64, 0)
        for e, edge in enumerate(edges):
            above = below = ir.Constant(i64, -1)
            for py in rows:
                value = folded_edge_values(builder, edge, folded_column_terms(builder, edge, px), py)
                above = builder.and_(above, _lane_bits(builder, builder.fcmp_ordered(">", value, zero)))
                below = builder.and_(below, _lane_bits(builder, builder.fcmp_ordered("<", value, zero)))
            # pixel k's corners are columns k and k + 1; lane 7's column ends pixel 6
            above = builder.and_(above, builder.lshr(above, one))
            below = builder.and_(below, builder.lshr(below, one))
            dead = builder.or_(dead, below)
            states = builder.or_(states, builder.shl(above, ir.Constant(i64, 8 + 8 * e)))
        row = ir.Constant(i64, (1 << STATE_ROW_PIXELS) - 1)
        return builder.or_(builder.and_(dead, row), builder.and_(states, ir.Constant(i64, 0x7F7F7F00)))

    return signature, codegen


@intrinsic
def row_whole_pixels(typingctx, edge_a, edge_b, edge_c, x0, x_lo, x_hi, y_lo, y_hi):
    """For the WHOLE_ROW_PIXELS pixels x0 + k of a row (x0 a whole number, as a float):
    bit k where every edge (raster.triangle_edges) passes raster.covers at the four
    corners (x0 + k + x_lo or x0 + k + x_hi, y_lo or y_hi) of the subsample grid: the
    pixels whose abuffer.pixel_mask is full (abuffer.opaque_prepass says why the
    corners decide), as corner_tests' bits 32-43 all set said it of one pixel."""
    f64 = types.float64
    signature = types.int64(edge_a, edge_b, edge_c, f64, f64, f64, f64, f64)

    def codegen(context, builder, signature, args):
        edges, (x0, x_lo, x_hi, y_lo, y_hi) = args[:3], args[3:]
        columns = (_row_columns(builder, x0, x_lo), _row_columns(builder, x0, x_hi))
        zero = ir.Constant(columns[0].type, [0.0] * _ROW_LANES)
        whole = ir.Constant(ir.VectorType(ir.IntType(1), _ROW_LANES), [1] * _ROW_LANES)
        for edge in edges:
            top_left = builder.extract_value(edge, 5)
            for px in columns:
                for py in (y_lo, y_hi):
                    value = folded_edge_values(builder, edge, folded_column_terms(builder, edge, px), py)
                    # raster.covers: >= 0 where top-left, else > 0; ordered, so NaN fails
                    passes = builder.select(top_left, builder.fcmp_ordered(">=", value, zero),
                                            builder.fcmp_ordered(">", value, zero))
                    whole = builder.and_(whole, passes)
        return _lane_bits(builder, whole)

    return signature, codegen
