"""Procedural meshes, polygon triangulation and mesh transforms for scene loading.

Sources: SCENE_FORMAT.md (the `sphere`, `box`, `quad` sources, the quad's in-plane
axes, the transform order scale -> rotate -> translate) and DESIGN.md "Conventions"
(winding: the front is the side from which a triangle runs counter-clockwise,
Ng = (v1 - v0) x (v2 - v0); a transform with negative determinant flips the winding so
the front stays the front; polygons are fan-triangulated with a triangle -> polygon
map). The icosphere is the usual subdivided icosahedron (vertices pushed onto the
sphere after every split).

Every function validates its own input and raises `SceneError` with `file` unset and
a field path under `where`; the loader fills in the file name.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from .errors import SceneError
from .tolerances import GEOMETRY, GeometryTolerances

MAX_SUBDIVISIONS = 8  # 20 * 4^8 = 1.3 M triangles; more would only exhaust memory


class MeshData(NamedTuple):
    vertices: np.ndarray  # (V, 3) float64
    triangles: np.ndarray  # (T, 3) int64
    triangle_polygon: np.ndarray  # (T,) int64: source polygon of each triangle
    normals: np.ndarray | None  # (V, 3) float64 unit vertex normals, or None


def _vec3(value, where: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SceneError(None, where, "expected 3 finite numbers")
    return v


def _unit(v: np.ndarray, where: str, what: str = "vector") -> np.ndarray:
    """v / |v|, or a SceneError if v is zero (or so small that dividing overflows)."""
    norm = float(np.linalg.norm(v))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = v / norm if norm > 0.0 else np.full(3, np.nan)
    if not np.all(np.isfinite(u)):
        raise SceneError(None, where, f"{what} must be non-zero")
    return u


# -- procedural sources -------------------------------------------------------------

_T = (1.0 + math.sqrt(5.0)) / 2.0
_ICOSAHEDRON_VERTICES = np.array(
    [
        [-1, _T, 0], [1, _T, 0], [-1, -_T, 0], [1, -_T, 0],
        [0, -1, _T], [0, 1, _T], [0, -1, -_T], [0, 1, -_T],
        [_T, 0, -1], [_T, 0, 1], [-_T, 0, -1], [-_T, 0, 1],
    ],
    dtype=np.float64,
)
# Counter-clockwise seen from outside (tests check Ng . centroid > 0 on every face).
_ICOSAHEDRON_FACES = np.array(
    [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ],
    dtype=np.int64,
)


def _subdivide(unit: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints, projected onto the sphere."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges.sort(axis=1)
    # One int64 key per undirected edge: a 1-D unique is much faster than unique(axis=0).
    keys, inverse = np.unique(edges[:, 0] * len(unit) + edges[:, 1], return_inverse=True)
    mid = unit[keys // len(unit)] + unit[keys % len(unit)]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    m = inverse.reshape(3, -1) + len(unit)  # midpoint index of edge ab, bc, ca per face
    ab, bc, ca = m
    a, b, c = faces.T
    # Each child keeps its parent's orientation.
    children = np.stack(
        [
            np.stack([a, ab, ca], axis=1),
            np.stack([b, bc, ab], axis=1),
            np.stack([c, ca, bc], axis=1),
            np.stack([ab, bc, ca], axis=1),
        ],
        axis=1,
    ).reshape(-1, 3)
    return np.concatenate([unit, mid]), children


def icosphere(center, radius: float, subdivisions: int, *, where: str = "sphere") -> MeshData:
    """Icosphere: 20 * 4^subdivisions triangles, outward CCW, smooth radial normals.

    Every vertex lies on the sphere (to rounding); the normals are the unit radial
    directions, so Phong shading of the sphere is exact at the vertices.
    """
    c = _vec3(center, f"{where}.center")
    if isinstance(radius, bool) or not (math.isfinite(radius) and radius > 0.0):
        raise SceneError(None, f"{where}.radius", f"must be a finite number > 0, got {radius!r}")
    if isinstance(subdivisions, bool) or not isinstance(subdivisions, (int, np.integer)):
        raise SceneError(None, f"{where}.subdivisions", f"expected an integer, got {subdivisions!r}")
    if not 0 <= subdivisions <= MAX_SUBDIVISIONS:
        raise SceneError(
            None, f"{where}.subdivisions", f"must be in 0..{MAX_SUBDIVISIONS}, got {subdivisions}"
        )
    unit = _ICOSAHEDRON_VERTICES / np.linalg.norm(_ICOSAHEDRON_VERTICES, axis=1, keepdims=True)
    faces = _ICOSAHEDRON_FACES
    for _ in range(int(subdivisions)):
        unit, faces = _subdivide(unit, faces)
    vertices = c + float(radius) * unit
    return MeshData(vertices, faces.astype(np.int64), np.arange(len(faces), dtype=np.int64), unit.copy())


# Corner k of a box has x = max if bit 0 of k is set, y: bit 1, z: bit 2.
# Each face is listed counter-clockwise seen from outside.
_BOX_FACES = np.array(
    [
        [0, 4, 6, 2],  # -x
        [1, 3, 7, 5],  # +x
        [0, 1, 5, 4],  # -y
        [2, 6, 7, 3],  # +y
        [0, 2, 3, 1],  # -z
        [4, 5, 7, 6],  # +z
    ],
    dtype=np.int64,
)


def box(min, max, *, where: str = "box") -> MeshData:  # noqa: A002 - the format's key names
    """Axis-aligned box: 8 vertices, 12 outward CCW triangles (6 polygons), face normals."""
    lo = _vec3(min, f"{where}.min")
    hi = _vec3(max, f"{where}.max")
    for axis, name in enumerate("xyz"):
        if not lo[axis] < hi[axis]:
            raise SceneError(
                None, where, f"min must be < max in every component ({name}: {lo[axis]!r} >= {hi[axis]!r})"
            )
    bits = np.arange(8)
    vertices = np.stack(
        [np.where(bits & 1, hi[0], lo[0]), np.where(bits & 2, hi[1], lo[1]), np.where(bits & 4, hi[2], lo[2])],
        axis=1,
    )
    triangles, polygon = fan_triangulate(_BOX_FACES)
    return MeshData(vertices, triangles, polygon, None)


def quad_axes(normal, *, where: str = "quad.normal", tol: GeometryTolerances = GEOMETRY):
    """The quad's in-plane axes (u, v) and unit normal n, exactly as SCENE_FORMAT.md defines."""
    n = _unit(_vec3(normal, where), where, "normal")
    r = np.array([0.0, 1.0, 0.0])
    if abs(float(n @ r)) > tol.axis_fallback_cos:
        r = np.array([1.0, 0.0, 0.0])
    u = np.cross(r, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return u, v, n


def quad(center, normal, size, *, where: str = "quad") -> MeshData:
    """Rectangle facing `normal`: 2 triangles, counter-clockwise seen from +normal."""
    c = _vec3(center, f"{where}.center")
    s = np.asarray(size, dtype=np.float64)
    if s.shape != (2,) or not np.all(np.isfinite(s)) or not np.all(s > 0.0):
        raise SceneError(None, f"{where}.size", "expected 2 finite numbers > 0")
    u, v, _ = quad_axes(normal, where=f"{where}.normal")
    hu, hv = 0.5 * s[0] * u, 0.5 * s[1] * v
    # (u, v, n) is right-handed, so -u-v, +u-v, +u+v, -u+v runs counter-clockwise about n.
    vertices = np.array([c - hu - hv, c + hu - hv, c + hu + hv, c - hu + hv])
    triangles, polygon = fan_triangulate(np.array([[0, 1, 2, 3]]))
    return MeshData(vertices, triangles, polygon, None)


# -- polygons -----------------------------------------------------------------------


def fan_triangulate(faces) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons: [a, b, c, d] -> (a, b, c), (a, c, d).

    `faces` is a sequence of index sequences (or an (F, k) array). Returns the
    (T, 3) int64 triangles and the (T,) int64 index of each triangle's polygon.
    No checks: see `polygon_mesh` for the validated version.
    """
    triangles: list[tuple[int, int, int]] = []
    polygon: list[int] = []
    for j, face in enumerate(faces):
        first = int(face[0])
        for k in range(1, len(face) - 1):
            triangles.append((first, int(face[k]), int(face[k + 1])))
            polygon.append(j)
    return (
        np.array(triangles, dtype=np.int64).reshape(-1, 3),
        np.array(polygon, dtype=np.int64),
    )


def polygon_problem(points: np.ndarray, tol: GeometryTolerances = GEOMETRY, indices=None) -> str | None:
    """Why the polygon `points` (k > 3, in order) may not be fan-triangulated, or None;
    `indices`, the mesh's numbers of its vertices, name the one a message is about.

    A polygon of more than 3 vertices must be planar and convex (SCENE_FORMAT.md):
    only then is the fan a faithful triangulation. Repeated vertices are allowed, and
    so is a fully collinear polygon (zero area, like a zero-area triangle).
    """
    p = np.asarray(points, dtype=np.float64)
    extent = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    if extent == 0.0:
        return None  # every vertex the same point
    centred = p - p.mean(axis=0)

    # Collinear: every vertex near the line through the two farthest-apart vertices.
    d2 = np.sum((centred[:, None, :] - centred[None, :, :]) ** 2, axis=2)
    i, j = np.unravel_index(np.argmax(d2), d2.shape)
    axis = (centred[j] - centred[i]) / math.sqrt(d2[i, j])
    off_line = np.linalg.norm(np.cross(centred - centred[i], axis), axis=1)
    if float(off_line.max()) <= tol.collinear_rel * extent:
        return None

    # Newell's normal: robust for nearly planar polygons, oriented by the vertex order.
    newell = np.sum(np.cross(centred, np.roll(centred, -1, axis=0)), axis=0)
    area2 = float(np.linalg.norm(newell))
    if area2 <= tol.convexity_rel * extent * extent:
        return "polygon is not convex (its boundary encloses no net area)"
    n = newell / area2
    off_plane = np.abs(centred @ n)
    if float(off_plane.max()) > tol.planarity_rel * extent:
        worst = int(np.argmax(off_plane))
        named = int(indices[worst]) if indices is not None else worst
        return (f"polygon is not planar: vertex {named} lies {off_plane[worst]:.3g} off the polygon's plane "
                f"(more than {tol.planarity_rel:g} of its extent {extent:.3g})")

    # Convex: drop repeated vertices, then every turn is to the left (or straight) and
    # the boundary turns once around (a star polygon turns left everywhere but winds more).
    edges = np.roll(centred, -1, axis=0) - centred
    keep = np.linalg.norm(edges, axis=1) > tol.collinear_rel * extent
    edges = edges[keep]
    if len(edges) < 3:
        return None
    following = np.roll(edges, -1, axis=0)
    cross = np.cross(edges, following) @ n
    dot = np.sum(edges * following, axis=1)
    lengths = np.linalg.norm(edges, axis=1) * np.linalg.norm(following, axis=1)
    straight = np.abs(cross) <= tol.convexity_rel * lengths
    if np.any(cross < -tol.convexity_rel * lengths) or np.any(straight & (dot < 0.0)):
        return "polygon is not convex"
    turning = float(np.sum(np.arctan2(cross, dot)))
    if abs(turning - 2.0 * math.pi) > tol.turning_abs:
        return "polygon is not convex (its boundary winds more than once)"
    return None


def polygon_mesh(
    vertices,
    faces: Sequence[Sequence[int]],
    normals=None,
    *,
    where: str = "mesh",
    tol: GeometryTolerances = GEOMETRY,
) -> MeshData:
    """An inline mesh: vertices, polygon faces (zero-based), optional vertex normals.

    Checks what SCENE_FORMAT.md requires (faces of >= 3 in-range indices, faces of more
    than 3 vertices planar and convex, normals one per vertex and non-zero), then
    fan-triangulates. Errors name `<where>.faces[j]` or `<where>.normals`.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(v)):
        raise SceneError(None, f"{where}.vertices", "coordinates must be finite")
    count = len(v)
    if len(faces) == 0:
        raise SceneError(None, f"{where}.faces", "a mesh needs at least one face")
    for j, face in enumerate(faces):
        path = f"{where}.faces[{j}]"
        if len(face) < 3:
            raise SceneError(None, path, f"a face needs at least 3 vertices, got {len(face)}")
        for index in face:
            if not 0 <= index < count:
                raise SceneError(
                    None, path, f"vertex index {index} out of range: the mesh has {count} vertices (0..{count - 1})"
                )
        if len(face) > 3:
            problem = polygon_problem(v[list(face)], tol, indices=face)
            if problem:
                raise SceneError(None, path, problem)
    triangles, polygon = fan_triangulate(faces)
    return MeshData(v, triangles, polygon, vertex_normals(normals, count, where=f"{where}.normals"))


