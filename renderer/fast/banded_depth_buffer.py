"""The depth-buffer (z-buffer) visible-surface method.

Source: the seed, "Depth buffer method (Image space method)": two buffers, a depth
buffer and a frame buffer; each polygon is processed one at a time, and at each
projected pixel position its depth is compared with the stored one, the nearer
surface winning (E. Catmull, 1974). Here the frame buffer holds the *surface* that won
(a raster-triangle index); the illumination model runs afterwards, once per visible
pixel (shading.py), so overdraw costs no shading.

Conventions (DESIGN.md): samples at pixel centres with the top-left rule (raster.py);
the depth interpolated across the screen is an affine quantity of screen space (1/z_eye
under perspective, z_eye under orthographic projection), never eye depth itself; what
the buffer stores is a monotone function of it, chosen by `render.depth`:

- float64: d = NDC depth mapped to [0, 1] (smaller nearer), in float64;
- float32: the same d rounded to float32;
- fixed24: d quantised to 24-bit integers, as a classic hardware depth buffer;
- reversed32: 1 - d in float32 (larger nearer: the seed's own convention, and the
  reversed-Z trick that spends float32's exponent where perspective needs it).

Ties go to the surface drawn first (a strict test), so results do not depend on
rounding luck. The Frame still reports the exact eye depth of the winner.

Every method interpolates q the same way, from one plane per raster triangle solved for
q (`depth_plane`, evaluated as `plane_q`): the depth buffer, the scan-line method and
the A-buffer then compute the same key at the same sample to the bit.

Speed (profiled at 1024x1024, issue 12): the buffers are swept in horizontal bands of
rows that come through the core's caches in turn, every triangle listed in the bands it
touches in drawing order (so each pixel still sees the triangles in the same order),
and cleared a band at a time. A wide triangle's rows are filled span by span
(raster.band_spans gives exactly the per-pixel predicate's pixels, for a band's rows at
once) on vectors of SPAN_LANES pixels, every lane read and stored whole
(span_depth_test.py; for the float64 key, one copy per projection with no branch on it,
and one for float32 in perspective). Before a span is tested pixel by pixel, it and
then each 64-column piece of it are tested at once against a bound of
the depths stored there (N. Greene, M. Kass and G. Miller's hierarchical z-buffer,
SIGGRAPH 1993, in one level): behind many surfaces, most pieces are rejected without
reading a pixel.
A narrow triangle tests each row of its bounding box on vectors, NARROW pixels at once
(two rows of NARROW // 2 at once where the box is that narrow), and depth-tests the run
that passes; with the default float64 key, a box at most NARROW // 2 wide has both
rows' pixels tested, keyed and depth-tested at once (narrow_depth_test.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..depth_keys import (
    DEPTH_FLOAT32,
    DEPTH_FLOAT64,
    depth_key,
    depth_plane,
)
from ..raster import (
    band_spans,
    inside_branch_free,
    oriented,
    oriented_triangle,
    pixel_bounds,
    triangle_edges,
)
from .farthest_in_chunk import farthest_in_chunk
from .narrow_depth_test import narrow_pair_depth_test, pair_row_width
from .prefetch import prefetch_row
from .span_depth_test import SPAN_LANES, span_depth_test, span_depth_test_float32

# Rows per band, as a shift (a shift, not a run-time division, gives a row's band).
# 64 rows: a band's depth buffer stays in the core's L2 beside the band's winners,
# and fewer bands set up fewer triangles twice (figures: docs/decisions/code-history.md).
BAND_SHIFT = 6
# Columns per depth-bound chunk: the nearest-possible key of a span's piece is tested
# against the farthest key stored in its chunk of a row before any pixel is; a wider
# chunk rejects less, a narrower one spends more on its keys and bound
# (docs/decisions/code-history.md).
HIZ_COLUMNS = 64
_farthest_key_of_chunk = farthest_in_chunk(HIZ_COLUMNS)
# Triangles whose bounding box is narrower than this many pixels test all of a box row
# at once (_narrow_row_span): a band's span set-up costs more than a small box
# (docs/decisions/code-history.md).
NARROW = 16
# How many listed triangles ahead the drawing loop prefetches the records of (a band's
# list skips through the arrays wherever a mesh is not in screen order;
# docs/decisions/code-history.md).
PREFETCH_AHEAD = 6


@njit(cache=True, error_model="numpy", inline="always")
def _fill_span(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    """Depth-test pixels [lo, hi) of row j, all inside triangle r, against row depth_j
    of the depth buffer (j itself, or j's row in a band's buffer); returns the writes.

    The loop of the quantised modes and of frames narrower than SPAN_LANES; the
    float64 key and float32 in perspective go through span_depth_test.py, which is held
    to this loop. Written for the vectoriser: zero-based indices into row slices (no
    negative-index fix-up), a select in place of the branch, and the pixel centre as
    (lo + 0.5) plus the lane's offset converted from int32, the same double as
    (lo + u) + 0.5: AVX2 converts int32 lanes to doubles on vectors but int64 ones only
    one at a time (docs/decisions/code-history.md).
    """
    depth_row = depth[depth_j, lo:hi]
    winner_row = winner[j, lo:hi]
    r32 = np.int32(r)
    writes = 0
    for u in range(hi - lo):
        key = depth_key(q_row + qx * ((lo + 0.5) + np.float64(np.int32(u))), perspective, near, far, mode)
        old = depth_row[u]
        take = key < old
        depth_row[u] = key if take else old
        winner_row[u] = r32 if take else winner_row[u]
        writes += take
    return writes


@njit(cache=True, error_model="numpy", inline="always")
def _fill_span_by_mode(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    # The default float64 key, and float32 in perspective (the mode the float32
    # depth-test target is set in), go on vectors (span_depth_test.py), with the
    # projection constant so the loop carries no branch on it (docs/decisions/code-history.md).
    # The other quantised
    # modes, for studies of depth precision rather than speed, and frames narrower than
    # a step share one scalar copy.
    if depth.shape[1] >= SPAN_LANES:
        if mode == DEPTH_FLOAT64:
            if perspective:
                return span_depth_test(depth, winner, j, depth_j, r, lo, hi, q_row, qx, True, near, far)
            return span_depth_test(depth, winner, j, depth_j, r, lo, hi, q_row, qx, False, near, far)
        if mode == DEPTH_FLOAT32 and perspective:
            return span_depth_test_float32(depth, winner, j, depth_j, r, lo, hi, q_row, qx, True, near, far)
    return _fill_span(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode)


@njit(cache=True, error_model="numpy", inline="always")
def _farthest_key(depth, j, a, b):
    """max(depth[j, a:b]) (0 <= a < b), in four chains: the compiler may not reorder a
    floating-point max, so one chain would wait on every comparison. The columns
    index as unsigned, so no load carries Numba's fix-up of a negative index. For the
    last chunk of a row, in part; a whole chunk goes on vectors (farthest_in_chunk.py:
    the kernel alone, best of 30, interleaved, the same buffers, cornell-box 2.31 to
    2.11 ms, the overlapping triangles 14.7 to 14.2)."""
    row = depth[j]
    m0 = row[np.uint64(a)]
    m1, m2, m3 = m0, m0, m0
    t = a + 1
    while t + 4 <= b:
        v0, v1, v2, v3 = row[np.uint64(t)], row[np.uint64(t + 1)], row[np.uint64(t + 2)], row[np.uint64(t + 3)]
        m0 = v0 if v0 > m0 else m0
        m1 = v1 if v1 > m1 else m1
        m2 = v2 if v2 > m2 else m2
        m3 = v3 if v3 > m3 else m3
        t += 4
    while t < b:
        v0 = row[np.uint64(t)]
        m0 = v0 if v0 > m0 else m0
        t += 1
    m0 = m1 if m1 > m0 else m0
    m2 = m3 if m3 > m2 else m2
    return m2 if m2 > m0 else m0


@njit(cache=True, error_model="numpy", inline="always")
def _bound_written_chunks(farthest, j, c_lo, c_hi, lo, hi, q_row, qx, perspective, near, far, mode):
    """Row j's chunk bounds after a run [lo, hi) of chunks c_lo to c_hi - 1 was depth
    tested and wrote. A chunk the run tested whole now holds at every pixel at most the
    run's key there, so at most the larger of the keys at its two borders (the key is
    monotone along the row): its bound, if below the old one, with no pixel read. A
    chunk tested in part gets NaN, to be computed again when asked, so that a written
    chunk is not read back (docs/decisions/code-history.md)."""
    for c in range(c_lo, c_hi):
        a = c * HIZ_COLUMNS
        b = a + HIZ_COLUMNS
        bound = np.nan
        if a >= lo and b <= hi:
            key_a = depth_key(q_row + qx * (a + 0.5), perspective, near, far, mode)
            key_b = depth_key(q_row + qx * (b + 0.5), perspective, near, far, mode)
            if key_a == key_a and key_b == key_b:
                bound = key_a if key_a > key_b else key_b
                old = farthest[j, c]
                bound = old if old < bound else bound
        farthest[j, c] = bound


@njit(cache=True, error_model="numpy", inline="always")
def _fill_span_bounded(depth, winner, farthest, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    """_fill_span over [lo, hi), skipping each chunk piece that no pixel of can pass.

    Exact, not a heuristic: along a row the key is a monotone function of the pixel's
    x in floating point too (q_row + qx * px rounds monotonically, and so does every
    step of depth_key), so on a piece [a, b) it is no smaller than the smaller of its
    values at a and b (b, the next piece's first pixel, so that neighbours share one
    key); where that is not below the farthest key stored in the chunk, the strict
    test would fail at every pixel of the piece. The whole span is first tested so at
    once, against every chunk it crosses. A NaN key is never skipped here, and never
    written by the test either. The pieces that may pass are filled as one run, so a
    row that passes everywhere keeps one long vectorised loop.

    farthest[j, c] is an upper bound of row j's keys in chunk c, or NaN where it is to
    be computed again when a later triangle asks (`_bound_written_chunks`).
    Returns (writes, pixels skipped).
    """
    if hi <= lo:
        return 0, 0
    key_next = depth_key(q_row + qx * (lo + 0.5), perspective, near, far, mode)
    key_span = min(key_next, depth_key(q_row + qx * ((hi - 1) + 0.5), perspective, near, far, mode))
    behind_all = True
    # no branch, so the loop runs on vectors; unsigned, so its loads carry no fix-up of
    # a negative index (docs/decisions/code-history.md)
    bounds_row = farthest[j]
    for c in range(lo // HIZ_COLUMNS, (hi - 1) // HIZ_COLUMNS + 1):
        behind_all &= key_span >= bounds_row[np.uint64(c)]
    if behind_all:
        return 0, hi - lo
    writes = 0
    skipped = 0
    width = depth.shape[1]
    c = lo // HIZ_COLUMNS
    run_lo = -1
    run_c = c
    while True:
        at_end = lo >= hi
        end = min(hi, (c + 1) * HIZ_COLUMNS)
        accept = False
        if not at_end:
            key_first = key_next
            key_next = depth_key(q_row + qx * (end + 0.5), perspective, near, far, mode)
            bound = farthest[j, c]
            if bound != bound:
                if (c + 1) * HIZ_COLUMNS <= width:
                    bound = _farthest_key_of_chunk(depth, depth_j, c * HIZ_COLUMNS)
                else:  # the row's last chunk, in part
                    bound = _farthest_key(depth, depth_j, c * HIZ_COLUMNS, width)
                farthest[j, c] = bound
            accept = not (key_first >= bound and key_next >= bound)
        if accept:
            if run_lo < 0:
                run_lo = lo
                run_c = c
        else:
            if run_lo >= 0:
                taken = _fill_span_by_mode(depth, winner, j, depth_j, r, run_lo, lo, q_row, qx, perspective, near, far,
                                           mode)
                if taken:
                    writes += taken
                    _bound_written_chunks(farthest, j, run_c, c, run_lo, lo, q_row, qx, perspective, near, far, mode)
                run_lo = -1
            if at_end:
                break
            skipped += end - lo
        lo = end
        c += 1
    return writes, skipped


@njit(cache=True, error_model="numpy", inline="always")
def _narrow_row_span(edges, i_lo, count, py):
    """Pixels [lo, hi) of the `count` (<= NARROW) from i_lo on a row of a narrow
    triangle that pass the shared predicate (`raster.sample_inside`, to the bit).

    All NARROW pixels are tested, with no branch on the outcome, so the loop runs on
    vectors; they form one run, since along a row each edge's test passes on a prefix
    or a suffix of the pixels. Testing them one by one and stopping at the first edge
    that fails mispredicts its branches at every entry and exit of the triangle
    (docs/decisions/code-history.md).
    """
    lo = NARROW
    hi = 0
    for u in range(NARROW):
        px = (i_lo + 0.5) + np.float64(np.int32(u))  # as in _fill_span
        inside = (u < count) & inside_branch_free(edges, px, py)
        lo = min(lo, u if inside else NARROW)
        hi = max(hi, u + 1 if inside else 0)
    if hi < lo:
        hi = lo
    return i_lo + lo, i_lo + hi


@njit(cache=True, error_model="numpy", inline="always")
def _narrow_row_pair_spans(edges, i_lo, count, py, second):
    """_narrow_row_span for two rows at once, py and py + 1 (the second only where
    `second`), of a box at most NARROW // 2 wide: the two rows' pixels tested in one
    vector loop of NARROW // 2. Returns (lo, hi) of the first row, then of the second.

    Most narrow boxes are that narrow, and a 16-pixel test of each row spent half its
    lanes outside them (docs/decisions/code-history.md)."""
    half = NARROW // 2
    py1 = py + 1.0
    lo0 = lo1 = half
    hi0 = hi1 = 0
    for u in range(half):
        px = (i_lo + 0.5) + np.float64(np.int32(u))  # as in _fill_span
        inside = (u < count) & inside_branch_free(edges, px, py)
        lo0 = min(lo0, u if inside else half)
        hi0 = max(hi0, u + 1 if inside else 0)
        inside = (u < count) & second & inside_branch_free(edges, px, py1)
        lo1 = min(lo1, u if inside else half)
        hi1 = max(hi1, u + 1 if inside else 0)
    if hi0 < lo0:
        hi0 = lo0
    if hi1 < lo1:
        hi1 = lo1
    return i_lo + lo0, i_lo + hi0, i_lo + lo1, i_lo + hi1


@njit(cache=True, error_model="numpy", inline="always")
def triangle_row_spans(xa, ya, xb, yb, xc, yc, j0, rows, i_lo, i_hi, lo_out, hi_out, unsettled):
    """The pixels [lo, hi) of rows j0 .. j0 + rows - 1 of an oriented triangle whose box
    spans columns i_lo..i_hi, found as the drawing loop finds them (raster.row_span's,
    to the bit), into lo_out[:rows] and hi_out[:rows], for the methods that need the
    spans themselves: a box narrower than NARROW by testing its pixels on vectors, two
    rows at once where it is at most NARROW // 2 wide (so lo_out and hi_out need
    rows + 1 entries), a wider one by raster.band_spans (`unsettled`: rows entries)."""
    if i_hi - i_lo < NARROW:
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        box = i_hi - i_lo + 1
        if box <= NARROW // 2:
            for t in range(0, rows, 2):
                lo_out[t], hi_out[t], lo_out[t + 1], hi_out[t + 1] = _narrow_row_pair_spans(
                    edges, i_lo, box, (j0 + t) + 0.5, t + 1 < rows)
        else:
            for t in range(rows):
                lo_out[t], hi_out[t] = _narrow_row_span(edges, i_lo, box, (j0 + t) + 0.5)
        return
    band_spans(xa, ya, xb, yb, xc, yc, j0, rows, i_lo, i_hi, lo_out, hi_out, unsettled)


@njit(cache=True, error_model="numpy", inline="always")
def _depth_test_run(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    """The strict depth test of pixels [lo, hi) of row j (row depth_j of the depth
    buffer), all inside triangle r, one by one (a narrow triangle's run is a few
    pixels); returns the writes."""
    writes = 0
    for i in range(lo, hi):
        key = depth_key(q_row + qx * (i + 0.5), perspective, near, far, mode)
        if key < depth[depth_j, i]:
            depth[depth_j, i] = key
            winner[j, i] = r
            writes += 1
    return writes


@njit(cache=True, error_model="numpy")
def depth_buffer(screen, q, width, height, perspective, near, far, mode, band_shift):
    """Scan-convert every raster triangle into a depth buffer and a surface buffer.

    screen: (R, 3, 2) pixel coordinates; q: (R, 3) affine depth per vertex; the buffers
    are swept in bands of 2**band_shift rows (BAND_SHIFT; the tests take smaller bands
    too, so that small frames cross band borders).
    Returns (depth buffer (H, W) of keys, winner (H, W) int32 raster index or -1,
    fragments (samples inside some triangle), depth writes, degenerate triangles,
    fragments whose test a chunk's depth bound decided without reading their pixels).
    The buffer is float64 in every mode: it holds every mode's keys exactly, and a
    second buffer type would cost a second compilation of this function
    (docs/decisions/code-history.md).
    """
    depth = np.empty((height, width))
    winner = np.empty((height, width), dtype=np.int32)  # half the span loop's traffic of int64
    count = screen.shape[0]
    return depth_buffer_into(depth, winner, np.empty((count, 2), dtype=np.int32), np.empty(2 * count, dtype=np.int64),
                             screen, q, width, height, perspective, near, far, mode, band_shift)


@njit(cache=True, error_model="numpy")
def depth_buffer_into(depth, winner, band_range, listed, screen, q, width, height, perspective, near, far, mode,
                      band_shift):
    """`depth_buffer` into buffers the caller owns, whatever they hold: the depth and
    winner buffers (height, width) float64 and int32, each raster triangle's first and
    last band (R, 2) int32, and room for the bands' triangle lists (int64; a longer
    list than it holds is allocated here). The pipeline reuses them from frame to frame
    (scratch.py): fresh ones cost a page fault every 4 KiB on first touch, 3000 for the
    pair at 1024x1024."""
    degenerate, start, listed, farthest = depth_buffer_setup(band_range, listed, screen, width, height, band_shift)
    fragments, writes, bounded = draw_bands(depth, winner, farthest, start, listed, screen, q, width, height,
                                            perspective, near, far, mode, band_shift, 0, 1)
    return depth, winner, fragments, writes, degenerate, bounded


@njit(cache=True, error_model="numpy")
def depth_buffer_setup(band_range, kept, screen, width, height, band_shift):
    """Which raster triangles each band of 2**band_shift rows draws, in order, and the
    chunk bounds to start from: (degenerate triangles, start (bands + 1,), listed,
    farthest), for `draw_bands`; `listed` is the front of `kept` where that is long
    enough. `band_range` (R, 2) receives each triangle's first and last band (0, -1
    where it has no pixel centre in its box, or is degenerate).

    Only the screen positions are read here: `draw_bands` finds each triangle's depth
    plane and pixel bounds itself, from the record it reads anyway, rather than read
    back what the set-up would store (docs/decisions/code-history.md)."""
    count = screen.shape[0]
    bands = ((height - 1) >> band_shift) + 1
    start = np.zeros(bands + 2, dtype=np.int64)
    degenerate = 0
    for r in range(count):
        xa, ya = screen[r, 0, 0], screen[r, 0, 1]
        xb, yb = screen[r, 1, 0], screen[r, 1, 1]
        xc, yc = screen[r, 2, 0], screen[r, 2, 1]
        # oriented_triangle's test; its swap of b and c leaves the box as it is
        area2, _ = oriented(xa, ya, xb, yb, xc, yc)
        first, last = 0, -1
        if not area2 > 0.0:
            degenerate += 1
        else:
            i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
            if i_lo <= i_hi and j_lo <= j_hi:
                first, last = j_lo >> band_shift, j_hi >> band_shift
        band_range[r, 0], band_range[r, 1] = first, last
        # each band from first to last counts the triangle: +1 at first, -1 after last,
        # summed below (for no band, first = 0 and last = -1 cancel): no branch a band
        start[first + 1] += 1
        start[last + 2] -= 1
    for band in range(bands):
        start[band + 2] += start[band + 1]
    for band in range(bands):
        start[band + 1] += start[band]
    start = start[: bands + 1]  # the last entry had only closed the sums
    fill = start[:-1].copy()
    listed = kept[: start[bands]] if start[bands] <= kept.shape[0] else np.empty(start[bands], dtype=np.int64)
    # Consecutive triangles mostly fall in one band; the place in that band's list is
    # kept in a register until a triangle lists elsewhere, rather than read from and
    # written back to `fill` for every triangle (docs/decisions/code-history.md).
    run_band, at = 0, fill[0]
    for r in range(count):
        first, last = band_range[r, 0], band_range[r, 1]
        if first == last and first == run_band:
            listed[at] = r
            at += 1
        elif first <= last:
            fill[run_band] = at
            for band in range(first, last + 1):
                listed[fill[band]] = r
                fill[band] += 1
            run_band, at = first, fill[first]
    # The narrow path's writes leave these stale, which only makes them larger: still
    # bounds, so they reject less there and never wrongly.
    farthest = np.full((height, (width + HIZ_COLUMNS - 1) // HIZ_COLUMNS), np.inf)
    return degenerate, start, listed, farthest


@njit(cache=True, error_model="numpy", nogil=True)
def draw_bands(depth, winner, farthest, start, listed, screen, q, width, height, perspective, near, far, mode,
               band_shift, first, step):
    """Draw bands first, first + step, ... of `depth_buffer_setup`'s lists into the
    buffers: (fragments, depth writes, fragments the chunk bounds decided). A band's
    rows are its own, in the buffers and the chunk bounds alike, so threads can draw
    bands of one frame at once; it lets go of Python's lock for that
    (pipeline.depth_buffer_on_threads). `depth` is the frame's (height, width), or,
    with fewer rows than the frame, a band's: at least 2**band_shift rows, each band
    drawn into its first ones, so that only the last band's keys are left in it."""
    return _draw_bands(depth, winner, farthest, start, listed, screen, q, width, height, perspective, near, far,
                       mode, band_shift, first, step, False)


