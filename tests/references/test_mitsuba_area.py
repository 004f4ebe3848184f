"""The Mitsuba reference's area mode: Mitsuba's own `direct` integrator and the classic
estimator at the same stratified samples; variance; and orthographic cameras."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.references.mitsuba import render
from crossrender.references.mitsuba.modes import split_spp

from crossrender import scenes
from tests.llvm import needs_llvm
from tests.references.test_mitsuba import BUILTIN_ONLY

pytestmark = needs_llvm


def test_the_direct_integrator_and_the_estimator_agree_within_their_variance():
    scene = scenes.loads(BUILTIN_ONLY)
    auto = render(scene, mode="area", spp=64, seed=1)
    assert auto.source["method"].startswith("mi.render: direct")
    ours = render(scene, mode="area", spp=64, seed=2, integrator="estimator")
    assert ours.source["method"].startswith("classic estimator")
    assert auto.variance is not None and ours.variance is not None
    sigma = np.sqrt(auto.variance.astype(np.float64) + ours.variance)
    z = np.abs(auto.radiance - ours.radiance) / np.maximum(sigma, 1e-4 * np.percentile(auto.radiance, 99))
    # two independent estimates of the same pixel average: |z| > 5 should be rare
    assert np.mean(z > 5.0) < 0.01, np.sort(z.ravel())[-10:]
    assert abs(float(auto.radiance.mean() / ours.radiance.mean()) - 1.0) < 0.01


def test_the_area_average_equals_the_centre_where_radiance_is_constant_and_differs_on_edges():
    text = BUILTIN_ONLY.replace('type = "point"\nposition = [3.0, 4.0, 2.0]\nintensity = 20.0',
                                'type = "directional"\ndirection = [0.0, -1.0, 0.0]\nintensity = 2.0')
    text = text[: text.index("[[lights]]\ntype = \"point\"\nposition = [-3.0")]
    scene = scenes.loads(text)
    centre = render(scene)
    area = render(scene, mode="area", spp=16)
    assert area.source["settings"]["spp"] == 16 and area.source["settings"]["strata"] == "2x2"
    np.testing.assert_array_equal(area.ids, centre.ids)
    # the floor and the box top face up at the light: one radiance each wherever a whole
    # pixel sees one of them (interior: the same id in all 8 neighbours)
    ids = np.pad(centre.ids, 1, mode="edge")
    interior = np.ones(centre.ids.shape, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            interior &= ids[1 + dy: ids.shape[0] - 1 + dy, 1 + dx: ids.shape[1] - 1 + dx] == centre.ids
    up = centre.normal[..., 1] > 0.99
    flat = interior & up & (centre.ids >> 32 == 0) & (centre.radiance.max(axis=2) > 0.1)
    assert flat.sum() > 50
    np.testing.assert_allclose(area.radiance[flat], centre.radiance[flat], rtol=1e-5)
    assert np.all(area.variance[flat] < 1e-10)
    edges = ~interior
    assert np.abs(area.radiance - centre.radiance).max(axis=2)[edges].max() > 0.05


def test_the_spp_must_split_into_repeats_of_square_strata():
    assert split_spp(64) == (4, 4)
    assert split_spp(256) == (8, 4)
    with pytest.raises(ValueError, match="4 x a square"):
        split_spp(32)


ORTHO = """
name = "ortho"
[camera]
eye = [2.0, 3.0, 6.0]
target = [0.0, 0.5, 0.0]
projection = "orthographic"
ortho_height = 5.0
width = 40
height = 28
[[materials]]
name = "m"
ka = 0.1
kd = [0.7, 0.6, 0.5]
ks = 0.3
shininess = 20.0
[[meshes]]
name = "floor"
material = "m"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [6.0, 6.0] }
[[meshes]]
name = "ball"
material = "m"
closed = true
sphere = { center = [0.5, 1.0, 0.0], radius = 1.0, subdivisions = 3 }
[[lights]]
type = "point"
position = [3.0, 4.0, 2.0]
intensity = 20.0
"""


def test_an_orthographic_camera_sees_what_the_renderer_sees():
    from crossrender import renderer

    # shadow maps and shadow rays differ at shadow edges: that is the harness's business
    scene = scenes.loads(ORTHO + "\n[ambient]\nintensity = 1.0\n[effects]\nshadows = false\n")
    ours = renderer.render(scene, "zbuffer")
    theirs = render(scene)
    assert (ours.ids != theirs.ids).mean() <= 0.01
    assert (ours.ids >= 0).mean() > 0.3
    same = (ours.ids == theirs.ids) & (ours.ids >= 0)
    np.testing.assert_allclose(ours.depth[same], theirs.depth[same], rtol=1e-4)
    eps = 1e-3 * np.percentile(theirs.radiance, 99)
    rel = np.abs(ours.radiance - theirs.radiance)[same] / np.maximum(theirs.radiance[same], eps)
    assert rel.max() < 2e-3, rel.max()
