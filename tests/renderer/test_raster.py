"""The raster rules (renderer/raster.py): row 0 at the top, samples at pixel centres, the top-left rule, watertight meshes."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer import geometry
from crossrender.renderer.camera import view_of
from crossrender.renderer.raster import coverage_count
from crossrender.renderer.stages import triangle_soup

from crossrender import renderer

from .conftest import AMBIENT, MATERIAL, ortho_camera, quad_mesh, toml_array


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
