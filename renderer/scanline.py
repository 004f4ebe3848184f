"""The scan-line visible-surface method.

Source: the seed, "Scan line method" (an image-space method keeping depth information
for one scan line at a time, with an edge table, a polygon table, an active edge list
sorted by x, and a per-surface flag turned on at a surface's left edge and off at its
right edge; depth calculations only where several flags are on, Fig. 13-10);
W. J. Bouknight, "A procedure for generation of three-dimensional half-toned computer
graphics presentations", CACM 1970; Watkins' scan-line algorithm (1970).

The book's data structures, by name:

- the **edge table**: every non-horizontal projected edge, bucketed by its first scan
  line, with its x at that line, its inverse slope 1/m, its last scan line and the
  surface it bounds;
- the **polygon table**: per surface (a raster triangle, its source triangle and
  polygon id kept) the plane A x + B y + C z + D = 0 of z = q, the affine depth of
  screen space (1/z_eye under perspective, z_eye under orthographic projection:
  DESIGN.md), stored solved for z as z = z0 + (dz/dx) x + (dz/dy) y
  (depth_keys.depth_plane, the form every method evaluates), so that along a line z is
  affine in x;
- the **active edge list**: the edges crossing the current scan line, sorted by
  increasing x, x updated incrementally (x += 1/m) from line to line;
- the **flag** per surface: on from its left edge to its right edge on this line.

The textbook kernel (scanline_textbook.py) keeps these structures as the book does,
with the edge table and the active edge list written here. This one, `scan_lines`, keeps
the polygon table and the flags, but finds a line's surfaces from an active surface
list (the surfaces bucketed by their first line, dropped after their last,
`surface_buckets`), and orders the line's crossings by pixel (`order_by_pixel`): that
ordering was all the active edge list was for, and keeping it sorted cost more than the
rest of the line (docs/decisions/2026-12-25-scanline-speed.md). Both give the same
surface at every pixel, to the bit.

Agreement with the depth buffer, pixel for pixel: the active edge list only *orders*
the crossings. Where a surface's span starts and ends on a line is decided by the
depth buffer's own predicate (raster.row_span: the edge functions with the top-left
rule at pixel centres, never an accumulated 1/m), and depths use the same key
(depth_keys.depth_key) and the same tie rule (the surface drawn first wins).

Between consecutive crossings the set of surfaces whose flags are on is constant.
One surface on: its span is filled with no depth calculation. Several: their depths are
compared; because z is affine along the line, the pixel where another surface's depth
line may cross below the winner's is computed, and the span is split there
(interpenetrating polygons come out right without pre-splitting the scene). The winner
holds across crossings until that pixel: where only new surfaces turn on, each is
compared with the winner alone, and every surface on is compared again only where the
winner turns off, a new surface is nearer, or a predicted crossing is reached.
With a quantised depth buffer (float32, fixed24, reversed32) keys are not affine, so
those spans compare depths per pixel instead.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .depth_keys import DEPTH_FLOAT64, depth_key, depth_plane, plane_q
from .fast.banded_depth_buffer import triangle_row_spans
from .raster import oriented_triangle, pixel_bounds

ENTER, LEAVE = 1, 0

# Two surfaces whose eye depths at a pixel differ by less than this (relative) are a
# tie: both methods resolve ties to the surface drawn first, but they compute depth by
# different roundings (plane equation here, edge-function weights in the depth
# buffer), so at a tie they may pick different surfaces. Comparisons count such pixels
# as ties, not as disagreements. Only coplanar (or touching) surfaces produce them.
TIE_TOLERANCE = 1e-9


@njit(cache=True, error_model="numpy")
def polygon_table(screen, q, width, height):
    """Per raster triangle: the plane of z = q in screen space, and its pixel bounds.

    Returns (plane (R, 3): depth_keys.depth_plane's (q0, dq/dx, dq/dy), NaN where
    degenerate; bounds (R, 4) i_lo, i_hi, j_lo, j_hi; empty where i_lo > i_hi
    or j_lo > j_hi), oriented screen vertices (R, 3, 2) with positive area (b and c
    swapped where needed, as the depth buffer does), and the count of degenerate ones.
    """
    count = screen.shape[0]
    return polygon_table_into(screen, q, width, height, np.empty((count, 3)), np.empty((count, 4), dtype=np.int64),
                              np.empty((count, 3, 2)))


@njit(cache=True, error_model="numpy")
def polygon_table_into(screen, q, width, height, plane, bounds, vertices):
    """`polygon_table` into arrays the caller gives, whatever they hold (the A-buffer
    reuses them from frame to frame, runtime/scratch.py; a degenerate triangle's
    vertices are left as they were)."""
    degenerate = 0
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            degenerate += 1
            plane[r, 0], plane[r, 1], plane[r, 2] = np.nan, np.nan, np.nan
            bounds[r, 0], bounds[r, 1], bounds[r, 2], bounds[r, 3] = 0, -1, 0, -1
            continue
        vertices[r, 0, 0], vertices[r, 0, 1] = xa, ya
        vertices[r, 1, 0], vertices[r, 1, 1] = xb, yb
        vertices[r, 2, 0], vertices[r, 2, 1] = xc, yc
        plane[r, 0], plane[r, 1], plane[r, 2] = depth_plane(xa, ya, xb, yb, xc, yc, qa, qb, qc)
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        bounds[r, 0], bounds[r, 1], bounds[r, 2], bounds[r, 3] = i_lo, i_hi, j_lo, j_hi
    return plane, bounds, vertices, degenerate


@njit(cache=True, error_model="numpy", inline="always")
def _edge_lines(vertices, bounds, r, k):
    """Edge k of surface r (from vertex k to vertex k + 1), lowest vertex first, and the
    scan lines it crosses within the surface's rows: (xa, ya, xb, yb, first, last),
    first > last where it crosses none (horizontal, or between two lines)."""
    xa, ya = vertices[r, k, 0], vertices[r, k, 1]
    xb, yb = vertices[r, (k + 1) % 3, 0], vertices[r, (k + 1) % 3, 1]
    if ya == yb:
        return xa, ya, xb, yb, 1, 0  # horizontal: never crossed by a scan line
    if ya > yb:
        xa, ya, xb, yb = xb, yb, xa, ya
    line_first = max(bounds[r, 2], int(math.ceil(min(max(ya - 0.5, -1e9), 1e9))))
    line_last = min(bounds[r, 3], int(math.floor(min(max(yb - 0.5, -1e9), 1e9))))
    return xa, ya, xb, yb, line_first, line_last


@njit(cache=True, error_model="numpy")
def edge_table(vertices, bounds, height):
    """Every non-horizontal edge that crosses a scan line, bucketed by its first scan line.

    Returns (bucket_start (H + 1,), and per edge in bucket order: x at its first line,
    inverse slope dx/dy, first line, last line, surface). Two passes over the edges,
    the first counting each bucket, the second writing each edge into its place (a
    counting sort: each bucket in surface order).
    """
    count = vertices.shape[0]
    bucket_start = np.zeros(height + 1, dtype=np.int64)
    for r in range(count):
        if bounds[r, 0] > bounds[r, 1] or bounds[r, 2] > bounds[r, 3]:
            continue
        for k in range(3):
            line_first, line_last = _edge_lines(vertices, bounds, r, k)[4:]
            if line_first <= line_last:
                bucket_start[line_first + 1] += 1
    for j in range(height):
        bucket_start[j + 1] += bucket_start[j]
    n = bucket_start[height]
    x_first = np.empty(n)
    inverse_slope = np.empty(n)
    first = np.empty(n, dtype=np.int64)
    last = np.empty(n, dtype=np.int64)
    surface = np.empty(n, dtype=np.int64)
    fill = bucket_start[:-1].copy()
    for r in range(count):
        if bounds[r, 0] > bounds[r, 1] or bounds[r, 2] > bounds[r, 3]:
            continue
        for k in range(3):
            xa, ya, xb, yb, line_first, line_last = _edge_lines(vertices, bounds, r, k)
            if line_first > line_last:
                continue
            e = fill[line_first]
            fill[line_first] += 1
            slope = (xb - xa) / (yb - ya)
            x_first[e] = xa + slope * (line_first + 0.5 - ya)
            inverse_slope[e] = slope
            first[e] = line_first
            last[e] = line_last
            surface[e] = r
    return bucket_start, x_first, inverse_slope, first, last, surface


@njit(cache=True, error_model="numpy")
def update_active_edges(active_edges, n_active, x, j, bucket_start, et_inverse_slope, et_last):
    """The active edge list from the previous scan line's to line j's; returns its length.

    Drops the edges whose last line has passed, steps the others' x by 1/m, and merges in
    the edge table's bucket for line j, all by x. The order is that of a stable sort of
    the kept edges followed by the bucket (equal x keep that order), made in near-linear
    time: the kept edges were sorted on the line before and 1/m swaps only a few, so an
    insertion sort fixes them; the bucket is sorted on its own and merged, where an
    insertion sort of the new edges would carry each across the whole list.
    """
    kept = 0
    for k in range(n_active):
        e = active_edges[k]
        if et_last[e] >= j:
            x[e] += et_inverse_slope[e]
            active_edges[kept] = e
            kept += 1
    for k in range(1, kept):
        e = active_edges[k]
        m = k - 1
        while m >= 0 and x[active_edges[m]] > x[e]:
            active_edges[m + 1] = active_edges[m]
            m -= 1
        active_edges[m + 1] = e
    first, count = bucket_start[j], bucket_start[j + 1] - bucket_start[j]
    if count == 0:
        return kept
    order = np.argsort(x[first:first + count], kind="mergesort")  # stable: bucket order at equal x
    # merged from the back: at equal x a kept edge stays before a new one
    i, m = kept - 1, count - 1
    for w in range(kept + count - 1, -1, -1):
        if m < 0:
            break
        new = first + order[m]
        if i >= 0 and x[active_edges[i]] > x[new]:
            active_edges[w] = active_edges[i]
            i -= 1
        else:
            active_edges[w] = new
            m -= 1
    return kept + count


@njit(cache=True, error_model="numpy")
def surface_spans(vertices, bounds, height):
    """Each surface's span [lo, hi) on each of its rows j_lo..j_hi: the pixels the depth
    buffer's predicate gives (raster.row_span's, to the bit), found for all of a
    surface's rows at once rather than row by row as the scan line meets it, as the
    depth buffer finds them (banded_depth_buffer.triangle_row_spans: a narrow box's
    pixels tested on vectors, which costs less than band_spans' set-up). Returns (first (R + 1,): surface s's rows start at first[s], lo, hi)."""
    count = vertices.shape[0]
    first = np.zeros(count + 1, dtype=np.int64)
    for s in range(count):
        rows = bounds[s, 3] - bounds[s, 2] + 1 if bounds[s, 0] <= bounds[s, 1] else 0
        first[s + 1] = first[s] + max(rows, 0)
    lo = np.empty(first[count] + 1, dtype=np.int32)  # one more: a narrow pair may write past the last row
    hi = np.empty(first[count] + 1, dtype=np.int32)
    unsettled = np.empty(height + 1, dtype=np.bool_)
    for s in range(count):
        rows = first[s + 1] - first[s]
        if rows <= 0:
            continue
        at = first[s]
        triangle_row_spans(vertices[s, 0, 0], vertices[s, 0, 1], vertices[s, 1, 0], vertices[s, 1, 1],
                           vertices[s, 2, 0], vertices[s, 2, 1], bounds[s, 2], rows, bounds[s, 0], bounds[s, 1],
                           lo[at:at + rows + 1], hi[at:at + rows + 1], unsettled)
    return first, lo[:first[count]], hi[:first[count]]


@njit(cache=True, error_model="numpy")
def surface_buckets(bounds, height):
    """The surfaces that cover a pixel centre (non-empty bounds), bucketed by their first
    scan line, each bucket in drawing order (a counting sort): (bucket_start (H + 1,),
    surfaces)."""
    bucket_start = np.zeros(height + 1, dtype=np.int64)
    for s in range(bounds.shape[0]):
        if bounds[s, 0] <= bounds[s, 1] and bounds[s, 2] <= bounds[s, 3]:
            bucket_start[bounds[s, 2] + 1] += 1
    for j in range(height):
        bucket_start[j + 1] += bucket_start[j]
    fill = bucket_start[:-1].copy()
    bucketed = np.empty(bucket_start[height], dtype=np.int64)
    for s in range(bounds.shape[0]):
        if bounds[s, 0] <= bounds[s, 1] and bounds[s, 2] <= bounds[s, 3]:
            bucketed[fill[bounds[s, 2]]] = s
            fill[bounds[s, 2]] += 1
    return bucket_start, bucketed


@njit(cache=True, error_model="numpy", inline="always")
def _depth_at(plane, s, px, py, perspective, near, far, mode):
    """The depth-buffer key of surface s at (px, py), as the depth buffer computes it."""
    return depth_key(plane_q(plane[s, 0], plane[s, 1], plane[s, 2], px, py), perspective, near, far, mode)


# A bound on the rounding of one key's evaluation, relative to the magnitudes it is
# computed from (plane_q's three terms, then depth_key's affine map): a few ulps each.
KEY_ROUNDING = 16 * 2.0**-52


@njit(cache=True, error_model="numpy", inline="always")
def _q_magnitude(plane, s, px, py):
    """The magnitudes plane_q sums for surface s at (px, py), which bound its rounding."""
    return abs(plane[s, 0]) + abs(plane[s, 2] * py) + abs(plane[s, 1] * px)


@njit(cache=True, error_model="numpy")
def order_by_pixel(n, raw_at, raw_kind, raw_surface, count, at, kind, surface):
    """The n events (pixel, kind, surface) ordered by pixel, ties in the order met: a
    counting sort over the line's columns, linear where an insertion sort carried each
    event across all the spans still open to its left. count: (width + 2,) scratch."""
    if n == 0:
        return
    first = raw_at[0]
    last = raw_at[0]
    for k in range(n):
        first = min(first, raw_at[k])
        last = max(last, raw_at[k])
    for c in range(last - first + 2):
        count[c] = 0
    for k in range(n):
        count[raw_at[k] - first + 1] += 1
    for c in range(1, last - first + 2):
        count[c] += count[c - 1]
    for k in range(n):
        c = raw_at[k] - first
        place = count[c]
        count[c] += 1
        at[place], kind[place], surface[place] = raw_at[k], raw_kind[k], raw_surface[k]


# a pixel no scan line reaches: "the winner holds to the end of the line"
NEVER = 1 << 62


@njit(cache=True, error_model="numpy", inline="always")
def _nearest(on, n_on, plane, px, py, perspective, near, far, mode, keys_on):
    """The nearest of the n_on surfaces `on` at (px, py), the surface drawn first at equal
    keys, and its key; every surface's key into keys_on."""
    best = -1
    best_key = np.inf
    for m in range(n_on):
        s = on[m]
        keys_on[m] = _depth_at(plane, s, px, py, perspective, near, far, mode)
        if keys_on[m] < best_key or (keys_on[m] == best_key and s < best):
            best, best_key = s, keys_on[m]
    return best, best_key


