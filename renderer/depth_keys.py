"""Depth keys and depth planes: what every visible-surface method shares.

Every method interpolates q, the affine depth of screen space (1/z_eye under
perspective, z_eye under orthographic projection: DESIGN.md), from one plane per raster
triangle solved for q (`depth_plane`, evaluated as `plane_q`), and stores a monotone
function of it, the key, chosen by `render.depth`:

- float64: d = NDC depth mapped to [0, 1] (smaller nearer), in float64;
- float32: the same d rounded to float32;
- fixed24: d quantised to 24-bit integers, as a classic hardware depth buffer;
- reversed32: 1 - d in float32 (larger nearer: the seed's own convention, and the
  reversed-Z trick that spends float32's exponent where perspective needs it).

So the depth buffer, the scan-line method and the A-buffer compute the same key at the
same sample to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

DEPTH_FLOAT64, DEPTH_FLOAT32, DEPTH_FIXED24, DEPTH_REVERSED32 = 0, 1, 2, 3
DEPTH_MODES = {"float64": DEPTH_FLOAT64, "float32": DEPTH_FLOAT32, "fixed24": DEPTH_FIXED24, "reversed32": DEPTH_REVERSED32}
_FIXED24_MAX = float(2**24 - 1)


@njit(cache=True, error_model="numpy")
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
def depth_plane(xa, ya, xb, yb, xc, yc, qa, qb, qc):
    """The plane of affine depth q over the screen, solved for q: (q0, dq/dx, dq/dy).

    The normal (A, B, C) = (Pb - Pa) x (Pc - Pa) with P = (x, y, q), so that
    q = qa - (A (x - xa) + B (y - ya)) / C. C is twice the signed screen area, non-zero
    for every triangle that is not degenerate.
    """
    ux, uy, uq = xb - xa, yb - ya, qb - qa
    vx, vy, vq = xc - xa, yc - ya, qc - qa
    a = uy * vq - uq * vy
    b = uq * vx - ux * vq
    c = ux * vy - uy * vx
    qx = -a / c
    qy = -b / c
    return qa - qx * xa - qy * ya, qx, qy


@njit(cache=True, error_model="numpy")
def plane_q(q0, qx, qy, px, py):
    """q of a depth plane at (px, py); the row part first, so a row can hoist it."""
    return (q0 + qy * py) + qx * px
