"""The shadow-map lookup rules (renderer/shadow_lookup.py): the triangles rule's exact
test is scenes/shadow_rays.py's rule, each rule is what `shadows.rule` selects, and the
failures the triangles rule was made for (a receiver the light grazes, covering no
texel) are gone where the older rules still show them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.comparisons.shadows import classify_shadows
from crossrender.renderer.shadow_lookup import BETWEEN, segment_meets
from crossrender.renderer.shadows import candidate_rows
from crossrender.scenes.shadow_rays import counts_as_occluder

from crossrender import renderer, scenes

from .test_shadows import TOP_CAMERA, sphere_over_plane


def _numpy_between(vertices, triangle, p, n, light, point_light):
    """The rule written out in numpy: Moller-Trumbore along the raised segment, then
    shadow_rays.counts_as_occluder."""
    slack = 16 * 2.0**-24 * np.linalg.norm(p)
    start = p + n * slack
    d = (light - p) / np.linalg.norm(light - p) if point_light else light
    limit = np.linalg.norm(light - start) if point_light else np.inf
    a, b, c = vertices[triangle]
    e1, e2 = b - a, c - a
    q = np.cross(d, e2)
    det = e1 @ q
    if det == 0.0:
        return False
    t = start - a
    u = (t @ q) / det
    r = np.cross(t, e1)
    v = (d @ r) / det
    s = (e2 @ r) / det
    if u < 0 or u > 1 or v < 0 or u + v > 1 or not 0 < s < limit:
        return False
    hit = start + s * d
    return bool(counts_as_occluder(p[None], n[None], hit[None], light[None] if point_light else None)[0])


@pytest.mark.parametrize("point_light", [True, False])
def test_the_exact_test_is_the_shadow_ray_rule(point_light):
    rng = np.random.default_rng(7)
    agree = between = 0
    for _ in range(2000):
        vertices = rng.normal(size=(3, 3)) * rng.choice([1e-3, 1.0, 30.0])
        triangles = np.array([[0, 1, 2]])
        p = rng.normal(size=3) * 5
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        if point_light:
            light = p + rng.normal(size=3) * rng.choice([1e-4, 1.0, 10.0])
            if (light - p) @ n < 0:
                n = -n
        else:
            light = rng.normal(size=3)
            light /= np.linalg.norm(light)
            if light @ n < 0:
                n = -n
        if rng.random() < 0.5:  # a triangle around a point of the segment, near either end too
            target = light if point_light else p + 3.0 * light
            middle = p + rng.choice([1e-6, 1e-3, 0.5, 1.0 - 1e-6]) * (target - p)
            vertices = middle + rng.normal(size=(3, 3)) * np.linalg.norm(target - p) * rng.choice([1e-3, 0.3])
        ours = segment_meets(candidate_rows(vertices, triangles), 0, *p, *n, *light, point_light) == BETWEEN
        agree += ours == _numpy_between(vertices, triangles[0], p, n, light, point_light)
        between += ours
    assert agree == 2000
    assert 50 < between < 1950, "both answers occur"


def _with_rule(scene, rule, **more):
    return dataclasses.replace(scene, shadows=dataclasses.replace(scene.shadows, rule=rule, **more))


def _shadow_figures(scene):
    shadowed = renderer.render(scene, "zbuffer", terms=True)
    switches = dataclasses.replace(scene.effect_switches, shadows=False)
    unshadowed = renderer.render(dataclasses.replace(scene, effect_switches=switches), "zbuffer", terms=True)
    return shadowed, classify_shadows(scene, shadowed, shadowed.terms, unshadowed.terms)


def test_a_receiver_the_light_grazes_is_shadowed_by_the_triangles_rule_where_midpoint_maps_leak():
    # a spot 1e-4 above a floor (N.L about 1e-4): the floor covers no texel centre, so
    # the texels behind the box see nothing, and depth maps let the light through
    scene = scenes.load(scenes.library_dir() / "hard" / "shadow-grazing-orthographic.toml")
    _, triangles = _shadow_figures(scene)
    _, midpoint = _shadow_figures(_with_rule(scene, "midpoint"))
    assert triangles["lit_pairs"] == midpoint["lit_pairs"] > 10000
    assert triangles["misclassified_fraction"] < 1e-3
    assert midpoint["misclassified_fraction"] > 0.05


def test_an_occluder_close_above_a_point_light_shadows_the_grazed_ceiling():
    scene = scenes.load(scenes.library_dir() / "hard" / "shadow-occluders-near-lights.toml")
    frame, found = _shadow_figures(scene)
    assert found["unexplained_fraction"] == 0.0
    assert found["misclassified_fraction"] < 1e-3
    assert frame.counters["shadow_lookups_undecided"] == 0


@pytest.mark.parametrize("rule", ["triangles", "midpoint", "depth", "receiver_plane"])
def test_each_rule_is_what_the_scene_file_names(make_scene, rule):
    text = sphere_over_plane(256).replace("shadow = { resolution = 256 }",
                                          f'shadow = {{ resolution = 256, rule = "{rule}" }}')
    frame = renderer.render(make_scene(TOP_CAMERA, text))
    assert frame.source["shadow_maps"][0]["rule"] == rule
    default = renderer.render(make_scene(TOP_CAMERA, sphere_over_plane(256)))
    assert default.source["shadow_maps"][0]["rule"] == "triangles"
    # the depth rule with no bias has acne everywhere on the lit floor; the others do not
    floor = (frame.ids >> 32) == 1
    dark = floor & (frame.radiance[..., 0] < 0.5 * (default.radiance[floor][:, 0].max() + 0.1))
    assert (dark.sum() > 0.5 * floor.sum()) == (rule == "depth")


def test_an_unknown_rule_is_refused_naming_the_key(make_scene):
    with pytest.raises(scenes.SceneError, match=r"shadows\.rule"):
        make_scene(TOP_CAMERA, sphere_over_plane(256).replace("[[lights]]", '[shadows]\nrule = "nearest"\n\n[[lights]]'))


def test_a_mesh_finer_than_the_map_is_left_to_the_planes_and_counted(make_scene):
    frame = renderer.render(make_scene(TOP_CAMERA, sphere_over_plane(64, subdivisions=5)))
    assert frame.counters["shadow_lookups_by_planes"] > 0
    assert frame.counters["shadow_lookups_by_planes"] <= frame.counters["shadow_lookups"]


def test_a_normal_offset_of_one_texel_removes_the_depth_rules_acne():
    scene = scenes.load(scenes.library_dir() / "hard" / "shadow-coplanar-grazing.toml")
    _, plain = _shadow_figures(_with_rule(scene, "depth"))
    _, offset = _shadow_figures(_with_rule(scene, "depth", normal_offset=1.0))
    assert plain["misclassified_fraction"] > 0.1
    assert offset["misclassified_fraction"] < 1e-3


def test_a_light_within_the_float32_slack_of_the_receivers_plane_is_counted_undecided(make_scene):
    light = """
    [[lights]]
    type = "point"
    position = [3.0, 1e-7, 0.0]
    intensity = 5.0
    """
    text = sphere_over_plane(256).split("[[lights]]")[0] + light
    frame = renderer.render(make_scene(TOP_CAMERA, text))
    assert frame.counters["shadow_lookups_undecided"] > 0
    assert "undecided" in frame.effects["limits"]["shadows"]


def test_an_open_height_field_does_not_shadow_itself_through_its_neighbours_planes():
    # one surface per texel, finer than the map: a neighbouring facet's plane carried to
    # the receiver lies above a curved surface, and must not shadow it
    from crossrender.benchmarks.workloads import terrain

    scene = terrain(128, 112)
    scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=True))
    frame, found = _shadow_figures(scene)
    assert frame.counters["shadow_lookups_by_planes"] > 0, "the mesh is finer than the maps"
    assert found["lit_pairs"] > 10000
    assert found["misclassified_fraction"] < 1e-4
