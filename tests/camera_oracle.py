"""The camera oracle the tests share: rays through every pixel centre, from the scene's
camera convention (scenes/camera_rays.py, the one both references use), never from the
renderer under test's own camera code."""

from __future__ import annotations

import numpy as np
from crossrender.scenes.camera_rays import camera_rays


def pixel_rays(camera) -> tuple[np.ndarray, np.ndarray]:
    """Eye-relative origins and directions through every pixel centre, (H, W, 3), scaled
    so that the ray parameter t is eye depth: origin + t * direction, plus camera.eye, is
    the world point at eye depth t (through the eye under perspective; from the plane of
    the eye under orthographic projection)."""
    origins, directions = camera_rays(camera)  # (H, W, 1, 3): from the near plane
    origins, directions = origins[:, :, 0], directions[:, :, 0]
    return origins - camera.near * directions, directions


def world_points_on(camera, axis: int, value: float) -> np.ndarray:
    """Where each pixel centre's ray meets the plane world[axis] = value, (H, W, 3)."""
    origins, directions = pixel_rays(camera)
    o = origins + camera.eye
    t = (value - o[..., axis]) / directions[..., axis]
    return o + t[..., None] * directions
