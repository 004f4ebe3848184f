"""Edge functions and the top-left fill rule: the one coverage predicate.

Source: J. Pineda, "A Parallel Algorithm for Polygon Rasterization", SIGGRAPH 1988
(edge functions), and the top-left rule of Direct3D / OpenGL rasterisation.
Conventions (DESIGN.md): screen x right, y down, in pixels; samples at pixel centres
(i + 0.5, j + 0.5) or at the A-buffer's subsample positions; every renderer that asks
"does this sample belong to this triangle" goes through `setup_edge` / `edge_value` /
`covers` here.

Watertightness: a sample on an edge shared by two triangles must belong to exactly
one of them. The top-left rule decides which; for it to work in floating point, the
two triangles must see *exactly* opposite edge-function values. An edge is therefore
always evaluated from its lexicographically smaller end point, and negated for the
other direction, so E_ab(p) == -E_ba(p) bit for bit.

Compile time: the helpers that take only scalars are plain `njit` functions, not
`inline="always"`. Numba inlines those at its own IR level and types the callee again at
every call site; LLVM's inliner inlines them anyway. Measured: the depth buffer compiled
in 7 s instead of 17 s, at the same speed, and a cold warm-up of every kernel in 59 s
instead of 102 s. `oriented_triangle` takes arrays, so it stays inlined: a Numba call
that passes arrays pays reference counting on each of them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def setup_edge(ax, ay, bx, by):
    """The edge a -> b in canonical form (ox, oy, dx, dy, sign), see `edge_value`."""
    if ax < bx or (ax == bx and ay < by):
        return ax, ay, bx - ax, by - ay, 1.0
    return bx, by, ax - bx, ay - by, -1.0


@njit(cache=True)
def edge_value(ox, oy, dx, dy, sign, px, py):
    """(b - a) x (p - a), evaluated from the canonical end point o.

    Positive where p lies on the interior side of a -> b; with y down, a triangle
    whose three values are positive inside is clockwise on screen.
    """
    return sign * (dx * (py - oy) - dy * (px - ox))


@njit(cache=True)
def edge_function(ax, ay, bx, by, px, py):
    ox, oy, dx, dy, sign = setup_edge(ax, ay, bx, by)
    return edge_value(ox, oy, dx, dy, sign, px, py)


@njit(cache=True)
def is_top_left(ax, ay, bx, by):
    """Whether samples exactly on edge a -> b (interior on the positive side) are inside.

    Top edge: horizontal with the interior below it (dy == 0, dx > 0); left edge: the
    interior to its right (dy < 0), with y pointing down.
    """
    dx = bx - ax
    dy = by - ay
    return (dy == 0.0 and dx > 0.0) or dy < 0.0


@njit(cache=True)
def covers(e, top_left):
    return e > 0.0 or (e == 0.0 and top_left)


@njit(cache=True)
def oriented(x0, y0, x1, y1, x2, y2):
    """Twice the signed area with the vertex order made positive, and whether b and c swap.

    Returns (area2, swapped). area2 == 0 (or NaN): degenerate on screen, covers nothing.
    """
    area2 = edge_function(x0, y0, x1, y1, x2, y2)
    if area2 < 0.0:
        return -area2, True
    return area2, False


@njit(cache=True, inline="always")
def oriented_triangle(screen, q, r):
    """Raster triangle r (0 <= r < len(screen): it is read unsigned, so a negative r
    does not count from the end) with its vertex order made positive (b and c swapped
    if needed), as every method orders it: (xa, ya, xb, yb, xc, yc, qa, qb, qc,
    area2); area2 <= 0 (or NaN): degenerate."""
    u = np.uint64(r)  # unsigned: no fix-up of a negative index in every load
    xa, ya = screen[u, 0, 0], screen[u, 0, 1]
    xb, yb = screen[u, 1, 0], screen[u, 1, 1]
    xc, yc = screen[u, 2, 0], screen[u, 2, 1]
    qa, qb, qc = q[u, 0], q[u, 1], q[u, 2]
    area2, swapped = oriented(xa, ya, xb, yb, xc, yc)
    if swapped:
        xb, yb, xc, yc = xc, yc, xb, yb
        qb, qc = qc, qb
    return xa, ya, xb, yb, xc, yc, qa, qb, qc, area2


@njit(cache=True)
def triangle_edges(xa, ya, xb, yb, xc, yc):
    """The three edges of an oriented triangle, set up once for all its samples: each
    (origin x, origin y, dx, dy, sign, top-left), in the order every method uses
    (a: b -> c, b: c -> a, c: a -> b)."""
    oxa, oya, dxa, dya, sa = setup_edge(xb, yb, xc, yc)
    oxb, oyb, dxb, dyb, sb = setup_edge(xc, yc, xa, ya)
    oxc, oyc, dxc, dyc, sc = setup_edge(xa, ya, xb, yb)
    return (
        (oxa, oya, dxa, dya, sa, is_top_left(xb, yb, xc, yc)),
        (oxb, oyb, dxb, dyb, sb, is_top_left(xc, yc, xa, ya)),
        (oxc, oyc, dxc, dyc, sc, is_top_left(xa, ya, xb, yb)),
    )


@njit(cache=True)
def sample_inside(edges, px, py):
    """(covered, ea, eb, ec): the shared predicate at one sample, with the three edge
    values (the unnormalised barycentrics) where it holds; stops at the first edge that
    fails."""
    edge_a, edge_b, edge_c = edges
    ea = edge_value(edge_a[0], edge_a[1], edge_a[2], edge_a[3], edge_a[4], px, py)
    if not covers(ea, edge_a[5]):
        return False, ea, 0.0, 0.0
    eb = edge_value(edge_b[0], edge_b[1], edge_b[2], edge_b[3], edge_b[4], px, py)
    if not covers(eb, edge_b[5]):
        return False, ea, eb, 0.0
    ec = edge_value(edge_c[0], edge_c[1], edge_c[2], edge_c[3], edge_c[4], px, py)
    return covers(ec, edge_c[5]), ea, eb, ec


@njit(cache=True, error_model="numpy", inline="always")
def inside_branch_free(edges, px, py):
    """`sample_inside`'s answer, to the bit, with no branch on the outcome: every edge
    is tested, for the loops that test a row of samples on vectors."""
    edge_a, edge_b, edge_c = edges
    oxa, oya, dxa, dya, sa, ta = edge_a
    oxb, oyb, dxb, dyb, sb, tb = edge_b
    oxc, oyc, dxc, dyc, sc, tc = edge_c
    ea = edge_value(oxa, oya, dxa, dya, sa, px, py)
    eb = edge_value(oxb, oyb, dxb, dyb, sb, px, py)
    ec = edge_value(oxc, oyc, dxc, dyc, sc, px, py)
    return (((ea > 0.0) | ((ea == 0.0) & ta)) & ((eb > 0.0) | ((eb == 0.0) & tb))
            & ((ec > 0.0) | ((ec == 0.0) & tc)))


@njit(cache=True)
def _clamp(x):
    # far off-screen vertices (an unbounded guard band) must not overflow int()
    return min(max(x, -1e9), 1e9)


@njit(cache=True)
def pixel_bounds(x0, y0, x1, y1, x2, y2, width, height):
    """Pixel index range whose centres can lie in the triangle's bounding box, clamped."""
    x_min = min(x0, min(x1, x2))
    x_max = max(x0, max(x1, x2))
    y_min = min(y0, min(y1, y2))
    y_max = max(y0, max(y1, y2))
    # centre i + 0.5 >= x_min  <=>  i >= x_min - 0.5
    i_lo = max(0, int(math.ceil(_clamp(x_min - 0.5))))
    i_hi = min(width - 1, int(math.floor(_clamp(x_max - 0.5))))
    j_lo = max(0, int(math.ceil(_clamp(y_min - 0.5))))
    j_hi = min(height - 1, int(math.floor(_clamp(y_max - 0.5))))
    return i_lo, i_hi, j_lo, j_hi


