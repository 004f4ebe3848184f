"""Shadows: hidden-surface detection with the light at the view position.

Source: the seed, "Shadows" ("by applying a hidden-surface method with a light source at
the view position, we can determine which surface sections cannot be seen from the
light source"); L. Williams, "Casting Curved Shadows on Curved Surfaces", SIGGRAPH 1978
(shadow depth maps); Reeves, Salesin and Cook, "Rendering Antialiased Shadows with Depth
Maps", SIGGRAPH 1987 (percentage-closer filtering); and, for transparent occluders, the
A-buffer's idea seen from the light (a list of transparent depths per texel, as in
Lokovic and Veach's deep shadow maps, SIGGRAPH 2000, without their compression).

DESIGN.md defines S_i: the product of kt of the transparent surfaces strictly between
the point and light i, 0 if an opaque surface is in between, 1 if nothing is; a surface
never shadows itself. Each shadow-casting light gets depth maps rendered by the
renderer's own depth buffer (fast/banded_depth_buffer.py), never culling back faces, with the depth buffer's predicate and interpolation:

- a spot whose cone fits one (cutoff <= 60 degrees): one perspective map around its axis;
- a point light, or a wider spot: the six faces of a cube map;
- a directional light: one orthographic map fitted to the scene's bounds.

Per texel the maps keep the two nearest opaque surfaces the light sees through the
texel's centre (their raster triangles, with each triangle's scene triangle and its
depth plane over the face, from its own plane in float64), coplanar duplicates (depths
within COPLANAR_REL) counted once, and the depths and kt of the transparent surfaces in
front of the nearest. What a receiver's lookup makes of them, by the light's
`shadows.rule`, is shadow_lookup.py's.

Map near planes come from the scene (a small fraction of its extent), so a light lying on
a surface still has a map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crossrender.scenes.errors import BadInput
from crossrender.scenes.frame_memory import memory_setting
from numba import njit

from . import geometry
from .camera import camera_space
from .depth_keys import depth_plane
from .fast.banded_depth_buffer import NARROW
from .raster import (
    oriented_triangle,
    pixel_bounds,
    row_span,
    sample_inside,
    triangle_edges,
)
from .records import ShadowTables
from .runtime import scratch
from .runtime.threads import run as run_on_threads

# Columns of the face table: one row per map face.
ROTATION = 0  # 9: rows u, v, w; face view = R (P - origin), the face looks down -w
ORIGIN = 9  # 3, camera-relative
PERSPECTIVE = 12
SCALE_X = 13
SCALE_Y = 14
NEAR = 15
FAR = 16
RESOLUTION = 17
OFFSET = 18  # first texel in the flat texel arrays
BIAS = 19
SLOPE_BIAS = 20
FILTER = 21
PLANES = 22  # the face's first row in ShadowMaps.planes
RULE = 23  # RULES[settings.rule]
NORMAL_OFFSET = 24  # texels
NEARNESS = 25  # the light's row in ShadowMaps.nearness
FACE_COLUMNS = 26

# how a lookup decides that a receiver is in shadow (shadow_lookup.py)
RULES = {"triangles": 0, "midpoint": 1, "depth": 2, "receiver_plane": 3}

# The default rule (triangles) needs no bias for opaque occluders, nor does the midpoint's
# occluder to escape itself, and a slope bias would let light under thin walls, so its
# default is 0; transparent surfaces (kept at their own depth) are skipped within
# TRANSPARENT_SLOPE texels of depth slope.
DEFAULT_SLOPE_BIAS = 0.0  # texels of depth per unit tan(theta)
TRANSPARENT_SLOPE = 2.0
DEFAULT_BIAS_FRACTION = 1e-6  # of the scene's extent
CUBE_CUTOFF = 60.0  # spots wider than this get a cube map
# per texel: the two nearest opaque surfaces' rows kept for shading (4 bytes each), and
# the transparent list head where transparent surfaces cast shadows (8 bytes); and the
# two nearest depths of the face being rendered, in scratch buffers the size of the
# largest face
BYTES_PER_TEXEL = 8
BYTES_PER_TRANSPARENT_TEXEL = 8
BYTES_PER_FACE_TEXEL = 16
DEFAULT_SHADOW_MEMORY_GIB = 4.0


class ShadowMemoryError(BadInput):
    """The shadow maps would need more memory than their limit allows."""


def shadow_memory_limit() -> int:
    """Bytes the shadow maps may use: CROSSRENDER_SHADOW_MEMORY (GiB), or 4 GiB."""
    return int(memory_setting(None, "CROSSRENDER_SHADOW_MEMORY", DEFAULT_SHADOW_MEMORY_GIB) * 2**30)


_CUBE_AXES = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0))


@dataclass
class ShadowMaps:
    """Every light's maps, as the flat arrays the shading kernels read."""

    faces: np.ndarray  # (F, FACE_COLUMNS)
    light_faces: np.ndarray  # (L, 2) int64: first face, face count (0: the light casts no shadow)
    opaque_depth: np.ndarray  # (texels,) int32: the second-nearest opaque surface's row in `planes`, or -1
    head: np.ndarray  # (texels,) first transparent entry, -1 where none; empty with no transparent caster
    link: np.ndarray  # (entries,) next entry
    depth: np.ndarray  # (entries,) eye depth of a transparent surface
    kt: np.ndarray  # (entries, 3) its transparency
    counters: dict
    # (texels,) int32: the nearest opaque surface's row in `planes`, face-local (from
    # faces[f, PLANES]), -1 where a texel sees none; and (rows, 3) those depth planes
    # (q0, dq/dx, dq/dy, over the face's texel coordinates) of each face's opaque raster
    # triangles
    nearest: np.ndarray = None
    planes: np.ndarray = None
    # (rows,) int64: the scene triangle of each row of `planes`; (T, CANDIDATE_COLUMNS)
    # every scene triangle as the triangles rule tests it (candidate_rows); and (lights
    # with maps, T) how near each comes to each light (light_nearness, row faces[f, NEARNESS])
    sources: np.ndarray = None
    candidates: np.ndarray = None
    nearness: np.ndarray = None
    # (3,) int64, counted by shadow_lookup.shadow_factors as shading runs: lookups, those
    # undecided at the maps' precision, and those the triangles rule left to the planes
    lookups: np.ndarray = None
    maps: list = None  # per shadow-casting light: what its maps resolve (map_description)

    def __post_init__(self):
        if self.lookups is None:
            self.lookups = np.zeros(3, dtype=np.int64)
        if self.maps is None:
            self.maps = []
        if self.planes is None:
            self.planes = np.zeros((0, 3))
        if self.nearest is None:
            self.nearest = np.zeros(0, dtype=np.int32)
        if self.sources is None:
            self.sources = np.zeros(0, dtype=np.int64)
        if self.candidates is None:
            self.candidates = np.zeros((0, CANDIDATE_COLUMNS))
        if self.nearness is None:
            self.nearness = np.zeros((0, 0))

    def as_tuple(self) -> ShadowTables:
        return ShadowTables(self.faces, self.light_faces, self.opaque_depth, self.nearest, self.planes, self.sources,
                            self.candidates, self.nearness, self.head, self.link, self.depth, self.kt, self.lookups)


