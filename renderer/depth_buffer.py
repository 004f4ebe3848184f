"""The depth-buffer (z-buffer) visible-surface method, as the seed gives it.

Source: the seed, "Depth buffer method (Image space method)" (E. Catmull, 1974): two
buffers, a depth buffer and a frame buffer, initialised to the farthest depth and the
background; each polygon is processed one at a time, and at each projected pixel
position (x, y) its depth is calculated and compared with the value in the depth
buffer: if it is nearer, the depth and the surface are stored there.

Here the frame buffer holds the *surface* that won (a raster-triangle index); the
illumination model runs afterwards, once per visible pixel (shading.py). Depth is
evaluated from the triangle's plane at each pixel centre (depth_keys.py: the form every
method shares), not stepped incrementally, so that every method computes the same key
to the bit; the comparison is strict, so the surface drawn first wins a tie.

This is `render.kernel = "textbook"`. The fast kernel, the same buffers to the bit, is
fast/banded_depth_buffer.py (tests/renderer/test_depth_buffer_kernel.py holds them
equal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .depth_keys import depth_key, depth_plane, plane_q
from .raster import oriented_triangle, pixel_bounds, sample_inside, triangle_edges


@njit(cache=True, error_model="numpy")
def depth_buffer(screen, q, width, height, perspective, near, far, mode):
    """Every raster triangle in drawing order into a (height, width) depth buffer.

    Returns (depth keys, winner int32 raster index or -1, fragments, depth writes,
    degenerate triangles)."""
    depth = np.full((height, width), np.inf)  # the depth buffer: every key is nearer than this
    winner = np.full((height, width), -1, dtype=np.int32)  # the frame buffer: the background
    fragments = writes = degenerate = 0
    for r in range(screen.shape[0]):  # each polygon, one at a time
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            degenerate += 1
            continue
        q0, qx, qy = depth_plane(xa, ya, xb, yb, xc, yc, qa, qb, qc)
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        for j in range(j_lo, j_hi + 1):
            for i in range(i_lo, i_hi + 1):  # each projected pixel position
                if not sample_inside(edges, i + 0.5, j + 0.5)[0]:
                    continue
                fragments += 1
                key = depth_key(plane_q(q0, qx, qy, i + 0.5, j + 0.5), perspective, near, far, mode)
                if key < depth[j, i]:  # nearer than what is stored
                    depth[j, i] = key
                    winner[j, i] = r
                    writes += 1
    return depth, winner, fragments, writes, degenerate