def vertex_normals(normals, count: int, *, where: str = "normals") -> np.ndarray | None:
    """Unit vertex normals, one per vertex; None or [] means none (face normals)."""
    if normals is None or len(normals) == 0:
        return None
    n = np.asarray(normals, dtype=np.float64)
    if n.ndim != 2 or n.shape[1] != 3:
        raise SceneError(None, where, "expected an array of [x, y, z] normals")
    if len(n) != count:
        raise SceneError(None, where, f"{len(n)} normals for {count} vertices: give one normal per vertex")
    norm = np.linalg.norm(n, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        unit = n / norm[:, None]
    bad = ~np.all(np.isfinite(unit), axis=1)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise SceneError(None, f"{where}[{k}]", "normal must be non-zero and finite")
    return unit


# -- transforms ---------------------------------------------------------------------


def rotation_matrix(angle_degrees: float, axis, *, where: str = "rotate") -> np.ndarray:
    """Rotation by `angle_degrees` about `axis`, right-hand rule (Rodrigues' formula)."""
    k = _unit(_vec3(axis, where), where, "rotation axis")
    theta = math.radians(angle_degrees)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * kx + (1.0 - math.cos(theta)) * (kx @ kx)


def transform_matrix(scale=1.0, rotate=None, translate=None, *, where: str = "transform") -> np.ndarray:
    """The 4x4 matrix T @ R @ S: scale first, then rotate, then translate.

    `scale` is one number or 3 (non-zero; negative mirrors), `rotate` is
    [angle in degrees, axis x, y, z], `translate` 3 numbers.
    """
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(s)) or np.any(s == 0.0):
        raise SceneError(None, f"{where}.scale", "scale components must be finite and non-zero")
    r = np.eye(3)
    if rotate is not None:
        rot = np.asarray(rotate, dtype=np.float64)
        if rot.shape != (4,) or not np.all(np.isfinite(rot)):
            raise SceneError(None, f"{where}.rotate", "expected [angle in degrees, axis x, y, z]")
        r = rotation_matrix(float(rot[0]), rot[1:], where=f"{where}.rotate")
    t = np.zeros(3) if translate is None else _vec3(translate, f"{where}.translate")
    m = np.eye(4)
    m[:3, :3] = r @ np.diag(s)
    m[:3, 3] = t
    return m


def apply_transform(mesh: MeshData, matrix: np.ndarray, *, where: str = "transform") -> MeshData:
    """Transform a mesh by an affine 4x4 matrix.

    Points map by the matrix, normals by the inverse transpose of its linear part
    (renormalised), and where the determinant is negative (a mirror) every triangle
    swaps two indices, so that Ng keeps pointing to the side that was the front.
    """
    a = matrix[:3, :3]
    with np.errstate(over="ignore", invalid="ignore"):
        vertices = mesh.vertices @ a.T + matrix[:3, 3]
    if not np.all(np.isfinite(vertices)):
        raise SceneError(None, where, "the transformed vertices overflow (not finite)")
    normals = None
    if mesh.normals is not None:
        # Row vectors: (A^-T n)^T = n^T A^-1.
        normals = mesh.normals @ np.linalg.inv(a)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    triangles = mesh.triangles
    if np.linalg.det(a) < 0.0:
        triangles = triangles[:, [0, 2, 1]]
    return MeshData(vertices, np.ascontiguousarray(triangles), mesh.triangle_polygon, normals)
