"""Viewing and projection, in float64, camera-relative.

Source: the seed's viewing pipeline (projection coordinates with the view direction
along -z_v, a right-handed viewing system) and the OpenGL conventions DESIGN.md pins:
look-at basis, vertical field of view, pixel (i, j) centred at (i + 0.5, j + 0.5) with
row 0 at the top, eye depth = -z_view.

Everything is made camera-relative first (the eye subtracted in float64), so a scene
translated 1e6 from the origin loses no precision before projection.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import njit


@dataclass(frozen=True)
class View:
    """The camera reduced to the numbers the kernels need."""

    eye: np.ndarray  # world position; every array below is relative to it
    rotation: np.ndarray  # (3, 3) rows u, v, w: view = rotation @ (world - eye)
    perspective: bool
    # clip-space scale: x_ndc = sx * x_view / w, y_ndc = sy * y_view / w, with
    # w = -z_view (perspective) or 1 (orthographic)
    sx: float
    sy: float
    near: float
    far: float
    width: int
    height: int

    @property
    def forward(self) -> np.ndarray:
        """World direction the camera looks along (-w)."""
        return -self.rotation[2]


_KEPT_VIEWS: dict = {}
_KEPT_VIEWS_AT_MOST = 16


def kept_view_of(camera) -> View:
    """`view_of(camera)`, the same View object for a camera of the same values as
    one seen before (every field, the arrays by their bytes and type): recomputing it
    was a large share of the render loop's set-up
    (docs/decisions/code-history.md). The View's arrays are copies,
    so an edit of the camera's own arrays made in place is a new key rather than a
    changed View; none of the renderer writes into a View."""
    arrays = tuple(np.asarray(a) for a in (camera.eye, camera.target, camera.up))
    key = (*((a.dtype.str, a.shape, a.tobytes()) for a in arrays), camera.projection, camera.fov_y,
           camera.ortho_height, camera.width, camera.height, camera.near, camera.far)
    view = _KEPT_VIEWS.get(key)
    if view is None:
        view = view_of(camera)
        view = replace(view, eye=view.eye.copy())
        if len(_KEPT_VIEWS) >= _KEPT_VIEWS_AT_MOST:
            _KEPT_VIEWS.clear()
        _KEPT_VIEWS[key] = view
    return view


def view_of(camera) -> View:
    u, v, w = camera.basis()
    rotation = np.stack([u, v, w]).astype(np.float64)
    if camera.projection == "perspective":
        f = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
        sx, sy = f / camera.aspect, f
    else:
        half_h = camera.ortho_height / 2.0
        sx, sy = 1.0 / (half_h * camera.aspect), 1.0 / half_h
    return View(
        eye=np.asarray(camera.eye, dtype=np.float64),
        rotation=rotation,
        perspective=camera.projection == "perspective",
        sx=float(sx),
        sy=float(sy),
        near=float(camera.near),
        far=float(camera.far),
        width=int(camera.width),
        height=int(camera.height),
    )


@njit(cache=True, error_model="numpy", nogil=True)
def camera_space(world, eye, rotation, relative, view_points):
    """World points (N, 3) made camera-relative (world - eye, into `relative`) and
    turned to view space (rotation @ relative, into `view_points`), in one pass: numpy's
    broadcast subtraction alone runs a three-element inner loop per point, 6 ms for the
    500k vertices of a 1M-triangle mesh, and its matrix product another 2.

    Returns the nearest and farthest eye depth (-z_view) among the points, both NaN
    if any is NaN, (inf, -inf) for none: the geometry stage skips its count of the
    triangles that cross near or far when every point lies between them.
    """
    e0, e1, e2 = eye[0], eye[1], eye[2]
    nearest, farthest = np.inf, -np.inf
    unordered = False
    for n in range(world.shape[0]):
        dx, dy, dz = world[n, 0] - e0, world[n, 1] - e1, world[n, 2] - e2
        relative[n, 0], relative[n, 1], relative[n, 2] = dx, dy, dz
        for k in range(3):
            view_points[n, k] = rotation[k, 0] * dx + rotation[k, 1] * dy + rotation[k, 2] * dz
        depth = -view_points[n, 2]
        nearest = min(nearest, depth)
        farthest = max(farthest, depth)
        unordered |= depth != depth
    if unordered:
        return np.nan, np.nan
    return nearest, farthest


def to_view(view: View, world: np.ndarray) -> np.ndarray:
    """World points (..., 3) to view space, camera-relative in float64: the same
    values, to the bit, as the renderer's own (camera_space)."""
    world = np.asarray(world, dtype=np.float64)
    points = np.ascontiguousarray(world.reshape(-1, 3))
    relative, out = np.empty_like(points), np.empty_like(points)
    camera_space(points, view.eye, view.rotation, relative, out)
    return out.reshape(world.shape)


def to_screen(view: View, view_points: np.ndarray) -> np.ndarray:
    """View-space points (..., 3) in front of the eye to screen (x, y, eye depth).

    Screen x runs right, y down, in pixels; the pixel (i, j) has its centre at
    (i + 0.5, j + 0.5).
    """
    depth = -view_points[..., 2]
    wclip = depth if view.perspective else np.ones_like(depth)
    x_ndc = view.sx * view_points[..., 0] / wclip
    y_ndc = view.sy * view_points[..., 1] / wclip
    sx = (x_ndc + 1.0) * 0.5 * view.width
    sy = (1.0 - y_ndc) * 0.5 * view.height
    return np.stack([sx, sy, depth], axis=-1)


def pixel_rays(view: View) -> tuple[np.ndarray, np.ndarray]:
    """Camera-relative ray origins and directions through every pixel centre, (H, W, 3).

    Directions are scaled so that the ray parameter t is eye depth; used by tests
    and by anything that needs the exact inverse of `to_screen`.
    """
    jj, ii = np.mgrid[0 : view.height, 0 : view.width].astype(np.float64)
    x_ndc = (ii + 0.5) / view.width * 2.0 - 1.0
    y_ndc = 1.0 - (jj + 0.5) / view.height * 2.0
    if view.perspective:
        d_view = np.stack([x_ndc / view.sx, y_ndc / view.sy, -np.ones_like(x_ndc)], axis=-1)
        o_view = np.zeros_like(d_view)
    else:
        o_view = np.stack([x_ndc / view.sx, y_ndc / view.sy, np.zeros_like(x_ndc)], axis=-1)
        d_view = np.zeros_like(o_view)
        d_view[..., 2] = -1.0
    # rotation is orthonormal: world = rotation.T @ view
    return o_view @ view.rotation, d_view @ view.rotation