def map_description(light_index: int, rows: list) -> dict:
    """What one light's maps resolve, for the comparison's shadow classes: their kind and
    resolution, and one texel's size: its angle in radians (at the centre of a
    perspective face, tan spanned per texel) or its width in scene units (orthographic)."""
    row = rows[0]
    perspective = row[PERSPECTIVE] > 0.0
    texel = 2.0 / (row[SCALE_X] * row[RESOLUTION])
    rule = next(name for name, code in RULES.items() if code == int(row[RULE]))
    return {"light": int(light_index), "kind": ("cube" if len(rows) == 6 else "spot") if perspective else "orthographic",
            "rule": rule, "faces": len(rows), "resolution": int(row[RESOLUTION]), "texel_angle": float(texel) if perspective else None,
            "texel_size": None if perspective else float(texel)}


def no_shadows(light_count: int) -> ShadowMaps:
    return ShadowMaps(
        faces=np.zeros((0, FACE_COLUMNS)), light_faces=np.zeros((light_count, 2), dtype=np.int64),
        opaque_depth=np.zeros(0, dtype=np.int32), head=np.zeros(0, dtype=np.int64), link=np.zeros(0, dtype=np.int64),
        depth=np.zeros(0), kt=np.zeros((0, 3)), counters={"shadow_maps": 0},
    )


