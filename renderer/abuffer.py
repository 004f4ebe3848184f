"""The A-buffer: antialiased, area-averaged visible surfaces with transparency.

Source: the seed, "A-buffer method" (the accumulation buffer: per pixel a depth field
and an intensity field; depth >= 0: a single surface covers the pixel and the
intensity field holds its RGB and its percent of coverage; depth < 0: several surfaces
contribute and the intensity field points to a list of fragments, each with RGB
intensity, opacity, depth, percent of area coverage and surface identifier), the
seed's transparency rule I = (1 - kt) I_refl + kt I_trans, and L. Carpenter, "The
A-buffer, an Antialiased Hidden Surface Method", SIGGRAPH 1984 (coverage as a
subpixel bit mask, 4x8 in the original; one shading per fragment).

Conventions (DESIGN.md): subsamples at fixed positions inside each pixel (below),
tested with the depth buffer's own predicate (raster.py: edge functions, top-left
rule), so a mesh's shared edges split every subsample between exactly one of its
triangles; depths compared with the depth buffer's key and tie rule (the surface
drawn first wins); the Frame's ids, depth and normal are those of the nearest
fragment at the subsample nearest the pixel centre.

Subsample positions (scenes/sampling.py, shared with the references' subsample modes):
a regular grid of nx x ny points, (i + (a + 0.5)/nx, j + (b + 0.5)/ny) for pixel (i, j),
bit a + nx*b of the mask. Sizes: 1 (the pixel centre), 4 = 2x2, 16 = 4x4, 32 = 8 wide
by 4 tall (Carpenter's 4x8), 64 = 8x8. "The subsample nearest the pixel centre" is the
pixel centre for 1 and, where four are equally near, the one up and to the left of it
(the lowest bit).

Passes:
1. opaque pre-pass: per pixel, the farthest depth (over the pixel's square) of the
   nearest opaque fragment that covers the whole pixel; a later fragment that lies
   entirely behind it (its nearest point over the square farther) never enters a list;
2. fragments: per raster triangle and pixel, the coverage mask; fragments kept go into
   per-pixel lists (the accumulation buffer);
3. resolve, per pixel: a single fragment (depth field >= 0) is shaded once and blended
   with the background by its coverage; otherwise, per subsample, the fragments that
   cover it are sorted by depth there and composited front to back, an opaque one
   ending the subsample, the background behind everything; the pixel is the box-filtered
   average of its subsamples.

Shading rate: `fragment` shades a fragment once, at the centroid of its covered
subsamples (moved to the nearest covered subsample where the centroid falls outside
the triangle); `sample` shades every covered subsample (supersampling).
"""

from __future__ import annotations

import math

import numpy as np
from crossrender.scenes.errors import BadInput
from crossrender.scenes.frame_memory import memory_setting
from crossrender.scenes.sampling import GRIDS, centre_subsample, subsample_offsets  # noqa: F401 - re-exported
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros

from .depth_keys import depth_key, plane_q
from .fast.subsample_masks import (
    STATE_ROW_PIXELS,
    WHOLE_ROW_PIXELS,
    corner_tests,
    edge_mask_2x2,
    edge_mask_4x4,
    edge_mask_8x4,
    edge_mask_8x8,
    row_corner_states,
    row_whole_pixels,
)
from .illumination import KT
from .raster import covers, edge_value, row_span, setup_edge, triangle_edges
from .shading import sample_buffers, shade_samples, surface_samples

RATE_FRAGMENT, RATE_SAMPLE = 0, 1
BYTES_PER_FRAGMENT = 24  # surface identifier, coverage mask, list link: 3 x 8 bytes
BYTES_PER_PIXEL = 24  # accumulation buffer: depth field, list head, list length
DEFAULT_FRAGMENT_MEMORY_GIB = 4.0
_NOT_FOUND = -1


class FragmentMemoryError(BadInput):
    """The A-buffer would need more fragment storage than its limit allows."""


def fragment_estimate(screen: np.ndarray, width: int, height: int) -> int:
    """Fragments the raster triangles will make at most, roughly: per triangle, the pixels
    its area and perimeter can touch, but never more than its clamped bounding box."""
    return int(_fragment_estimate(np.ascontiguousarray(screen, dtype=np.float64), width, height))