@njit(cache=True, error_model="numpy", inline="always")
def _reach(plane, s, best, key, best_key, i, far_px, py, key_per_q):
    """The first pixel from i + 1 on where surface s (key at pixel i) may come nearer than
    `best` (best_key there), one pixel early at worst, or NEVER where their gap only
    widens. Each key is evaluated with rounding, so a gap within `noise` of zero (surfaces
    near coplanar) gives i + 1: decided pixel by pixel, as the textbook loop decides it
    (scanline_textbook.py). The magnitudes are taken at far_px, the row's farthest pixel."""
    gap = key - best_key  # >= 0: best is the nearest at pixel i
    noise = KEY_ROUNDING * (abs(key_per_q) * (_q_magnitude(plane, s, far_px, py) + _q_magnitude(plane, best, far_px, py))
                            + abs(key) + abs(best_key) + 1.0)
    if gap <= noise:
        return i + 1
    rate = (plane[s, 1] - plane[best, 1]) * key_per_q  # how fast the gap closes
    if rate <= 0.0:
        return NEVER
    return max(i + int(math.floor(min((gap - noise) / rate, 1e9))), i + 1)


@njit(cache=True, error_model="numpy")
def scan_lines(screen, q, width, height, perspective, near, far, mode):
    """The scan-line method over every raster triangle.

    Returns (winner (H, W) int32 raster index or -1, counters: spans, pixels filled without
    a depth calculation, depth calculations, span splits, degenerate triangles).
    """
    plane, bounds, vertices, degenerate = polygon_table(screen, q, width, height)
    return scan_lines_of_table(plane, bounds, vertices, degenerate, width, height, perspective, near, far, mode)