def _basis(axis: np.ndarray) -> np.ndarray:
    """Rows u, v, w of a frame looking along `axis` (w = -axis)."""
    w = -axis / np.linalg.norm(axis)
    helper = np.array([0.0, 1.0, 0.0]) if abs(w[1]) < 0.999 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(w, u), w])


def _face_row(rotation, origin, perspective, sx, sy, near, far, resolution, bias, slope_bias, filter_width,
              rule=0, normal_offset=0.0):
    row = np.zeros(FACE_COLUMNS)
    row[RULE], row[NORMAL_OFFSET] = rule, normal_offset
    row[ROTATION : ROTATION + 9] = rotation.ravel()
    row[ORIGIN : ORIGIN + 3] = origin
    row[PERSPECTIVE] = 1.0 if perspective else 0.0
    row[SCALE_X], row[SCALE_Y] = sx, sy
    row[NEAR], row[FAR] = near, far
    row[RESOLUTION] = resolution
    row[BIAS], row[SLOPE_BIAS], row[FILTER] = bias, slope_bias, filter_width
    return row


def light_faces(light, position, vertices, settings, extent) -> list[np.ndarray]:
    """The map faces of one light: position camera-relative, vertices camera-relative."""
    resolution = int(settings.resolution)
    bias = settings.bias if settings.bias is not None else DEFAULT_BIAS_FRACTION * extent
    slope_bias = settings.slope_bias if settings.slope_bias is not None else DEFAULT_SLOPE_BIAS
    filter_width = int(settings.filter)
    lookup = (RULES[settings.rule], float(settings.normal_offset))
    if light.type == "directional":
        rotation = _basis(np.asarray(light.direction, dtype=np.float64))
        local = vertices @ rotation.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        margin = 0.01 * extent + 1e-12
        centre = 0.5 * (lo + hi)
        half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1]) * 1.02 + margin
        origin = rotation.T @ np.array([centre[0], centre[1], hi[2] + margin])
        far = hi[2] - lo[2] + 2 * margin
        return [_face_row(rotation, origin, False, 1.0 / half, 1.0 / half, 0.5 * margin, far,
                          resolution, bias, slope_bias, filter_width, *lookup)]
    distance = np.linalg.norm(vertices - position, axis=1) if len(vertices) else np.zeros(1)
    near = max(1e-6 * extent, 1e-12)
    far = float(distance.max()) * 1.01 + near
    if light.type == "spot" and light.cutoff <= CUBE_CUTOFF:
        half_angle = np.radians(min(light.cutoff + 2.0, 89.0))
        scale = 1.0 / np.tan(half_angle)
        rotation = _basis(np.asarray(light.direction, dtype=np.float64))
        return [_face_row(rotation, position, True, scale, scale, near, far, resolution, bias, slope_bias, filter_width,
                          *lookup)]
    return [
        _face_row(_basis(np.array(axis)), position, True, 1.0, 1.0, near, far, resolution, bias, slope_bias, filter_width,
                  *lookup)
        for axis in _CUBE_AXES
    ]


# Two surfaces whose depths at a texel differ by less than this, relatively, are one
# (coplanar duplicates): the second nearest is the next surface beyond them. Float64
# planes of one plane triangulated apart differ by ~1e-15; no occluder is resolved this close.
COPLANAR_REL = 1e-9


# Columns of ShadowMaps.candidates, one row per scene triangle: its first vertex,
# camera-relative, its two edges from it (Moller and Trumbore's e1, e2), its longest edge
CORNER, EDGE_1, EDGE_2, LONGEST = 0, 3, 6, 9
CANDIDATE_COLUMNS = 10