@njit(cache=True, error_model="numpy")
def _fragment_estimate(screen, width, height):
    # a loop, not numpy: the array version's temporaries cost more than the loop. Edge
    # lengths by sqrt, not math.hypot, whose guard against overflow is not needed here
    # (an infinite length still leaves the box as the bound; docs/decisions/code-history.md).
    total = 0.0
    for r in range(screen.shape[0]):
        x0, y0 = screen[r, 0, 0], screen[r, 0, 1]
        x1, y1 = screen[r, 1, 0], screen[r, 1, 1]
        x2, y2 = screen[r, 2, 0], screen[r, 2, 1]
        area = 0.5 * abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))
        perimeter = (math.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0))
                     + math.sqrt((x2 - x1) * (x2 - x1) + (y2 - y1) * (y2 - y1))
                     + math.sqrt((x0 - x2) * (x0 - x2) + (y0 - y2) * (y0 - y2)))
        box_w = min(max(np.ceil(max(x0, max(x1, x2))), 0.0), width) - min(max(np.floor(min(x0, min(x1, x2))), 0.0), width)
        box_h = min(max(np.ceil(max(y0, max(y1, y2))), 0.0), height) - min(max(np.floor(min(y0, min(y1, y2))), 0.0), height)
        touched = min(area + 1.5 * perimeter + 4.0, max(box_w, 0.0) * max(box_h, 0.0))
        if math.isnan(touched):
            continue
        total += min(touched, float(width * height))
    return total


@njit(cache=True)
def _popcount(mask):
    count = 0
    while mask:
        mask &= mask - np.uint64(1)
        count += 1
    return count


@njit(cache=True)
def _corner_key(q0, dq_dx, dq_dy, i, j, perspective, near, far, mode, nearest):
    """The nearest (or farthest) depth key over pixel (i, j)'s square of the surface
    whose depth plane is (q0, dq_dx, dq_dy).

    z = q is affine on the screen, and every key is monotone in q, so the extreme lies at
    the corner the plane's gradient points to: one evaluation instead of four. The plane
    comes as numbers, not as the table: a call that passes an array costs Numba reference
    counting, and this one runs per pixel.
    """
    # nearer means larger q = 1/z_eye under perspective, smaller q = z_eye under orthographic
    toward_larger_q = nearest == perspective
    x = i + 1.0 if (dq_dx > 0.0) == toward_larger_q else i * 1.0
    y = j + 1.0 if (dq_dy > 0.0) == toward_larger_q else j * 1.0
    return depth_key(plane_q(q0, dq_dx, dq_dy, x, y), perspective, near, far, mode)


@njit(cache=True, inline="always")
def _one_centre_sample(offsets):
    return offsets.shape[0] == 1 and offsets[0, 0] == 0.5 and offsets[0, 1] == 0.5


@njit(cache=True, inline="always")
def _corners_of(vertices, r):
    return vertices[r, 0, 0], vertices[r, 0, 1], vertices[r, 1, 0], vertices[r, 1, 1], vertices[r, 2, 0], vertices[r, 2, 1]


@njit(cache=True, inline="always")
def _edges_of(vertices, r):
    return triangle_edges(vertices[r, 0, 0], vertices[r, 0, 1], vertices[r, 1, 0], vertices[r, 1, 1],
                          vertices[r, 2, 0], vertices[r, 2, 1])


@njit(cache=True)
def _passes(edge, px, py):
    ox, oy, dx, dy, sign, top_left = edge
    return covers(edge_value(ox, oy, dx, dy, sign, px, py), top_left)


@njit(cache=True, error_model="numpy", inline="always")
def _subsample_mask(edges, i, j, offsets, full, state_a, state_b, state_c):
    """The mask of pixel (i, j) from its three edges' corner states."""
    if state_a < 0 or state_b < 0 or state_c < 0:
        return np.uint64(0)
    edge_a, edge_b, edge_c = edges
    # only the edges that cross the pixel are tested at its subsamples (an edge whose
    # corners all pass passes everywhere in it): usually one edge of three
    mask = full
    # 4x4 apart: the mask's call is then small enough for LLVM to inline at each site
    # (docs/decisions/code-history.md)
    if offsets.shape[0] == 16:
        if state_a == 0:
            mask &= _edge_mask_4x4(edge_a, i, j)
        if state_b == 0:
            mask &= _edge_mask_4x4(edge_b, i, j)
        if state_c == 0:
            mask &= _edge_mask_4x4(edge_c, i, j)
        return mask
    if state_a == 0:
        mask &= _edge_mask(edge_a, i, j, offsets)
    if state_b == 0:
        mask &= _edge_mask(edge_b, i, j, offsets)
    if state_c == 0:
        mask &= _edge_mask(edge_c, i, j, offsets)
    return mask


@njit(cache=True, error_model="numpy")
def _edge_mask_4x4(edge, i, j):
    """_edge_mask of the 4x4 grid."""
    ox, oy, dx, dy, sign, top_left = edge
    return edge_mask_4x4(ox, oy, dx, dy, sign, top_left, float(i), float(j))


