"""Pixel centres, row 0 at the top, the top-left fill rule, watertightness, clipping, depth."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer import geometry
from crossrender.renderer.camera import pixel_rays, view_of
from crossrender.renderer.raster import coverage_count
from crossrender.renderer.stages import triangle_soup

from crossrender import renderer

from .conftest import ortho_camera, toml_array

MATERIAL = """
[[materials]]
name = "white"
ka = 1.0
kd = 0.0
"""
AMBIENT = """
[ambient]
intensity = 1.0
"""


def quad_mesh(name, x0, x1, y0, y1, z=0.0):
    return f"""
    [[meshes]]
    name = "{name}"
    material = "white"
    vertices = [[{x0}, {y0}, {z}], [{x1}, {y0}, {z}], [{x1}, {y1}, {z}], [{x0}, {y1}, {z}]]
    faces = [[0, 1, 2, 3]]
    """


def test_row_zero_is_the_top_and_column_zero_the_left(make_scene):
    # world x in [-4, -3], y in [3, 4] is the top-left pixel of an 8x8 unit-pixel view
    scene = make_scene(ortho_camera(), MATERIAL, AMBIENT, quad_mesh("corner", -4.0, -3.0, 3.0, 4.0))
    frame = renderer.render(scene)
    covered = frame.ids >= 0
    assert covered[0, 0]
    assert covered.sum() == 1
    assert np.isfinite(frame.depth[0, 0]) and np.isinf(frame.depth[1:, :]).all()
    np.testing.assert_allclose(frame.depth[0, 0], 5.0, rtol=1e-12)
    np.testing.assert_allclose(frame.radiance[0, 0], 1.0)
    assert (frame.radiance[~covered] == 0.0).all()


def test_samples_are_pixel_centres_with_the_top_left_rule(make_scene):
    # an edge through the pixel centres x = 2.5 (world -1.5): the left quad owns it only
    # where it is a left edge, i.e. the right quad takes column 2, the left one columns 0-1
    left = quad_mesh("left", -4.0, -1.5, -4.0, 4.0)
    right = quad_mesh("right", -1.5, 4.0, -4.0, 4.0)
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, left, right))
    mesh = frame.ids >> 32
    assert (mesh[:, :2] == 0).all()
    assert (mesh[:, 2:] == 1).all()
    # a horizontal edge through centres y = 3.5 (world 0.5): it is the top edge of the lower quad
    top = quad_mesh("top", -4.0, 4.0, 0.5, 4.0)
    bottom = quad_mesh("bottom", -4.0, 4.0, -4.0, 0.5)
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, top, bottom))
    mesh = frame.ids >> 32
    assert (mesh[:3] == 0).all()
    assert (mesh[3:] == 1).all()
    # a quad strictly between two centres covers nothing
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, quad_mesh("thin", -3.9, -3.6, -4.0, 4.0)))
    assert (frame.ids == -1).all()


def grid_mesh_toml(n, lo, hi, jitter, rng, z=0.0, snap=None):
    """An n x n vertex grid over [lo, hi]^2, vertices jittered, some snapped to a lattice.

    Draws again until no triangle folds over (a tiling, not an overlap).
    """
    while True:
        vertices, faces = _grid(n, lo, hi, jitter, rng, z, snap)
        p = vertices[np.array(faces)]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        if (area > 0).all():
            break
    return f"""
    [[meshes]]
    name = "grid"
    material = "white"
    vertices = {toml_array(vertices)}
    faces = {toml_array(faces)}
    """, len(faces)


def _grid(n, lo, hi, jitter, rng, z, snap):
    u = np.linspace(lo, hi, n)
    x, y = np.meshgrid(u, u)
    inner = np.zeros_like(x, dtype=bool)
    inner[1:-1, 1:-1] = True
    x = x + np.where(inner, rng.uniform(-jitter, jitter, x.shape), 0.0)
    y = y + np.where(inner, rng.uniform(-jitter, jitter, y.shape), 0.0)
    if snap is not None:
        # put every third inner vertex exactly on the lattice (pixel centres or corners)
        pick = inner & (rng.uniform(size=x.shape) < 0.35)
        pick &= (np.abs(np.round(x - snap) + snap - x) < 0.3) & (np.abs(np.round(y - snap) + snap - y) < 0.3)
        x = np.where(pick, np.round(x - snap) + snap, x)
        y = np.where(pick, np.round(y - snap) + snap, y)
    vertices = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = idx[j, i], idx[j, i + 1], idx[j + 1, i + 1], idx[j + 1, i]
            faces += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    return vertices, faces


@pytest.mark.parametrize("snap", [0.5, 0.0, None], ids=["on-centres", "on-corners", "jittered"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_tiling_mesh_covers_every_pixel_exactly_once(make_scene, snap, seed):
    rng = np.random.default_rng(seed)
    mesh, _ = grid_mesh_toml(14, -6.0, 6.0, 0.3, rng, snap=snap)
    scene = make_scene(ortho_camera(width=12, height=12, ortho_height=12.0), MATERIAL, AMBIENT, mesh)
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, *_ = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    counts = coverage_count(screen, 12, 12)
    assert (counts == 1).all(), counts
    frame = renderer.render(scene)
    assert frame.counters["fragments"] == 144
    assert (frame.ids >= 0).all()


def test_perspective_fan_around_a_pixel_centre_is_watertight(make_scene):
    # eight triangles meeting at a vertex that projects exactly onto a pixel centre
    # (the view axis through the centre of a 9x9 image), tilted so nothing is axis-aligned
    ring = [(np.cos(a) * 3.0, np.sin(a) * 3.0) for a in np.linspace(0.0, 2 * np.pi, 8, endpoint=False) + 0.3]
    vertices = [[0.0, 0.0, 0.0]] + [[x, y, 0.2 * x] for x, y in ring]
    faces = [[0, 1 + k, 1 + (k + 1) % 8] for k in range(8)]
    mesh = f"""
    [[meshes]]
    name = "fan"
    material = "white"
    vertices = {toml_array(vertices)}
    faces = {toml_array(faces)}
    """
    camera = """
    [camera]
    eye = [0.0, 0.0, 4.0]
    target = [0.0, 0.0, 0.0]
    fov_y = 40.0
    width = 9
    height = 9
    """
    scene = make_scene(camera, MATERIAL, AMBIENT, mesh)
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, *_ = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    assert np.allclose(screen[0, 0], [4.5, 4.5])
    counts = coverage_count(screen, 9, 9)
    assert counts[4, 4] == 1
    assert counts.max() == 1


def reference_hits(scene, triangle):
    """Numpy ray casting through every pixel centre: (covered, eye depth) of one triangle."""
    view = view_of(scene.camera)
    origins, directions = pixel_rays(view)
    v0, v1, v2 = (np.asarray(p, dtype=np.float64) - view.eye for p in triangle)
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
    covered = inside & (t >= view.near) & (t <= view.far)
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


@pytest.mark.parametrize("mode", ["float64", "float32", "fixed24", "reversed32"])
def test_depth_precision_modes_agree_on_a_simple_scene_and_report_exact_depth(make_scene, mode):
    camera = """
    [camera]
    eye = [0.0, 0.0, 5.0]
    target = [0.0, 0.0, 0.0]
    width = 32
    height = 32
    near = 0.1
    far = 100.0
    """
    front = quad_mesh("front", -1.0, 1.0, -1.0, 1.0, z=0.5)
    back = quad_mesh("back", -3.0, 3.0, -3.0, 3.0, z=-1.0)
    scene = make_scene(camera, MATERIAL, AMBIENT, back, front)
    reference = renderer.render(scene, depth="float64")
    frame = renderer.render(scene, depth=mode)
    assert np.array_equal(frame.ids, reference.ids)
    assert np.array_equal(frame.depth, reference.depth)
    assert (frame.ids[16, 16] >> 32) == 1
    np.testing.assert_allclose(frame.depth[16, 16], 4.5, rtol=1e-12)


def test_coarse_depth_precision_loses_nearly_coplanar_surfaces(make_scene):
    """fixed24 cannot separate surfaces 1e-6 apart at depth ~900; float64 can."""
    camera = """
    [camera]
    eye = [0.0, 0.0, 0.0]
    target = [0.0, 0.0, -1.0]
    width = 16
    height = 16
    near = 0.01
    far = 1000.0
    """
    far_quad = quad_mesh("behind", -500.0, 500.0, -500.0, 500.0, z=-900.0)
    near_quad = quad_mesh("front", -500.0, 500.0, -500.0, 500.0, z=-899.999)
    scene = make_scene(camera, MATERIAL, AMBIENT, far_quad, near_quad)
    exact = renderer.render(scene, depth="float64")
    assert ((exact.ids >> 32) == 1).all()
    coarse = renderer.render(scene, depth="fixed24")
    assert ((coarse.ids >> 32) == 0).any()  # ties go to the surface drawn first


def test_surface_ids_encode_mesh_and_triangle(make_scene):
    mesh_a = quad_mesh("a", -4.0, 0.0, -4.0, 4.0)
    mesh_b = quad_mesh("b", 0.0, 4.0, -4.0, 4.0)
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, mesh_a, mesh_b))
    assert frame.ids.dtype == np.int64
    assert set(np.unique(frame.ids >> 32)) == {0, 1}
    assert set(np.unique(frame.ids & 0xFFFFFFFF)) <= {0, 1}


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