@njit(cache=True, error_model="numpy", nogil=True)
def candidate_rows(vertices, triangles):
    """(T, CANDIDATE_COLUMNS): triangles (T, 3) of camera-relative `vertices` as the
    triangles rule tests them, set up once per frame instead of once per lookup."""
    rows = np.empty((triangles.shape[0], CANDIDATE_COLUMNS))
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        longest = 0.0
        for k in range(3):
            rows[t, CORNER + k] = vertices[a, k]
            rows[t, EDGE_1 + k] = vertices[b, k] - vertices[a, k]
            rows[t, EDGE_2 + k] = vertices[c, k] - vertices[a, k]
        for u, v in ((a, b), (b, c), (c, a)):
            length = 0.0
            for k in range(3):
                length += (vertices[u, k] - vertices[v, k]) ** 2
            longest = max(longest, length)
        rows[t, LONGEST] = np.sqrt(longest)
    return rows


@njit(cache=True, error_model="numpy", nogil=True)
def light_nearness(vertices, triangles, position, toward, point_light, out):
    """out[t]: how near the light triangle t comes, in the measure the lookup compares
    with a receiver's: the least distance of its vertices from a point light at
    `position`, or for a directional light the least -(v . toward) (toward: unit, toward
    the light), both camera-relative."""
    for t in range(triangles.shape[0]):
        nearest = np.inf
        for k in range(3):
            v = triangles[t, k]
            if point_light:
                m = np.sqrt((vertices[v, 0] - position[0]) ** 2 + (vertices[v, 1] - position[1]) ** 2
                            + (vertices[v, 2] - position[2]) ** 2)
            else:
                m = -(vertices[v, 0] * toward[0] + vertices[v, 1] * toward[1] + vertices[v, 2] * toward[2])
            nearest = min(nearest, m)
        out[t] = nearest


@njit(cache=True, error_model="numpy", nogil=True)
def texel_planes(view_vertices, triangles, sources, perspective, scale_x, scale_y, resolution):
    """(R, 3): the depth plane of triangle sources[r] over the face's texel coordinates
    (tx, ty): q = A + B tx + C ty, with q = 1 / depth under perspective and q = depth
    otherwise.

    From the triangle's own plane in the face's view space, n . X = d, in float64: along
    the ray t (sx, sy, -1) of a texel position, 1 / t = (nx sx + ny sy - nz) / d, affine
    in (sx, sy), and so in (tx, ty). Never from the raster triangles, whose planes a clip
    at a near plane close to the light makes ill-conditioned far from the cut.
    """
    # tx -> sx = (2 tx / res - 1) / scale_x; ty -> sy = (1 - 2 ty / res) / scale_y
    ax, bx = -1.0 / scale_x, 2.0 / (resolution * scale_x)
    ay, by = 1.0 / scale_y, -2.0 / (resolution * scale_y)
    planes = np.zeros((sources.shape[0], 3))
    for r in range(sources.shape[0]):
        t = sources[r]
        i, j, k = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ux, uy, uz = (view_vertices[j, 0] - view_vertices[i, 0], view_vertices[j, 1] - view_vertices[i, 1],
                      view_vertices[j, 2] - view_vertices[i, 2])
        vx, vy, vz = (view_vertices[k, 0] - view_vertices[i, 0], view_vertices[k, 1] - view_vertices[i, 1],
                      view_vertices[k, 2] - view_vertices[i, 2])
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        d = nx * view_vertices[i, 0] + ny * view_vertices[i, 1] + nz * view_vertices[i, 2]
        if perspective:
            if d != 0.0:
                planes[r, 0] = (nx * ax + ny * ay - nz) / d
                planes[r, 1] = nx * bx / d
                planes[r, 2] = ny * by / d
        elif nz != 0.0:
            # the ray (sx, sy, 0) - t (0, 0, 1): t = (nx sx + ny sy - d) / nz
            planes[r, 0] = (nx * ax + ny * ay - d) / nz
            planes[r, 1] = nx * bx / nz
            planes[r, 2] = ny * by / nz
    return planes