@njit(cache=True, error_model="numpy")
def _edge_mask(edge, i, j, offsets):
    """The subsamples of pixel (i, j) that pass one edge's test, as bits: on vectors
    (subsample_masks.py) for the grids of subsample_offsets, which `offsets` always
    is; `looped_edge_mask` otherwise."""
    samples = offsets.shape[0]
    if samples == 16:
        return _edge_mask_4x4(edge, i, j)
    ox, oy, dx, dy, sign, top_left = edge
    if samples == 32:
        return edge_mask_8x4(ox, oy, dx, dy, sign, top_left, float(i), float(j))
    if samples == 64:
        return edge_mask_8x8(ox, oy, dx, dy, sign, top_left, float(i), float(j))
    if samples == 4:
        return edge_mask_2x2(ox, oy, dx, dy, sign, top_left, float(i), float(j))
    return looped_edge_mask(edge, i, j, offsets)


@njit(cache=True, error_model="numpy")
def looped_edge_mask(edge, i, j, offsets):
    """_edge_mask as a loop over `offsets`, subsample by subsample: what the vector
    masks are held to."""
    # branch-free over the subsamples, `covers` with | and & for its `or` and `and`:
    # about half of them pass, unpredictably
    ox, oy, dx, dy, sign, top_left = edge
    mask = np.uint64(0)
    for k in range(offsets.shape[0]):
        e = edge_value(ox, oy, dx, dy, sign, i + offsets[k, 0], j + offsets[k, 1])
        mask |= np.uint64((e > 0.0) | ((e == 0.0) & top_left)) << np.uint64(k)
    return mask


@njit(cache=True, error_model="numpy", inline="always")
def pixel_mask(edges, i, j, offsets, full):
    """The subsample coverage mask of a triangle (its `triangle_edges`) over pixel (i, j)."""
    edge_a, edge_b, edge_c = edges
    if offsets.shape[0] == 1:  # the pixel centre: exactly the depth buffer's test
        px, py = i + offsets[0, 0], j + offsets[0, 1]
        if _passes(edge_a, px, py) and _passes(edge_b, px, py) and _passes(edge_c, px, py):
            return full
        return np.uint64(0)
    # Each edge at the pixel's four corners, on one vector: where its value is negative
    # at all four, every subsample fails it (the edge function is monotone in x and in
    # y separately, in floating point too); where positive at all four, every one
    # passes; otherwise the edge crosses the pixel (state 0), and its subsamples are
    # tested. On vectors, not one corner at a time with an early return
    # (docs/decisions/code-history.md).
    tests = corner_tests(edge_a, edge_b, edge_c, i * 1.0, i + 1.0, j * 1.0, j + 1.0)
    below = tests >> np.uint64(16)
    if (((below & np.uint64(0xF)) == np.uint64(0xF)) | ((below & np.uint64(0xF0)) == np.uint64(0xF0))
            | ((below & np.uint64(0xF00)) == np.uint64(0xF00))):
        return np.uint64(0)
    state_a = 1 if (tests & np.uint64(0xF)) == np.uint64(0xF) else 0
    state_b = 1 if (tests & np.uint64(0xF0)) == np.uint64(0xF0) else 0
    state_c = 1 if (tests & np.uint64(0xF00)) == np.uint64(0xF00) else 0
    return _subsample_mask(edges, i, j, offsets, full, state_a, state_b, state_c)


@njit(cache=True, error_model="numpy", inline="always")
def subsample_grid(offsets):
    """(x_lo, x_hi, y_lo, y_hi): the extreme offsets of the regular subsample grid."""
    return offsets[:, 0].min(), offsets[:, 0].max(), offsets[:, 1].min(), offsets[:, 1].max()


@njit(cache=True, error_model="numpy")
def coverage_sum(vertices, bounds, offsets, width, height):
    """Per pixel, the summed coverage (covered subsamples / S) of every raster triangle.

    Exactly 1 inside a watertight tiling: tests use it to prove the masks neither leave
    gaps nor double-cover at any mask size.
    """
    total = np.zeros((height, width))
    full = np.uint64((1 << offsets.shape[0]) - 1) if offsets.shape[0] < 64 else ~np.uint64(0)
    for r in range(vertices.shape[0]):
        edges = _edges_of(vertices, r)
        for j in range(bounds[r, 2], bounds[r, 3] + 1):
            for i in range(bounds[r, 0], bounds[r, 1] + 1):
                total[j, i] += _popcount(pixel_mask(edges, i, j, offsets, full)) / offsets.shape[0]
    return total


@njit(cache=True, error_model="numpy")
def _cover_bounds(vertices, plane, width, height):
    """Pixel bounds for coverage by subsamples anywhere in the pixel (not only its centre)."""
    out = np.empty((vertices.shape[0], 4), dtype=np.int64)
    for r in range(vertices.shape[0]):
        if np.isnan(plane[r, 0]):
            out[r, 0], out[r, 1], out[r, 2], out[r, 3] = 0, -1, 0, -1  # degenerate: covers nothing
            continue
        x_min = min(vertices[r, 0, 0], min(vertices[r, 1, 0], vertices[r, 2, 0]))
        x_max = max(vertices[r, 0, 0], max(vertices[r, 1, 0], vertices[r, 2, 0]))
        y_min = min(vertices[r, 0, 1], min(vertices[r, 1, 1], vertices[r, 2, 1]))
        y_max = max(vertices[r, 0, 1], max(vertices[r, 1, 1], vertices[r, 2, 1]))
        out[r, 0] = max(0, int(math.floor(min(max(x_min, -1e9), 1e9))))
        out[r, 1] = min(width - 1, int(math.floor(min(max(x_max, -1e9), 1e9))))
        out[r, 2] = max(0, int(math.floor(min(max(y_min, -1e9), 1e9))))
        out[r, 3] = min(height - 1, int(math.floor(min(max(y_max, -1e9), 1e9))))
    return out


