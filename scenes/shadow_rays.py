"""Which surfaces lie between a point and a light: the rule both references' shadow rays follow.

DESIGN.md: S_i is the product of kt of the surfaces strictly between the point and
light i, 0 if an opaque one is, 1 if none is; a surface never shadows itself. A surface
through the shading point, the receiver itself or one coplanar with it, is not between.

In float32 a receiver's hit point, and a coplanar surface's plane, are uncertain by a
few ulps of their distance from the eye (everything is camera-relative), so "through the
point" means: within `plane_slack` of the receiver's tangent plane. A shadow ray starts
from the receiver, offset that far along its geometric normal toward the light, and a
hit counts as an occluder only where it lies farther than `plane_slack` above that plane
(on the light's side) and, for a point light, farther than `plane_slack` from the light
itself. Hits that do not count are passed, the ray going on past them.

The slack is SHADOW_ULPS float32 ulps of the larger of the two points' distances from
the eye: 16 x 6e-8 = 1e-6 of it, the float32 error of a hit point (the references'
barycentric interpolation of rounded vertices: a few ulps) with a margin of four. An
occluder closer than that to the receiver's plane cannot be told from a coplanar
surface in float32; the shadow comparison classifies it as a coplanar occluder.
"""

from __future__ import annotations

import numpy as np

SHADOW_ULPS = 16.0
FLOAT32_ULP = 2.0**-24


def plane_slack(receivers: np.ndarray, hits: np.ndarray | None = None) -> np.ndarray:
    """The slack (N,) at camera-relative receivers (N, 3), and hits (N, 3) if given."""
    size = np.linalg.norm(np.asarray(receivers, dtype=np.float64), axis=-1)
    if hits is not None:
        size = np.maximum(size, np.linalg.norm(np.asarray(hits, dtype=np.float64), axis=-1))
    return SHADOW_ULPS * FLOAT32_ULP * size


def toward(normals: np.ndarray, to_light: np.ndarray) -> np.ndarray:
    """The geometric normals (N, 3), unit, flipped to the light's side of each receiver."""
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    side = np.where(np.einsum("ij,ij->i", n, to_light) < 0.0, -1.0, 1.0)
    return n * side[:, None]


def counts_as_occluder(receivers, normals_toward, hits, light=None, min_height=None) -> np.ndarray:
    """Whether each hit (N, 3) on a shadow ray from receivers (N, 3) is between the
    receiver and the light: above its plane by more than the slack, and (point lights,
    `light` (3,) or (N, 3)) not within the slack of the light. `min_height` (scalar or
    (N,)) widens the slack above the plane: the comparison's test for occluders a shadow
    map cannot tell from the receiver's own plane."""
    slack = plane_slack(receivers, hits)
    if min_height is not None:
        slack = np.maximum(slack, min_height)
    height = np.einsum("ij,ij->i", np.asarray(hits, dtype=np.float64) - receivers, normals_toward)
    between = height > slack
    if light is not None:
        between &= np.linalg.norm(np.asarray(hits, dtype=np.float64) - light, axis=-1) > slack
    return between
