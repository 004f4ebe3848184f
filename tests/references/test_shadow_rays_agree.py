"""Embree's and Mitsuba's shadow rays agree, per pixel and light, on every bundled and
hard scene with shadows (scenes/shadow_rays.py's rule, implemented twice).

Where they differ the pair must be a tie of the rule itself (shadow_ties.py): the light
within the float32 slack of the receiver's plane (a terminator), or a shadow boundary
within float32's slack of the shadow ray, where two float32 ray casters may decide
differently.
"""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.comparisons.shadows import geometric_normals
from crossrender.references import embree, mitsuba
from crossrender.scenes.camera_rays import surface_points

from crossrender import scenes

from .shadow_ties import shadow_ties

SCENES = [p for p in list(scenes.bundled_scenes()) + sorted((scenes.library_dir() / "hard").glob("*.toml"))
          if "shadows" in scenes.load(p).effects().enabled]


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
            tied = shadow_ties(scene, light, tracer, points[differ], normals[differ])
            assert tied.all(), (f"light {k}: {int((~tied).sum())} of {len(points)} pairs differ untied, e.g. at "
                                f"{points[differ[~tied][0]]}: Embree {ours[differ[~tied][0]]}, Mitsuba "
                                f"{theirs[differ[~tied][0]]}")
        compared += len(points)
    assert compared > 0, "a scene with shadows has a shadow-casting light that reaches something"