@njit(cache=True, error_model="numpy")
def opaque_prepass(vertices, bounds, plane, opaque, offsets, width, height, perspective, near, far, mode, bound):
    """Per pixel, the farthest corner key of the nearest opaque fragment covering all of
    it, into `bound` (height, width), whatever it held.

    With one sample at the pixel centre the pixel is its sample: the bound is then the
    nearest opaque key there, exactly the key the resolve compares, and the covered
    pixels of a row come as one span (raster.row_span: the depth buffer's pixels).

    With more, a fragment covers all of a pixel where every edge passes its test at the
    four corners of the pixel's subsample grid: then every subsample passes it. Exact in
    floating point too: the edge value fl(A(y) - B(x)) is monotone in A = dx (y - oy) and
    in B = dy (x - ox), each monotone in its coordinate, so its smallest value over the
    grid is at a corner; and the test passes every value above one it passes. Twelve edge
    tests, where the pixel corners' states and then every subsample took up to 12 + 3 S.
    They are made for eight pixels of a row at once (subsample_masks.row_whole_pixels),
    which also makes cutting a wide row to the triangle's strip needless
    (docs/decisions/code-history.md).
    """
    bound[:, :] = np.inf
    if _one_centre_sample(offsets):
        for r in range(vertices.shape[0]):
            if not opaque[r]:
                continue
            xa, ya, xb, yb, xc, yc = _corners_of(vertices, r)
            q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
            for j in range(bounds[r, 2], bounds[r, 3] + 1):
                lo, hi = row_span(xa, ya, xb, yb, xc, yc, j + 0.5, bounds[r, 0], bounds[r, 1])
                for i in range(lo, hi):
                    key = depth_key(plane_q(q0, dq_dx, dq_dy, i + 0.5, j + 0.5), perspective, near, far, mode)
                    if key < bound[j, i]:
                        bound[j, i] = key
        return bound
    x_lo, x_hi, y_lo, y_hi = subsample_grid(offsets)
    for r in range(vertices.shape[0]):
        if not opaque[r]:
            continue
        edge_a, edge_b, edge_c = _edges_of(vertices, r)
        q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
        i_lo, i_hi = bounds[r, 0], bounds[r, 1] + 1
        for j in range(bounds[r, 2], bounds[r, 3] + 1):
            # whether pixel_mask would be full, for WHOLE_ROW_PIXELS pixels at once
            for i_first in range(i_lo, i_hi, WHOLE_ROW_PIXELS):
                whole = row_whole_pixels(edge_a, edge_b, edge_c, float(i_first), x_lo, x_hi, j + y_lo, j + y_hi)
                whole &= _low_bits(min(WHOLE_ROW_PIXELS, i_hi - i_first))
                while whole:
                    i = i_first + trailing_zeros(whole)
                    whole &= whole - 1
                    far_key = _corner_key(q0, dq_dx, dq_dy, i, j, perspective, near, far, mode, False)
                    if far_key < bound[j, i]:
                        bound[j, i] = far_key
    return bound


def build_fragments(vertices, bounds, plane, bound, offsets, width, height, perspective, near, far, mode,
                    head, length, surface, coverage, link, limit, fragments_from=None):
    """Every raster triangle's fragments into per-pixel lists (the accumulation buffer),
    in storage the caller gives, whatever it holds: head and length (height, width)
    int64, and room for fragments' surfaces, coverage masks and links (int64, uint64,
    int64), grown here (to at most `limit`) when they run out.

    Returns (list head per pixel, list length per pixel, fragment surface, coverage mask,
    next link, fragments stored, discarded behind opaque coverage, status: 0 ok, 1 the
    storage would pass `limit` fragments).

    The storage is grown here, between passes of the kernel (_fragments_from), not in
    its pixel loop: an array variable that a Numba loop may rebind is reference-counted
    at every pixel
    (docs/decisions/code-history.md). Written in Python, it is one kernel fewer to compile.

    `fragments_from`, where given, makes the passes in place of _fragments_from, with its
    arguments and results: a fast path (fast/centre_fragments.py).
    """
    passes = fragments_from or _fragments_from
    head[:, :] = _NOT_FOUND
    length[:, :] = 0
    n = discarded = 0
    r, j, i = 0, -1, 0
    while True:
        n, discarded, r, j, i, out_of_room = passes(
            vertices, bounds, plane, bound, offsets, perspective, near, far, mode, head, length, surface,
            coverage, link, n, discarded, r, j, i,
        )
        if not out_of_room:
            return head, length, surface[:n], coverage[:n], link[:n], n, discarded, 0
        grown = min(2 * n + 1024, limit)
        if grown <= n:
            return head, length, surface, coverage, link, n, discarded, 1
        surface = np.concatenate([surface[:n], np.empty(grown - n, dtype=np.int64)])
        coverage = np.concatenate([coverage[:n], np.empty(grown - n, dtype=np.uint64)])
        link = np.concatenate([link[:n], np.empty(grown - n, dtype=np.int64)])


