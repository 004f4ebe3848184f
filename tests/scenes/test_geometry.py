"""Procedural meshes, fan triangulation, polygon checks and transforms (scenes.geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from crossrender.scenes import SceneError
from crossrender.scenes import geometry as g
from crossrender.scenes.tolerances import GEOMETRY
from hypothesis import given, settings
from hypothesis import strategies as st


def face_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Ng = (v1 - v0) x (v2 - v0), DESIGN.md's winding convention."""
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    return np.cross(v1 - v0, v2 - v0)


def directed_edges(triangles: np.ndarray) -> list[tuple[int, int]]:
    return [(int(t[a]), int(t[b])) for t in triangles for a, b in ((0, 1), (1, 2), (2, 0))]


def assert_closed_and_oriented(triangles: np.ndarray) -> None:
    """Every edge used exactly once in each direction: a closed, consistently wound surface."""
    edges = directed_edges(triangles)
    assert len(set(edges)) == len(edges), "an edge is used twice in the same direction"
    assert set(edges) == {(b, a) for a, b in edges}, "an edge has no opposite"


def quad_axes_from_format(normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SCENE_FORMAT.md's quad axes, written out independently of scenes.geometry."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    r = np.array([0.0, 1.0, 0.0]) if abs(n[1]) <= 0.999 else np.array([1.0, 0.0, 0.0])
    u = np.cross(r, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u), n


# -- fan triangulation --------------------------------------------------------------


def test_fan_triangulation_and_polygon_map():
    triangles, polygon = g.fan_triangulate([[0, 1, 2], [0, 2, 3, 4, 5], [5, 6, 7, 8]])
    assert triangles.dtype == np.int64 and polygon.dtype == np.int64
    assert triangles.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [5, 6, 7], [5, 7, 8]]
    assert polygon.tolist() == [0, 1, 1, 1, 2, 2]


def test_polygon_mesh_triangulates_a_planar_convex_pentagon():
    angles = np.linspace(0.0, 2.0 * np.pi, 5, endpoint=False)
    pentagon = np.stack([np.cos(angles), np.sin(angles), np.zeros(5)], axis=1)
    mesh = g.polygon_mesh(pentagon, [[0, 1, 2, 3, 4]])
    assert mesh.triangles.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    assert mesh.triangle_polygon.tolist() == [0, 0, 0]
    ng = face_normals(mesh.vertices, mesh.triangles)
    assert np.all(ng[:, 2] > 0) and np.allclose(ng[:, :2], 0)
    assert mesh.normals is None


@pytest.mark.parametrize(
    "points",
    [
        pytest.param([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], id="repeated-vertex"),
        pytest.param([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], id="straight-run"),
        pytest.param([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]], id="collinear-quad"),
        pytest.param([[1, 1, 1]] * 4, id="all-one-point"),
        pytest.param([[0, 0, 0], [1e-8, 0, 0], [1e-8, 1e-8, 0], [0, 1e-8, 0]], id="tiny-square"),
        pytest.param([[0, 0, 0], [1, 0, 0], [1, 1, 1e-9], [0, 1, 0]], id="within-planarity-tolerance"),
    ],
)
def test_acceptable_polygons(points):
    assert g.polygon_problem(np.array(points, float)) is None


@pytest.mark.parametrize(
    "points, problem",
    [
        pytest.param([[0, 0, 0], [1, 0, 0], [1, 1, 1e-4], [0, 1, 0]], "not planar", id="skew-quad"),
        pytest.param([[0, 0, 0], [2, 0, 0], [0.5, 0.5, 0], [0, 2, 0]], "not convex", id="dart"),
        pytest.param([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "not convex", id="bow-tie"),
        pytest.param([[0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 1, 0]], "not convex", id="spike"),
        pytest.param(
            [[math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5), 0] for k in range(5)],
            "not convex",
            id="pentagram",
        ),
    ],
)
def test_rejected_polygons(points, problem):
    assert problem in (g.polygon_problem(np.array(points, float)) or "")


