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
renderer's own depth buffer (zbuffer.py), never culling back faces, with the depth buffer's predicate and interpolation:

- a spot whose cone fits one (cutoff <= 60 degrees): one perspective map around its axis;
- a point light, or a wider spot: the six faces of a cube map;
- a directional light: one orthographic map fitted to the scene's bounds.

Per texel the map keeps the eye depths (along the map's axis) of the two nearest opaque
surfaces, and the depths and kt of the transparent surfaces in front of the nearest. An
opaque occluder shadows a point at map depth z when z lies beyond the midpoint of the
two nearest opaque depths (A. Woo's midpoint shadow maps, Graphics Gems III, 1992) plus a
bias: the occluder itself, at the first depth, never falls behind the midpoint, so it
needs no bias to escape shadowing itself, and a receiver just behind a thin wall (a
closed box) is not let through by a bias as wide as a texel's depth slope. Coplanar
duplicates (depths within COPLANAR_REL) count as one surface. Where a texel sees one
surface alone (a receiver nearly edge-on to the light registers in almost no texel),
the texel keeps that surface's depth plane, and the test evaluates it along the
receiver's own direction: a receiver on that surface is never behind it, and everything
behind it is in its shadow, without a bias. Transparent
surfaces filter the light of a point at depth z when they lie nearer than z - bias.
The bias is a constant plus a slope-scaled part (the depth a surface at angle theta to
the light gains across one texel). `filter` > 1 averages S over a filter x filter block
of texels (percentage-closer filtering).

Map near planes come from the scene (a small fraction of its extent), so a light lying on
a surface still has a map.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import geometry, scratch
from .camera import camera_space
from .raster import oriented_triangle, pixel_bounds, row_span, sample_inside, triangle_edges
from .threads import run as run_on_threads
from .zbuffer import NARROW, depth_plane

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
FACE_COLUMNS = 23

# With midpoint maps an opaque occluder needs no slope-scaled bias to escape itself, and a
# slope bias would let light under thin walls, so its default is 0; transparent surfaces
# (kept at their own depth) are skipped within TRANSPARENT_SLOPE texels of depth slope.
DEFAULT_SLOPE_BIAS = 0.0  # texels of depth per unit tan(theta)
TRANSPARENT_SLOPE = 2.0
DEFAULT_BIAS_FRACTION = 1e-6  # of the scene's extent
CUBE_CUTOFF = 60.0  # spots wider than this get a cube map
# per texel: the opaque midpoint depth kept for shading, and the transparent list head
# where transparent surfaces cast shadows (8 bytes each); and the two nearest depths and
# the nearest one's triangle of the face being rendered, in scratch buffers the size of the
# largest face
BYTES_PER_TEXEL = 8
BYTES_PER_TRANSPARENT_TEXEL = 8
BYTES_PER_FACE_TEXEL = 24
DEFAULT_SHADOW_MEMORY_GIB = 4.0


class ShadowMemoryError(ValueError):
    """The shadow maps would need more memory than their limit allows."""


def shadow_memory_limit() -> int:
    """Bytes the shadow maps may use: CROSSRENDER_SHADOW_MEMORY (GiB), or 4 GiB."""
    return int(float(os.environ.get("CROSSRENDER_SHADOW_MEMORY", DEFAULT_SHADOW_MEMORY_GIB)) * 2**30)
_CUBE_AXES = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0))