@njit(cache=True, error_model="numpy")
def _fragments_from(vertices, bounds, plane, bound, offsets, perspective, near, far, mode, head, length, surface,
                    coverage, link, n, discarded, r_from, j_from, i_from):
    """build_fragments' pass from triangle r_from (its row j_from and pixel i_from on,
    where j_from >= 0: a pass resumed where the storage ran out) until the storage is
    full: (fragments stored, discarded, where it stopped (r, j, i), whether it ran out)."""
    full = np.uint64((1 << offsets.shape[0]) - 1) if offsets.shape[0] < 64 else ~np.uint64(0)
    if _one_centre_sample(offsets):
        return _centre_fragments_from(vertices, bounds, plane, bound, perspective, near, far, mode, head, length,
                                      surface, coverage, link, n, discarded, r_from, j_from, i_from, full)
    for r in range(r_from, vertices.shape[0]):
        edges = _edges_of(vertices, r)
        edge_a, edge_b, edge_c = edges
        q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
        resumed = r == r_from and j_from >= 0
        for j in range(j_from if resumed else bounds[r, 2], bounds[r, 3] + 1):
            i_lo, i_hi = bounds[r, 0], bounds[r, 1] + 1
            if resumed and j == j_from:
                i_lo = max(i_lo, i_from)
            # pixel_mask's corner states of STATE_ROW_PIXELS pixels at once
            # (row_corner_states); a pixel that some edge's corners all fail has no
            # subsample inside, so only the others are masked
            for i_first in range(i_lo, i_hi, STATE_ROW_PIXELS):
                states = row_corner_states(edge_a, edge_b, edge_c, float(i_first), float(j))
                live = ~states & _low_bits(min(STATE_ROW_PIXELS, i_hi - i_first))
                while live:
                    k = trailing_zeros(live)
                    live &= live - 1
                    i = i_first + k
                    mask = _subsample_mask(edges, i, j, offsets, full, (states >> (8 + k)) & 1,
                                           (states >> (16 + k)) & 1, (states >> (24 + k)) & 1)
                    if mask == 0:
                        continue
                    if bound[j, i] < np.inf:
                        near_key = _corner_key(q0, dq_dx, dq_dy, i, j, perspective, near, far, mode, True)
                        if near_key > bound[j, i]:
                            discarded += 1
                            continue
                    if n == surface.shape[0]:
                        return n, discarded, r, j, i, True
                    n = _stored_fragment(head, length, surface, coverage, link, n, r, mask, j, i)
    return n, discarded, vertices.shape[0], -1, 0, False


@njit(cache=True, error_model="numpy", inline="always")
def _centre_fragments_from(vertices, bounds, plane, bound, perspective, near, far, mode, head, length, surface,
                           coverage, link, n, discarded, r_from, j_from, i_from, full):
    """_fragments_from with the one sample at the pixel centre: the covered pixels of a
    row come as one span (raster.row_span, the depth buffer's pixels), untested."""
    for r in range(r_from, vertices.shape[0]):
        xa, ya, xb, yb, xc, yc = _corners_of(vertices, r)
        q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
        resumed = r == r_from and j_from >= 0
        for j in range(j_from if resumed else bounds[r, 2], bounds[r, 3] + 1):
            i_lo, i_hi = row_span(xa, ya, xb, yb, xc, yc, j + 0.5, bounds[r, 0], bounds[r, 1])
            if resumed and j == j_from:
                i_lo = max(i_lo, i_from)
            for i in range(i_lo, i_hi):
                if depth_key(plane_q(q0, dq_dx, dq_dy, i + 0.5, j + 0.5), perspective, near, far, mode) > bound[j, i]:
                    discarded += 1  # behind the nearest opaque surface at the only sample
                    continue
                if n == surface.shape[0]:
                    return n, discarded, r, j, i, True
                n = _stored_fragment(head, length, surface, coverage, link, n, r, full, j, i)
    return n, discarded, vertices.shape[0], -1, 0, False


