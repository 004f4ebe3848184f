"""The geometry stage: per triangle, back-face detection, clipping and projection.

One pass over the scene's triangles (camera-relative, float64) applies, in the order
of the classic pipeline: back-face detection (backface.py, the seed's V.N test),
near/far clipping (clipping.py, Sutherland-Hodgman) and projection to the screen
(camera.py's conventions: pixel centres at (i + 0.5, j + 0.5), row 0 at the top). Fusing
them keeps a 100k-triangle mesh from being copied stage by stage.

Output is a list of *raster triangles*: screen positions, the affine depth q of each
vertex (1/z_eye under perspective, z_eye under orthographic projection) and the source
triangle; clipped ones also carry barycentric weights with respect to their source.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .backface import v_dot_n
from .clipping import clip_triangle
from .runtime import scratch


@njit(cache=True, error_model="numpy", inline="always")
def _project(x, y, z, perspective, sx, sy, width, height):
    """(screen x, screen y, affine depth q) of a view-space point."""
    depth = -z
    w = depth if perspective else 1.0
    return (sx * x / w + 1.0) * 0.5 * width, (1.0 - sy * y / w) * 0.5 * height, 1.0 / depth if perspective else depth


@njit(cache=True, error_model="numpy", nogil=True)
def raster_capacity(view_vertices, triangles, near, far):
    """(raster triangles the geometry stage may emit, triangles crossing near or far):
    one per triangle, three for one that crosses (a clipped polygon has at most five
    vertices)."""
    capacity = 0
    crossing = 0
    for t in range(triangles.shape[0]):
        inside = 0
        for k in range(3):
            depth = -view_vertices[triangles[t, k], 2]
            if depth >= near and depth <= far:
                inside += 1
        capacity += 1 if inside == 3 else 3
        if inside != 3:
            crossing += 1
    return capacity, crossing


def geometry_stage(view_vertices, triangles, cullable, perspective, sx, sy, width, height, near, far,
                   reuse: str | None = None, depth_range: tuple[float, float] | None = None):
    """Back faces, clipping and projection of every triangle.

    view_vertices (V, 3): view space (eye at the origin, looking down -z).
    Returns (screen (R, 3, 2), q (R, 3), source (R,), clip_slot (R,) index into
    clip_weights or -1 for an unclipped triangle, clip_weights (C, 3, 3), back (T,) bool
    (V.N > 0: seen from its back), culled, clipped, clipped_away). With `reuse`, the
    arrays are this thread's kept under that name (scratch.py): valid until its next
    call with the same name.
    `depth_range`, the nearest and farthest eye depth of the vertices (as
    camera.camera_space returns it), spares the count of crossing triangles where all
    of them lie between near and far.
    """
    t_count = triangles.shape[0]
    if depth_range is not None and near <= depth_range[0] and depth_range[1] <= far:
        capacity, crossing = t_count, 0
    else:
        capacity, crossing = raster_capacity(view_vertices, triangles, near, far)
    arrays = scratch.Arrays(reuse)
    return _geometry_stage_into(
        view_vertices, triangles, cullable, perspective, sx, sy, width, height, near, far,
        arrays.empty("screen", (capacity, 3, 2)), arrays.empty("q", (capacity, 3)),
        arrays.empty("source", capacity, np.int64), arrays.empty("clip slot", capacity, np.int64),
        np.empty((3 * crossing, 3, 3)), arrays.empty("back", t_count, np.bool_),
        arrays.empty("projected vertices", (view_vertices.shape[0], 3)),
    )


@njit(cache=True, error_model="numpy", nogil=True)
def _geometry_stage_into(view_vertices, triangles, cullable, perspective, sx, sy, width, height, near, far,
                         screen, q, source, clip_slot, clip_weights, back, projected):
    t_count = triangles.shape[0]
    # Every vertex projected once, where a triangle's own projection had projected each
    # of a mesh's vertices about six times, three divisions each: the 1M height
    # field's geometry stage was mostly divisions. A vertex outside near and far gets
    # a value no triangle reads (its triangles are clipped from the source vertices).
    # Through flat views, so that LLVM sees the three coordinates' stride and projects
    # four vertices at once on vectors (the same operations, lane by lane): with the
    # (V, 3) arrays' strides known only at run time it stays scalar
    # (docs/decisions/code-history.md).
    points = np.ascontiguousarray(view_vertices).reshape(-1)
    out = projected.reshape(-1)
    for v in range(view_vertices.shape[0]):
        out[3 * v], out[3 * v + 1], out[3 * v + 2] = _project(
            points[3 * v], points[3 * v + 1], points[3 * v + 2], perspective, sx, sy, width, height)
    polygon = np.empty((5, 3))
    weights = np.empty((5, 3))
    clip_scratch = np.empty((5, 3))
    clip_scratch_weights = np.empty((5, 3))
    r = 0
    c = 0
    culled = 0
    clipped = 0
    clipped_away = 0
    for t in range(t_count):
        # unsigned, so that Numba does not wrap each gather's index as a negative one
        # (a compare and an add each); the loader has checked every index is in range
        i0, i1, i2 = np.uint64(triangles[t, 0]), np.uint64(triangles[t, 1]), np.uint64(triangles[t, 2])
        # the sign only, as a byte: the float64 V.N of every triangle, then compared in
        # numpy, had cost the 1M height field 16 MB more traffic a frame
        facing = v_dot_n(view_vertices, i0, i1, i2, perspective)
        back[t] = facing > 0.0
        if cullable[t] and facing >= 0.0:
            culled += 1
            continue
        d0, d1, d2 = -view_vertices[i0, 2], -view_vertices[i1, 2], -view_vertices[i2, 2]
        if d0 >= near and d0 <= far and d1 >= near and d1 <= far and d2 >= near and d2 <= far:
            screen[r, 0, 0], screen[r, 0, 1], q[r, 0] = projected[i0, 0], projected[i0, 1], projected[i0, 2]
            screen[r, 1, 0], screen[r, 1, 1], q[r, 1] = projected[i1, 0], projected[i1, 1], projected[i1, 2]
            screen[r, 2, 0], screen[r, 2, 1], q[r, 2] = projected[i2, 0], projected[i2, 1], projected[i2, 2]
            source[r] = t
            clip_slot[r] = -1
            r += 1
            continue
        # wholly in front of near or beyond far: what clip_triangle would find, without
        # building the polygon (half of a cube map face's triangles are behind it)
        if (d0 < near and d1 < near and d2 < near) or (d0 > far and d1 > far and d2 > far):
            clipped_away += 1
            continue
        made = _clipped_into(view_vertices, t, i0, i1, i2, perspective, sx, sy, width, height, near, far,
                             screen, q, source, clip_slot, clip_weights, r, c,
                             polygon, weights, clip_scratch, clip_scratch_weights)
        if made == 0:
            clipped_away += 1
            continue
        clipped += 1
        r += made
        c += made
    return screen[:r], q[:r], source[:r], clip_slot[:r], clip_weights[:c], back, culled, clipped, clipped_away


@njit(cache=True, error_model="numpy", nogil=True)
def _clipped_into(view_vertices, t, i0, i1, i2, perspective, sx, sy, width, height, near, far,
                  screen, q, source, clip_slot, clip_weights, r, c, polygon, weights, clip_scratch,
                  clip_scratch_weights):
    """Triangle t clipped to near and far and fanned into raster triangles r, r + 1, ...
    (clip weights c, c + 1, ...); returns how many, 0 where nothing is left.

    A function of its own, out of the geometry stage's loop: written in the loop, this
    path left the loop's hot path fewer registers (docs/decisions/code-history.md)."""
    n = clip_triangle(view_vertices[i0], view_vertices[i1], view_vertices[i2], near, far,
                      polygon, weights, clip_scratch, clip_scratch_weights)
    if n == 0:
        return 0
    if r + n - 2 > screen.shape[0] or c + n - 2 > clip_weights.shape[0]:
        # only a depth range that was wrong about every vertex lying inside gets here
        raise ValueError("geometry stage: more clipped triangles than the buffers were sized for")
    for k in range(1, n - 1):
        for slot, vertex in ((0, 0), (1, k), (2, k + 1)):
            screen[r, slot, 0], screen[r, slot, 1], q[r, slot] = _project(
                polygon[vertex, 0], polygon[vertex, 1], polygon[vertex, 2], perspective, sx, sy, width, height)
            clip_weights[c, slot, :] = weights[vertex, :]
        source[r] = t
        clip_slot[r] = c
        r += 1
        c += 1
    return n - 2