@dataclass
class ShadowMaps:
    """Every light's maps, as the flat arrays the shading kernels read."""

    faces: np.ndarray  # (F, FACE_COLUMNS)
    light_faces: np.ndarray  # (L, 2) int64: first face, face count (0: the light casts no shadow)
    opaque_depth: np.ndarray  # (texels,) midpoint of the two nearest opaque eye depths, +inf where none
    head: np.ndarray  # (texels,) first transparent entry, -1 where none; empty with no transparent caster
    link: np.ndarray  # (entries,) next entry
    depth: np.ndarray  # (entries,) eye depth of a transparent surface
    kt: np.ndarray  # (entries, 3) its transparency
    counters: dict
    # (rows, 3): the depth planes (q0, dq/dx, dq/dy, over the face's texel coordinates) of
    # each face's opaque raster triangles, from faces[f, PLANES]; a texel that sees one
    # surface alone holds -(its face-local row + 1) in opaque_depth instead of a depth
    planes: np.ndarray = None
    # (2,) int64, counted by shadow_factors as shading runs: lookups, and those of them on
    # receivers the light grazes within one texel's angle (GRAZING), undecided at this resolution
    lookups: np.ndarray = None
    maps: list = None  # per shadow-casting light: what its maps resolve (map_description)

    def __post_init__(self):
        if self.lookups is None:
            self.lookups = np.zeros(2, dtype=np.int64)
        if self.maps is None:
            self.maps = []
        if self.planes is None:
            self.planes = np.zeros((0, 3))

    def as_tuple(self) -> tuple:
        return (self.faces, self.light_faces, self.opaque_depth, self.planes, self.head, self.link, self.depth,
                self.kt, self.lookups)


def map_description(light_index: int, rows: list) -> dict:
    """What one light's maps resolve, for the comparison's shadow classes: their kind and
    resolution, and one texel's size: its angle in radians (at the centre of a
    perspective face, tan spanned per texel) or its width in scene units (orthographic)."""
    row = rows[0]
    perspective = row[PERSPECTIVE] > 0.0
    texel = 2.0 / (row[SCALE_X] * row[RESOLUTION])
    return {"light": int(light_index), "kind": ("cube" if len(rows) == 6 else "spot") if perspective else "orthographic",
            "faces": len(rows), "resolution": int(row[RESOLUTION]), "texel_angle": float(texel) if perspective else None,
            "texel_size": None if perspective else float(texel)}


def no_shadows(light_count: int) -> ShadowMaps:
    return ShadowMaps(
        faces=np.zeros((0, FACE_COLUMNS)), light_faces=np.zeros((light_count, 2), dtype=np.int64),
        opaque_depth=np.zeros(0), head=np.zeros(0, dtype=np.int64), link=np.zeros(0, dtype=np.int64),
        depth=np.zeros(0), kt=np.zeros((0, 3)), counters={"shadow_maps": 0},
    )


def _basis(axis: np.ndarray) -> np.ndarray:
    """Rows u, v, w of a frame looking along `axis` (w = -axis)."""
    w = -axis / np.linalg.norm(axis)
    helper = np.array([0.0, 1.0, 0.0]) if abs(w[1]) < 0.999 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(w, u), w])


def _face_row(rotation, origin, perspective, sx, sy, near, far, resolution, bias, slope_bias, filter_width):
    row = np.zeros(FACE_COLUMNS)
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
                          resolution, bias, slope_bias, filter_width)]
    distance = np.linalg.norm(vertices - position, axis=1) if len(vertices) else np.zeros(1)
    near = max(1e-6 * extent, 1e-12)
    far = float(distance.max()) * 1.01 + near
    if light.type == "spot" and light.cutoff <= CUBE_CUTOFF:
        half_angle = np.radians(min(light.cutoff + 2.0, 89.0))
        scale = 1.0 / np.tan(half_angle)
        rotation = _basis(np.asarray(light.direction, dtype=np.float64))
        return [_face_row(rotation, position, True, scale, scale, near, far, resolution, bias, slope_bias, filter_width)]
    return [
        _face_row(_basis(np.array(axis)), position, True, 1.0, 1.0, near, far, resolution, bias, slope_bias, filter_width)
        for axis in _CUBE_AXES
    ]


@njit(cache=True, error_model="numpy", nogil=True)
def _opaque_midpoints(first, second, nearest, opaque_depth, start):
    """A face's opaque depths into the flat array: the midpoint of the two nearest
    surfaces; where a texel sees one surface alone, -(its raster triangle + 1), whose
    plane shadow_factors evaluates at the receiver's own position in the map (a receiver
    on that surface is never behind it, everything behind it is); +inf where it sees
    none. One pass; numpy's where, ravel and slice assignment took 10 ms a 1024^2 face."""
    first_flat, second_flat, nearest_flat = first.ravel(), second.ravel(), nearest.ravel()
    for k in range(first_flat.shape[0]):
        if np.isfinite(second_flat[k]):
            opaque_depth[start + k] = 0.5 * (first_flat[k] + second_flat[k])
        elif np.isfinite(first_flat[k]):
            opaque_depth[start + k] = -(nearest_flat[k] + 1.0)
        else:
            opaque_depth[start + k] = np.inf