@njit(cache=True, error_model="numpy", inline="always")
def _stored_fragment(head, length, surface, coverage, link, n, r, mask, j, i):
    """Fragment n (surface r, coverage `mask`) put at the head of pixel (i, j)'s list:
    the fragments stored after it."""
    surface[n] = r
    coverage[n] = mask
    link[n] = head[j, i]
    head[j, i] = n
    length[j, i] += 1
    return n + 1


@njit(cache=True, inline="always")
def _low_bits(count):
    """An int64 with its lowest `count` (0 to 62) bits set."""
    return (np.int64(1) << count) - 1


@njit(cache=True, error_model="numpy", inline="always")
def _shading_point(vertices, r, i, j, offsets, mask):
    """The centroid of the covered subsamples, or the covered subsample nearest it when
    the centroid lies outside the triangle."""
    sx = 0.0
    sy = 0.0
    count = 0
    for k in range(offsets.shape[0]):
        if mask & (np.uint64(1) << np.uint64(k)):
            sx += offsets[k, 0]
            sy += offsets[k, 1]
            count += 1
    cx = i + sx / count
    cy = j + sy / count
    xa, ya = vertices[r, 0, 0], vertices[r, 0, 1]
    xb, yb = vertices[r, 1, 0], vertices[r, 1, 1]
    xc, yc = vertices[r, 2, 0], vertices[r, 2, 1]
    ox, oy, dx, dy, sa = setup_edge(xb, yb, xc, yc)
    inside = edge_value(ox, oy, dx, dy, sa, cx, cy) >= 0.0
    ox, oy, dx, dy, sb = setup_edge(xc, yc, xa, ya)
    inside = inside and edge_value(ox, oy, dx, dy, sb, cx, cy) >= 0.0
    ox, oy, dx, dy, sc = setup_edge(xa, ya, xb, yb)
    inside = inside and edge_value(ox, oy, dx, dy, sc, cx, cy) >= 0.0
    if inside:
        return cx, cy
    best = np.inf
    bx, by = cx, cy
    for k in range(offsets.shape[0]):
        if mask & (np.uint64(1) << np.uint64(k)):
            x = i + offsets[k, 0]
            y = j + offsets[k, 1]
            d = (x - cx) ** 2 + (y - cy) ** 2
            if d < best:
                best, bx, by = d, x, y
    return bx, by


