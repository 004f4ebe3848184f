"""The camera rays the estimator traces, and the check that Mitsuba's sensor agrees with them.

The estimator's camera rays are built in float64 by the camera convention
(scenes/camera_rays.py), camera-relative, and rounded to float32 once, so both of
Mitsuba's variants trace the same rays, each direction within half a float32 ulp of
the exact one. Mitsuba's own `perspective` and `orthographic` sensors build theirs in
float32 through a chain of transforms whose rounding differs between the variants
(measured on spheres-kd: directions off the exact ones by a median of 3.5e-8 in
llvm_ad_rgb and 6.5e-8 in scalar_rgb, and up to 2.4e-7 apart from each other). At
grazing incidence a hit point moves by t |delta d| / cos(theta), and with it the
interpolated normal: enough for the two variants' radiance to differ by 1e-4 relative
on a few hundred pixels of spheres-kd, one variant failing where the other passed.

The sensor is still the reference's own account of the camera: `check_sensor` asks it
for rays at a grid of film positions and requires each to pass through the same screen
point as the convention's ray, to within `SENSOR_TOLERANCE_PX`, and to start on the
same near plane. A mistranslated camera (field of view on the wrong axis, the image
flipped, a half-pixel shift) fails it by a large margin.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.camera_rays import (  # noqa: F401
    CLIP_MARGIN,
    camera_basis,
    clip_slack,
    rays_through,
    screen_points,
)

from .backends import Rays

# float32 rays err by about 1e-7 in direction; a pixel of a 1-degree field of view over
# 4096 rows spans 4e-6 radians, so the sensor's rounding stays below 1/40 pixel even there
SENSOR_TOLERANCE_PX = 0.05
SENSOR_GRID = 9


class SensorMismatch(RuntimeError):
    """Mitsuba's sensor and the camera convention disagree: the translation is wrong."""


def _f32(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float32).astype(np.float64)


def camera_rays(camera, film_xy: np.ndarray) -> Rays:
    """Rays through film positions (N, 2) in [0, 1]^2 (x to the right, y down), unit
    directions, from just before the near plane to just past the far plane (CLIP_MARGIN);
    float64 arrays holding float32 values, the ones Mitsuba traces."""
    film = np.asarray(film_xy, dtype=np.float64)
    origins, directions = rays_through(camera, film[:, 0] * camera.width, film[:, 1] * camera.height)
    length = np.linalg.norm(directions, axis=1)
    unit = _f32(directions / length[:, None])
    # directions are scaled to one unit of eye depth: t along them is depth from the near plane
    start = origins - (CLIP_MARGIN * camera.near) * directions
    span = camera.far * (1.0 + CLIP_MARGIN) - camera.near * (1.0 - CLIP_MARGIN)
    return Rays(_f32(start), unit, span * length)



def sensor_grid(width: int, height: int, n: int = SENSOR_GRID) -> np.ndarray:
    """Film positions (n^2, 2) of pixel centres spread over the image, corners included."""
    xs = (np.round(np.linspace(0, width - 1, n)) + 0.5) / width
    ys = (np.round(np.linspace(0, height - 1, n)) + 0.5) / height
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def check_sensor(camera, sensor_rays: Rays, film_xy: np.ndarray) -> float:
    """The largest screen distance, in pixels, between Mitsuba's sensor rays and the
    convention's rays through the same film positions; raises SensorMismatch beyond
    SENSOR_TOLERANCE_PX or where a sensor ray does not start on the near plane."""
    film = np.asarray(film_xy, dtype=np.float64)
    x, y = screen_points(camera, sensor_rays.o, sensor_rays.d)
    apart = np.hypot(x - film[:, 0] * camera.width, y - film[:, 1] * camera.height)
    # the sensor's rays start on the near plane (ours CLIP_MARGIN before it), to float32's
    # rounding of the origin (far off axis under a wide field of view it lies far from the eye)
    depth = -(sensor_rays.o @ camera_basis(camera)[2])
    off_plane = np.abs(depth - camera.near) > 1e-5 * camera.near + 1e-6 * np.linalg.norm(sensor_rays.o, axis=1)
    worst = float(np.max(apart)) if len(apart) else 0.0
    if not np.all(np.isfinite(apart)) or worst > SENSOR_TOLERANCE_PX:
        raise SensorMismatch(f"Mitsuba's sensor rays pass up to {worst:.3g} pixels from the camera convention's "
                             f"(tolerance {SENSOR_TOLERANCE_PX}): the camera is mistranslated")
    if np.any(off_plane):
        raise SensorMismatch("Mitsuba's sensor rays do not start on the near plane")
    return worst