@njit(cache=True, error_model="numpy", nogil=True)
def two_nearest(screen, q, resolution, perspective, first, second, nearest_triangle, second_triangle):
    """The depth buffer with two depth fields: per texel the eye depths of the nearest and
    the second-nearest opaque surface (+inf where there is none), into `first` and
    `second`, and their raster triangles into `nearest_triangle` and `second_triangle`
    (-1 where there is none; resolution x resolution each, overwritten: the depths are
    scratch the caller reuses across faces, since fresh buffers of this size cost their
    page faults on every face, and the triangles the maps' own rows of the face).
    Surfaces within COPLANAR_REL of the nearest are the nearest again, not a second.

    The depth buffer's own pixels and depth: the per-texel predicate (each row's span
    from raster.row_span for wide triangles, the same texels to the bit) and q from the
    triangle's plane (depth_keys.depth_plane, evaluated as depth_keys.plane_q is); both depths
    come from the same arithmetic, so a surface is never its own second.
    """
    first[:, :] = np.inf
    second[:, :] = np.inf
    nearest_triangle[:, :] = -1
    second_triangle[:, :] = -1
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            continue
        q0, qx, qy = depth_plane(xa, ya, xb, yb, xc, yc, qa, qb, qc)
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, resolution, resolution)
        # as in the depth buffer: a span costs more to find than a narrow row to test
        narrow = i_hi - i_lo < NARROW
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        for j in range(j_lo, j_hi + 1):
            py = j + 0.5
            lo, hi = i_lo, i_hi + 1
            if not narrow:
                lo, hi = row_span(xa, ya, xb, yb, xc, yc, py, i_lo, i_hi)
            q_row = q0 + qy * py  # plane_q's row part, hoisted
            for i in range(lo, hi):
                if narrow and not sample_inside(edges, i + 0.5, py)[0]:
                    continue
                qp = q_row + qx * (i + 0.5)
                z = 1.0 / qp if perspective else qp
                nearest = first[j, i]
                tolerance = COPLANAR_REL * abs(z)
                if z < nearest - tolerance:
                    if nearest - z > COPLANAR_REL * abs(nearest):
                        second[j, i] = nearest
                        second_triangle[j, i] = nearest_triangle[j, i]
                    first[j, i] = z
                    nearest_triangle[j, i] = r
                elif z > nearest + tolerance and z < second[j, i]:
                    second[j, i] = z
                    second_triangle[j, i] = r


@njit(cache=True, error_model="numpy", nogil=True)
def transparent_entries(screen, q, kt, nearest, offset, resolution, perspective, head, capacity_hint):
    """Per texel of one face, the transparent surfaces in front of its nearest opaque one.

    `nearest` is this face's nearest opaque depths, flat (resolution^2,); `head` is every
    face's, this face's from `offset`. Returns (link, depth, kt) of the new entries;
    `head` (this face's slice) is updated.
    """
    link = np.empty(capacity_hint, dtype=np.int64)
    depth = np.empty(capacity_hint)
    tint = np.empty((capacity_hint, 3))
    n = 0
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, qa, qb, qc, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            continue
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, resolution, resolution)
        edges = triangle_edges(xa, ya, xb, yb, xc, yc)
        for j in range(j_lo, j_hi + 1):
            py = j + 0.5
            for i in range(i_lo, i_hi + 1):
                inside, ea, eb, ec = sample_inside(edges, i + 0.5, py)
                if not inside:
                    continue
                qp = (ea * qa + eb * qb + ec * qc) / area2
                z = 1.0 / qp if perspective else qp
                if z >= nearest[j * resolution + i]:
                    continue
                texel = offset + j * resolution + i
                if n == link.shape[0]:
                    grown = 2 * n + 1024
                    link2 = np.empty(grown, dtype=np.int64)
                    depth2 = np.empty(grown)
                    tint2 = np.empty((grown, 3))
                    link2[:n], depth2[:n], tint2[:n] = link[:n], depth[:n], tint[:n]
                    link, depth, tint = link2, depth2, tint2
                link[n] = head[texel]
                depth[n] = z
                tint[n, 0], tint[n, 1], tint[n, 2] = kt[r, 0], kt[r, 1], kt[r, 2]
                head[texel] = n
                n += 1
    return link[:n], depth[:n], tint[:n]