@njit(cache=True, error_model="numpy")
def resolve(head, length, surface, coverage, link, oriented_vertices, plane, offsets, centre, rate, surfaces,
            surface_id, background, perspective_projection, near, far, depth_mode,
            radiance, depth_out, normal_out, ids, alpha, terms_out):
    """Shade and composite every pixel; returns (single-surface pixels, longest list).

    terms_out is (T, H, W, 3) when per-term images were asked for (composited with the
    same coverage and transparency weights as the radiance; the background is in no
    term), else (0, H, W, 3).

    Shading goes through `shading.shade_samples` a batch at a time: at the `fragment`
    rate every fragment of a row at once; at the `sample` rate, per pixel, every
    (subsample, fragment) pair the front-to-back compositing reaches, found first from
    the fragments' opacities alone (which is all the compositing weights depend on).
    The batch scratch is sized for the longest: the fragments of the fullest row, or
    the subsamples times the longest list (about 0.6 KB a pair with 4 lights and terms).
    """
    material, materials, lights = surfaces.material, surfaces.materials, surfaces.lights
    source = surfaces.raster_source
    height, width = head.shape
    n_samples = offsets.shape[0]
    n_terms = terms_out.shape[0]
    with_terms = n_terms > 0
    longest = 0
    single = 0
    max_list = 0
    most_in_a_row = 0
    for j in range(height):
        in_row = 0
        for i in range(width):
            max_list = max(max_list, length[j, i])
            in_row += length[j, i]
        most_in_a_row = max(most_in_a_row, in_row)
    most_pairs = max(n_samples * max_list, 1)  # (subsample, fragment) pairs of one pixel, at most
    capacity = max(most_in_a_row, 1) if rate == RATE_FRAGMENT else most_pairs
    buffers = sample_buffers(capacity, lights.shape[0], n_terms)
    rgb, terms = buffers[0], buffers[4]
    raster = np.empty(capacity, dtype=np.int64)
    sample_x = np.empty(capacity)
    sample_y = np.empty(capacity)
    pair_fragment = np.empty(most_pairs, dtype=np.int64)  # index into the pixel's fragment list
    weight = np.empty((most_pairs, 3))  # the pair's compositing weight, per channel
    # the nearest fragment at each pixel's centre subsample: ids, depth and normal
    nearest_buffers = sample_buffers(width, 0, 0)
    nearest_normal, nearest_depth, nearest_source = nearest_buffers[1], nearest_buffers[2], nearest_buffers[3]
    nearest_raster = np.empty(width, dtype=np.int64)
    nearest_x = np.empty(width)
    nearest_y = np.empty(width)
    nearest_column = np.empty(width, dtype=np.int64)
    # the fragment list of one pixel: surface identifier, coverage, opacity (1 - kt,
    # RGB), and per subsample its depth key
    frag = np.empty(max_list, dtype=np.int64)
    frag_coverage = np.empty(max_list, dtype=np.uint64)
    frag_opacity = np.empty((max_list, 3))
    frag_depth = np.empty(max_list)
    order = np.empty(max_list, dtype=np.int64)
    pixel_terms = np.zeros((n_terms, 3))
    sample_pairs = np.empty(n_samples + 1, dtype=np.int64)  # pairs of subsample k: [sample_pairs[k], [k + 1])
    sample_rest = np.empty((n_samples, 3))  # what each subsample lets through to the background
    for j in range(height):
        if rate == RATE_FRAGMENT:
            count = np.int64(0)  # not the literal 0, which Numba would compile the batch calls for too
            for i in range(width):
                f = head[j, i]
                for k in range(length[j, i]):
                    raster[count] = surface[f]
                    sample_x[count], sample_y[count] = _shading_point(oriented_vertices, surface[f], i, j, offsets,
                                                                      coverage[f])
                    count += 1
                    f = link[f]
            shade_samples(surfaces, buffers, count, raster, sample_x, sample_y)
        first = 0  # the pixel's first fragment in the row's batch (fragment rate)
        nearest_count = np.int64(0)
        for i in range(width):
            n = length[j, i]
            longest = max(longest, n)
            if n == 0:
                ids[j, i] = -1
                depth_out[j, i] = np.inf
                alpha[j, i] = 0.0
                for c in range(3):
                    radiance[j, i, c] = background[c]
                continue
            f = head[j, i]
            for k in range(n):
                frag[k] = surface[f]
                frag_coverage[k] = coverage[f]
                m = material[source[surface[f]]]
                for c in range(3):
                    frag_opacity[k, c] = 1.0 - materials[m, KT + c]
                f = link[f]
            if n == 1 and rate == RATE_FRAGMENT:
                # depth field >= 0: one surface, its RGB and its percent of coverage
                single += 1
                cover = _popcount(frag_coverage[0]) / n_samples
                for c in range(3):
                    surface_value = frag_opacity[0, c] * rgb[first, c] + (1.0 - frag_opacity[0, c]) * background[c]
                    radiance[j, i, c] = cover * surface_value + (1.0 - cover) * background[c]
                transmitted = 0.0
                for c in range(3):
                    transmitted += (1.0 - frag_opacity[0, c]) / 3.0
                alpha[j, i] = cover * (1.0 - transmitted)
                if with_terms:
                    for q in range(n_terms):
                        for c in range(3):
                            terms_out[q, j, i, c] = cover * frag_opacity[0, c] * terms[first, q, c]
            else:
                # depth field < 0: composite the fragment list per subsample, front to
                # back; first the pairs each subsample reaches and their weights
                pairs = np.int64(0)
                for k in range(n_samples):
                    sample_pairs[k] = pairs
                    bit = np.uint64(1) << np.uint64(k)
                    px = i + offsets[k, 0]
                    py = j + offsets[k, 1]
                    count = 0
                    for m in range(n):
                        if frag_coverage[m] & bit:
                            s = frag[m]
                            frag_depth[m] = depth_key(plane_q(plane[s, 0], plane[s, 1], plane[s, 2], px, py),
                                                      perspective_projection, near, far, depth_mode)
                            # insertion by (depth key, drawing order): the depth buffer's tie rule
                            p = count
                            while p > 0 and (frag_depth[order[p - 1]] > frag_depth[m] or (
                                    frag_depth[order[p - 1]] == frag_depth[m] and frag[order[p - 1]] > frag[m])):
                                order[p] = order[p - 1]
                                p -= 1
                            order[p] = m
                            count += 1
                    tr, tg, tb = 1.0, 1.0, 1.0
                    for p in range(count):
                        m = order[p]
                        pair_fragment[pairs] = m
                        if rate == RATE_SAMPLE:
                            raster[pairs], sample_x[pairs], sample_y[pairs] = frag[m], px, py
                        weight[pairs, 0] = tr * frag_opacity[m, 0]
                        weight[pairs, 1] = tg * frag_opacity[m, 1]
                        weight[pairs, 2] = tb * frag_opacity[m, 2]
                        pairs += 1
                        tr *= 1.0 - frag_opacity[m, 0]
                        tg *= 1.0 - frag_opacity[m, 1]
                        tb *= 1.0 - frag_opacity[m, 2]
                        if tr == 0.0 and tg == 0.0 and tb == 0.0:
                            break  # opaque: the subsample ends here
                    sample_rest[k, 0], sample_rest[k, 1], sample_rest[k, 2] = tr, tg, tb
                sample_pairs[n_samples] = pairs
                if rate == RATE_SAMPLE:
                    shade_samples(surfaces, buffers, pairs, raster, sample_x, sample_y)
                total_r = 0.0
                total_g = 0.0
                total_b = 0.0
                background_weight = 0.0
                if with_terms:
                    pixel_terms[:, :] = 0.0
                for k in range(n_samples):
                    ar, ag, ab = 0.0, 0.0, 0.0
                    for p in range(sample_pairs[k], sample_pairs[k + 1]):
                        # fragment rate: the fragment's own shading, in the row's batch
                        shaded = first + pair_fragment[p] if rate == RATE_FRAGMENT else p
                        if with_terms:
                            for q in range(n_terms):
                                pixel_terms[q, 0] += weight[p, 0] * terms[shaded, q, 0]
                                pixel_terms[q, 1] += weight[p, 1] * terms[shaded, q, 1]
                                pixel_terms[q, 2] += weight[p, 2] * terms[shaded, q, 2]
                        ar += weight[p, 0] * rgb[shaded, 0]
                        ag += weight[p, 1] * rgb[shaded, 1]
                        ab += weight[p, 2] * rgb[shaded, 2]
                    tr, tg, tb = sample_rest[k, 0], sample_rest[k, 1], sample_rest[k, 2]
                    total_r += ar + tr * background[0]
                    total_g += ag + tg * background[1]
                    total_b += ab + tb * background[2]
                    background_weight += (tr + tg + tb) / 3.0
                radiance[j, i, 0] = total_r / n_samples
                radiance[j, i, 1] = total_g / n_samples
                radiance[j, i, 2] = total_b / n_samples
                alpha[j, i] = 1.0 - background_weight / n_samples
                if with_terms:
                    for q in range(n_terms):
                        for c in range(3):
                            terms_out[q, j, i, c] = pixel_terms[q, c] / n_samples
            first += n
            # ids, depth and normal: the nearest fragment at the subsample nearest the centre
            bit = np.uint64(1) << np.uint64(centre)
            px = i + offsets[centre, 0]
            py = j + offsets[centre, 1]
            nearest = -1
            nearest_key = np.inf
            for m in range(n):
                if frag_coverage[m] & bit:
                    s = frag[m]
                    key = depth_key(plane_q(plane[s, 0], plane[s, 1], plane[s, 2], px, py), perspective_projection,
                                    near, far, depth_mode)
                    if key < nearest_key or (key == nearest_key and frag[m] < nearest):
                        nearest, nearest_key = frag[m], key
            if nearest < 0:
                ids[j, i] = -1
                depth_out[j, i] = np.inf
                continue
            nearest_raster[nearest_count], nearest_x[nearest_count], nearest_y[nearest_count] = nearest, px, py
            nearest_column[nearest_count] = i
            nearest_count += 1
        surface_samples(surfaces, nearest_buffers, nearest_count, nearest_raster, nearest_x, nearest_y)
        for k in range(nearest_count):
            i = nearest_column[k]
            ids[j, i] = surface_id[nearest_source[k]]
            depth_out[j, i] = nearest_depth[k]
            normal_out[j, i, 0], normal_out[j, i, 1], normal_out[j, i, 2] = (
                nearest_normal[k, 0], nearest_normal[k, 1], nearest_normal[k, 2])
    return single, longest