def test_planarity_tolerance_is_relative_to_the_polygon_extent():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    lifted = square.copy()
    lifted[2, 2] = 10 * GEOMETRY.planarity_rel
    assert g.polygon_problem(lifted) is not None
    # The same shape a thousand times larger keeps the same verdict.
    assert g.polygon_problem(lifted * 1000.0) is not None
    lifted[2, 2] = 0.1 * GEOMETRY.planarity_rel
    assert g.polygon_problem(lifted * 1000.0) is None


def test_zero_area_triangles_are_not_checked():
    vertices = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 0, 0]]
    mesh = g.polygon_mesh(vertices, [[0, 1, 2], [0, 3, 1]])
    assert len(mesh.triangles) == 2
    assert np.allclose(face_normals(mesh.vertices, mesh.triangles), 0.0)


@given(
    st.integers(min_value=3, max_value=12),
    st.floats(min_value=0.1, max_value=10.0),
    st.lists(st.floats(min_value=-1.0, max_value=1.0), min_size=3, max_size=3),
    st.randoms(use_true_random=False),
)
@settings(max_examples=60, deadline=None)
def test_random_convex_polygons_pass_and_fan_keeps_their_area(count, radius, axis, rnd):
    if np.linalg.norm(axis) < 1e-3:
        axis = [0.0, 0.0, 1.0]
    u, v, n = quad_axes_from_format(axis)
    angles = np.sort([rnd.uniform(0, 2 * math.pi) for _ in range(count)])
    if np.any(np.diff(np.concatenate([angles, [angles[0] + 2 * math.pi]])) < 1e-3):
        return  # nearly repeated points: fine, but their area comparison is ill-conditioned
    points = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v) + np.array([1.0, -2.0, 3.0])
    mesh = g.polygon_mesh(points, [list(range(count))])
    ng = face_normals(mesh.vertices, mesh.triangles)
    assert np.all(ng @ n >= -1e-12)
    # The fan's area equals the polygon's (shoelace in the polygon's own plane).
    x, y = (points - points[0]) @ u, (points - points[0]) @ v
    shoelace = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert np.isclose(0.5 * np.linalg.norm(ng, axis=1).sum(), shoelace, rtol=1e-9)


# -- polygon_mesh errors ------------------------------------------------------------


def test_face_index_past_the_vertex_list_names_the_face():
    with pytest.raises(SceneError) as info:
        g.polygon_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], where="meshes[4]")
    assert info.value.field == "meshes[4].faces[1]"
    assert "out of range" in info.value.problem


def test_face_of_two_vertices_is_rejected():
    with pytest.raises(SceneError) as info:
        g.polygon_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], where="meshes[0]")
    assert info.value.field == "meshes[0].faces[0]"


@pytest.mark.parametrize(
    "points, problem",
    [
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]], "polygon is not planar"),
        ([[0, 0, 0], [2, 0, 0], [0.5, 0.5, 0], [0, 2, 0]], "polygon is not convex"),
    ],
)
def test_polygon_errors_name_the_face(points, problem):
    faces = [[0, 1, 2], [0, 1, 2, 3]]
    with pytest.raises(SceneError) as info:
        g.polygon_mesh(points, faces, where="meshes[2]")
    assert info.value.field == "meshes[2].faces[1]"
    assert info.value.problem.startswith(problem)


# -- vertex normals -----------------------------------------------------------------


def test_vertex_normals_are_normalised_and_empty_means_none():
    n = g.vertex_normals([[0, 0, 2], [3, 4, 0]], 2)
    assert np.allclose(n, [[0, 0, 1], [0.6, 0.8, 0]])
    assert g.vertex_normals([], 5) is None
    assert g.vertex_normals(None, 5) is None


def test_vertex_normals_count_and_zero_are_errors():
    with pytest.raises(SceneError) as info:
        g.vertex_normals([[0, 0, 1]], 3, where="meshes[1].normals")
    assert info.value.field == "meshes[1].normals"
    with pytest.raises(SceneError) as info:
        g.vertex_normals([[0, 0, 1], [0, 0, 0]], 2, where="meshes[1].normals")
    assert info.value.field == "meshes[1].normals[1]"


