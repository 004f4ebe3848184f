"""Shadow maps: S_i exactly as DESIGN.md defines it, against closed forms and analytic shadows."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer.lights import LIGHT_COLUMNS, pack_lights, warn_factor
from crossrender.renderer.shadows import BYTES_PER_FACE_TEXEL
from crossrender.scenes.model import Flaps, Light

from crossrender import renderer
from tests.camera_oracle import world_points_on

from .conftest import ortho_camera, toml_array


def test_warn_factor_matches_the_closed_form_to_1e_9():
    light = Light(type="spot", intensity=np.ones(3), position=np.zeros(3), direction=np.array([0.2, -1.0, 0.1]),
                  exponent=7.5, cutoff=35.0, flaps=Flaps(x=(-0.4, 0.9), y=(-0.2, 0.5)))
    table = pack_lights([light], np.zeros(3))
    assert table.shape == (1, LIGHT_COLUMNS)
    x, y, a = light.frame()
    rng = np.random.default_rng(5)
    checked = {"axis": 0, "lit": 0, "cone": 0, "flap": 0}
    directions = [a] + list(rng.normal(size=(400, 3)) * 0.5 + a)
    for d in directions:
        d = 3.0 * d / np.linalg.norm(d)
        xp, yp, zp = d @ x, d @ y, d @ a
        gamma = np.degrees(np.arccos(np.clip(zp / np.linalg.norm(d), -1, 1)))
        inside_flaps = -0.4 <= xp <= 0.9 and -0.2 <= yp <= 0.5
        expected = (zp / np.linalg.norm(d)) ** 7.5 if (zp > 0 and gamma <= 35.0 and inside_flaps) else 0.0
        got = warn_factor(table, 0, d[0], d[1], d[2])
        assert abs(got - expected) <= 1e-9 * max(1.0, expected)
        key = "axis" if gamma < 1e-5 else ("cone" if gamma > 35.0 else ("flap" if not inside_flaps else "lit"))
        checked[key] += 1
    assert all(v > 0 for v in checked.values()), checked


def panes_toml(kt_a, kt_b):
    return f"""
    [render]
    method = "abuffer"
    samples = 1

    [[materials]]
    name = "pane-a"
    ka = 0.0
    kd = [0.6, 0.5, 0.4]
    kt = {toml_array(kt_a)}

    [[materials]]
    name = "pane-b"
    ka = 0.0
    kd = [0.3, 0.6, 0.2]
    kt = {toml_array(kt_b)}

    [[materials]]
    name = "floor"
    ka = 0.0
    kd = [0.9, 0.8, 0.7]

    [[meshes]]
    name = "pane-a"
    material = "pane-a"
    vertices = [[-4.0, -4.0, 2.0], [1.0, -4.0, 2.0], [1.0, 4.0, 2.0], [-4.0, 4.0, 2.0]]
    faces = [[0, 1, 2, 3]]

    [[meshes]]
    name = "pane-b"
    material = "pane-b"
    vertices = [[-1.0, -4.0, 1.0], [4.0, -4.0, 1.0], [4.0, 4.0, 1.0], [-1.0, 4.0, 1.0]]
    faces = [[0, 1, 2, 3]]

    [[meshes]]
    name = "floor"
    material = "floor"
    vertices = [[-6.0, -6.0, 0.0], [6.0, -6.0, 0.0], [6.0, 6.0, 0.0], [-6.0, 6.0, 0.0]]
    faces = [[0, 1, 2, 3]]

    [[lights]]
    type = "directional"
    direction = [0.0, 0.0, -1.0]
    intensity = 2.0
    shadow = {{ resolution = 256 }}
    """


@pytest.mark.parametrize("kt_a, kt_b", [(0.5, 0.25), ([0.2, 0.6, 0.9], [0.8, 0.5, 0.1])])
def test_light_through_two_panes_is_tinted_by_each_pane_in_front(make_scene, kt_a, kt_b):
    scene = make_scene(ortho_camera(eye=(0.0, 0.0, 5.0)), panes_toml(kt_a, kt_b))
    frame = renderer.render(scene)
    ka_, kb_ = np.broadcast_to(kt_a, 3), np.broadcast_to(kt_b, 3)
    a = np.array([0.6, 0.5, 0.4]) * 2.0  # pane A: lit, unshadowed
    b = np.array([0.3, 0.6, 0.2]) * 2.0 * ka_  # pane B: behind A only
    floor = np.array([0.9, 0.8, 0.7]) * 2.0
    # screen column i samples world x = i + 0.5 - 4: A covers x < 1, B covers x > -1
    only_a = (1 - ka_) * a + ka_ * (floor * ka_)
    both = (1 - ka_) * a + ka_ * ((1 - kb_) * b + kb_ * (floor * ka_ * kb_))
    only_b = (1 - kb_) * (np.array([0.3, 0.6, 0.2]) * 2.0) + kb_ * (floor * kb_)
    np.testing.assert_allclose(frame.radiance[4, 1], only_a, atol=1e-6)
    np.testing.assert_allclose(frame.radiance[4, 3], both, atol=1e-6)
    np.testing.assert_allclose(frame.radiance[4, 6], only_b, atol=1e-6)
    assert frame.counters["shadow_maps"] == 1 and frame.counters["shadow_transparent_entries"] > 0
    assert frame.counters["shadow_map_resolutions"] == [256] and frame.counters["shadow_texels"] == 256 * 256
    assert frame.counters["shadow_lookups"] > 0 and "shadows" in frame.timings


def sphere_over_plane(resolution, direction=(0.3, -1.0, 0.2), radius=1.0, height=2.0, subdivisions=5):
    return f"""
    [ambient]
    intensity = 0.1

    [[materials]]
    name = "m"
    ka = 1.0
    kd = 0.8

    [[meshes]]
    name = "ball"
    material = "m"
    closed = true
    sphere = {{ center = [0.0, {height}, 0.0], radius = {radius}, subdivisions = {subdivisions} }}

    [[meshes]]
    name = "floor"
    material = "m"
    quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [8.0, 8.0] }}

    [[lights]]
    type = "directional"
    direction = {toml_array(direction)}
    intensity = 1.0
    shadow = {{ resolution = {resolution} }}
    """


def floor_points(scene):
    return world_points_on(scene.camera, 1, 0.0)


TOP_CAMERA = """
[camera]
eye = [0.0, 10.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
projection = "orthographic"
ortho_height = 6.0
width = 96
height = 96
"""


@pytest.mark.parametrize("resolution", [256, 1024, 4096])
def test_a_sphere_casts_the_analytic_shadow_on_a_plane(make_scene, resolution):
    direction = np.array([0.3, -1.0, 0.2])
    scene = make_scene(TOP_CAMERA, sphere_over_plane(resolution, direction))
    frame = renderer.render(scene)
    p = floor_points(scene)
    on_floor = (frame.ids >> 32) == 1
    to_light = -direction / np.linalg.norm(direction)
    c = np.array([0.0, 2.0, 0.0])
    along = (c - p) @ to_light
    closest = np.linalg.norm((c - p) - along[..., None] * to_light, axis=-1)
    analytic = (closest < 1.0) & (along > 0)
    lit_value = 0.1 + 0.8 * (to_light @ np.array([0.0, 1.0, 0.0]))
    shadowed = frame.radiance[..., 0] < 0.5 * (0.1 + lit_value)
    # allowed disagreement: one map texel (projected on the floor) plus the tessellation
    maps_half_width = 4.0  # the ortho map spans the scene's bounds, about the floor's 8 units
    texel = 2 * maps_half_width * 1.05 / resolution / abs(to_light[1])
    tessellation = 1.0 * (1 - np.cos(np.radians(63.4 / 2**5)))  # subdivisions 5
    margin = 1.5 * texel + tessellation + 0.5 * 6.0 / 96
    decided = on_floor & (np.abs(closest - 1.0) > margin)
    assert analytic[decided].sum() > 100 and (~analytic[decided]).sum() > 100
    assert np.array_equal(shadowed[decided], analytic[decided])


@pytest.mark.parametrize("elevation", [5.0, 15.0, 45.0, 85.0])
def test_no_shadow_acne_down_to_five_degrees_from_grazing(make_scene, elevation):
    e = np.radians(elevation)
    direction = [np.cos(e), -np.sin(e), 0.3 * np.cos(e)]
    mesh = f"""
    [[materials]]
    name = "m"
    ka = 0.0
    kd = 1.0

    [[meshes]]
    name = "floor"
    material = "m"
    quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [60.0, 60.0] }}

    [[meshes]]
    name = "occluder outside the view"
    material = "m"
    closed = true
    box = {{ min = [25.0, 0.0, 25.0], max = [27.0, 2.0, 27.0] }}

    [[lights]]
    type = "directional"
    direction = {toml_array(direction)}
    intensity = 1.0
    """
    camera = """
    [camera]
    eye = [0.0, 6.0, 6.0]
    target = [0.0, 0.0, 0.0]
    fov_y = 50.0
    width = 64
    height = 64
    """
    frame = renderer.render(make_scene(camera, mesh))
    assert frame.counters["shadow_maps"] == 1
    floor = frame.ids >= 0
    lit = np.sin(e) / np.linalg.norm(direction)  # kd I (N.L)
    np.testing.assert_allclose(frame.radiance[floor][:, 0], lit, rtol=1e-5)


def box_toml(light, closed_box="false"):
    return f"""
    [ambient]
    intensity = 0.05

    [[materials]]
    name = "m"
    ka = 1.0
    kd = 0.8

    [[meshes]]
    name = "room"
    material = "m"
    closed = {closed_box}
    box = {{ min = [-2.0, 0.0, -2.0], max = [2.0, 3.0, 2.0] }}

    [[meshes]]
    name = "ground"
    material = "m"
    quad = {{ center = [0.0, -0.01, 0.0], normal = [0.0, 1.0, 0.0], size = [20.0, 20.0] }}

    {light}
    """


def test_no_light_leaks_into_a_closed_box_from_outside(make_scene):
    light = """
    [[lights]]
    type = "point"
    position = [5.0, 8.0, 4.0]
    intensity = 80.0
    """
    camera = """
    [camera]
    eye = [0.5, 2.5, 1.5]
    target = [-0.5, 0.0, -1.0]
    fov_y = 90.0
    width = 64
    height = 64
    near = 0.01
    """
    frame = renderer.render(make_scene(camera, box_toml(light)))
    seen = frame.ids >= 0
    assert seen.all()
    np.testing.assert_allclose(frame.radiance[seen][:, 0], 0.05, rtol=1e-6)  # ambient only, up to the corners


def test_no_light_leaks_out_of_a_closed_box_from_inside(make_scene):
    light = """
    [[lights]]
    type = "point"
    position = [0.0, 2.5, 0.0]
    intensity = 20.0
    """
    camera = """
    [camera]
    eye = [7.0, 6.0, 7.0]
    target = [0.0, 0.0, 0.0]
    fov_y = 60.0
    width = 64
    height = 64
    """
    frame = renderer.render(make_scene(camera, box_toml(light)))
    seen = frame.ids >= 0
    np.testing.assert_allclose(frame.radiance[seen][:, 0], 0.05, rtol=1e-6)


def test_a_scene_without_shadow_casting_lights_builds_no_maps(make_scene):
    scene = make_scene(TOP_CAMERA, sphere_over_plane(256).replace("intensity = 1.0\n", "intensity = 1.0\ncasts_shadows = false\n"))
    frame = renderer.render(scene)
    assert frame.counters["shadow_maps"] == 0
    assert "shadows" not in frame.effects["simulated"]
    assert "shadows" not in frame.timings


def test_percentage_closer_filtering_softens_only_the_boundary(make_scene):
    hard = make_scene(TOP_CAMERA, sphere_over_plane(256))
    soft = make_scene(TOP_CAMERA, sphere_over_plane(256).replace("shadow = { resolution = 256 }",
                                                                  "shadow = { resolution = 256, filter = 5 }"))
    a, b = renderer.render(hard), renderer.render(soft)
    floor = (a.ids >> 32) == 1
    lit, dark = a.radiance[floor][:, 0].max(), a.radiance[floor][:, 0].min()
    between = floor & (b.radiance[..., 0] > dark + 1e-4) & (b.radiance[..., 0] < lit - 1e-4)
    assert between.sum() > 20, "a 5x5 kernel gives partial shadow along the boundary"
    assert not (floor & (a.radiance[..., 0] > dark + 1e-4) & (a.radiance[..., 0] < lit - 1e-4)).any()
    far_from_edge = floor & (np.abs(a.radiance[..., 0] - b.radiance[..., 0]) > 1e-6)
    assert far_from_edge.sum() < 0.2 * floor.sum()


def test_a_point_light_lying_on_a_surface_still_gets_maps(make_scene):
    # the light lies on the floor (d = 0 there): the floor's own N.L is 0, but the ball
    # above is lit on the side that faces the light, and nothing is NaN
    light = """
    [[lights]]
    type = "point"
    position = [2.0, 0.0, 0.0]
    intensity = 9.0
    """
    side = """
    [camera]
    eye = [7.0, 1.0, 3.0]
    target = [0.0, 1.5, 0.0]
    fov_y = 40.0
    width = 64
    height = 64
    """
    frame = renderer.render(make_scene(side, sphere_over_plane(256).split("[[lights]]")[0], light))
    assert frame.counters["shadow_maps"] == 6
    assert np.isfinite(frame.radiance).all()
    ball = (frame.ids >> 32) == 0
    assert (frame.radiance[ball][:, 0] > 0.1 + 1e-3).sum() > 50
    floor = (frame.ids >> 32) == 1
    np.testing.assert_allclose(frame.radiance[floor][:, 0], 0.1, rtol=1e-6)  # N.L = 0 on the floor


def test_maps_larger_than_the_memory_limit_are_refused_before_anything_is_allocated(make_scene, monkeypatch, tmp_path):
    import time

    from crossrender.cli.commands import main
    from crossrender.renderer.shadows import ShadowMemoryError

    from crossrender import scenes

    text = (scenes.library_dir() / "shadows-several-lights.toml").read_text()
    assert "[shadows]\nresolution = 512\n" in text
    huge = text.replace("[shadows]\nresolution = 512\n", "[shadows]\nresolution = 30000\n", 1)
    scene = scenes.loads(huge, base_dir=scenes.library_dir())
    started = time.perf_counter()
    with pytest.raises(ShadowMemoryError, match=r"shadows\.resolution: .* GiB, more than the 4\.00 GiB"):
        renderer.render(scene)
    assert time.perf_counter() - started < 30  # refused, not attempted (about 20 GiB per cube map)
    path = tmp_path / "huge.toml"
    path.write_text(huge)
    assert main(["render", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    # the limit is a setting of the machine, not of the scene
    monkeypatch.setenv("CROSSRENDER_SHADOW_MEMORY", "1e-6")
    with pytest.raises(ShadowMemoryError, match="CROSSRENDER_SHADOW_MEMORY"):
        renderer.render(scenes.load(scenes.library_dir() / "shadows-several-lights.toml"))
    with pytest.raises(scenes.SceneError, match=r"shadows\.resolution"):
        scenes.loads(text.replace("[shadows]\nresolution = 512\n", "[shadows]\nresolution = 40000\n", 1))


@pytest.mark.parametrize("name, transparent", [("shadows-several-lights", False), ("shadows-tinted-pane", True)])
def test_maps_of_opaque_casters_need_8_bytes_a_texel_and_transparent_ones_16(monkeypatch, name, transparent):
    # opaque casters keep no transparent list heads, so the memory check must not count them
    from crossrender.renderer.shadows import ShadowMemoryError

    from crossrender import scenes

    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    reference = renderer.render(scene)
    texels = reference.counters["shadow_texels"]
    largest = max(reference.counters["shadow_map_resolutions"])
    assert (reference.counters["shadow_transparent_entries"] > 0) == transparent
    limit_bytes = texels * 8 + largest**2 * BYTES_PER_FACE_TEXEL + 1024
    monkeypatch.setenv("CROSSRENDER_SHADOW_MEMORY", repr(limit_bytes / 2**30))
    if transparent:
        with pytest.raises(ShadowMemoryError, match="CROSSRENDER_SHADOW_MEMORY"):
            renderer.render(scene)
    else:
        np.testing.assert_array_equal(renderer.render(scene).radiance, reference.radiance)


@pytest.mark.skipif((__import__("os").cpu_count() or 1) < 2, reason="one core: no second thread")
def test_each_thread_rendering_a_face_is_counted_in_the_memory_the_maps_need(monkeypatch):
    # two threads hold two faces' two nearest depths and slope at once (24 bytes a texel each)
    from crossrender.renderer.shadows import ShadowMemoryError

    from crossrender import scenes

    scene = scenes.load(scenes.library_dir() / "shadows-several-lights.toml")
    reference = renderer.render(scene)
    texels = reference.counters["shadow_texels"]
    largest = max(reference.counters["shadow_map_resolutions"])
    monkeypatch.setenv("CROSSRENDER_SHADOW_MEMORY", repr((texels * 8 + largest**2 * BYTES_PER_FACE_TEXEL + 1024) / 2**30))
    np.testing.assert_array_equal(renderer.render(scene).radiance, reference.radiance)
    with pytest.raises(ShadowMemoryError, match="CROSSRENDER_SHADOW_MEMORY"):
        renderer.render(scene, threads=2)
