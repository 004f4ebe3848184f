"""Shadow factors compared per pixel and light, every disagreement classified before it is judged.

DESIGN.md's S_i (the product of kt of the surfaces strictly between a point and light
i) against the method's own: at each pixel a method reports, and for each light that
lights it there, ours is the light's term with shadows over the same term without
(`renderer.render(..., terms=True)`, both), and the exact one is Embree's shadow rays
from the same surface point (`references.embree.shadow_factor`, by
scenes/shadow_rays.py's rule, which Mitsuba's shadow rays follow too). A (pixel, light)
pair disagrees where the two differ by more than one half. Each disagreement gets the
first of these classes that holds, from the geometry alone and the method's own
account of what its maps resolve (`Frame.source["shadow_maps"]`: one texel's angle, or
its size):

- terminator: the light lies within the float32 uncertainty of the receiver's plane
  (its height above the plane, d N_g . L, no more than scenes/shadow_rays.py's
  plane_slack of the point, or for a directional light N_g . L no more than SHADOW_ULPS
  float32 ulps), or the light meets the receiver's geometric plane from its back while
  the shading normal faces it (the terminator of a smooth mesh): no float32 geometry
  decides which side of the plane the light is on;
- coplanar_occluder: an occluder lies within one texel footprint w (the texel's angle
  times the distance to the light, or its size) of the receiver's plane: the exact
  rays with occluders up to w above the plane passed over decide the other way;
- texel_boundary: the receiver lies within one texel footprint of a shadow boundary:
  the exact factor at a point w away along either direction of the receiver's plane
  differs from the one at the point;
- unexplained: none of these.

Only the unexplained share of the lit pairs is judged (`shadow_unexplained_fraction`);
the misclassified share of the lit pairs (`shadow_misclassified_fraction`) and every
class's count are reported. The pixels where every light's factor equals the exact one
(within SAME) are returned as a map, so that the radiance there can be held to the
strict tolerance: the factors alone would pass a method that gets the lighting wrong.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.shadow_rays import FLOAT32_ULP, SHADOW_ULPS, plane_slack

CLASSES = ("terminator", "coplanar_occluder", "texel_boundary", "unexplained")
DISAGREE = 0.5
# factors are ratios of float32 terms: a few ulps apart where they agree
SAME = 1e-5


def geometric_normals(scene, ids) -> np.ndarray:
    """Unit geometric normals (H, W, 3) of the triangles `ids` names (0 for background)."""
    out = np.zeros(ids.shape + (3,))
    hit = ids >= 0
    mesh_of = np.where(hit, ids >> 32, -1)
    for index, mesh in enumerate(scene.meshes):
        rows = mesh_of == index
        if not rows.any():
            continue
        corners = mesh.vertices[mesh.triangles[ids[rows] & 0xFFFFFFFF]]
        normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        out[rows] = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    return out


def _light_term(terms, k) -> np.ndarray:
    return sum(np.asarray(terms[f"light{k}.{part}"], dtype=np.float64) for part in ("diffuse", "specular")).mean(axis=2)


def _plane_axes(normals) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning each receiver's plane."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    first = np.cross(normals, helper)
    first /= np.maximum(np.linalg.norm(first, axis=1, keepdims=True), 1e-300)
    return first, np.cross(normals, first)


def classify_shadows(scene, frame, shadowed_terms: dict, unshadowed_terms: dict, maps: list | None = None) -> dict:
    """The shadow comparison of `frame` (a method's pixel-centre Frame): per light and in
    all, the lit pairs, the disagreements by class, and the two fractions; "exact_pixels",
    the (H, W) map of covered pixels whose every factor is the exact one."""
    from crossrender.references import embree
    from crossrender.scenes.camera_rays import surface_points

    hit = frame.ids >= 0
    points = surface_points(scene.camera, frame.depth)
    geometric = geometric_normals(scene, frame.ids)
    shading = np.asarray(frame.normal, dtype=np.float64)
    # the geometric normal on the side the shading normal is on (the viewer's, after the flip)
    side = np.where(np.einsum("ijk,ijk->ij", geometric, shading) < 0.0, -1.0, 1.0)
    geometric = geometric * side[..., None]
    maps = {m["light"]: m for m in (maps if maps is not None else frame.source.get("shadow_maps", []))}
    tracer = embree.EmbreeScene(scene, scene.camera.eye)
    # a method that treats every surface as opaque is compared with opaque surfaces
    transparency = "transparency" in frame.effects.get("simulated", ())
    counts = dict.fromkeys(CLASSES, 0)
    per_light, lit_total = [], 0
    exact_pixels = hit.copy()
    for k, light in enumerate(scene.lights):
        if k not in maps or not light.casts_shadows:
            continue
        unshadowed = _light_term(unshadowed_terms, k)
        peak = float(unshadowed.max()) if unshadowed.size else 0.0
        lit = hit & (unshadowed > 1e-9 * max(peak, 1e-30))
        if not lit.any():
            continue
        p, n_g, n_s = points[lit], geometric[lit], shading[lit]
        ours = _light_term(shadowed_terms, k)[lit] / unshadowed[lit]
        exact = embree.shadow_factor(scene, p, light, normals=n_g, embree=tracer,
                                     transparency=transparency).mean(axis=1)
        wrong = np.flatnonzero(np.abs(ours - exact) > DISAGREE)
        rows, columns = np.nonzero(lit)
        differ = np.abs(ours - exact) > SAME
        exact_pixels[rows[differ], columns[differ]] = False
        found = dict.fromkeys(CLASSES, 0)
        if len(wrong):
            found = _classes(scene, light, maps[k], tracer, p[wrong], n_g[wrong], n_s[wrong], exact[wrong],
                             transparency)
        for name in CLASSES:
            counts[name] += found[name]
        lit_total += int(lit.sum())
        per_light.append({"light": k, "lit_pairs": int(lit.sum()), "misclassified": int(len(wrong)), **found})
    if not lit_total:
        return {"lit_pairs": 0, "counts": counts, "per_light": per_light, "misclassified_fraction": None,
                "unexplained_fraction": None, "exact_pixels": exact_pixels}
    misclassified = sum(counts.values())
    return {"lit_pairs": lit_total, "counts": counts, "per_light": per_light,
            "misclassified_fraction": misclassified / lit_total,
            "unexplained_fraction": counts["unexplained"] / lit_total,
            "exact": "Embree's shadow rays at the method's own surface points (scenes/shadow_rays.py's rule)",
            "exact_pixels": exact_pixels}


def _classes(scene, light, described, tracer, points, normals, shading, exact, transparency) -> dict:
    """The class counts of the disagreeing pairs (module docstring)."""
    from crossrender.references import embree

    if light.type == "directional":
        to_light = np.broadcast_to(-np.asarray(light.direction, dtype=np.float64), points.shape)
        to_light = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        distance = None
    else:
        segment = np.asarray(light.position, dtype=np.float64) - points
        distance = np.linalg.norm(segment, axis=1)
        to_light = segment / np.maximum(distance, 1e-300)[:, None]
    angle = described.get("texel_angle")
    if angle is not None and distance is not None:
        footprint = angle * distance
    else:
        footprint = np.full(len(points), described.get("texel_size") or 0.0)
    cos_geometric = np.einsum("ij,ij->i", normals, to_light)
    cos_shading = np.einsum("ij,ij->i", shading, to_light)
    if distance is None:
        undecidable = cos_geometric <= SHADOW_ULPS * FLOAT32_ULP
    else:
        undecidable = distance * cos_geometric <= plane_slack(points - scene.camera.eye)
    code = np.full(len(points), len(CLASSES) - 1)
    undecided = np.ones(len(points), dtype=bool)
    terminator = undecidable | ((cos_geometric <= 0.0) & (cos_shading > 0.0))
    code[terminator] = 0
    undecided &= ~terminator

    def factor(at, rows, **kwargs):
        return embree.shadow_factor(scene, at, light, normals=normals[rows], embree=tracer,
                                    transparency=transparency, **kwargs).mean(axis=1)

    rows = np.flatnonzero(undecided)
    if len(rows):
        widened = factor(points[rows], rows, min_height=footprint[rows])
        coplanar = np.abs(widened - exact[rows]) > DISAGREE
        code[rows[coplanar]] = 1
        undecided[rows[coplanar]] = False
    rows = np.flatnonzero(undecided)
    if len(rows):
        first, second = _plane_axes(normals[rows])
        boundary = np.zeros(len(rows), dtype=bool)
        for direction in (first, -first, second, -second):
            moved = factor(points[rows] + direction * footprint[rows, None], rows)
            boundary |= np.abs(moved - exact[rows]) > DISAGREE
        code[rows[boundary]] = 2
    return {name: int(np.count_nonzero(code == k)) for k, name in enumerate(CLASSES)}