def _render_face(f, vertices, triangles, never_cull, transparent, kt_of_triangle, opaque_depth, nearest_out, head,
                 largest):
    """One map face: its opaque depths into its texels of opaque_depth; and, where
    transparent surfaces cross it, its entries (link, depth, tint), numbered from 0 for
    its texels of head, None where none do; and its opaque triangles' depth planes. Its
    working arrays are this thread's (scratch.py), `largest` texels for the two nearest
    depths."""
    rotation = f[ROTATION : ROTATION + 9].reshape(3, 3)
    resolution = int(f[RESOLUTION])
    perspective = bool(f[PERSPECTIVE])
    near, far = float(f[NEAR]), float(f[FAR])
    # each face's arrays die before the next face's are made (scratch.py)
    relative = scratch.reused("shadow face vertices", vertices.shape)
    view_vertices = scratch.reused("shadow face view vertices", vertices.shape)
    camera_space(vertices, np.ascontiguousarray(f[ORIGIN : ORIGIN + 3]), np.ascontiguousarray(rotation),
                 relative, view_vertices)
    screen, q, source, *_ = geometry.geometry_stage(
        view_vertices, triangles, never_cull, perspective, float(f[SCALE_X]), float(f[SCALE_Y]),
        resolution, resolution, near, far, reuse="shadow face raster",
    )
    is_transparent = transparent[source]
    any_transparent = bool(is_transparent.any())
    if any_transparent:
        keep = ~is_transparent
        opaque_screen, opaque_q = np.ascontiguousarray(screen[keep]), np.ascontiguousarray(q[keep])
    else:
        opaque_screen, opaque_q = screen, q
    start = int(f[OFFSET])
    first_scratch = scratch.reused("shadow first", largest)
    second_scratch = scratch.reused("shadow second", largest)
    first = first_scratch[: resolution * resolution].reshape(resolution, resolution)
    second = second_scratch[: resolution * resolution].reshape(resolution, resolution)
    texels = slice(start, start + resolution * resolution)
    nearest = nearest_out[texels].reshape(resolution, resolution)
    second_nearest = opaque_depth[texels].reshape(resolution, resolution)
    opaque_source = source[~is_transparent] if any_transparent else source
    planes = texel_planes(view_vertices, triangles, opaque_source, perspective, float(f[SCALE_X]), float(f[SCALE_Y]),
                          resolution)
    two_nearest(opaque_screen, opaque_q, resolution, perspective, first, second, nearest, second_nearest)
    # a copy: `source` is this thread's geometry-stage scratch, which the next face overwrites
    sources = opaque_source.astype(np.int64) if any_transparent else opaque_source.copy()
    if not any_transparent:
        return None, planes, sources
    return transparent_entries(
        np.ascontiguousarray(screen[is_transparent]), np.ascontiguousarray(q[is_transparent]),
        np.ascontiguousarray(kt_of_triangle[source[is_transparent]]), first_scratch[: resolution * resolution],
        start, resolution, perspective, head, 1024,
    ), planes, sources