@njit(cache=True)
def coverage_count(screen, width, height):
    """How many triangles cover each pixel centre: (H, W) int64.

    The same predicate, evaluated the same way, as the depth buffer; tests use this to
    prove that a mesh tiling the screen covers every pixel centre exactly once.
    """
    count = np.zeros((height, width), dtype=np.int64)
    q = np.zeros((screen.shape[0], 3))
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            continue
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        for j in range(j_lo, j_hi + 1):
            for i in range(i_lo, i_hi + 1):
                if sample_inside(edges, i + 0.5, j + 0.5)[0]:
                    count[j, i] += 1
    return count


@njit(cache=True)
def _edge_run(xa, ya, xb, yb, py, i_lo, i_hi):
    """Pixels [lo, hi) of the row at height py whose centres pass the edge a -> b's test.

    Exactly `covers(edge_function(...))` per pixel: the edge function is monotone along
    a row in floating point too, so the boundary is found from the analytic crossing
    and then confirmed or moved by evaluating the predicate itself.
    """
    ox, oy, dx, dy, sign = setup_edge(xa, ya, xb, yb)
    top_left = is_top_left(xa, ya, xb, yb)
    slope = -sign * dy  # dE/dpx
    if slope == 0.0:
        if covers(edge_value(ox, oy, dx, dy, sign, i_lo + 0.5, py), top_left):
            return i_lo, i_hi + 1
        return i_lo, i_lo
    root = ox + dx * (py - oy) / dy  # E = 0 here, up to rounding
    guess = int(math.floor(_clamp(root - 0.5))) + 1
    c = min(max(guess, i_lo), i_hi + 1)
    if slope > 0.0:  # inside to the right: find the first pixel that passes
        while c > i_lo and covers(edge_value(ox, oy, dx, dy, sign, c - 0.5, py), top_left):
            c -= 1
        while c <= i_hi and not covers(edge_value(ox, oy, dx, dy, sign, c + 0.5, py), top_left):
            c += 1
        return c, i_hi + 1
    # inside to the left: find the first pixel that fails
    while c > i_lo and not covers(edge_value(ox, oy, dx, dy, sign, c - 0.5, py), top_left):
        c -= 1
    while c <= i_hi and covers(edge_value(ox, oy, dx, dy, sign, c + 0.5, py), top_left):
        c += 1
    return i_lo, c


