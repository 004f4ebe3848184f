"""The Mitsuba reference: the pixel-centre estimator against closed forms, against Mitsuba's
own integrator, and against the renderer (which it never imports)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.references.mitsuba import render

from crossrender import scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm

PLANE = """
name = "lambert"
[camera]
eye = [0.3, 0.2, 6.0]
target = [0.0, 0.0, 0.0]
fov_y = 50.0
width = 48
height = 40
[[materials]]
name = "m"
ka = 0.0
kd = [0.8, 0.5, 0.2]
[[meshes]]
name = "plane"
material = "m"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0], size = [20.0, 20.0] }
[[lights]]
type = "point"
position = [0.7, -0.4, 2.0]
intensity = 3.0
"""


def test_a_lambertian_plane_under_a_point_light_is_the_closed_form():
    scene = scenes.loads(PLANE)
    frame = render(scene)
    assert frame.source["variant"] == "llvm_ad_rgb" and frame.source["checked"]["diffuse"].startswith("mitsuba: ")
    # the surface point of each pixel from its id-free geometry: the plane z = 0 along the ray
    cam = scene.camera
    w = cam.eye - cam.target
    w /= np.linalg.norm(w)
    u = np.cross(cam.up, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    jj, ii = np.mgrid[0 : cam.height, 0 : cam.width]
    f = 1 / np.tan(np.radians(cam.fov_y) / 2)
    x = ((ii + 0.5) / cam.width * 2 - 1) * cam.aspect / f
    y = (1 - (jj + 0.5) / cam.height * 2) / f
    d = x[..., None] * u + y[..., None] * v - w
    t = -cam.eye[2] / d[..., 2]
    p = cam.eye + t[..., None] * d
    to_light = np.array([0.7, -0.4, 2.0]) - p
    dist = np.linalg.norm(to_light, axis=-1)
    expected = np.array([0.8, 0.5, 0.2]) * 3.0 * (to_light[..., 2] / dist)[..., None] / (dist**2)[..., None]
    np.testing.assert_allclose(frame.radiance, expected, rtol=1e-5)
    np.testing.assert_allclose(frame.depth, t * np.linalg.norm(d, axis=-1) * (d @ -w / np.linalg.norm(d, axis=-1)), rtol=1e-5)


BUILTIN_ONLY = """
name = "built-ins"
[camera]
eye = [0.0, 4.0, 7.0]
target = [0.0, 0.5, 0.0]
fov_y = 45.0
width = 40
height = 32
[[materials]]
name = "m"
ka = 0.0
kd = [0.7, 0.6, 0.5]
[[meshes]]
name = "floor"
material = "m"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [10.0, 10.0] }
[[meshes]]
name = "block"
material = "m"
closed = true
box = { min = [-1.0, 0.0, -1.0], max = [1.0, 1.5, 1.0] }
[[lights]]
type = "point"
position = [3.0, 4.0, 2.0]
intensity = 20.0
[[lights]]
type = "point"
position = [-3.0, 3.0, 1.0]
intensity = [5.0, 9.0, 14.0]
"""


def test_the_estimator_equals_mitsubas_direct_integrator_summed_per_light():
    import drjit as dr
    import mitsuba as mi
    from crossrender.references.mitsuba.translate import translate

    scene = scenes.loads(BUILTIN_ONLY)
    ours = render(scene, effects={"diffuse", "attenuation", "shadows"})
    total = np.zeros((scene.camera.height, scene.camera.width, 3))
    for k in range(len(scene.lights)):
        single = dataclasses.replace(scene, lights=[scene.lights[k]])
        tr = translate(single, mi, dr)
        sensor = mi.load_dict({
            "type": "perspective", "fov": scene.camera.fov_y, "fov_axis": "y",
            "near_clip": scene.camera.near, "far_clip": scene.camera.far,
            "to_world": mi.ScalarTransform4f().look_at(
                origin=[0.0, 0.0, 0.0], target=[float(c) for c in scene.camera.target - scene.camera.eye],
                up=[float(c) for c in scene.camera.up]),
            "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
            "film": {"type": "hdrfilm", "width": scene.camera.width, "height": scene.camera.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        })
        integrator = mi.load_dict({"type": "direct", "emitter_samples": 1, "bsdf_samples": 0})
        image = mi.render(tr.mi_scene, sensor=sensor, integrator=integrator, spp=1)
        total += np.asarray(image, dtype=np.float64)
    np.testing.assert_allclose(ours.radiance, total, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_the_renderer_and_mitsuba_agree_on_radiance_without_shadows(path):
    from crossrender import renderer

    scene = scenes.load(path)
    scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=False))
    ours = renderer.render(scene, "zbuffer")
    reference = render(scene, effects=ours.effects["simulated"])
    same = (ours.ids == reference.ids) & (ours.ids >= 0)
    assert (ours.ids != reference.ids).sum() <= 0.001 * ours.ids.size
    eps = 1e-3 * np.percentile(np.abs(reference.radiance), 99)
    rel = np.abs(ours.radiance - reference.radiance)[same] / np.maximum(np.abs(reference.radiance)[same], eps)
    # a point on a discontinuity of the model (a spot's cone or flap, N.L = 0) may be
    # decided one way in float32 and the other in float64: warn-studio has one, on a
    # cone to 2e-8 in cos(gamma); at most one agreeing pixel in 10,000
    assert np.count_nonzero(rel.max(axis=-1) >= 2e-3) <= max(1, 1e-4 * rel.shape[0]), np.sort(rel.ravel())[-5:]
    assert np.percentile(rel, 99.99) < 2e-3


@pytest.mark.parametrize("name", ["abuffer-panes", "abuffer-layers", "shadows-tinted-pane"])
def test_transparent_layers_agree_with_the_one_sample_abuffer(name):
    from crossrender import renderer

    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=False))
    ours = renderer.render(scene, "abuffer", samples=1)
    assert "transparency" in ours.effects["simulated"]
    reference = render(scene, effects=ours.effects["simulated"])
    same = (ours.ids == reference.ids) & (ours.ids >= 0)
    assert (ours.ids != reference.ids).sum() <= 0.001 * ours.ids.size
    eps = 1e-3 * np.percentile(np.abs(reference.radiance), 99)
    rel = np.abs(ours.radiance - reference.radiance)[same] / np.maximum(np.abs(reference.radiance)[same], eps)
    # behind a pane, a layer further back may have an edge at the pixel centre that the
    # first layer's id does not show: allow those few pixels, nothing else
    assert np.mean(rel.max(axis=1) > 2e-3) <= 1e-3, np.sort(rel.max(axis=1))[-10:]
    assert np.percentile(rel, 99.9) < 2e-3


def test_shadow_rays_through_two_panes_tint_by_each_pane_in_front():
    from tests.renderer.test_shadows import panes_toml

    text = panes_toml(0.5, [0.2, 0.6, 0.9]).replace('method = "abuffer"\n    samples = 1', "")
    scene = scenes.loads('name = "panes"\n[camera]\neye = [0.0, 0.0, 5.0]\ntarget = [0.0, 0.0, 4.0]\n'
                         'projection = "perspective"\nfov_y = 60.0\nwidth = 16\nheight = 16\n' + text.replace("\n    ", "\n"))
    frame = render(scene)
    kt_a, kt_b = np.full(3, 0.5), np.array([0.2, 0.6, 0.9])
    a = np.array([0.6, 0.5, 0.4]) * 2.0
    b = np.array([0.3, 0.6, 0.2]) * 2.0 * kt_a
    floor = np.array([0.9, 0.8, 0.7]) * 2.0 * kt_a * kt_b
    both = (1 - kt_a) * a + kt_a * ((1 - kt_b) * b + kt_b * floor)
    np.testing.assert_allclose(frame.radiance[8, 8], both, rtol=1e-5)
