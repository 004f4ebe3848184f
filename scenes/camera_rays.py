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
The same convention as a projection (`projection_of`, `to_view`, `to_screen`) is what
the comparison classifies ties with.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class Projection:
    """The camera convention as a projection, camera-relative in float64: what the
    comparison projects a scene's triangles with (comparisons/visibility.py), from
    this module rather than from the renderer under test."""

    eye: np.ndarray
    rotation: np.ndarray  # (3, 3) rows u, v, w: view = rotation @ (world - eye)
    perspective: bool
    sx: float  # x_ndc = sx * x_view / w_clip, w_clip = eye depth (perspective) or 1
    sy: float
    near: float
    far: float
    width: int
    height: int


def projection_of(camera) -> Projection:
    u, v, w = camera_basis(camera)
    if camera.projection == "perspective":
        f = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
        sx, sy = f / camera.aspect, f
    else:
        half_h = camera.ortho_height / 2.0
        sx, sy = 1.0 / (half_h * camera.aspect), 1.0 / half_h
    return Projection(eye=np.asarray(camera.eye, dtype=np.float64), rotation=np.stack([u, v, w]),
                      perspective=camera.projection == "perspective", sx=float(sx), sy=float(sy),
                      near=float(camera.near), far=float(camera.far), width=int(camera.width),
                      height=int(camera.height))


def to_view(projection: Projection, world: np.ndarray) -> np.ndarray:
    """World points (..., 3) in view space: rotation @ (world - eye)."""
    relative = np.asarray(world, dtype=np.float64) - projection.eye
    return relative @ projection.rotation.T


def to_screen(projection: Projection, view_points: np.ndarray) -> np.ndarray:
    """View-space points (..., 3) in front of the eye to screen (x, y, eye depth), in
    pixels, x right and y down; pixel (i, j) has its centre at (i + 0.5, j + 0.5)."""
    depth = -view_points[..., 2]
    w_clip = depth if projection.perspective else np.ones_like(depth)
    x_ndc = projection.sx * view_points[..., 0] / w_clip
    y_ndc = projection.sy * view_points[..., 1] / w_clip
    return np.stack([(x_ndc + 1.0) * 0.5 * projection.width, (1.0 - y_ndc) * 0.5 * projection.height, depth],
                    axis=-1)
