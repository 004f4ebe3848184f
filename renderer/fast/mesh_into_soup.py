"""One mesh written into the scene's triangle soup (stages.triangle_soup), in one call.

A scene of several meshes had its soup built by some twelve numpy operations a mesh
(the vertices' offset, the constants of each triangle, the ids, the polygons' count),
each of a few triangles on a small scene, more than its geometry stage
(docs/decisions/code-history.md). Here each
mesh is one kernel call, with the same values: camera_space's own arithmetic, and the
integer columns as numpy wrote them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..camera import camera_space

NO_NORMALS = np.zeros((0, 3))  # a mesh's normals where it has none


@njit(cache=True, error_model="numpy", nogil=True)
def mesh_into_soup(world, triangles, triangle_polygon, normals, has_normals, eye, rotation, vertex_offset, first,
                   polygon_offset, mesh_index, material_index, cullable,
                   soup_vertices, soup_view_vertices, soup_triangles, soup_normals, soup_has_normals, soup_material,
                   soup_polygon, soup_ids, soup_cullable):
    """Mesh `mesh_index` (world (V, 3), triangles (T, 3) and triangle_polygon (T,) int64,
    normals (V, 3), read only where `has_normals`) into the soup's arrays from vertex
    `vertex_offset` and triangle `first` on, its polygons numbered from
    `polygon_offset`. Returns (nearest, farthest) eye depth of its vertices, as
    camera_space does, and its polygons' count (the largest index + 1, 0 for none)."""
    v = world.shape[0]
    n = triangles.shape[0]
    nearest, farthest = camera_space(world, eye, rotation, soup_vertices[vertex_offset:vertex_offset + v],
                                     soup_view_vertices[vertex_offset:vertex_offset + v])
    for k in range(v):
        for c in range(3):
            soup_normals[vertex_offset + k, c] = normals[k, c] if has_normals else 0.0
    high = triangle_polygon[0] if n else -1
    upper = np.int64(mesh_index) << np.int64(32)
    for t in range(n):
        at = first + t
        for c in range(3):
            soup_triangles[at, c] = triangles[t, c] + vertex_offset
        soup_has_normals[at] = has_normals
        soup_material[at] = material_index
        soup_polygon[at] = triangle_polygon[t] + polygon_offset
        high = max(high, triangle_polygon[t])
        soup_ids[at] = np.int64(t) | upper
        soup_cullable[at] = cullable
    return nearest, farthest, high + 1