@njit(cache=True, error_model="numpy")
def scan_lines_of_table(plane, bounds, vertices, degenerate, width, height, perspective, near, far, mode):
    """`scan_lines` from its polygon table (`polygon_table`'s four results), which the
    pipeline fills into arrays it reuses (runtime/scratch.py). The bounds of surfaces that
    cover no pixel centre are emptied."""
    span_first, span_lo, span_hi = surface_spans(vertices, bounds, height)
    for s in range(vertices.shape[0]):
        covered = False
        for at in range(span_first[s], span_first[s + 1]):
            covered = covered or span_hi[at] > span_lo[at]
        if not covered:  # no pixel centre on any row: its edges would turn no flag on
            bounds[s, 0], bounds[s, 1] = 0, -1
    bucket_start, bucketed = surface_buckets(bounds, height)
    winner = np.full((height, width), -1, dtype=np.int32)  # as the depth buffer's: one type for the shading kernels
    n_surfaces = vertices.shape[0]
    flag = np.zeros(n_surfaces, dtype=np.bool_)
    # the surfaces whose rows include the current line, with their last line and where
    # their spans' rows start (span_first[s] - first line), kept side by side
    active = np.empty(n_surfaces, dtype=np.int64)
    active_last = np.empty(n_surfaces, dtype=np.int64)
    active_rows = np.empty(n_surfaces, dtype=np.int64)
    n_active = 0
    raw_at = np.empty(2 * n_surfaces, dtype=np.int64)  # a line's events as the walk meets them
    raw_kind = np.empty(2 * n_surfaces, dtype=np.int64)
    raw_surface = np.empty(2 * n_surfaces, dtype=np.int64)
    column_count = np.empty(width + 2, dtype=np.int64)
    event_at = np.empty(2 * n_surfaces, dtype=np.int64)  # and ordered by pixel
    event_kind = np.empty(2 * n_surfaces, dtype=np.int64)
    event_surface = np.empty(2 * n_surfaces, dtype=np.int64)
    on = np.empty(n_surfaces, dtype=np.int64)  # the surfaces whose flag is on
    place_on = np.empty(n_surfaces, dtype=np.int64)  # where each of them is in `on`
    entered = np.empty(n_surfaces, dtype=np.int64)  # those turned on at the current crossing
    keys_on = np.empty(n_surfaces)
    # d(key)/d(q), signed so that a positive gap closing rate means "comes nearer":
    # perspective keys fall as q = 1/z_eye grows, orthographic keys grow with q = z_eye
    key_per_q = far * near / (far - near) if perspective else -1.0 / (far - near)
    row_far = width - 0.5  # the farthest pixel centre of a row: bounds the keys' magnitudes on it
    spans = 0
    coherent_pixels = 0
    depth_calculations = 0
    splits = 0
    for j in range(height):
        py = j + 0.5
        kept = 0
        for k in range(n_active):
            if active_last[k] >= j:
                active[kept], active_last[kept], active_rows[kept] = active[k], active_last[k], active_rows[k]
                kept += 1
        for b in range(bucket_start[j], bucket_start[j + 1]):
            s = bucketed[b]
            active[kept], active_last[kept], active_rows[kept] = s, bounds[s, 3], span_first[s] - bounds[s, 2]
            kept += 1
        n_active = kept
        # a surface's flag turns on at its left edge and off at its right edge, at the
        # pixels the exact predicate gives; the crossings are walked left to right
        n_events = 0
        for k in range(n_active):
            s = active[k]
            at = active_rows[k] + j
            lo, hi = span_lo[at], span_hi[at]
            if lo >= hi:
                continue
            raw_at[n_events], raw_kind[n_events], raw_surface[n_events] = lo, ENTER, s
            raw_at[n_events + 1], raw_kind[n_events + 1], raw_surface[n_events + 1] = hi, LEAVE, s
            n_events += 2
        order_by_pixel(n_events, raw_at, raw_kind, raw_surface, column_count, event_at, event_kind, event_surface)
        n_on = 0
        best = -1  # the nearest surface of `on` at every pixel before valid_until (float64 keys)
        valid_until = 0
        k = 0
        while k < n_events:
            start = event_at[k]
            winner_left = False
            n_entered = 0
            while k < n_events and event_at[k] == start:
                s = event_surface[k]
                if event_kind[k] == ENTER:
                    flag[s] = True
                    on[n_on] = s
                    place_on[s] = n_on
                    n_on += 1
                    entered[n_entered] = s
                    n_entered += 1
                else:
                    flag[s] = False
                    m = place_on[s]  # the last one takes its place
                    on[m] = on[n_on - 1]
                    place_on[on[m]] = m
                    n_on -= 1
                    winner_left = winner_left or s == best
                k += 1
            if n_on == 0:
                best = -1
            if n_on == 0 or k >= n_events:
                continue
            end = event_at[k]
            spans += 1
            if n_on == 1:
                best, valid_until = on[0], NEVER
                for i in range(start, end):
                    winner[j, i] = best
                coherent_pixels += end - start
                continue
            if mode != DEPTH_FLOAT64:
                # quantised keys are not affine along the line: compare at every pixel
                for i in range(start, end):
                    best, best_key = _nearest(on, n_on, plane, i + 0.5, py, perspective, near, far, mode, keys_on)
                    depth_calculations += n_on
                    winner[j, i] = best
                best = -1
                continue
            # The depth lines are straight, so the winner stays the winner up to the first
            # pixel where another surface may come nearer (_reach). Where only new
            # surfaces turned on and the winner still holds, each is compared with the
            # winner alone; otherwise every surface on is compared.
            evaluate = winner_left or best < 0 or valid_until <= start
            if not evaluate:
                px = start + 0.5
                best_key = _depth_at(plane, best, px, py, perspective, near, far, mode)
                depth_calculations += 1
                for t in range(n_entered):
                    e = entered[t]
                    key = _depth_at(plane, e, px, py, perspective, near, far, mode)
                    depth_calculations += 1
                    if key < best_key or (key == best_key and e < best):
                        evaluate = True
                        break
                    valid_until = min(valid_until, _reach(plane, e, best, key, best_key, start, row_far, py, key_per_q))
            i = start
            while i < end:
                if evaluate:
                    previous = best
                    best, best_key = _nearest(on, n_on, plane, i + 0.5, py, perspective, near, far, mode, keys_on)
                    depth_calculations += n_on
                    if i > start and best != previous:
                        splits += 1
                    valid_until = NEVER
                    for m in range(n_on):
                        s = on[m]
                        if s != best:
                            valid_until = min(valid_until, _reach(plane, s, best, keys_on[m], best_key, i, row_far,
                                                                  py, key_per_q))
                            if valid_until == i + 1:
                                break
                stop = min(valid_until, end)
                for p in range(i, stop):
                    winner[j, p] = best
                i = stop
                evaluate = True
    return winner, spans, coherent_pixels, depth_calculations, splits, degenerate
