"""The geometric tolerances of scene loading, all in one place.

Following trimesh's `trimesh.constants.tol`: one small frozen dataclass instead of
literals scattered through the checks. Relative tolerances are scaled by the size of
the thing tested (a polygon's extent, the length of a vector), so a scene modelled in
millimetres is judged like the same scene in metres.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class GeometryTolerances:
    # A vertex of a polygon (> 3 vertices) may lie this far from the polygon's plane,
    # relative to the polygon's extent (its bounding-box diagonal). Decimal vertex
    # coordinates written by hand or by exporters are planar to about this.
    planarity_rel: float = 1e-6
    # A turn of a polygon's boundary counts as reflex (not convex) when the sine of
    # the turn angle is below minus this; straight runs (three collinear vertices,
    # sine ~0) are allowed. Also: a polygon that is not collinear but whose Newell
    # area is below this times extent^2 overlaps itself.
    convexity_rel: float = 1e-9
    # Every vertex within this distance (relative to extent) of the line through the
    # polygon's two farthest vertices: the polygon is collinear, has no plane, and is
    # accepted as zero-area (like zero-area triangles).
    collinear_rel: float = 1e-9
    # Total turning of a convex polygon's boundary is 2 pi; a star polygon winds more.
    turning_abs: float = 1e-6
    # camera.up is parallel to the view direction when the sine of the angle between
    # them is below this (the view basis would be ill-conditioned).
    parallel_sin: float = 1e-6
    # Not a tolerance but the format's own constant (SCENE_FORMAT.md, quad and spot
    # frames): the reference axis switches from +y to +x where |n . (+y)| > this.
    axis_fallback_cos: float = 0.999


GEOMETRY = GeometryTolerances()


# The metrics a scene's [tolerances] table may name (SCENE_FORMAT.md), at its top level
# or in a sub-table of one reference; comparisons/tolerances.py holds their defaults.
METRIC_NAMES = (
    "visibility_agreement", "visibility_strict", "depth_rel_max", "depth_rel_p99",
    "radiance_rel_p50", "radiance_rel_p99", "radiance_rel_p999", "radiance_rel_max",
    "radiance_excess_p999", "radiance_excess_max", "radiance_slack_mean",
    "radiance_abs_mean", "radiance_abs_max", "radiance_rmse", "radiance_relmse", "radiance_psnr",
    "radiance_ciede2000_mean", "radiance_ciede2000_max", "radiance_flip_mean", "ztest_fraction",
    "radiance_outlier_fraction", "shadow_outlier_fraction", "shadow_unexplained_fraction",
    "shadow_misclassified_fraction", "shadow_agreeing_rel_p999",
)
TOLERANCE_REFERENCES = ("embree", "mitsuba", "image")
