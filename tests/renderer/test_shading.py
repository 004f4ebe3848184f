"""Flat, faceted, Gouraud and Phong shading (renderer/shading.py)."""

from __future__ import annotations

import numpy as np

from crossrender import renderer

from .conftest import ortho_camera, toml_array

MODES = ("flat", "faceted", "gouraud", "phong")


def quad_grid(n=4, size=8.0, normals=True):
    """An n x n grid of quads (polygons of 4 vertices) on z = 0, with vertex normals +z."""
    u = np.linspace(-size / 2, size / 2, n + 1)
    x, y = np.meshgrid(u, u)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = [[idx[j, i], idx[j, i + 1], idx[j + 1, i + 1], idx[j + 1, i]] for j in range(n) for i in range(n)]
    normal_line = f"normals = {toml_array(np.tile([0.0, 0.0, 1.0], (len(vertices), 1)))}" if normals else ""
    return f"""
    [[materials]]
    name = "m"
    ka = 0.0
    kd = 0.8
    ks = 0.0

    [[meshes]]
    name = "grid"
    material = "m"
    vertices = {toml_array(vertices)}
    faces = {toml_array(faces)}
    {normal_line}
    """


CAMERA = ortho_camera(width=32, height=32, ortho_height=8.0, eye=(0.0, 0.0, 5.0))


DIRECTIONAL = """
[[lights]]
type = "directional"
direction = [0.3, -0.2, -1.0]
intensity = 1.5
casts_shadows = false
"""


NEAR_POINT = """
[[lights]]
type = "point"
position = [0.7, -0.3, 0.8]
intensity = 2.0
casts_shadows = false
"""


def test_all_shading_modes_agree_where_the_model_is_constant(make_scene):
    images = {mode: renderer.render(make_scene(CAMERA, quad_grid(), DIRECTIONAL), shading=mode).radiance for mode in MODES}
    expected = 0.8 * 1.5 * (1.0 / np.linalg.norm([0.3, -0.2, -1.0]))
    for mode, image in images.items():
        np.testing.assert_allclose(image, expected, rtol=1e-6, err_msg=mode)


def test_shading_modes_differ_as_expected_under_a_near_point_light(make_scene):
    scene = make_scene(CAMERA, quad_grid(), NEAR_POINT)
    frames = {mode: renderer.render(scene, shading=mode) for mode in MODES}
    polygon = frames["flat"].ids  # triangle ids; two triangles per polygon
    polygon_of_pixel = (polygon & 0xFFFFFFFF) // 2
    flat = frames["flat"].radiance[..., 0]
    faceted = frames["faceted"].radiance[..., 0]
    for p in np.unique(polygon_of_pixel):
        inside = polygon_of_pixel == p
        assert np.ptp(flat[inside]) == 0.0, "flat is constant per polygon"
    spreads = [np.ptp(faceted[polygon_of_pixel == p]) for p in np.unique(polygon_of_pixel)]
    assert max(spreads) > 0.05, "faceted evaluates the model per pixel"
    # a plane's vertex normals equal its face normal, so faceted == phong exactly here,
    # while Gouraud interpolates intensities and must differ near the light
    np.testing.assert_allclose(frames["phong"].radiance, frames["faceted"].radiance, rtol=1e-6)
    assert np.abs(frames["gouraud"].radiance - frames["phong"].radiance).max() > 0.01


def test_gouraud_interpolates_the_vertex_intensities(make_scene):
    # one quad, fan-triangulated into (a, b, c) below the diagonal y = x and (a, c, d) above
    frame = renderer.render(make_scene(CAMERA, quad_grid(n=1), NEAR_POINT), shading="gouraud")
    light = np.array([0.7, -0.3, 0.8])
    corners = np.array([[-4.0, -4.0, 0.0], [4.0, -4.0, 0.0], [4.0, 4.0, 0.0], [-4.0, 4.0, 0.0]])
    to_light = light - corners
    d = np.linalg.norm(to_light, axis=1)
    at_vertex = 0.8 * 2.0 * np.minimum(1.0, 1.0 / d**2) * to_light[:, 2] / d
    jj, ii = np.mgrid[0:32, 0:32]
    x = (ii + 0.5) / 4.0 - 4.0
    y = 4.0 - (jj + 0.5) / 4.0
    u, v = (x + 4.0) / 8.0, (y + 4.0) / 8.0  # bilinear parameters of the quad
    lower = v < u
    expected = np.where(
        lower,
        (1 - u) * at_vertex[0] + (u - v) * at_vertex[1] + v * at_vertex[2],
        (1 - v) * at_vertex[0] + u * at_vertex[2] + (v - u) * at_vertex[3],
    )
    np.testing.assert_allclose(frame.radiance[..., 0], expected, rtol=1e-5)


def test_flat_shading_evaluates_once_at_the_polygon_centroid(make_scene):
    scene = make_scene(CAMERA, quad_grid(n=1), NEAR_POINT)
    frame = renderer.render(scene, shading="flat")
    # one polygon: the centroid is (0, 0, 0); the model there with the face normal +z
    light = np.array([0.7, -0.3, 0.8])
    d = np.linalg.norm(light)
    expected = 0.8 * 2.0 * (light[2] / d) / d**2
    np.testing.assert_allclose(frame.radiance[..., 0], expected, rtol=1e-6)


def test_phong_shading_interpolates_normals_and_renormalises(make_scene):
    # a single triangle with diverging normals: at its centroid the normal is the
    # normalised mean, so a light along that direction gives N.L = 1 there
    normals = np.array([[1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]) / np.sqrt(2)
    mesh = f"""
    [[materials]]
    name = "m"
    ka = 0.0
    kd = 1.0

    [[meshes]]
    name = "tri"
    material = "m"
    vertices = [[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [0.0, 3.0, 0.0]]
    faces = [[0, 1, 2]]
    normals = {toml_array(normals)}
    """
    light = """
    [[lights]]
    type = "directional"
    direction = [0.0, 0.0, -1.0]
    intensity = 1.0
    casts_shadows = false
    """
    scene = make_scene(ortho_camera(width=6, height=6, ortho_height=6.0), mesh, light)
    frame = renderer.render(scene, shading="phong")
    # pixel (3, 2) samples world (0.5, 0.5): barycentrics of the source triangle
    b1 = (0.5 + 3.0 - (0.5 + 3.0) / 2.0) / 6.0
    b2 = (0.5 + 3.0) / 6.0
    b0 = 1.0 - b1 - b2
    n = b0 * normals[0] + b1 * normals[1] + b2 * normals[2]
    n /= np.linalg.norm(n)
    np.testing.assert_allclose(frame.normal[2, 3], n, rtol=1e-6)
    np.testing.assert_allclose(frame.radiance[2, 3, 0], n[2], rtol=1e-6)
