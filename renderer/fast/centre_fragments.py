"""The A-buffer's passes at one sample, the pixel centre, on the depth buffer's machinery.

At one sample a pixel is its centre, and the two passes (abuffer.py) become depth-buffer
work:

- the opaque pre-pass's bound is the nearest opaque key at the centre: what the depth
  buffer holds once it has drawn the opaque surfaces in order. banded_depth_buffer
  draws them with the same planes, pixels and keys (depth_keys.py, raster.py), its
  hierarchical test and its vectors, into the bound itself;
- a fragment is kept where its key is not behind the bound. Along a row the key is
  monotone in x, in floating point too (banded_depth_buffer._fill_span_bounded), so a
  span's piece within one chunk of HIZ_COLUMNS columns whose end keys are both behind
  the farthest bound of the chunk is behind it at every pixel: discarded at once, and
  counted, without a key per pixel.

The same bound, the same lists in the same order, the same counts and the same place to
resume when the storage runs out as abuffer.opaque_prepass and
abuffer._centre_fragments_from, to the bit (tests/renderer/test_centre_fragments.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..abuffer import _corners_of, _stored_fragment
from ..depth_keys import DEPTH_FLOAT64, depth_key
from ..raster import row_span
from .banded_depth_buffer import (
    BAND_SHIFT,
    HIZ_COLUMNS,
    depth_buffer_setup,
    draw_bands,
    draw_bands_float64,
    triangle_row_spans,
)

# A piece shorter than this is tested pixel by pixel: two keys and a bound cost more
# than a few keys.
_PIECE_TESTED = 4
_ONE_SAMPLE = np.uint64(1)  # the full coverage mask of one sample


def opaque_centre_bound(screen, q, opaque, width, height, perspective, near, far, mode, bound, winner, band_range,
                        listed):
    """abuffer.opaque_prepass at one sample: into `bound` (height, width), the nearest
    key of an opaque surface at each pixel centre, inf where none covers it. `winner`
    (height, width) int32, `band_range` (>= R, 2) int32 and `listed` (int64) are the
    depth buffer's working arrays, whatever they hold."""
    if not opaque.all():
        screen, q = screen[opaque], q[opaque]  # drawing order kept: the bound is a minimum anyway
    count = screen.shape[0]
    _, start, bins, farthest = depth_buffer_setup(band_range[:count], listed, screen, width, height, BAND_SHIFT)
    if mode == DEPTH_FLOAT64:
        draw_bands_float64(bound, winner, farthest, start, bins, screen, q, width, height, perspective, near, far,
                           BAND_SHIFT, 0, 1)
    else:
        draw_bands(bound, winner, farthest, start, bins, screen, q, width, height, perspective, near, far, mode,
                   BAND_SHIFT, 0, 1)
    return bound


@njit(cache=True, error_model="numpy")
def chunk_bounds(bound):
    """Per row and chunk of HIZ_COLUMNS columns, the farthest bound in it (the bound
    holds no NaN: keys are written only where nearer)."""
    height, width = bound.shape
    chunks = (width + HIZ_COLUMNS - 1) // HIZ_COLUMNS
    out = np.empty((height, chunks))
    for j in range(height):
        for c in range(chunks):
            farthest = bound[j, c * HIZ_COLUMNS]
            for i in range(c * HIZ_COLUMNS + 1, min(width, (c + 1) * HIZ_COLUMNS)):
                v = bound[j, i]
                farthest = v if v > farthest else farthest
            out[j, c] = farthest
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _none_behind(bound, j, lo, hi, q_row, qx, perspective, near, far, mode):
    """Whether no pixel of [lo, hi) on row j is behind the bound: every key tested, with
    no branch on the outcome, so that the loop runs on vectors."""
    bound_row = bound[j, lo:hi]
    behind = 0
    for u in range(hi - lo):
        behind += depth_key(q_row + qx * ((lo + 0.5) + np.float64(np.int32(u))), perspective, near, far,
                            mode) > bound_row[u]
    return behind == 0