@njit(cache=True)
def row_span(xa, ya, xb, yb, xc, yc, py, i_lo, i_hi):
    """Pixels [lo, hi) of a row covered by an oriented triangle (area2 > 0), within [i_lo, i_hi].

    The same pixels, to the bit, as the depth buffer's per-pixel test of the three edges.
    """
    lo_a, hi_a = _edge_run(xb, yb, xc, yc, py, i_lo, i_hi)
    lo_b, hi_b = _edge_run(xc, yc, xa, ya, py, i_lo, i_hi)
    lo_c, hi_c = _edge_run(xa, ya, xb, yb, py, i_lo, i_hi)
    lo = max(lo_a, max(lo_b, lo_c))
    hi = min(hi_a, min(hi_b, hi_c))
    if hi < lo:
        hi = lo
    return lo, hi


@njit(cache=True)
def _edge_rows_setup(ax, ay, bx, by):
    """`_edge_run`'s set-up of edge a -> b, with its kind: 1 bounds a row's span on the
    left (interior to the right), -1 on the right, 0 a horizontal edge."""
    ox, oy, dx, dy, sign = setup_edge(ax, ay, bx, by)
    slope = -sign * dy
    kind = 1 if slope > 0.0 else (-1 if slope < 0.0 else 0)
    return ox, oy, dx, dy, sign, is_top_left(ax, ay, bx, by), kind


@njit(cache=True)
def _edge_row(edge, py, column_lo, column_hi):
    """(lo, hi, settled) of one edge on one row: `_edge_run`'s guess and the two tests
    its loops begin with, computed whatever the outcome (no branch on it, so that a
    loop over rows runs on vectors); settled is False where a test would move the
    guess, and the caller then asks `_edge_run`.

    The columns are whole numbers held as doubles (column_lo, column_hi: the box's
    i_lo, i_hi), the same values as `_edge_run`'s integers: AVX2 converts between
    doubles and int64 one lane at a time, and this loop would make four such
    conversions an edge a row (docs/decisions/code-history.md). A NaN guess takes
    column_lo, as the integer's clamp took i_lo.
    """
    ox, oy, dx, dy, sign, top_left, kind = edge
    root = ox + dx * (py - oy) / (dy if kind != 0 else 1.0)
    guess = math.floor(_clamp(root - 0.5)) + 1.0
    c = min(max(column_lo, guess), column_hi + 1.0)
    if kind == 0:
        c = column_lo
    before = covers(edge_value(ox, oy, dx, dy, sign, c - 0.5, py), top_left)
    at = covers(edge_value(ox, oy, dx, dy, sign, c + 0.5, py), top_left)
    left_settled = (c == column_lo or not before) and (c > column_hi or at)
    right_settled = (c == column_lo or before) and (c > column_hi or not at)
    if kind > 0:
        return c, column_hi + 1.0, left_settled
    if kind < 0:
        return column_lo, c, right_settled
    # horizontal: the whole row or none of it, by its first pixel (c == column_lo)
    return column_lo, column_hi + 1.0 if at else column_lo, True


@njit(cache=True)
def band_spans(xa, ya, xb, yb, xc, yc, j0, n, i_lo, i_hi, lo_out, hi_out, unsettled):
    """`row_span` for the n rows from j0 (n <= len(lo_out)), into lo_out / hi_out.

    The same spans to the bit, found for all the rows at once
    (docs/decisions/code-history.md). Returns how many rows needed
    `row_span` itself (where a guess was off, as at a vertex on a pixel centre).
    The columns go out through int32, which AVX2 converts on vectors (a frame is far
    narrower than 2**31 pixels).
    """
    edge_a = _edge_rows_setup(xb, yb, xc, yc)
    edge_b = _edge_rows_setup(xc, yc, xa, ya)
    edge_c = _edge_rows_setup(xa, ya, xb, yb)
    column_lo, column_hi = float(i_lo), float(i_hi)
    for t in range(n):
        py = (j0 + t) + 0.5
        lo_a, hi_a, settled_a = _edge_row(edge_a, py, column_lo, column_hi)
        lo_b, hi_b, settled_b = _edge_row(edge_b, py, column_lo, column_hi)
        lo_c, hi_c, settled_c = _edge_row(edge_c, py, column_lo, column_hi)
        lo = max(lo_a, max(lo_b, lo_c))
        hi = min(hi_a, min(hi_b, hi_c))
        lo_out[t] = np.int32(lo)
        hi_out[t] = np.int32(hi if hi >= lo else lo)
        unsettled[t] = not (settled_a and settled_b and settled_c)
    redone = 0
    for t in range(n):
        if unsettled[t]:
            lo_out[t], hi_out[t] = row_span(xa, ya, xb, yb, xc, yc, (j0 + t) + 0.5, i_lo, i_hi)
            redone += 1
    return redone
