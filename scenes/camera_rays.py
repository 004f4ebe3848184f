"""The camera convention as rays: where a reference's camera ray through a screen point goes.

Source: DESIGN.md's conventions. A look-at camera (eye, target, up) with basis u (right),
v (up), w (back: the camera looks down -w); perspective with a vertical field of view
`fov_y`, or orthographic with a view `ortho_height` tall; `width` x `height` pixels,
row 0 at the top, pixel (i, j) spanning [i, i + 1] x [j, j + 1] in screen units, so its
centre is (i + 0.5, j + 0.5); near <= eye depth <= far, both inclusive.

The references build their camera rays here, in float64 and camera-relative (the eye
at the origin), and round them to float32 once: the renderer under test has its own
projection (renderer/camera.py), and neither imports the other. A ray starts on the
near plane; its direction is scaled so that the ray parameter t is the eye depth
measured from the near plane (eye depth = near + t), so the far plane is t = far - near.
"""

from __future__ import annotations

import numpy as np

from .sampling import subsample_offsets

# Near and far are inclusive in eye depth. A float32 ray started exactly on the near plane
# meets a surface lying on it at t = 0, which an intersector may or may not report, so the
# references start their rays CLIP_MARGIN of the near distance before it and end them as
# far past the far plane, and keep the hits whose eye depth lies within `clip_slack` of
# [near, far]: CLIP_ULPS float32 ulps of the hit's distance from the eye, what its
# float32 hit point is uncertain by. A surface that close to a plane is a clip tie for
# the comparison (comparisons/visibility.py).
CLIP_MARGIN = 2.0**-16
CLIP_ULPS = 8.0
FLOAT32_ULP = 2.0**-24


def clip_slack(points: np.ndarray) -> np.ndarray:
    """How far outside [near, far] a float32 hit at camera-relative `points` (N, 3) may
    lie and still count as on the plane."""
    return CLIP_ULPS * FLOAT32_ULP * np.linalg.norm(np.asarray(points, dtype=np.float64), axis=-1)


def camera_basis(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, w): right, up and back, orthonormal, in float64."""
    w = camera.eye - camera.target
    w = w / np.linalg.norm(w)
    u = np.cross(camera.up, w)
    u = u / np.linalg.norm(u)
    return u, np.cross(w, u), w


def rays_through(camera, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-relative float64 rays through screen points (x, y) in pixels, any shape.

    Returns (origins, directions), each of shape x.shape + (3,): origins on the near
    plane, directions scaled so that the ray parameter is eye depth from the near plane.
    """
    u, v, w = camera_basis(camera)
    x_ndc = np.asarray(x, dtype=np.float64) * (2.0 / camera.width) - 1.0
    y_ndc = 1.0 - np.asarray(y, dtype=np.float64) * (2.0 / camera.height)
    # one plane per coordinate: four times fewer temporaries than broadcasting
    # (..., 1) against (3,), which dominated the subsample modes' time
    origins = np.empty(x_ndc.shape + (3,))
    directions = np.empty(x_ndc.shape + (3,))
    if camera.projection == "perspective":
        f = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
        xv, yv = x_ndc * (camera.aspect / f), y_ndc * (1.0 / f)
        for k in range(3):
            np.multiply(xv, u[k], out=directions[..., k])
            directions[..., k] += yv * v[k]
            directions[..., k] -= w[k]
        np.multiply(directions, camera.near, out=origins)
    else:
        half_h = camera.ortho_height / 2.0
        xv, yv = x_ndc * (half_h * camera.aspect), y_ndc * half_h
        for k in range(3):
            np.multiply(xv, u[k], out=origins[..., k])
            origins[..., k] += yv * v[k]
            origins[..., k] -= camera.near * w[k]
        directions[...] = -w
    return origins, directions


def camera_rays(camera, samples: int = 1, subsamples=None) -> tuple[np.ndarray, np.ndarray]:
    """Rays through every pixel's sample points (scenes.sampling's grid of `samples`).

    Returns (origins, directions) of shape (H, W, S, 3), as `rays_through`.
    `subsamples` (indices into the grid of `samples`) keeps only those sample points.
    """
    offsets = subsample_offsets(samples)
    if subsamples is not None:
        offsets = offsets[np.asarray(subsamples)]
    jj, ii = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    return rays_through(camera, ii[..., None] + offsets[:, 0], jj[..., None] + offsets[:, 1])


def screen_points(camera, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The screen points (x, y) in pixels that camera-relative rays pass through: the
    inverse of `rays_through`, for checking another camera model's rays against this one."""
    u, v, w = camera_basis(camera)
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    if camera.projection == "perspective":
        f = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
        forward = -(d @ w)
        x_ndc = (d @ u) / forward * (f / camera.aspect)
        y_ndc = (d @ v) / forward * f
    else:
        half_h = camera.ortho_height / 2.0
        x_ndc = (o @ u) / (half_h * camera.aspect)
        y_ndc = (o @ v) / half_h
    return (x_ndc + 1.0) * (camera.width / 2.0), (1.0 - y_ndc) * (camera.height / 2.0)


def surface_points(camera, depth: np.ndarray) -> np.ndarray:
    """World points (H, W, 3) at eye depth `depth` along each pixel-centre ray (the eye
    where depth is +inf), the inverse of the depth a Frame reports."""
    origins, directions = camera_rays(camera)
    depth = np.where(np.isfinite(depth), depth, camera.near)
    points = origins[..., 0, :] + (depth - camera.near)[..., None] * directions[..., 0, :]
    return points + np.asarray(camera.eye, dtype=np.float64)