@njit(cache=True, error_model="numpy")
def front_fragments(head, length, surface, coverage, link, plane, offsets, raster_ids, perspective_projection, near,
                    far, depth_mode, out):
    """Per pixel and subsample, the id of the nearest fragment that covers the subsample
    (-1 where none does), into `out` (H, W, S): what a reference's ray through that
    subsample must hit first. The same depth keys and tie rule as `resolve` (the
    surface drawn first wins), so its centre subsample is the Frame's ids."""
    height, width = head.shape
    for j in range(height):
        for i in range(width):
            for k in range(offsets.shape[0]):
                bit = np.uint64(1) << np.uint64(k)
                px = i + offsets[k, 0]
                py = j + offsets[k, 1]
                nearest = -1
                nearest_key = np.inf
                f = head[j, i]
                for _ in range(length[j, i]):
                    if coverage[f] & bit:
                        s = surface[f]
                        key = depth_key(plane_q(plane[s, 0], plane[s, 1], plane[s, 2], px, py),
                                        perspective_projection, near, far, depth_mode)
                        if key < nearest_key or (key == nearest_key and s < nearest):
                            nearest, nearest_key = s, key
                    f = link[f]
                out[j, i, k] = raster_ids[nearest] if nearest >= 0 else -1


def fragment_memory_limit(settings) -> int:
    """Bytes the fragment storage may use: `render.fragment_memory` GiB, or the
    CROSSRENDER_FRAGMENT_MEMORY environment variable (GiB), or 4 GiB."""
    gib = memory_setting(getattr(settings, "fragment_memory", None), "CROSSRENDER_FRAGMENT_MEMORY",
                         DEFAULT_FRAGMENT_MEMORY_GIB)
    return int(gib * 2**30)
