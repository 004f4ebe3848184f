"""The area mode's Dr.Jit estimator against the numpy one, at the same film positions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.references.mitsuba import render, select_variant
from crossrender.references.mitsuba.backends import WideBackend
from crossrender.references.mitsuba.camera import camera_rays
from crossrender.references.mitsuba.estimator import Estimator
from crossrender.references.mitsuba.modes import _mitsuba, _stratified
from crossrender.references.mitsuba.translate import translate
from crossrender.references.mitsuba.wide_estimator import WideEstimator, applies

from crossrender import renderer, scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm

OPAQUE = [p for p in scenes.bundled_scenes()
          if applies(renderer.render(scenes.load(p), "abuffer").effects["simulated"])]


def both(scene, effects, film_xy):
    mi, dr = _mitsuba(select_variant())
    tr = translate(scene, mi, dr, effects)
    numpy_side = Estimator(scene, tr, WideBackend(mi, dr, tr), effects).trace(camera_rays(scene.camera, film_xy))
    return numpy_side, WideEstimator(scene, tr, mi, dr, effects).trace(film_xy)


@pytest.mark.parametrize("path", OPAQUE, ids=lambda p: p.stem)
def test_the_wide_estimator_gives_the_numpy_estimators_radiance_at_the_same_samples(path):
    scene = scenes.load(path)
    effects = set(renderer.render(scene, "abuffer").effects["simulated"])
    film_xy = _stratified(scene.camera.width, scene.camera.height, 2, np.random.default_rng(7))
    reference, (radiance, alpha) = both(scene, effects, film_xy)
    np.testing.assert_array_equal(alpha, reference.alpha)
    # float32 shading against float64: rounding apart, the same numbers
    relative = np.abs(radiance - reference.radiance) / np.maximum(np.abs(reference.radiance), 1e-3)
    assert np.mean(relative.max(axis=1) > 1e-5) <= 1e-4, np.sort(relative.max(axis=1))[-5:]
    assert relative.max() < 1e-2


def test_culled_back_faces_shadows_and_spots_are_what_the_scenes_exercise():
    # the comparison above is only as strong as what the scenes contain
    kinds = set()
    for path in OPAQUE:
        scene = scenes.load(path)
        effects = set(renderer.render(scene, "abuffer").effects["simulated"])
        kinds |= {e for e in ("shadows", "spotlights", "specular", "ambient") if e in effects}
        kinds |= {"closed mesh" for m in scene.meshes if m.closed}
        kinds |= {"directional" for light in scene.lights if light.type == "directional"}
    assert kinds == {"shadows", "spotlights", "specular", "ambient", "closed mesh", "directional"}


def test_a_camera_inside_a_closed_mesh_sees_past_its_back_faces_in_both():
    scene = scenes.load(scenes.library_dir() / "backface-polyhedron.toml")
    mesh = next(m for m in scene.meshes if m.closed)
    centre = mesh.vertices.mean(axis=0)
    camera = dataclasses.replace(scene.camera, eye=centre, target=centre + np.array([0.0, 0.0, -1.0]), near=1e-3)
    inside = dataclasses.replace(scene, camera=camera)
    effects = set(renderer.render(inside, "abuffer").effects["simulated"])
    film_xy = _stratified(camera.width, camera.height, 1, np.random.default_rng(3))
    mi, dr = _mitsuba(select_variant())
    backend = WideBackend(mi, dr, translate(inside, mi, dr, effects))
    rays = camera_rays(camera, film_xy)
    first = backend.intersect(rays, np.ones(len(film_xy), dtype=bool))
    assert np.mean((first.mesh >= 0) & (np.einsum("ij,ij->i", first.n, rays.d) >= 0.0)) > 0.5  # back faces first
    reference, (radiance, alpha) = both(inside, effects, film_xy)
    np.testing.assert_array_equal(alpha, reference.alpha)
    np.testing.assert_allclose(radiance, reference.radiance, rtol=1e-5, atol=1e-6)


def test_transparency_stays_with_the_numpy_estimator():
    scene = scenes.load(scenes.library_dir() / "abuffer-panes.toml")
    effects = set(renderer.render(scene, "abuffer").effects["simulated"])
    assert not applies(effects)
    mi, dr = _mitsuba(select_variant())
    with pytest.raises(ValueError, match="opaque scenes only"):
        WideEstimator(scene, translate(scene, mi, dr, effects), mi, dr, effects)
    frame = render(scene, mode="area", spp=4)
    assert frame.source["method"] == "classic estimator at stratified jittered samples"
    opaque = render(scenes.load(OPAQUE[0]), mode="area", spp=4)
    assert "Dr.Jit" in opaque.source["method"]


@pytest.mark.parametrize("path", OPAQUE, ids=lambda p: p.stem)
def test_the_pixel_centre_mode_on_dr_jit_arrays_reports_what_the_numpy_estimator_does(path):
    scene = scenes.load(path)
    effects = set(renderer.render(scene, "zbuffer").effects["simulated"])
    wide = render(scene, mode="center", spp=None, effects=effects)
    numpy_side = render(scene, mode="center", spp=None, effects=effects, terms=True)  # terms: the numpy estimator
    assert "Dr.Jit" in wide.source["method"] and "Dr.Jit" not in numpy_side.source["method"]
    np.testing.assert_array_equal(wide.ids, numpy_side.ids)
    np.testing.assert_array_equal(wide.depth, numpy_side.depth)
    np.testing.assert_array_equal(wide.alpha, numpy_side.alpha)
    # the normal as shaded: flipped toward the viewer by a float32 sign test here, float64 there
    same_normal = np.all(wide.normal == numpy_side.normal, axis=2)
    assert same_normal.mean() >= 0.9999, np.argwhere(~same_normal)[:5]
    relative = np.abs(wide.radiance.astype(np.float64) - numpy_side.radiance) / np.maximum(
        np.abs(numpy_side.radiance.astype(np.float64)), 1e-3)
    assert np.mean(relative.max(axis=2) > 1e-5) <= 1e-4 and relative.max() < 1e-2