# -- icosphere ----------------------------------------------------------------------


@pytest.mark.parametrize("subdivisions", [0, 1, 2, 3, 4])
def test_icosphere_counts_radii_normals_and_outward_winding(subdivisions):
    center, radius = np.array([1.0, -2.0, 0.5]), 1.7
    mesh = g.icosphere(center, radius, subdivisions)
    assert mesh.triangles.shape == (20 * 4**subdivisions, 3)
    assert mesh.vertices.shape == (10 * 4**subdivisions + 2, 3)
    assert mesh.triangles.dtype == np.int64 and mesh.vertices.dtype == np.float64
    assert np.allclose(np.linalg.norm(mesh.vertices - center, axis=1), radius, rtol=0, atol=1e-12)
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-14)
    assert np.allclose(mesh.normals, (mesh.vertices - center) / radius, atol=1e-12)
    centroids = mesh.vertices[mesh.triangles].mean(axis=1)
    outward = np.sum(face_normals(mesh.vertices, mesh.triangles) * (centroids - center), axis=1)
    assert np.all(outward > 0)
    assert_closed_and_oriented(mesh.triangles)
    assert mesh.triangle_polygon.tolist() == list(range(len(mesh.triangles)))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(subdivisions=9), "sphere.subdivisions"),
        (dict(subdivisions=-1), "sphere.subdivisions"),
        (dict(subdivisions=2.0), "sphere.subdivisions"),
        (dict(radius=0.0), "sphere.radius"),
        (dict(radius=-1.0), "sphere.radius"),
        (dict(center=[0, 0]), "sphere.center"),
    ],
)
def test_icosphere_validates(kwargs, field):
    args = dict(center=[0, 0, 0], radius=1.0, subdivisions=1) | kwargs
    with pytest.raises(SceneError) as info:
        g.icosphere(**args)
    assert info.value.field == field


# -- box ----------------------------------------------------------------------------


def test_box_is_closed_with_12_outward_triangles():
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 3.0, 2.5])
    mesh = g.box(lo, hi)
    assert mesh.triangles.shape == (12, 3) and mesh.vertices.shape == (8, 3)
    assert mesh.normals is None
    assert np.array_equal(mesh.vertices.min(axis=0), lo) and np.array_equal(mesh.vertices.max(axis=0), hi)
    ng = face_normals(mesh.vertices, mesh.triangles)
    centroids = mesh.vertices[mesh.triangles].mean(axis=1)
    assert np.all(np.sum(ng * (centroids - (lo + hi) / 2), axis=1) > 0)
    # Each pair of triangles is one axis-aligned face: unit axis normals, total area correct.
    unit = ng / np.linalg.norm(ng, axis=1, keepdims=True)
    assert np.allclose(np.abs(unit).max(axis=1), 1.0)
    size = hi - lo
    area = 2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
    assert np.isclose(0.5 * np.linalg.norm(ng, axis=1).sum(), area)
    assert mesh.triangle_polygon.tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]
    assert_closed_and_oriented(mesh.triangles)


@pytest.mark.parametrize("hi", [[1, 1, 0], [1, -1, 1], [0, 1, 1]])
def test_box_needs_min_below_max(hi):
    with pytest.raises(SceneError) as info:
        g.box([0, 0, 0], hi, where="meshes[3].box")
    assert info.value.field == "meshes[3].box"