@njit(cache=True, error_model="numpy")
def face_normals(vertices, triangles, wanted, out):
    """Unit geometric normal Ng = (v1 - v0) x (v2 - v0) of each triangle `wanted` (T,)
    marks, into `out` (T, 3), whatever it held; zero where degenerate or not wanted."""
    for t in range(triangles.shape[0]):
        out[t, 0] = out[t, 1] = out[t, 2] = 0.0
        if not wanted[t]:
            continue
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ux, uy, uz = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        wx, wy, wz = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        nx = uy * wz - uz * wy
        ny = uz * wx - ux * wz
        nz = ux * wy - uy * wx
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0.0:
            out[t, 0] = nx / length
            out[t, 1] = ny / length
            out[t, 2] = nz / length
    return out


@njit(cache=True)
def visible_sources(winner, source, triangle_count):
    """Which source triangles won at least one pixel."""
    visible = np.zeros(triangle_count, dtype=np.bool_)
    height, width = winner.shape
    for j in range(height):
        for i in range(width):
            if winner[j, i] >= 0:
                visible[source[winner[j, i]]] = True
    return visible


@njit(cache=True, error_model="numpy")
def polygons(vertices, triangles, material, polygon, polygon_count, visible_triangle):
    """Per polygon: area centroid, unit normal, material, and whether any of it is visible.

    A zero-area polygon has no area centroid; it gets the mean of its triangles' centres.
    """
    area_sum = np.zeros(polygon_count)
    weighted = np.zeros((polygon_count, 3))
    plain = np.zeros((polygon_count, 3))
    count = np.zeros(polygon_count)
    summed = np.zeros((polygon_count, 3))
    poly_material = np.zeros(polygon_count, dtype=np.int64)
    visible = np.zeros(polygon_count, dtype=np.bool_)
    for t in range(triangles.shape[0]):
        p = polygon[t]
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        u = vertices[b] - vertices[a]
        w = vertices[c] - vertices[a]
        n = np.cross(u, w)
        area = 0.5 * np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        centre = (vertices[a] + vertices[b] + vertices[c]) / 3.0
        area_sum[p] += area
        weighted[p] += area * centre
        plain[p] += centre
        count[p] += 1.0
        summed[p] += n
        poly_material[p] = material[t]
        if visible_triangle[t]:
            visible[p] = True
    centroid = np.zeros((polygon_count, 3))
    normal = np.zeros((polygon_count, 3))
    for p in range(polygon_count):
        if area_sum[p] > 0.0:
            centroid[p] = weighted[p] / area_sum[p]
        elif count[p] > 0.0:
            centroid[p] = plain[p] / count[p]
        length = np.sqrt(summed[p, 0] ** 2 + summed[p, 1] ** 2 + summed[p, 2] ** 2)
        if length > 0.0:
            normal[p] = summed[p] / length
    return centroid, normal, poly_material, visible
