"""Visible-surface agreement: our ids against a reference's, every disagreement explained.

Source: the visibility question of the seed's visible-surface chapter ("which surface
is visible at this sample?") asked of two independent answers, ours and Embree's. Two
correct answers may still differ where the question has no single answer at the
precision the two sides work at, and the comparison separates those samples from
real errors:

- edge_tie: the sample lies on (within `edge_pixels` of) a projected edge of one of the
  two candidate triangles, where the fill rule of each side decides, and top-left
  (ours) and Embree's watertight test need not decide alike;
- depth_tie: the ray through the sample hits both triangles at the same eye depth
  (coplanar or z-fighting surfaces), where the depth test has no winner;
- clip_tie: the ray meets one of the two triangles at an eye depth on the near or the
  far plane, to within what a float32 reference can resolve there, where both planes
  are inclusive and float32 cannot say on which side the surface lies;
- reference_crack: Embree missed a ray that lies inside one mesh (it misses ~0.7% of
  rays aimed exactly at vertices of tilted grids, DESIGN.md); the reference sees the
  mesh all around the sample;
- missing / unexpected / wrong_surface: real disagreements.

Conventions (DESIGN.md): pixel (i, j) is sampled at (i + 0.5, j + 0.5), row 0 at the
top, or at subsample offsets relative to the pixel's corner (scenes.sampling); surface
id = (mesh << 32) | triangle, background -1; depth is eye depth, near <= depth <= far
visible. The geometry of the ties is recomputed here in float64 from the scene, never
taken from either renderer's output, so a tie is a property of the scene and not of
what one side happened to report; the projection is the camera convention's own
(scenes/camera_rays.py), not the renderer's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from crossrender.scenes.camera_rays import projection_of, to_screen, to_view
from crossrender.scenes.sampling import GRIDS, subsample_offsets

CLASSES = ("agree", "edge_tie", "depth_tie", "clip_tie", "reference_crack", "missing", "unexpected", "wrong_surface")
AGREE, EDGE_TIE, DEPTH_TIE, CLIP_TIE, REFERENCE_CRACK, MISSING, UNEXPECTED, WRONG_SURFACE = range(len(CLASSES))
TIES = (EDGE_TIE, DEPTH_TIE, CLIP_TIE, REFERENCE_CRACK)
_UNDECIDED = 255

# Okabe-Ito colours (legible to colour-blind readers): ties in blues and green,
# real errors in warm colours, agreement a dark neutral so the errors stand out.
LEGEND: dict[str, tuple[int, int, int]] = {
    "agree": (48, 48, 48),
    "edge_tie": (86, 180, 233),
    "depth_tie": (0, 114, 178),
    "clip_tie": (170, 210, 240),
    "reference_crack": (0, 158, 115),
    "missing": (240, 228, 66),
    "unexpected": (204, 121, 167),
    "wrong_surface": (213, 94, 0),
}

_TRIANGLE_MASK = np.int64(0xFFFFFFFF)
# the 8-neighbourhood of a pixel, (row, column) steps
_NEIGHBOURS = tuple((dj, di) for dj in (-1, 0, 1) for di in (-1, 0, 1) if (dj, di) != (0, 0))


@dataclass(frozen=True)
class VisibilityTolerances:
    """Every tolerance of the visibility comparison, in one place.

    edge_pixels = 1e-3: a sample this close to a projected edge lies on it at the
    precision of the reference. Embree works in float32 on camera-relative
    coordinates, so a vertex moves by about 2^-24 of its distance from the eye; a pixel
    spans about 2 tan(fov/2) / height of that distance (1.6e-3 of it for 45 degrees and
    512 rows), so the reference's edges are uncertain by ~4e-5 pixels at 512 rows and
    ~3e-4 at 4096 rows. Measured: every zbuffer/Embree disagreement on the bundled
    scenes, at pixel centres and at 4 and 16 subsamples, lies within 2.6e-5 pixels of
    an edge. 1e-3 leaves a margin of 40 and is still far below the 1/256 pixel of 8-bit
    subpixel snapping, so no sample that a rasteriser could resolve is excused (the
    Embree tests' EDGE_PX is the same).

    depth_rel = 1e-6: two surfaces whose eye depths at the sample differ by less than
    this, relatively, cannot be ordered reliably by the reference. Embree's float32
    depth differs from the exact one on agreeing pixels by at most 4.9e-7 at the
    99.9th percentile on every bundled scene (a few float32 ulps of 6e-8, from the
    hit distance and the rounded vertices); only pixels seen at grazing angles, on
    silhouettes, reach 1e-5 (bundled maximum 9.7e-6). Surfaces the scene separates by
    more (a decal 1e-4 above a floor at depth 10, 1e-5 relative) are not excused, so a depth buffer that cannot resolve
    them (24-bit fixed depth: ~6e-6 relative at depth 10 with near 0.1) shows up as
    wrong_surface, which is what that research knob is meant to reveal.

    clip_rel = 1e-6: a surface whose eye depth at the sample lies within clip_rel * plane
    * |d| of the near or the far plane (plane its depth, |d| the length of the sample's
    ray direction scaled to one unit of eye depth: 1 on the axis, more off it) is on the
    plane at a float32 reference's precision. The references start their rays just
    before the near plane and keep a hit whose float32 depth is within 8 ulps of |p| ~
    plane |d| of it (8 x 6e-8 = 4.8e-7 of plane |d|), and the hit point itself is
    uncertain by a few ulps more: 1e-6 covers both, and is the depth tie's tolerance.

    cover_barycentric = 1e-9: how far outside a triangle (in barycentric units) the ray
    may pass and still count as hitting it for a depth tie: only rounding, since any
    sample close to an edge has already been called an edge tie.

    crack_min_neighbours = 3: a crack needs the reference to see the same mesh in every
    8-neighbour that exists, and at least this many (3 is a corner pixel's count).
    """

    edge_pixels: float = 1e-3
    depth_rel: float = 1e-6
    clip_rel: float = 1e-6
    cover_barycentric: float = 1e-9
    crack_min_neighbours: int = 3


VISIBILITY_TOLERANCES = VisibilityTolerances()


@dataclass
class VisibilityResult:
    """Per-sample classes and the summary numbers of one visibility comparison.

    With (H, W) ids every pixel is one sample; with (H, W, S) ids (a subsample
    comparison) `classes` is (H, W, S) and every count and fraction is over samples.
    """

    classes: np.ndarray  # uint8 codes into CLASSES, the shape of the ids
    counts: dict[str, int]  # every class, over every sample (background-background is "agree")
    strict_agreement: float  # covered samples whose ids agree exactly / covered
    agreement_up_to_ties: float  # same, edge_tie, depth_tie and reference_crack counting as agreeing
    covered: int  # samples where ours or the reference sees a surface
    tolerances: dict
    depth: dict | None = field(default=None)  # depth_error on agreeing samples, when both depths were given


def classify(
    scene,
    ours_ids,
    ref_ids,
    ours_depth=None,
    ref_depth=None,
    tolerances: VisibilityTolerances = VISIBILITY_TOLERANCES,
    sample_offsets=None,
) -> VisibilityResult:
    """Classify every sample where our visible surface and the reference's differ.

    `ours_ids`, `ref_ids`: (H, W) pixel-centre ids, or (H, W, S) per-subsample ids with
    `sample_offsets` (S, 2) in pixels from the pixel's corner (default: the pixel
    centre for (H, W), the scenes.sampling grid of S for (H, W, S)). The tests run in
    order edge tie, depth tie, reference crack, then missing / unexpected /
    wrong_surface; the first that holds names the sample. Depths, when given, are not
    used to decide ties (those are recomputed from the geometry) but give
    `result.depth`, the depth error where the ids agree; they have the ids' shape.

    References: Embree's robust-mode miss rate on vertices (DESIGN.md, measured);
    Moller & Trumbore, "Fast, Minimum Storage Ray/Triangle Intersection", JGT 1997.
    """
    ours = np.asarray(ours_ids)
    ref = np.asarray(ref_ids)
    if ours.shape != ref.shape:
        raise ValueError(f"ours and reference ids differ in shape: {ours.shape} vs {ref.shape}")
    if ours.ndim not in (2, 3):
        raise ValueError(f"ids must be (H, W) or (H, W, S), got shape {ours.shape}")
    if (ours < -1).any() or (ref < -1).any():
        raise ValueError("ids below -1: background is -1, surfaces are (mesh << 32) | triangle")
    camera = scene.camera
    if ours.shape[:2] != (camera.height, camera.width):
        raise ValueError(f"ids are {ours.shape[:2]} but the scene's camera is {(camera.height, camera.width)} (H, W)")
    offsets = _offsets(ours.shape, sample_offsets)
    ours3 = ours.astype(np.int64, copy=False).reshape(camera.height, camera.width, -1)
    ref3 = ref.astype(np.int64, copy=False).reshape(ours3.shape)

    classes = np.zeros(ours3.shape, dtype=np.uint8)
    differ = ours3 != ref3
    jj, ii, ss = np.nonzero(differ)
    if len(jj):
        mine, theirs = ours3[jj, ii, ss], ref3[jj, ii, ss]
        points = np.stack([ii + offsets[ss, 0], jj + offsets[ss, 1]], axis=1)
        classes[jj, ii, ss] = _classify_differences(scene, tolerances, mine, theirs, points, jj, ii, ss, ref3)

    classes = classes.reshape(ours.shape)
    counts_array = np.bincount(classes.ravel(), minlength=len(CLASSES))
    counts = {name: int(counts_array[k]) for k, name in enumerate(CLASSES)}
    covered_mask = (ours != -1) | (ref != -1)
    covered = int(covered_mask.sum())
    if covered:
        # background-background samples are "agree" but not covered: counted out here
        exact = int((covered_mask & (classes == AGREE)).sum())
        tied = sum(counts[CLASSES[k]] for k in TIES)
        strict, up_to_ties = exact / covered, (exact + tied) / covered
    else:
        strict = up_to_ties = 1.0
    depth = None
    if ours_depth is not None and ref_depth is not None:
        depth = depth_error(ours_depth, ref_depth, classes == AGREE)
    return VisibilityResult(
        classes=classes, counts=counts, strict_agreement=strict, agreement_up_to_ties=up_to_ties,
        covered=covered, tolerances=asdict(tolerances), depth=depth,
    )


def _offsets(shape, sample_offsets) -> np.ndarray:
    samples = 1 if len(shape) == 2 else shape[2]
    if sample_offsets is None:
        if len(shape) == 2:
            return np.array([[0.5, 0.5]])
        if samples not in GRIDS:
            raise ValueError(f"{samples} subsamples per pixel is no scenes.sampling grid: pass sample_offsets")
        return subsample_offsets(samples)
    offsets = np.asarray(sample_offsets, dtype=np.float64)
    if offsets.shape != (samples, 2) or not np.all(np.isfinite(offsets)):
        raise ValueError(f"sample_offsets must be ({samples}, 2) finite pixel offsets for ids of shape {shape}")
    return offsets


def _classify_differences(scene, tol, mine, theirs, points, jj, ii, ss, ref3) -> np.ndarray:
    """Codes for the differing samples, vectorised over them."""
    n = len(mine)
    code = np.full(n, _UNDECIDED, dtype=np.uint8)
    view = projection_of(scene.camera)
    surfaces, triangles = _triangles(scene, view, np.concatenate([mine[mine >= 0], theirs[theirs >= 0]]))
    slot_mine = np.where(mine >= 0, np.searchsorted(surfaces, mine), -1)
    slot_theirs = np.where(theirs >= 0, np.searchsorted(surfaces, theirs), -1)

    polygons, counts = _clip_slab(triangles, view.near, view.far)
    with np.errstate(divide="ignore", invalid="ignore"):
        screen = to_screen(view, polygons)[..., :2]
    distance = np.full(n, np.inf)
    for slot in (slot_mine, slot_theirs):
        has = slot >= 0
        distance[has] = np.minimum(distance[has], _edge_distance(points[has], screen[slot[has]], counts[slot[has]]))
    code[distance <= tol.edge_pixels] = EDGE_TIE

    both = (code == _UNDECIDED) & (slot_mine >= 0) & (slot_theirs >= 0)
    if both.any():
        origin, direction = _rays(view, points[both])
        t_mine = _hit_depth(origin, direction, triangles[slot_mine[both]], tol.cover_barycentric)
        t_theirs = _hit_depth(origin, direction, triangles[slot_theirs[both]], tol.cover_barycentric)
        with np.errstate(invalid="ignore"):
            tie = np.abs(t_mine - t_theirs) <= tol.depth_rel * np.maximum(np.abs(t_mine), np.abs(t_theirs))
        code[np.flatnonzero(both)[tie]] = DEPTH_TIE

    code[_on_a_clip_plane(view, tol, points, triangles, slot_mine, slot_theirs, code)] = CLIP_TIE

    crack_candidates = np.flatnonzero((code == _UNDECIDED) & (theirs == -1) & (mine >= 0))
    if len(crack_candidates):
        rows = crack_candidates
        crack = _surrounded(ref3, jj[rows], ii[rows], ss[rows], mine[rows] >> 32, tol.crack_min_neighbours)
        code[rows[crack]] = REFERENCE_CRACK

    rest = code == _UNDECIDED
    code[rest & (mine == -1)] = MISSING
    code[rest & (theirs == -1)] = UNEXPECTED
    code[rest & (mine >= 0) & (theirs >= 0)] = WRONG_SURFACE
    return code


def _on_a_clip_plane(view, tol, points, triangles, slot_mine, slot_theirs, code) -> np.ndarray:
    """The undecided samples where the ray meets one of the two triangles on the near or
    the far plane, to within tol.clip_rel * plane * |d| (VisibilityTolerances)."""
    tied = np.zeros(len(points), dtype=bool)
    for slot in (slot_mine, slot_theirs):
        rows = np.flatnonzero((code == _UNDECIDED) & (slot >= 0))
        if not len(rows):
            continue
        origin, direction = _rays(view, points[rows])
        depth = _hit_depth(origin, direction, triangles[slot[rows]], tol.cover_barycentric)
        reach = np.linalg.norm(direction, axis=1) * tol.clip_rel
        with np.errstate(invalid="ignore"):
            on_plane = (np.abs(depth - view.near) <= reach * view.near) | (np.abs(depth - view.far) <= reach * view.far)
        tied[rows[on_plane]] = True
    return tied


def _triangles(scene, view, ids) -> tuple[np.ndarray, np.ndarray]:
    """The distinct surface ids among `ids`, sorted, and their view-space triangles (N, 3, 3)."""
    surfaces = np.unique(ids)
    mesh_of = surfaces >> 32
    triangle_of = surfaces & _TRIANGLE_MASK
    out = np.zeros((len(surfaces), 3, 3))
    for mesh_index in np.unique(mesh_of):
        rows = np.flatnonzero(mesh_of == mesh_index)
        if not 0 <= mesh_index < len(scene.meshes):
            raise ValueError(
                f"surface id {int(surfaces[rows[0]])} names mesh {int(mesh_index)}; the scene has {len(scene.meshes)}"
            )
        mesh = scene.meshes[int(mesh_index)]
        local = triangle_of[rows]
        if local.max() >= len(mesh.triangles):
            raise ValueError(
                f"surface id names triangle {int(local.max())} of mesh {mesh.name!r}, which has {len(mesh.triangles)}"
            )
        out[rows] = to_view(view, mesh.vertices[mesh.triangles[local]])
    return surfaces, out


def _clip_slab(triangles, near, far) -> tuple[np.ndarray, np.ndarray]:
    """Sutherland-Hodgman clipping of view-space triangles to near <= eye depth <= far.

    Returns polygons (N, 5, 3) and their vertex counts. What lies in front of the near
    plane is never drawn by either side, and projecting it would wrap it around the
    eye; the cut along a plane is itself an edge where the two sides may decide
    differently, so it is kept as one.
    """
    polygons = np.zeros((len(triangles), 5, 3))
    polygons[:, :3] = triangles
    counts = np.full(len(triangles), 3)
    for sign, depth in ((1.0, near), (-1.0, far)):
        polygons, counts = _clip_plane(polygons, counts, sign, depth)
    # unused slots get a point on the near plane, so projecting them stays finite
    unused = np.arange(polygons.shape[1])[None, :] >= counts[:, None]
    polygons[unused] = (0.0, 0.0, -near)
    return polygons, counts


def _clip_plane(polygons, counts, sign, depth) -> tuple[np.ndarray, np.ndarray]:
    n, slots, _ = polygons.shape
    out = np.zeros_like(polygons)
    written = np.zeros(n, dtype=np.int64)
    rows = np.arange(n)
    for k in range(slots):
        valid = k < counts
        a = polygons[:, k]
        b = polygons[rows, np.where(k + 1 < counts, k + 1, 0)]
        da = sign * (-a[:, 2] - depth)
        db = sign * (-b[:, 2] - depth)
        keep = valid & (da >= 0.0)
        out[rows[keep], written[keep]] = a[keep]
        written += keep
        cross = valid & ((da >= 0.0) != (db >= 0.0))
        if cross.any():
            t = (da[cross] / (da[cross] - db[cross]))[:, None]
            point = a[cross] + t * (b[cross] - a[cross])
            point[:, 2] = -depth  # on the plane exactly, whatever the rounding of t
            out[rows[cross], written[cross]] = point
            written += cross
    return out, written


def _edge_distance(points, polygons, counts) -> np.ndarray:
    """Pixel distance from each point (N, 2) to the nearest edge of its polygon (N, K, 2)."""
    best = np.full(len(points), np.inf)
    rows = np.arange(len(points))
    for k in range(polygons.shape[1]):
        valid = k < counts
        a = polygons[:, k]
        b = polygons[rows, np.where(k + 1 < counts, k + 1, 0)]
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        t = np.einsum("ij,ij->i", points - a, ab) / np.where(length2 > 0.0, length2, 1.0)
        nearest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
        d = np.hypot(points[:, 0] - nearest[:, 0], points[:, 1] - nearest[:, 1])
        best = np.where(valid, np.minimum(best, d), best)
    return best


def _rays(view, points) -> tuple[np.ndarray, np.ndarray]:
    """View-space rays through screen points (N, 2), scaled so that t is eye depth."""
    x_ndc = points[:, 0] / view.width * 2.0 - 1.0
    y_ndc = 1.0 - points[:, 1] / view.height * 2.0
    if view.perspective:
        direction = np.stack([x_ndc / view.sx, y_ndc / view.sy, -np.ones_like(x_ndc)], axis=1)
        origin = np.zeros_like(direction)
    else:
        origin = np.stack([x_ndc / view.sx, y_ndc / view.sy, np.zeros_like(x_ndc)], axis=1)
        direction = np.zeros_like(origin)
        direction[:, 2] = -1.0
    return origin, direction


def _hit_depth(origin, direction, triangles, eps) -> np.ndarray:
    """Eye depth at which each ray meets its triangle (Moller-Trumbore, float64), NaN on a miss."""
    v0, v1, v2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(p, axis=1)
    # edge-on triangles (det ~ 0) cover no area: a ray cannot meet them in a point
    ok = np.abs(det) > 1e-12 * scale
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    s = origin - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = np.einsum("ij,ij->i", direction, q) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    inside = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1.0 + eps) & (t > 0.0)
    return np.where(inside, t, np.nan)


def _surrounded(ref3, jj, ii, ss, mesh, minimum) -> np.ndarray:
    """Whether the reference sees `mesh` at every existing 8-neighbour (same subsample), and
    at least `minimum` of them exist."""
    height, width, _ = ref3.shape
    ok = np.ones(len(jj), dtype=bool)
    existing = np.zeros(len(jj), dtype=np.int64)
    for dj, di in _NEIGHBOURS:
        nj, ni = jj + dj, ii + di
        inside = (nj >= 0) & (nj < height) & (ni >= 0) & (ni < width)
        neighbour = ref3[np.clip(nj, 0, height - 1), np.clip(ni, 0, width - 1), ss]
        ok &= ~inside | ((neighbour >= 0) & ((neighbour >> 32) == mesh))
        existing += inside
    return ok & (existing >= minimum)


def class_image(result: VisibilityResult) -> np.ndarray:
    """(H, W, 3) uint8: each pixel in its class's LEGEND colour.

    For a subsample comparison a pixel shows its worst subsample: the codes are in the
    order of the tests, ties before errors, so the largest code is the most telling.
    """
    classes = result.classes
    if classes.ndim == 3:
        classes = classes.max(axis=2)
    palette = np.array([LEGEND[name] for name in CLASSES], dtype=np.uint8)
    return palette[classes]


def depth_error(ours_depth, ref_depth, mask) -> dict:
    """Relative eye-depth error |ours - ref| / ref where `mask` holds and both depths are finite.

    `mask` is typically `result.classes == 0` (agreeing samples); background there has
    +inf depth on both sides and is skipped. Returns max, p50, p99, p999 (None when
    no sample qualifies) and count.
    """
    ours = np.asarray(ours_depth, dtype=np.float64)
    ref = np.asarray(ref_depth, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if ours.shape != ref.shape or mask.shape != ours.shape:
        raise ValueError(f"depth_error: shapes differ: ours {ours.shape}, ref {ref.shape}, mask {mask.shape}")
    use = mask & np.isfinite(ours) & np.isfinite(ref) & (ref > 0.0)
    count = int(use.sum())
    if count == 0:
        return {"max": None, "p50": None, "p99": None, "p999": None, "count": 0}
    error = np.abs(ours[use] - ref[use]) / ref[use]
    p50, p99, p999 = np.percentile(error, [50.0, 99.0, 99.9])
    return {"max": float(error.max()), "p50": float(p50), "p99": float(p99), "p999": float(p999), "count": count}