def build_shadow_maps(scene, soup, lights_table, materials, simulated, eye, threads: int = 1) -> ShadowMaps:
    """Render every shadow-casting light's maps (only if the scene calls for shadows),
    their faces on `threads` threads (threads.py): each face writes only its own texels,
    and its transparent entries are numbered into the one list in face order after."""
    from .illumination import KT

    if "shadows" not in simulated or len(soup.triangles) == 0:
        return no_shadows(len(scene.lights))
    vertices = soup.vertices
    extent = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 1.0
    extent = max(extent, 1e-12)
    kt_of_triangle = materials[soup.material, KT : KT + 3]
    transparent = np.any(kt_of_triangle > 0.0, axis=1) if "transparency" in simulated else np.zeros(len(soup.material), bool)
    faces, light_rows, described, nearness = [], np.zeros((len(scene.lights), 2), dtype=np.int64), [], []
    for index, light in enumerate(scene.lights):
        if not light.casts_shadows or not np.any(light.intensity > 0):
            continue
        settings = light.shadow or scene.shadows
        position = None if light.position is None else np.asarray(light.position, dtype=np.float64) - eye
        rows = light_faces(light, position, vertices, settings, extent)
        for row in rows:
            row[NEARNESS] = len(nearness)
        toward = np.zeros(3) if light.direction is None else -np.asarray(light.direction, dtype=np.float64)
        toward = toward / max(np.linalg.norm(toward), 1e-300)
        near = np.empty(len(soup.triangles))
        light_nearness(vertices, soup.triangles, np.zeros(3) if position is None else position, toward,
                       light.type != "directional", near)
        nearness.append(near)
        light_rows[index] = (len(faces), len(rows))
        faces.extend(rows)
        described.append(map_description(index, rows))
    if not faces:
        return no_shadows(len(scene.lights))
    faces = np.array(faces)
    nearness = np.stack(nearness)
    offset = 0
    for f in faces:
        f[OFFSET] = offset
        offset += int(f[RESOLUTION]) ** 2
    # refused before anything is allocated: a few large cube maps exceed this machine's memory
    with_entries = bool(transparent.any())
    per_texel = BYTES_PER_TEXEL + (BYTES_PER_TRANSPARENT_TEXEL if with_entries else 0)
    # each thread rendering a face at once holds its two nearest depths
    largest_side = int(faces[:, RESOLUTION].max())
    face_texels = largest_side**2
    needed = offset * per_texel + min(threads, len(faces)) * face_texels * BYTES_PER_FACE_TEXEL
    limit = shadow_memory_limit()
    if needed > limit:
        raise ShadowMemoryError(
            f"shadows.resolution: {len(faces)} map faces (up to {largest_side} x {largest_side} texels) need "
            f"{needed / 2**30:.2f} GiB, more than the {limit / 2**30:.2f} GiB allowed (CROSSRENDER_SHADOW_MEMORY)")
    # every texel belongs to one face, and each face writes all of its texels; the two
    # nearest depths live only while their face renders, in buffers every face on the
    # same thread reuses
    opaque_depth = scratch.reused("shadow second nearest", offset, np.int32)
    nearest = scratch.reused("shadow nearest", offset, np.int32)
    # no transparent caster, no lists: an empty head array (25M texels of -1 took longer
    # to write than the four lights' maps took to render)
    head = np.full(offset if with_entries else 0, -1, dtype=np.int64)
    never_cull = np.zeros(len(soup.triangles), dtype=bool)

    def render_face(f):
        return _render_face(f, vertices, soup.triangles, never_cull, transparent, kt_of_triangle, opaque_depth, nearest,
                            head,
                            face_texels)

    links, depths, tints, planes, sources = [], [], [], [], []
    entry_count = plane_count = 0
    texels = 0
    for f, (entries, face_planes, face_sources) in zip(faces, run_on_threads(threads, render_face, faces)):
        resolution = int(f[RESOLUTION])
        texels += resolution * resolution
        f[PLANES] = plane_count
        planes.append(face_planes)
        sources.append(face_sources)
        plane_count += len(face_planes)
        if entries is None:
            continue
        link, depth, tint = entries
        start = int(f[OFFSET])
        # entries of this face were numbered from 0: shift them into the global list
        shifted = np.where(link >= 0, link + entry_count, -1)
        face_heads = head[start : start + resolution * resolution]
        head[start : start + resolution * resolution] = np.where(face_heads >= 0, face_heads + entry_count, -1)
        links.append(shifted)
        depths.append(depth)
        tints.append(tint)
        entry_count += len(depth)
    return ShadowMaps(
        faces=faces, light_faces=light_rows, opaque_depth=opaque_depth, nearest=nearest, head=head,
        link=np.concatenate(links) if links else np.zeros(0, dtype=np.int64),
        depth=np.concatenate(depths) if depths else np.zeros(0),
        kt=np.concatenate(tints) if tints else np.zeros((0, 3)),
        planes=np.concatenate(planes) if planes else np.zeros((0, 3)),
        sources=np.concatenate(sources) if sources else np.zeros(0, dtype=np.int64),
        candidates=candidate_rows(vertices, soup.triangles), nearness=nearness,
        counters={
            "shadow_maps": int(len(faces)),
            "shadow_map_resolutions": sorted({int(f[RESOLUTION]) for f in faces}),
            "shadow_texels": int(texels),
            "shadow_transparent_entries": int(entry_count),
        },
        maps=described,
    )
