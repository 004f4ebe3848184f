"""The Python plugins against Mitsuba's built-ins, and the two variants against each other."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.references.mitsuba import plugins, render

from crossrender import scenes
from tests.llvm import LLVM, needs_llvm


def _mi(variant):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(variant)
    plugins.register(mi)
    return mi, dr


def _render(mi, bsdf, emitter, plane_at=0.0):
    """Mitsuba's own `direct` integrator at pixel centres (no jitter, 1 spp)."""
    scene = mi.load_dict({
        "type": "scene",
        "plane": {"type": "rectangle", "bsdf": bsdf,
                  "to_world": mi.ScalarTransform4f().translate([0.0, 0.0, plane_at]).scale(4.0)},
        "light": emitter,
        "sensor": {"type": "perspective", "fov": 70.0,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0.5, -3.0, 4.0], target=[0, 0, 0], up=[0, 0, 1]),
                   "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
                   "film": {"type": "hdrfilm", "width": 32, "height": 24, "rfilter": {"type": "box"}}},
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
    })
    return np.asarray(mi.render(scene), dtype=np.float64)


VARIANTS = ["scalar_rgb"] + (["llvm_ad_rgb"] if LLVM else [])


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("two_sided", [False, True])
def test_the_classic_bsdf_without_specular_is_mitsubas_diffuse(variant, two_sided):
    mi, _ = _mi(variant)
    kd = [0.3, 0.55, 0.8]
    light = {"type": "point", "position": [0.5, 0.2, 1.5], "intensity": {"type": "rgb", "value": [9.0, 7.0, 5.0]}}
    diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": kd}}
    builtin = _render(mi, {"type": "twosided", "material": diffuse} if two_sided else diffuse, light)
    classic = _render(mi, {"type": "classic", "kd": mi.ScalarColor3f(*kd), "ks": mi.ScalarColor3f(0.0),
                           "two_sided": two_sided}, light)
    assert builtin.max() > 0.1
    np.testing.assert_allclose(classic, builtin, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_classic_point_emitter_is_mitsubas_point_where_no_surface_is_nearer_than_one(variant):
    mi, _ = _mi(variant)
    bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}}
    position, intensity = [0.4, -0.3, 1.25], [9.0, 7.0, 5.0]
    builtin = _render(mi, bsdf, {"type": "point", "position": position,
                                 "intensity": {"type": "rgb", "value": intensity}})
    classic = _render(mi, bsdf, {"type": "classic_point", "position": mi.ScalarPoint3f(*position),
                                 "intensity": mi.ScalarColor3f(*intensity),
                                 "attenuation": mi.ScalarColor3f(0.0, 0.0, 1.0)})
    assert builtin.max() > 0.1
    np.testing.assert_allclose(classic, builtin, rtol=1e-6, atol=1e-7)
    # nearer than 1 the classic clamp min(1, 1/d^2) takes over, and the two must differ
    near = _render(mi, bsdf, {"type": "classic_point", "position": mi.ScalarPoint3f(0.0, 0.0, 0.5),
                              "intensity": mi.ScalarColor3f(*intensity)})
    far = _render(mi, bsdf, {"type": "point", "position": [0.0, 0.0, 0.5],
                             "intensity": {"type": "rgb", "value": intensity}})
    assert near.max() < far.max() * 0.5


def test_the_spot_frame_is_scene_formats():
    light_x, light_y, axis = plugins.light_frame([0.0, -1.0, 0.0])  # within 0.999 of -y: u = +x
    scene_light = scenes.model.Light(type="spot", intensity=np.ones(3), position=np.zeros(3),
                                     direction=np.array([0.0, -1.0, 0.0]))
    for ours, theirs in zip((light_x, light_y, axis), scene_light.frame()):
        np.testing.assert_allclose(ours, theirs, atol=1e-12)
    tilted = np.array([0.3, -0.5, 0.81])
    tilted /= np.linalg.norm(tilted)
    spot = dataclasses.replace(scene_light, direction=tilted)
    for ours, theirs in zip(plugins.light_frame(tilted), spot.frame()):
        np.testing.assert_allclose(ours, theirs, atol=1e-12)


FLAPS = """
name = "flaps"
[camera]
eye = [0.0, 0.0, 6.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov_y = 60.0
width = 48
height = 48
[[materials]]
name = "m"
ka = 0.0
kd = 0.8
two_sided = true
[[meshes]]
name = "wall"
material = "m"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0], size = [12.0, 12.0] }
[[lights]]
type = "spot"
position = [0.2, -0.1, 3.0]
direction = [0.1, 0.05, -1.0]
intensity = 6.0
exponent = 4.0
cutoff = 40.0
flaps = { x = [-1.5, 0.4], y = [-0.3, 1.2] }
"""


@needs_llvm
def test_asymmetric_flaps_light_the_same_pixels_as_the_renderer():
    from crossrender import renderer

    scene = scenes.loads(FLAPS)
    ours = renderer.render(scene, "zbuffer")
    theirs = render(scene)
    assert theirs.source["plugins"]["lights"] == ["classic_point"]
    lit_ours, lit_theirs = ours.radiance.max(axis=2) > 1e-4, theirs.radiance.max(axis=2) > 1e-4
    # the flaps cut a window that is neither centred nor symmetric: so are its lit pixels
    assert 0.05 < lit_theirs.mean() < 0.6
    assert not np.array_equal(lit_theirs, lit_theirs[:, ::-1]) and not np.array_equal(lit_theirs, lit_theirs[::-1])
    assert (lit_ours != lit_theirs).mean() <= 0.01
    both = lit_ours & lit_theirs
    np.testing.assert_allclose(ours.radiance[both], theirs.radiance[both], rtol=2e-3, atol=1e-6)


SMALL = ["warn-studio", "phong-exponents-phong", "phong-exponents-blinn", "abuffer-panes", "shadows-tinted-pane",
         "coloured-lights", "cornell-box"]


@pytest.mark.skipif(not LLVM, reason="needs both variants")
@pytest.mark.parametrize("name", SMALL)
def test_the_scalar_and_llvm_variants_agree(name):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=32, height=24))
    wide = render(scene)
    scalar = render(scene, variant="scalar_rgb")
    assert wide.source["variant"] == "llvm_ad_rgb" and scalar.source["variant"] == "scalar_rgb"
    same = wide.ids == scalar.ids
    assert same.mean() >= 0.998
    # relative, with DESIGN.md's floor: float32 arithmetic in different orders
    floor = 1e-3 * float(np.percentile(np.abs(wide.radiance), 99))
    rel = np.abs(wide.radiance - scalar.radiance) / np.maximum(np.abs(wide.radiance), floor)
    # (V.R)^ns turns a relative change of V.R into ns times that, and V.R moves by about
    # 1e-6 where the two variants' float32 hit points differ in their last bit: for
    # shininess above 50 the bound grows with ns, as the conditioning of the power does
    mesh = np.where(wide.ids >= 0, wide.ids >> 32, 0)
    shininess = np.array([scene.materials[m.material].shininess for m in scene.meshes])[mesh]
    bound = np.maximum(1e-4, 2e-6 * shininess)
    assert np.all(rel.max(axis=2)[same] <= bound[same]), (rel.max(axis=2) / bound)[same].max()