# Two surfaces whose depths at a texel differ by less than this, relatively, are one
# (coplanar duplicates): the second nearest is the next surface beyond them. Float64
# planes of one plane triangulated apart differ by ~1e-15; no occluder is resolved this close.
COPLANAR_REL = 1e-9


def texel_planes(view_vertices, triangles, perspective: bool, scale_x: float, scale_y: float,
                 resolution: int) -> np.ndarray:
    """(T, 3): each triangle's depth plane over the face's texel coordinates (tx, ty):
    q = A + B tx + C ty, with q = 1 / depth under perspective and q = depth otherwise.

    From the triangle's own plane in the face's view space, n . X = d, in float64: along
    the ray t (sx, sy, -1) of a texel position, 1 / t = (nx sx + ny sy - nz) / d, affine
    in (sx, sy), and so in (tx, ty). Never from the raster triangles, whose planes a clip
    at a near plane close to the light makes ill-conditioned far from the cut.
    """
    a, b, c = (view_vertices[triangles[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    d = np.einsum("ij,ij->i", n, a)
    # tx -> sx = (2 tx / res - 1) / scale_x; ty -> sy = (1 - 2 ty / res) / scale_y
    ax, bx = -1.0 / scale_x, 2.0 / (resolution * scale_x)
    ay, by = 1.0 / scale_y, -2.0 / (resolution * scale_y)
    planes = np.zeros((len(triangles), 3))
    if perspective:
        ok = d != 0.0
        planes[ok, 0] = (n[ok, 0] * ax + n[ok, 1] * ay - n[ok, 2]) / d[ok]
        planes[ok, 1] = n[ok, 0] * bx / d[ok]
        planes[ok, 2] = n[ok, 1] * by / d[ok]
    else:
        # the ray (sx, sy, 0) - t (0, 0, 1): t = (nx sx + ny sy - d) / nz
        ok = n[:, 2] != 0.0
        planes[ok, 0] = (n[ok, 0] * ax + n[ok, 1] * ay - d[ok]) / n[ok, 2]
        planes[ok, 1] = n[ok, 0] * bx / n[ok, 2]
        planes[ok, 2] = n[ok, 1] * by / n[ok, 2]
    return planes


@njit(cache=True, error_model="numpy", nogil=True)
def two_nearest(screen, q, resolution, perspective, first, second, nearest_triangle):
    """The depth buffer with two depth fields: per texel the eye depths of the nearest and
    the second-nearest opaque surface (+inf where there is none), into `first` and
    `second`, and the nearest one's raster triangle into `nearest_triangle` (resolution x
    resolution each, overwritten: the caller reuses them across faces, since fresh
    buffers of this size cost their page faults on every face). Surfaces within
    COPLANAR_REL of the nearest are the nearest again, not a second.

    The depth buffer's own pixels and depth: the per-texel predicate (each row's span
    from raster.row_span for wide triangles, the same texels to the bit) and q from the
    triangle's plane (zbuffer.depth_plane, evaluated as zbuffer.plane_q is); both depths
    come from the same arithmetic, so a surface is never its own second.
    """
    first[:, :] = np.inf
    second[:, :] = np.inf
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
                    first[j, i] = z
                    nearest_triangle[j, i] = r
                elif z > nearest + tolerance and z < second[j, i]:
                    second[j, i] = z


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


def _render_face(f, vertices, triangles, never_cull, transparent, kt_of_triangle, opaque_depth, head, largest):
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
    nearest_scratch = scratch.reused("shadow nearest triangle", largest)
    first = first_scratch[: resolution * resolution].reshape(resolution, resolution)
    second = second_scratch[: resolution * resolution].reshape(resolution, resolution)
    nearest = nearest_scratch[: resolution * resolution].reshape(resolution, resolution)
    opaque_source = source[~is_transparent] if any_transparent else source
    planes = texel_planes(view_vertices, triangles[opaque_source], perspective, float(f[SCALE_X]), float(f[SCALE_Y]),
                          resolution)
    two_nearest(opaque_screen, opaque_q, resolution, perspective, first, second, nearest)
    _opaque_midpoints(first, second, nearest, opaque_depth, start)
    if not any_transparent:
        return None, planes
    return transparent_entries(
        np.ascontiguousarray(screen[is_transparent]), np.ascontiguousarray(q[is_transparent]),
        np.ascontiguousarray(kt_of_triangle[source[is_transparent]]), first_scratch[: resolution * resolution],
        start, resolution, perspective, head, 1024,
    ), planes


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
    faces, light_rows, described = [], np.zeros((len(scene.lights), 2), dtype=np.int64), []
    for index, light in enumerate(scene.lights):
        if not light.casts_shadows or not np.any(light.intensity > 0):
            continue
        settings = light.shadow or scene.shadows
        position = None if light.position is None else np.asarray(light.position, dtype=np.float64) - eye
        rows = light_faces(light, position, vertices, settings, extent)
        light_rows[index] = (len(faces), len(rows))
        faces.extend(rows)
        described.append(map_description(index, rows))
    if not faces:
        return no_shadows(len(scene.lights))
    faces = np.array(faces)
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
    opaque_depth = scratch.reused("shadow opaque depth", offset)
    # no transparent caster, no lists: an empty head array (25M texels of -1 took longer
    # to write than the four lights' maps took to render)
    head = np.full(offset if with_entries else 0, -1, dtype=np.int64)
    never_cull = np.zeros(len(soup.triangles), dtype=bool)

    def render_face(f):
        return _render_face(f, vertices, soup.triangles, never_cull, transparent, kt_of_triangle, opaque_depth, head,
                            face_texels)

    links, depths, tints, planes = [], [], [], []
    entry_count = plane_count = 0
    texels = 0
    for f, (entries, face_planes) in zip(faces, run_on_threads(threads, render_face, faces)):
        resolution = int(f[RESOLUTION])
        texels += resolution * resolution
        f[PLANES] = plane_count
        planes.append(face_planes)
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
        faces=faces, light_faces=light_rows, opaque_depth=opaque_depth, head=head,
        link=np.concatenate(links) if links else np.zeros(0, dtype=np.int64),
        depth=np.concatenate(depths) if depths else np.zeros(0),
        kt=np.concatenate(tints) if tints else np.zeros((0, 3)),
        planes=np.concatenate(planes) if planes else np.zeros((0, 3)),
        counters={
            "shadow_maps": int(len(faces)),
            "shadow_map_resolutions": sorted({int(f[RESOLUTION]) for f in faces}),
            "shadow_texels": int(texels),
            "shadow_transparent_entries": int(entry_count),
        },
        maps=described,
    )


@njit(cache=True, error_model="numpy")
def _face_for(first, count, dx, dy, dz):
    """The face of a light's maps that sees direction (dx, dy, dz) from the light."""
    if count == 1:
        return first
    # cube: the face whose axis (its -w) is the direction's major axis
    ax, ay, az = abs(dx), abs(dy), abs(dz)
    if ax >= ay and ax >= az:
        return first + (0 if dx > 0 else 1)
    if ay >= az:
        return first + (2 if dy > 0 else 3)
    return first + (4 if dz > 0 else 5)


@njit(cache=True, error_model="numpy")
def shadow_factors(count, points, normals, owner, lvec, shadowing, out):
    """out[k, i] = S_i of light i at camera-relative point k (RGB), with unit normal
    normals[k] and lvec[k, i] = (unit L toward light i, scale) from
    `illumination.light_vectors`. Looked up only where the light could contribute (the
    tests `illumination.illuminate` makes before it reads them); 1 elsewhere. Points
    with owner < 0 are skipped.

    A batch at a time, the maps' tuple unpacked once: a call that passes arrays costs
    Numba reference counting on each, and a lookup per call paid it on all eight.
    """
    faces, light_faces, opaque_depth, planes, head, link, depth, kt, lookups = shadowing
    for k in range(count):
        if owner[k] < 0:
            continue
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        for i in range(lvec.shape[1]):
            out[k, i, 0], out[k, i, 1], out[k, i, 2] = 1.0, 1.0, 1.0
            lx, ly, lz, scale = lvec[k, i, 0], lvec[k, i, 1], lvec[k, i, 2], lvec[k, i, 3]
            if scale == 0.0 or nx * lx + ny * ly + nz * lz <= 0.0:
                continue
            maps = light_faces[i, 1]
            if maps == 0:
                continue
            lookups[0] += 1
            first = light_faces[i, 0]
            # a perspective face's texel spans 2 / (scale resolution) in tan(angle) at its
            # centre: a receiver the light meets at a shallower angle (N.L below it) lies
            # within one texel of edge-on, where no depth map can place it
            if faces[first, PERSPECTIVE] > 0.0 and nx * lx + ny * ly + nz * lz < 2.0 / (
                    faces[first, SCALE_X] * faces[first, RESOLUTION]):
                lookups[1] += 1
            f = _face_for(first, maps, px - faces[first, ORIGIN], py - faces[first, ORIGIN + 1],
                          pz - faces[first, ORIGIN + 2])
            ox, oy, oz = px - faces[f, ORIGIN], py - faces[f, ORIGIN + 1], pz - faces[f, ORIGIN + 2]
            vx = faces[f, 0] * ox + faces[f, 1] * oy + faces[f, 2] * oz
            vy = faces[f, 3] * ox + faces[f, 4] * oy + faces[f, 5] * oz
            vz = faces[f, 6] * ox + faces[f, 7] * oy + faces[f, 8] * oz
            z = -vz
            perspective = faces[f, PERSPECTIVE] > 0.0
            if perspective and z <= 0.0:
                continue  # behind the light: no map covers it
            w = z if perspective else 1.0
            resolution = int(faces[f, RESOLUTION])
            tx = (faces[f, SCALE_X] * vx / w + 1.0) * 0.5 * resolution
            ty = (1.0 - faces[f, SCALE_Y] * vy / w) * 0.5 * resolution
            # bias: constant, plus the depth the surface gains across one texel at its slope
            cos_theta = max(nx * lx + ny * ly + nz * lz, 0.05)
            tan_theta = min(np.sqrt(max(1.0 - cos_theta * cos_theta, 0.0)) / cos_theta, 20.0)
            texel = 2.0 * w / (faces[f, SCALE_X] * resolution)
            opaque_limit = z - faces[f, BIAS] - faces[f, SLOPE_BIAS] * texel * tan_theta
            limit = z - faces[f, BIAS] - max(faces[f, SLOPE_BIAS], TRANSPARENT_SLOPE) * texel * tan_theta
            width = int(faces[f, FILTER])
            ci = int(np.floor(tx))
            cj = int(np.floor(ty))
            total_r = 0.0
            total_g = 0.0
            total_b = 0.0
            offset = int(faces[f, OFFSET])
            for dj in range(-(width // 2), width // 2 + 1):
                for di in range(-(width // 2), width // 2 + 1):
                    ti = min(max(ci + di, 0), resolution - 1)
                    tj = min(max(cj + dj, 0), resolution - 1)
                    texel_index = offset + tj * resolution + ti
                    opaque = opaque_depth[texel_index]
                    if opaque < 0.0:
                        # one surface alone at this texel (at a neighbour under a filter too):
                        # its plane's depth along the receiver's own direction, exact for a
                        # plane, which a receiver on that surface never lies behind
                        row = int(faces[f, PLANES]) + int(-opaque) - 1
                        qp = planes[row, 0] + planes[row, 1] * tx + planes[row, 2] * ty
                        surface = 1.0 / qp if perspective else qp
                        if z - faces[f, BIAS] > surface * (1.0 + COPLANAR_REL) and surface > 0.0:
                            continue
                    elif opaque < opaque_limit:
                        continue  # an opaque surface lies in between
                    sr, sg, sb = 1.0, 1.0, 1.0
                    e = head[texel_index] if head.shape[0] > 0 else -1
                    while e >= 0:
                        if depth[e] < limit:
                            sr *= kt[e, 0]
                            sg *= kt[e, 1]
                            sb *= kt[e, 2]
                        e = link[e]
                    total_r += sr
                    total_g += sg
                    total_b += sb
            n = width * width
            out[k, i, 0], out[k, i, 1], out[k, i, 2] = total_r / n, total_g / n, total_b / n