@njit(cache=True, error_model="numpy", nogil=True)
def draw_bands_float64(depth, winner, farthest, start, listed, screen, q, width, height, perspective, near, far,
                       band_shift, first, step):
    """`draw_bands` with the default key (render.depth = "float64"), the one a render
    uses unless asked for another: the same buffers and counters.

    A kernel of its own, so that LLVM, knowing the key, drops the other keys' code from
    its loop, and its narrow triangles that cannot go on vectors are drawn by a call
    (_draw_narrow_rows) rather than by code in the loop, which keeps more of the loop's
    values in registers. The other keys keep the one loop with that code in it, where
    the call cost float32 more (docs/decisions/code-history.md)."""
    return _draw_bands(depth, winner, farthest, start, listed, screen, q, width, height, perspective, near, far,
                       DEPTH_FLOAT64, band_shift, first, step, True)


@njit(cache=True, error_model="numpy", inline="always")
def _draw_bands(depth, winner, farthest, start, listed, screen, q, width, height, perspective, near, far, mode,
                band_shift, first, step, default_key):
    # both buffers are cleared a band at a time, just before the band is drawn, so the
    # clearing writes stay in cache instead of making a pass of their own through memory
    band_rows = 1 << band_shift
    # a depth buffer of fewer rows than the frame is a band's: each band is drawn into
    # its first band_rows rows, at the row's place in the band
    banded = depth.shape[0] < height
    if banded and depth.shape[0] < band_rows:
        raise ValueError("a band's depth buffer needs a band's rows")
    fragments = 0
    writes = 0
    bounded = 0
    span_lo = np.empty(band_rows, dtype=np.int64)
    span_hi = np.empty(band_rows, dtype=np.int64)
    unsettled = np.empty(band_rows, dtype=np.bool_)
    for band in range(first, start.shape[0] - 1, step):
        base = band * band_rows if banded else 0
        for j in range(band * band_rows, min(height, band * band_rows + band_rows)):
            for i in range(width):
                depth[j - base, i] = np.inf
                winner[j, i] = -1
        # unsigned indices into the list, and in oriented_triangle into the records: a
        # listed index's sign is unknown to the compiler, and each load would carry a
        # fix-up of a negative one (docs/decisions/code-history.md)
        for n in range(start[band], start[band + 1]):
            r = listed[np.uint64(n)]
            if n + PREFETCH_AHEAD < start[band + 1]:
                ahead = listed[np.uint64(n + PREFETCH_AHEAD)]
                prefetch_row(screen, ahead)
                prefetch_row(q, ahead)
            xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
            q0, qx, qy = depth_plane(xa, ya, xb, yb, xc, yc, qa, qb, qc)
            i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
            narrow = i_hi - i_lo < NARROW
            j0 = max(j_lo, band * band_rows)
            j1 = min(j_hi, band * band_rows + band_rows - 1)
            if narrow:
                edges = triangle_edges(xa, ya, xb, yb, xc, yc)  # only the narrow path tests edges itself
                box = i_hi - i_lo + 1
                row_width = pair_row_width(box)
                if box <= NARROW // 2 and mode == DEPTH_FLOAT64 and i_lo + row_width <= width:
                    # the default key, the box's lanes inside the frame: both rows on
                    # vectors, tested and written at once (narrow_depth_test.py)
                    for j in range(j0, j1 + 1, 2):
                        taken_fragments, taken = narrow_pair_depth_test(
                            row_width, depth, winner, edges[0], edges[1], edges[2], i_lo, box, j, j - base, j < j1,
                            q0, qx, qy, r, perspective, near, far,
                        )
                        fragments += taken_fragments
                        writes += taken
                    continue
                if default_key:
                    taken_fragments, taken = _draw_narrow_rows(depth, winner, r, edges, i_lo, box, j0, j1, base, q0,
                                                               qx, qy, perspective, near, far, mode)
                else:
                    taken_fragments, taken = _narrow_rows(depth, winner, r, edges, i_lo, box, j0, j1, base, q0, qx,
                                                          qy, perspective, near, far, mode)
                fragments += taken_fragments
                writes += taken
                continue
            band_spans(xa, ya, xb, yb, xc, yc, j0, j1 - j0 + 1, i_lo, i_hi, span_lo, span_hi, unsettled)
            for j in range(j0, j1 + 1):
                lo, hi = span_lo[j - j0], span_hi[j - j0]
                fragments += hi - lo
                taken, skipped = _fill_span_bounded(
                    depth, winner, farthest, j, j - base, r, lo, hi, q0 + qy * (j + 0.5), qx, perspective, near, far,
                    mode,
                )
                writes += taken
                bounded += skipped
    return fragments, writes, bounded


