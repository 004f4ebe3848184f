"""Embree's and Mitsuba's shadow rays agree, per pixel and light, on every bundled and
hard scene with shadows (scenes/shadow_rays.py's rule, implemented twice).

Where they differ the pair must be a tie of the rule itself: the light within the
float32 slack of the receiver's plane (a terminator), or a shadow boundary within
TIE_REL of the point (the exact factor a relative 1e-6 away along the receiver's plane
differs), where two float32 ray casters may decide differently.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenes
from comparisons.shadows import geometric_normals
from references import embree, mitsuba
from scenes.camera_rays import surface_points
from scenes.shadow_rays import plane_slack, toward

SCENES = [p for p in list(scenes.bundled_scenes()) + sorted((scenes.library_dir() / "hard").glob("*.toml"))
          if "shadows" in scenes.load(p).effects().enabled]
TIE_REL = 1e-6


def _ties(scene, light, tracer, points, normals) -> np.ndarray:
    """Which pairs are ties of the rule (the module docstring)."""
    if light.type == "directional":
        to_light = np.broadcast_to(-np.asarray(light.direction, dtype=np.float64), points.shape)
        to_light = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        height = np.full(len(points), np.inf)
    else:
        segment = np.asarray(light.position, dtype=np.float64) - points
        to_light = segment / np.linalg.norm(segment, axis=1, keepdims=True)
        height = np.einsum("ij,ij->i", segment, toward(normals, to_light))
    terminator = np.abs(height) <= plane_slack(points - scene.camera.eye)
    exact = embree.shadow_factor(scene, points, light, normals=normals, embree=tracer).mean(axis=1)
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    first = np.cross(normals, helper)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    second = np.cross(normals, first)
    step = TIE_REL * np.maximum(np.linalg.norm(points - scene.camera.eye, axis=1), 1.0)[:, None]
    boundary = np.zeros(len(points), dtype=bool)
    for direction in (first, -first, second, -second):
        moved = embree.shadow_factor(scene, points + direction * step, light, normals=normals, embree=tracer)
        boundary |= np.abs(moved.mean(axis=1) - exact) > 0.5
    return terminator | boundary


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_embree_and_mitsuba_shadow_rays_agree_up_to_ties(path):
    scene = scenes.load(path)
    frame = embree.render(scene)
    hit = frame.ids >= 0
    points = surface_points(scene.camera, frame.depth)[hit]
    normals = geometric_normals(scene, frame.ids)[hit]
    tracer = embree.EmbreeScene(scene, scene.camera.eye)
    compared = 0
    for k, light in enumerate(scene.lights):
        if not light.casts_shadows or not np.any(light.intensity > 0):
            continue
        ours = embree.shadow_factor(scene, points, light, normals=normals, embree=tracer)
        theirs = mitsuba.shadow_factor(scene, points, k, normals)
        differ = np.flatnonzero(np.abs(ours - theirs).max(axis=1) > 1e-6)
        if len(differ):
            tied = _ties(scene, light, tracer, points[differ], normals[differ])
            assert tied.all(), (f"light {k}: {int((~tied).sum())} of {len(points)} pairs differ untied, e.g. at "
                                f"{points[differ[~tied][0]]}: Embree {ours[differ[~tied][0]]}, Mitsuba "
                                f"{theirs[differ[~tied][0]]}")
        compared += len(points)
    assert compared > 0, "a scene with shadows has a shadow-casting light that reaches something"
