"""Near and far clipping (renderer/clipping.py): clipped, never wrapped; both planes inclusive."""

from __future__ import annotations

import numpy as np
from crossrender.renderer import geometry

from crossrender import renderer
from tests.camera_oracle import pixel_rays

from .conftest import AMBIENT, MATERIAL, ortho_camera, toml_array


def reference_hits(scene, triangle):
    """Numpy ray casting through every pixel centre: (covered, eye depth) of one triangle."""
    origins, directions = pixel_rays(scene.camera)
    v0, v1, v2 = (np.asarray(p, dtype=np.float64) - scene.camera.eye for p in triangle)
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(directions, e2)
    det = p @ e1
    s = origins - v0
    u = np.einsum("hwc,hwc->hw", s, p) / det
    qv = np.cross(s, e1)
    v = np.einsum("hwc,hwc->hw", directions, qv) / det
    t = (qv @ e2) / det  # Moller-Trumbore; directions are scaled so that t is eye depth
    margin = np.minimum(np.minimum(u, v), 1.0 - u - v)
    inside = margin > 0.0
    covered = inside & (t >= scene.camera.near) & (t <= scene.camera.far)
    ambiguous = np.abs(margin) < 1e-9
    return covered, t, ambiguous


def test_a_triangle_through_the_near_plane_is_clipped_not_wrapped(make_scene):
    # one vertex behind the eye, one beside it, one far ahead: the visible part is the
    # piece with eye depth >= near, and nothing is projected "around" the eye
    triangle = [[-3.0, -1.0, -6.0], [2.5, -0.5, 1.5], [1.0, 2.0, -2.0]]
    camera = """
    [camera]
    eye = [0.0, 0.0, 0.0]
    target = [0.0, 0.0, -1.0]
    fov_y = 70.0
    width = 64
    height = 48
    near = 0.5
    far = 50.0
    """
    mesh = f"""
    [[meshes]]
    name = "crossing"
    material = "white"
    vertices = {toml_array(triangle)}
    faces = [[0, 1, 2]]
    """
    scene = make_scene(camera, MATERIAL, AMBIENT, mesh)
    frame = renderer.render(scene)
    assert frame.counters["clipped"] == 1
    covered, t, ambiguous = reference_hits(scene, triangle)
    ours = frame.ids >= 0
    assert covered.sum() > 100
    assert np.array_equal(ours[~ambiguous], covered[~ambiguous])
    np.testing.assert_allclose(frame.depth[ours & covered], t[ours & covered], rtol=1e-9)
    assert frame.depth[ours].min() >= 0.5 * (1 - 1e-12)


def test_far_plane_clips_and_both_planes_are_inclusive(make_scene):
    camera = ortho_camera(width=16, height=4, ortho_height=4.0, eye=(0.0, 0.0, 0.0), near=1.0, far=9.0)
    # a strip receding from depth 0 to depth 10 along x: only 1 <= depth <= 9 survives
    mesh = """
    [[meshes]]
    name = "ramp"
    material = "white"
    vertices = [[-8.0, -2.0, 0.0], [8.0, -2.0, -10.0], [8.0, 2.0, -10.0], [-8.0, 2.0, 0.0]]
    faces = [[0, 1, 2, 3]]
    """
    frame = renderer.render(make_scene(camera, MATERIAL, AMBIENT, mesh))
    depth = frame.depth[0]
    # pixel column i samples x = i + 0.5 - 8, depth = (x + 8) * 10 / 16
    expected = (np.arange(16) + 0.5) * 10.0 / 16.0
    visible = (expected >= 1.0) & (expected <= 9.0)
    assert np.array_equal(np.isfinite(depth), visible)
    np.testing.assert_allclose(depth[visible], expected[visible], rtol=1e-12)
    assert frame.counters["clipped"] == 2


def test_triangles_wholly_outside_near_or_far_are_clipped_away_as_the_clipper_would():
    from crossrender.renderer.clipping import clip_triangle

    near, far = 1.0, 10.0
    # eye depth is -z: in front of near, beyond far, straddling near, inside, touching near
    depths = [(0.5, 0.2, 0.9), (11.0, 12.0, 30.0), (0.5, 2.0, 3.0), (2.0, 3.0, 4.0), (1.0, 0.5, 0.5)]
    vertices = np.array([[x, y, -d] for ds in depths for x, y, d in zip((-1.0, 1.0, 0.0), (-1.0, -1.0, 1.0), ds)])
    triangles = np.arange(len(vertices)).reshape(-1, 3)
    screen, q, source, clip_slot, weights, back, culled, clipped, clipped_away = geometry.geometry_stage(
        vertices, triangles, np.zeros(len(triangles), dtype=bool), True, 1.0, 1.0, 64, 64, near, far)
    expected_away = []
    for t, tri in enumerate(triangles):
        scratch = [np.empty((5, 3)) for _ in range(4)]
        if clip_triangle(vertices[tri[0]], vertices[tri[1]], vertices[tri[2]], near, far, *scratch) == 0:
            expected_away.append(t)
    # the one touching near keeps its vertex on the plane (a zero-area remnant): not away
    assert expected_away == [0, 1]
    assert clipped_away == len(expected_away) and culled == 0
    assert sorted(set(source.tolist())) == [2, 3, 4] and clipped == 2