# -- quad ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "normal",
    [[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 0, 0], [1, 2, 3], [0.0, 0.9995, 0.0316], [0, -5, 0.001]],
)
def test_quad_faces_its_normal_and_spans_the_format_axes(normal):
    center, size = np.array([0.5, -1.0, 2.0]), (3.0, 1.5)
    mesh = g.quad(center, normal, size)
    assert mesh.triangles.shape == (2, 3) and mesh.normals is None
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    ng = face_normals(mesh.vertices, mesh.triangles)
    assert np.allclose(ng / np.linalg.norm(ng, axis=1, keepdims=True), n)
    u, v, _ = quad_axes_from_format(normal)
    expected = {
        tuple(np.round(center + a * size[0] / 2 * u + b * size[1] / 2 * v, 12)) for a in (-1, 1) for b in (-1, 1)
    }
    assert {tuple(np.round(p, 12)) for p in mesh.vertices} == expected
    assert np.isclose(0.5 * np.linalg.norm(ng, axis=1).sum(), size[0] * size[1])
    assert mesh.triangle_polygon.tolist() == [0, 0]


def test_quad_axes_concrete_values():
    # n = +y: r falls back to +x, u = x cross y = +z, v = y cross z = +x.
    u, v, n = g.quad_axes([0, 1, 0])
    assert np.allclose(u, [0, 0, 1]) and np.allclose(v, [1, 0, 0])
    # n = -y: u = x cross -y = -z, v = -y cross -z = +x.
    u, v, n = g.quad_axes([0, -2, 0])
    assert np.allclose(u, [0, 0, -1]) and np.allclose(v, [1, 0, 0])
    # n = +z: r = +y, u = y cross z = +x, v = z cross x = +y.
    u, v, n = g.quad_axes([0, 0, 3])
    assert np.allclose(u, [1, 0, 0]) and np.allclose(v, [0, 1, 0])
    # size[0] runs along u (+z here), size[1] along v (+x).
    mesh = g.quad([0, 0, 0], [0, 1, 0], [4, 2])
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    assert np.allclose(extent, [2, 0, 4])


@pytest.mark.parametrize("kwargs, field", [(dict(normal=[0, 0, 0]), "quad.normal"), (dict(size=[1, 0]), "quad.size")])
def test_quad_validates(kwargs, field):
    with pytest.raises(SceneError) as info:
        g.quad(**(dict(center=[0, 0, 0], normal=[0, 1, 0], size=[1, 1]) | kwargs))
    assert info.value.field == field


# -- transforms ---------------------------------------------------------------------


