"""Back-face detection.

Source: the seed, "Back Face Detection algorithm (Object Space Method)": with N the
polygon normal (A, B, C) and V a vector in the viewing direction from the eye, the
polygon is a back face if V.N > 0. DESIGN.md makes it precise: V runs from the eye to
the polygon (any of its points; the view direction under orthographic projection),
and V.N >= 0 counts as back, so edge-on polygons (V.N = 0, no area on screen) are
dropped too. Only closed meshes with opaque materials are culled (DESIGN.md's back-face
table: `cullable`); every other back face is drawn and shaded per the material's
`two_sided`.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def v_dot_n(points, i0, i1, i2, perspective):
    """V.N of the view-space triangle points[i0], points[i1], points[i2].

    View space: the eye at the origin, looking down -z. N = (p1 - p0) x (p2 - p0)
    (counter-clockwise front); V = p0 under perspective, (0, 0, -1) under orthographic
    projection. Negative: front face; positive: back face; zero: edge-on.
    """
    x0, y0, z0 = points[i0, 0], points[i0, 1], points[i0, 2]
    ax, ay, az = points[i1, 0] - x0, points[i1, 1] - y0, points[i1, 2] - z0
    bx, by, bz = points[i2, 0] - x0, points[i2, 1] - y0, points[i2, 2] - z0
    nx = ay * bz - az * by
    ny = az * bx - ax * bz
    nz = ax * by - ay * bx
    if perspective:
        return x0 * nx + y0 * ny + z0 * nz
    return -nz

