"""The shadow comparison (comparisons/shadows.py): every disagreement between a method's
shadow factors and the exact shadow rays gets a class before the unexplained share is
judged. Method answers are forced here (all lit, all dark) so that each class is made
to appear where the geometry puts it, and nowhere else."""

from __future__ import annotations

import dataclasses

import pytest
from crossrender.comparisons.shadows import CLASSES, classify_shadows

from crossrender import renderer, scenes

CAMERA = """
name = "shadow-classes"
[camera]
eye = [0.0, 6.0, 0.01]
target = [0.0, 0.0, 0.0]
fov_y = 50.0
width = 48
height = 48
[ambient]
intensity = 0.05
[[materials]]
name = "m"
kd = 0.8
[[meshes]]
name = "floor"
material = "m"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [6.0, 6.0] }
"""

BOX = """
[[meshes]]
name = "box"
material = "m"
closed = true
box = { min = [-0.6, 0.8, -0.6], max = [0.6, 1.2, 0.6] }
"""


def _light(position):
    return f'[[lights]]\ntype = "point"\nposition = {list(position)}\nintensity = 4.0\n'


def _terms(scene):
    shadowed = renderer.render(scene, "zbuffer", terms=True)
    switches = dataclasses.replace(scene.effect_switches, shadows=False)
    unshadowed = renderer.render(dataclasses.replace(scene, effect_switches=switches), "zbuffer", terms=True)
    return shadowed, unshadowed


def _forced(terms, factor):
    return {name: value * factor for name, value in terms.items()}


def test_the_maps_of_an_ordinary_scene_leave_nothing_unexplained():
    scene = scenes.loads(CAMERA + BOX + _light([0.5, 4.0, 0.3]))
    shadowed, unshadowed = _terms(scene)
    found = classify_shadows(scene, shadowed, shadowed.terms, unshadowed.terms)
    assert found["lit_pairs"] > 1000
    assert found["counts"]["unexplained"] == 0
    assert found["misclassified_fraction"] < 0.01


def test_a_method_that_never_shadows_is_unexplained_inside_the_shadow_and_a_texel_boundary_at_its_edge():
    scene = scenes.loads(CAMERA + BOX + _light([0.5, 4.0, 0.3]))
    shadowed, unshadowed = _terms(scene)
    found = classify_shadows(scene, shadowed, unshadowed.terms, unshadowed.terms)
    counts = found["counts"]
    # every exactly shadowed pair is misclassified: most inside the umbra, some at its edge
    assert counts["unexplained"] > 30
    assert 0 < counts["texel_boundary"] < counts["unexplained"]
    assert counts["terminator"] == counts["coplanar_occluder"] == 0
    assert found["unexplained_fraction"] > 0.01
    assert sum(counts.values()) == round(found["misclassified_fraction"] * found["lit_pairs"])


def test_a_light_within_the_float32_slack_of_the_floor_is_a_terminator():
    # the light 1e-7 above the floor's plane: below plane_slack (16 float32 ulps of |p|)
    scene = scenes.loads(CAMERA + _light([4.0, 1e-7, 0.0]))
    shadowed, unshadowed = _terms(scene)
    found = classify_shadows(scene, shadowed, _forced(unshadowed.terms, 0.0), unshadowed.terms)
    assert found["lit_pairs"] > 1000
    assert found["counts"]["terminator"] == found["lit_pairs"]


def test_an_occluder_within_a_texel_footprint_of_the_receiver_is_a_coplanar_occluder():
    # a wall 1e-3 high, lit from 4 away at 8e-3 above the floor: its shadow runs about
    # 0.5 beyond it, and a 1024-texel map's footprint there, about 4 x 2 / 1024 = 8e-3,
    # is well above the wall, whose top is well above the float32 slack
    wall = """
    [[meshes]]
    name = "wall"
    material = "m"
    quad = { center = [0.0, 5e-4, 0.0], normal = [1.0, 0.0, 0.0], size = [2.0, 1e-3] }
    """
    scene = scenes.loads(CAMERA + wall + _light([-4.0, 8e-3, 0.0]))
    shadowed, unshadowed = _terms(scene)
    found = classify_shadows(scene, shadowed, unshadowed.terms, unshadowed.terms)
    counts = found["counts"]
    # the floor beyond the wall is exactly shadowed but lit when forced: no depth map
    # could have told, so no pair is unexplained
    assert counts["coplanar_occluder"] > 20
    assert counts["unexplained"] == 0 and counts["terminator"] == 0


def test_a_method_without_transparency_is_compared_with_opaque_surfaces():
    scene = scenes.load(scenes.library_dir() / "shadows-tinted-pane.toml")
    shadowed, unshadowed = _terms(scene)
    assert "transparency" not in shadowed.effects["simulated"]
    found = classify_shadows(scene, shadowed, shadowed.terms, unshadowed.terms)
    assert found["lit_pairs"] > 1000 and found["misclassified_fraction"] == 0.0


@pytest.mark.parametrize("name", CLASSES)
def test_every_class_is_reported(name):
    scene = scenes.loads(CAMERA + BOX + _light([0.5, 4.0, 0.3]))
    shadowed, unshadowed = _terms(scene)
    found = classify_shadows(scene, shadowed, shadowed.terms, unshadowed.terms)
    assert name in found["counts"] and all(name in row for row in found["per_light"])