@njit(cache=True, error_model="numpy", inline="always")
def _narrow_rows(depth, winner, r, edges, i_lo, box, j0, j1, base, q0, qx, qy, perspective, near, far, mode):
    """Rows j0..j1 of a narrow triangle that cannot go on vectors (another key than
    float64, a box too wide for a pair or past the frame's right edge), pixel by pixel,
    row j at row j - base of the depth buffer: (fragments, depth writes)."""
    fragments = 0
    writes = 0
    if box <= NARROW // 2:
        for j in range(j0, j1 + 1, 2):
            py = j + 0.5
            lo, hi, lo1, hi1 = _narrow_row_pair_spans(edges, i_lo, box, py, j < j1)
            fragments += (hi - lo) + (hi1 - lo1)
            writes += _depth_test_run(depth, winner, j, j - base, r, lo, hi, q0 + qy * py, qx, perspective, near, far,
                                      mode)
            writes += _depth_test_run(depth, winner, j + 1, j + 1 - base, r, lo1, hi1, q0 + qy * (py + 1.0), qx,
                                      perspective, near, far, mode)
        return fragments, writes
    for j in range(j0, j1 + 1):
        py = j + 0.5
        lo, hi = _narrow_row_span(edges, i_lo, box, py)
        fragments += hi - lo
        writes += _depth_test_run(depth, winner, j, j - base, r, lo, hi, q0 + qy * py, qx, perspective, near, far,
                                  mode)
    return fragments, writes


@njit(cache=True, error_model="numpy", nogil=True)
def _draw_narrow_rows(depth, winner, r, edges, i_lo, box, j0, j1, base, q0, qx, qy, perspective, near, far, mode):
    """`_narrow_rows` as a function of its own, called (draw_bands_float64)."""
    return _narrow_rows(depth, winner, r, edges, i_lo, box, j0, j1, base, q0, qx, qy, perspective, near, far, mode)
