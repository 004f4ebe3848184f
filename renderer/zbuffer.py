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
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .raster import oriented_triangle, pixel_bounds, sample_inside, triangle_edges

DEPTH_FLOAT64, DEPTH_FLOAT32, DEPTH_FIXED24, DEPTH_REVERSED32 = 0, 1, 2, 3
DEPTH_MODES = {"float64": DEPTH_FLOAT64, "float32": DEPTH_FLOAT32, "fixed24": DEPTH_FIXED24, "reversed32": DEPTH_REVERSED32}
_FIXED24_MAX = float(2**24 - 1)


@njit(cache=True, error_model="numpy", inline="always")
def depth_key(q, perspective, near, far, mode):
    """The value the depth buffer stores for affine depth q; smaller always means nearer.

    q is 1/z_eye (perspective) or z_eye (orthographic).
    """
    if perspective:
        d = far / (far - near) * (1.0 - near * q)
        reversed_d = near / (far - near) * (far * q - 1.0)
    else:
        d = (q - near) / (far - near)
        reversed_d = (far - q) / (far - near)
    if mode == DEPTH_FLOAT64:
        return d
    if mode == DEPTH_FLOAT32:
        return np.float64(np.float32(d))
    if mode == DEPTH_FIXED24:
        return np.floor(min(max(d, 0.0), 1.0) * _FIXED24_MAX + 0.5)
    # larger means nearer; negated (exactly) so one comparison serves every mode
    return -np.float64(np.float32(reversed_d))


@njit(cache=True, error_model="numpy")
def depth_buffer(screen, q, width, height, perspective, near, far, mode):
    """Scan-convert every raster triangle into a depth buffer and a surface buffer.

    screen: (R, 3, 2) pixel coordinates; q: (R, 3) affine depth per vertex.
    Returns (depth buffer (H, W) of keys, winner (H, W) raster index or -1,
    fragments (samples inside some triangle), depth writes, degenerate triangles).
    """
    depth = np.full((height, width), np.inf)
    winner = np.full((height, width), -1, dtype=np.int64)
    fragments = 0
    writes = 0
    degenerate = 0
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            degenerate += 1
            continue
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        inv_area2 = 1.0 / area2
        for j in range(j_lo, j_hi + 1):
            py = j + 0.5
            for i in range(i_lo, i_hi + 1):
                inside, ea, eb, ec = sample_inside(edges, i + 0.5, py)
                if not inside:
                    continue
                fragments += 1
                qp = (ea * qa + eb * qb + ec * qc) * inv_area2
                key = depth_key(qp, perspective, near, far, mode)
                if key < depth[j, i]:
                    depth[j, i] = key
                    winner[j, i] = r
                    writes += 1
    return depth, winner, fragments, writes, degenerate