def test_rotation_follows_the_right_hand_rule():
    assert np.allclose(g.rotation_matrix(90, [0, 0, 1]) @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(g.rotation_matrix(90, [1, 0, 0]) @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(g.rotation_matrix(90, [0, 2, 0]) @ [0, 0, 1], [1, 0, 0])


def test_transform_order_is_scale_then_rotate_then_translate():
    m = g.transform_matrix(scale=[2, 3, 1], rotate=[90, 0, 0, 1], translate=[1, 1, 1])
    # (1, 1, 0) -scale-> (2, 3, 0) -rotate 90 about z-> (-3, 2, 0) -translate-> (-2, 3, 1)
    assert np.allclose(m @ [1, 1, 0, 1], [-2, 3, 1, 1])
    # Rotating first would give (1, 1, 0) -> (-1, 1, 0) -> (-2, 3, 0) -> (-1, 4, 1).
    rotate_first = np.diag([2, 3, 1]) @ g.rotation_matrix(90, [0, 0, 1]) @ [1, 1, 0] + [1, 1, 1]
    assert np.allclose(rotate_first, [-1, 4, 1])


def test_apply_transform_moves_vertices_and_keeps_topology():
    mesh = g.box([0, 0, 0], [1, 1, 1])
    out = g.apply_transform(mesh, g.transform_matrix(scale=2.0, translate=[0, 0, -5]))
    assert np.allclose(out.vertices, mesh.vertices * 2 + [0, 0, -5])
    assert np.array_equal(out.triangles, mesh.triangles)
    assert np.array_equal(out.triangle_polygon, mesh.triangle_polygon)


@pytest.mark.parametrize("scale", [-1.0, [-1, 1, 1], [1, -2, 1], [-1, -1, -1], [2, 3, -0.5]])
def test_negative_determinant_flips_winding_so_box_stays_outward(scale):
    mesh = g.box([-1, -1, -1], [1, 1, 1])
    out = g.apply_transform(mesh, g.transform_matrix(scale=scale, rotate=[33, 1, 2, 3], translate=[5, 0, 0]))
    assert np.array_equal(out.triangles, mesh.triangles[:, [0, 2, 1]])
    ng = face_normals(out.vertices, out.triangles)
    centroids = out.vertices[out.triangles].mean(axis=1)
    assert np.all(np.sum(ng * (centroids - [5, 0, 0]), axis=1) > 0)


def test_positive_determinant_keeps_winding():
    mesh = g.box([-1, -1, -1], [1, 1, 1])
    out = g.apply_transform(mesh, g.transform_matrix(scale=[-1, -1, 1]))
    assert np.array_equal(out.triangles, mesh.triangles)


@given(
    st.lists(st.sampled_from([-3.0, -1.0, -0.5, 0.5, 2.0]), min_size=3, max_size=3),
    st.floats(min_value=-360, max_value=360),
    st.lists(st.floats(min_value=-1, max_value=1), min_size=3, max_size=3),
)
@settings(max_examples=50, deadline=None)
def test_any_transform_keeps_icosphere_normals_and_winding_outward(scale, angle, axis):
    if np.linalg.norm(axis) < 1e-3:
        axis = [0.0, 0.0, 1.0]
    mesh = g.icosphere([0, 0, 0], 1.0, 1)
    out = g.apply_transform(mesh, g.transform_matrix(scale=scale, rotate=[angle, *axis]))
    centroids = out.vertices[out.triangles].mean(axis=1)
    assert np.all(np.sum(face_normals(out.vertices, out.triangles) * centroids, axis=1) > 0)
    assert np.all(np.sum(out.normals * out.vertices, axis=1) > 0)
    assert np.allclose(np.linalg.norm(out.normals, axis=1), 1.0)


def test_normals_transform_by_the_inverse_transpose_under_non_uniform_scale():
    mesh = g.icosphere([0, 0, 0], 1.0, 2)
    out = g.apply_transform(mesh, g.transform_matrix(scale=[2, 1, 0.5]))
    # The ellipsoid x^2/4 + y^2 + z^2/0.25 = 1 has normals along its gradient (x/4, y, 4z).
    gradient = out.vertices * [0.25, 1.0, 4.0]
    assert np.allclose(out.normals, gradient / np.linalg.norm(gradient, axis=1, keepdims=True), atol=1e-12)
    # Simply scaling the normals like points would be wrong here.
    naive = mesh.normals * [2, 1, 0.5]
    naive /= np.linalg.norm(naive, axis=1, keepdims=True)
    assert not np.allclose(out.normals, naive, atol=1e-3)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(scale=0.0), "transform.scale"),
        (dict(scale=[1, 0, 1]), "transform.scale"),
        (dict(rotate=[30, 0, 0, 0]), "transform.rotate"),
        (dict(rotate=[30, 0, 1]), "transform.rotate"),
    ],
)
def test_transform_validates(kwargs, field):
    with pytest.raises(SceneError) as info:
        g.transform_matrix(**kwargs)
    assert info.value.field == field


def test_overflowing_transform_is_an_error_not_inf():
    mesh = g.box([0, 0, 0], [1e308, 1, 1])
    with pytest.raises(SceneError) as info:
        g.apply_transform(mesh, g.transform_matrix(scale=10.0), where="meshes[0].transform")
    assert info.value.field == "meshes[0].transform"


_COMPONENT = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(_COMPONENT, min_size=3, max_size=3), st.lists(_COMPONENT, min_size=3, max_size=3))
def test_cross_is_numpys_cross_to_the_bit(a, b):
    # Camera.basis and Light.frame use it in place of np.cross, and every renderer and
    # reference builds its view from that basis: the same bits keep them all as before
    from crossrender.scenes.model import cross

    assert np.array_equal(cross(a, b), np.cross(np.array(a), np.array(b)))
    assert cross([0, 1, 0], [1.0, 0.0, 0.0]).tolist() == [0.0, 0.0, -1.0]