@njit(cache=True, error_model="numpy", inline="always")
def _stored_run(head, length, surface, coverage, link, n, r, j, lo, hi):
    """abuffer._stored_fragment for every pixel of [lo, hi) on row j in turn, as one
    loop over row slices (zero-based, so that it runs on vectors)."""
    head_row = head[j, lo:hi]
    length_row = length[j, lo:hi]
    for u in range(hi - lo):
        surface[n + u] = r
        coverage[n + u] = _ONE_SAMPLE
        link[n + u] = head_row[u]
        head_row[u] = n + u
        length_row[u] += 1
    return n + (hi - lo)


def chunked_fragments_from(farthest):
    """A pass for abuffer.build_fragments at one sample, with abuffer._fragments_from's
    arguments and results, that discards by chunk (`farthest`: chunk_bounds of the
    bound)."""

    def fragments_from(vertices, bounds, plane, bound, offsets, perspective, near, far, mode, head, length, surface,
                       coverage, link, n, discarded, r_from, j_from, i_from):
        return _chunked_centre_fragments_from(vertices, bounds, plane, bound, farthest, perspective, near, far, mode,
                                              head, length, surface, coverage, link, n, discarded, r_from, j_from,
                                              i_from)

    return fragments_from


@njit(cache=True, error_model="numpy")
def _chunked_centre_fragments_from(vertices, bounds, plane, bound, farthest, perspective, near, far, mode, head,
                                   length, surface, coverage, link, n, discarded, r_from, j_from, i_from):
    height = bound.shape[0]
    span_lo = np.empty(height + 1, dtype=np.int64)  # one row more: a narrow box's pair may run past its last
    span_hi = np.empty(height + 1, dtype=np.int64)
    unsettled = np.empty(height, dtype=np.bool_)
    for r in range(r_from, vertices.shape[0]):
        resumed = r == r_from and j_from >= 0
        i_lo, i_hi = bounds[r, 0], bounds[r, 1]
        j0, j1 = (j_from if resumed else bounds[r, 2]), bounds[r, 3]
        if i_lo > i_hi or j0 > j1:
            continue
        xa, ya, xb, yb, xc, yc = _corners_of(vertices, r)
        # the row spans of the depth buffer's pixels, as banded_depth_buffer finds them;
        # a pass resumed inside this triangle takes row_span's, which are the same
        if resumed:
            for j in range(j0, j1 + 1):
                span_lo[j - j0], span_hi[j - j0] = row_span(xa, ya, xb, yb, xc, yc, j + 0.5, i_lo, i_hi)
            span_lo[0] = max(span_lo[0], i_from)
        else:
            triangle_row_spans(xa, ya, xb, yb, xc, yc, j0, j1 - j0 + 1, i_lo, i_hi, span_lo, span_hi, unsettled)
        q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
        for j in range(j0, j1 + 1):
            lo, hi = span_lo[j - j0], span_hi[j - j0]
            q_row = q0 + dq_dy * (j + 0.5)  # plane_q's row part, the same double
            i = lo
            while i < hi:
                c = i // HIZ_COLUMNS
                end = min(hi, (c + 1) * HIZ_COLUMNS)
                if end - i >= _PIECE_TESTED:
                    chunk = farthest[j, c]
                    if (depth_key(q_row + dq_dx * (i + 0.5), perspective, near, far, mode) > chunk
                            and depth_key(q_row + dq_dx * ((end - 1) + 0.5), perspective, near, far, mode) > chunk):
                        discarded += end - i  # the piece is behind the bound at every pixel
                        i = end
                        continue
                if n + (end - i) <= surface.shape[0] and _none_behind(bound, j, i, end, q_row, dq_dx, perspective,
                                                                      near, far, mode):
                    n = _stored_run(head, length, surface, coverage, link, n, r, j, i, end)
                    i = end
                    continue
                for p in range(i, end):
                    if depth_key(q_row + dq_dx * (p + 0.5), perspective, near, far, mode) > bound[j, p]:
                        discarded += 1
                        continue
                    if n == surface.shape[0]:
                        return n, discarded, r, j, p, True
                    n = _stored_fragment(head, length, surface, coverage, link, n, r, _ONE_SAMPLE, j, p)
                i = end
    return n, discarded, vertices.shape[0], -1, 0, False
