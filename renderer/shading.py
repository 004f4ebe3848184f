"""Surface rendering: flat, faceted, Gouraud and Phong shading of the visible surfaces.

Source: the seed's "Surface Rendering" (applying the illumination model to the projected
surface positions); H. Gouraud, "Continuous Shading of Curved Surfaces", IEEE Trans.
Computers 1971 (intensities at the vertices, interpolated); Bui Tuong Phong,
"Illumination for Computer Generated Pictures", CACM 1975 (normals interpolated,
the model evaluated per pixel). The four modes (SCENE_FORMAT.md, `render.shading`):

- flat: one evaluation per *polygon* (not per triangle), at its area centroid with the
  face normal: a constant colour per polygon;
- faceted: the face normal, the model evaluated at every pixel's surface point;
- gouraud: the model at the vertices, the intensities interpolated;
- phong: the vertex normals interpolated and renormalised, the model per pixel
  (= faceted on meshes without vertex normals).

Interpolation is perspective-correct everywhere: the screen-space barycentrics of the
raster triangle are weighted by 1/z_eye, then mapped through the clipping weights to
barycentrics of the source triangle.

Back faces (DESIGN.md): a triangle seen from its back with a two-sided material is
shaded with Ng and N flipped toward the viewer; with a one-sided material it is black
but still occludes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .illumination import TWO_SIDED, illuminate_batch, light_vectors
from .shadow_lookup import shadow_factors

FLAT, FACETED, GOURAUD, PHONG = 0, 1, 2, 3
CHANNEL_BATCH = 1024  # triangles (Gouraud) or polygons (flat) lit per batch
SHADING_MODES = {"flat": FLAT, "faceted": FACETED, "gouraud": GOURAUD, "phong": PHONG}


@njit(cache=True, error_model="numpy")
def interpolation_planes(screen, q, perspective, planes):
    """Per raster triangle, three planes P_k(x, y) = A x + B y + C, one per vertex, into
    `planes` (R, 3, 3), whatever it held.

    Screen-space barycentric lambda_k is affine in (x, y); under perspective the plane
    holds lambda_k / z_k, whose normalised values are the perspective-correct
    barycentrics. Rows (A, B, C) in the raster triangle's own vertex order; zero for a
    triangle of no area.
    """
    for r in range(screen.shape[0]):
        planes[r] = 0.0
        x0, y0 = screen[r, 0, 0], screen[r, 0, 1]
        x1, y1 = screen[r, 1, 0], screen[r, 1, 1]
        x2, y2 = screen[r, 2, 0], screen[r, 2, 1]
        area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area2 == 0.0:
            continue  # covers no pixel, never a winner
        for k in range(3):
            # lambda_k is the edge function of the opposite edge (a -> b), over area2
            ax, ay = screen[r, (k + 1) % 3, 0], screen[r, (k + 1) % 3, 1]
            bx, by = screen[r, (k + 2) % 3, 0], screen[r, (k + 2) % 3, 1]
            scale = (q[r, k] if perspective else 1.0) / area2
            planes[r, k, 0] = -(by - ay) * scale
            planes[r, k, 1] = (bx - ax) * scale
            planes[r, k, 2] = ((by - ay) * ax - (bx - ax) * ay) * scale


@njit(cache=True, error_model="numpy")
def light_points(count, points, normals, owner, material, perspective, ortho_v, materials, ambient, lights, shadowing,
                 flags, views, lvec, shadow, out, terms):
    """The illumination model at `count` points: V toward the viewer, the light vectors,
    the shadow factors (with shadows on), then the model (illumination.py) into out
    (n, 3) and terms (n, T, 3). Point k has material material[owner[k]]; points with
    owner < 0 are skipped, their out and terms left as they are. views (n, 3), lvec
    (n, L, 4), shadow (n, L, 3): scratch."""
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows = flags
    if do_shadows:
        light_vectors(count, points, owner, lights, do_attenuation, do_spot, lvec)
        shadow_factors(count, points, normals, owner, lvec, shadowing, shadow)
    illuminate_batch(count, points, normals, owner, material, perspective, ortho_v, views, lvec, shadow, materials,
                     ambient, lights, do_diffuse, do_specular, specular_model, do_attenuation, do_spot, do_shadows,
                     out, terms)


@njit(cache=True, error_model="numpy")
def sample_buffers(capacity, n_lights, n_terms):
    """Room to shade `capacity` samples at once (`shade_samples`): the outputs (radiance,
    normal as used, eye depth, source triangle, terms), then scratch (barycentrics,
    position, V, light vectors, shadow factors, the triangle whose material lights each
    sample or -1)."""
    return (
        np.empty((capacity, 3)), np.empty((capacity, 3)), np.empty(capacity), np.empty(capacity, dtype=np.int64),
        np.zeros((capacity, n_terms, 3)),
        np.empty((capacity, 3)), np.empty((capacity, 3)), np.empty((capacity, 3)), np.empty((capacity, n_lights, 4)),
        np.ones((capacity, n_lights, 3)), np.empty(capacity, dtype=np.int64),
    )


@njit(cache=True, error_model="numpy")
def surface_samples(surfaces, buffers, count, raster, sx, sy):
    """The surface of raster triangle raster[k] under screen point (sx[k], sy[k]), for
    k < count, into `buffers` (sample_buffers): source barycentrics, camera-relative
    position, the normal as used (after the two-sided flip), eye depth, source triangle.

    `surfaces` is the records.SurfaceData `stages.surface_data` builds.
    """
    (planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode,
     vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back,
     triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags) = surfaces
    _, normal_out, depth_out, source_out, _, bary, position, _, _, _, _ = buffers
    # Unsigned indices: Numba fixes up a negative signed index at every gather, a compare
    # and an add each, where these are known to be in range (raster triangles are the
    # geometry stage's, vertices the loader's checked ones; docs/decisions/code-history.md).
    for k in range(count):
        r = np.uint64(raster[k])
        px, py = sx[k], sy[k]
        la = planes[r, 0, 0] * px + planes[r, 0, 1] * py + planes[r, 0, 2]
        lb = planes[r, 1, 0] * px + planes[r, 1, 1] * py + planes[r, 1, 2]
        lc = planes[r, 2, 0] * px + planes[r, 2, 1] * py + planes[r, 2, 2]
        if perspective:
            inv = 1.0 / (la + lb + lc)
            la *= inv
            lb *= inv
            lc *= inv
        slot = clip_slot[r]
        if slot < 0:
            b0, b1, b2 = la, lb, lc
        else:  # barycentrics of the clipped polygon's vertices -> of the source triangle
            b0 = la * clip_weights[slot, 0, 0] + lb * clip_weights[slot, 1, 0] + lc * clip_weights[slot, 2, 0]
            b1 = la * clip_weights[slot, 0, 1] + lb * clip_weights[slot, 1, 1] + lc * clip_weights[slot, 2, 1]
            b2 = la * clip_weights[slot, 0, 2] + lb * clip_weights[slot, 1, 2] + lc * clip_weights[slot, 2, 2]
        t = raster_source[r]
        tu = np.uint64(t)
        v0, v1, v2 = np.uint64(triangles[tu, 0]), np.uint64(triangles[tu, 1]), np.uint64(triangles[tu, 2])
        bary[k, 0], bary[k, 1], bary[k, 2] = b0, b1, b2
        position[k, 0] = b0 * vertices[v0, 0] + b1 * vertices[v1, 0] + b2 * vertices[v2, 0]
        position[k, 1] = b0 * vertices[v0, 1] + b1 * vertices[v1, 1] + b2 * vertices[v2, 1]
        position[k, 2] = b0 * vertices[v0, 2] + b1 * vertices[v1, 2] + b2 * vertices[v2, 2]
        depth_out[k] = b0 * vertex_depth[v0] + b1 * vertex_depth[v1] + b2 * vertex_depth[v2]
        sign = -1.0 if back[tu] else 1.0
        if (mode == PHONG or mode == GOURAUD) and has_vertex_normals[tu]:
            nx = b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0]
            ny = b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1]
            nz = b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2]
            length = np.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0.0:
                inverse = 1.0 / length
                nx, ny, nz = nx * inverse, ny * inverse, nz * inverse
            else:
                nx, ny, nz = face_normal[tu, 0], face_normal[tu, 1], face_normal[tu, 2]
        else:
            nx, ny, nz = face_normal[tu, 0], face_normal[tu, 1], face_normal[tu, 2]
        normal_out[k, 0], normal_out[k, 1], normal_out[k, 2] = sign * nx, sign * ny, sign * nz
        source_out[k] = t


@njit(cache=True, error_model="numpy")
def shade_samples(surfaces, buffers, count, raster, sx, sy):
    """Shade raster triangle raster[k] at screen point (sx[k], sy[k]), for k < count:
    `surface_samples`, then the radiance (and terms, when the buffers have room for them)
    by the shading mode.

    Every visible-surface method shades through this one function, a batch at a time (a
    row of pixels, a row's fragments), so where two methods pick the same surface at the
    same point their radiance is identical to the bit.
    """
    surface_samples(surfaces, buffers, count, raster, sx, sy)
    (planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode,
     vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back,
     triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags) = surfaces
    rgb, normal, _, source, terms, bary, position, views, lvec, shadow, owner = buffers
    with_terms = terms.shape[1] > 0
    black = 0
    for k in range(count):
        t = source[k]
        owner[k] = t
        if back[t] and materials[material[t], TWO_SIDED] == 0.0:
            owner[k] = -1  # a one-sided surface seen from behind: black, but it occludes
            black += 1
    if mode == FLAT:
        for k in range(count):
            p = triangle_polygon[source[k]]
            rgb[k, 0], rgb[k, 1], rgb[k, 2] = polygon_ch[p, 0, 0], polygon_ch[p, 0, 1], polygon_ch[p, 0, 2]
            if with_terms:
                terms[k, :, :] = polygon_ch[p, 1:, :]
    elif mode == GOURAUD:
        for k in range(count):
            t = source[k]
            b0, b1, b2 = bary[k, 0], bary[k, 1], bary[k, 2]
            for c in range(3):
                rgb[k, c] = b0 * vertex_ch[t, 0, 0, c] + b1 * vertex_ch[t, 1, 0, c] + b2 * vertex_ch[t, 2, 0, c]
            if with_terms:
                for q in range(terms.shape[1]):
                    for c in range(3):
                        terms[k, q, c] = b0 * vertex_ch[t, 0, 1 + q, c] + b1 * vertex_ch[t, 1, 1 + q, c] + b2 * vertex_ch[t, 2, 1 + q, c]
    else:
        light_points(count, position, normal, owner, material, perspective, ortho_v, materials, ambient, lights,
                     shadowing, flags, views, lvec, shadow, rgb, terms)
    for k in range(count if black else 0):
        if owner[k] < 0:
            rgb[k, 0], rgb[k, 1], rgb[k, 2] = 0.0, 0.0, 0.0
            if with_terms:
                terms[k, :, :] = 0.0


@njit(cache=True, error_model="numpy")
def vertex_channels(
    visible, vertices, triangles, face_normal, normals, has_vertex_normals, material, back,
    perspective, ortho_v,
    materials, ambient, lights, shadowing, flags,
    channels,  # out (T, 3, C, 3): total, then (if C > 1) the terms
):
    """Gouraud: the illumination model at the three vertices of every visible triangle,
    CHANNEL_BATCH triangles at a time (the scratch stays small on million-triangle meshes)."""
    n_terms = channels.shape[2] - 1
    rgb, point_normals, _, _, terms, _, points, views, lvec, shadow, owner = sample_buffers(
        3 * CHANNEL_BATCH, lights.shape[0], n_terms)
    for first in range(0, triangles.shape[0], CHANNEL_BATCH):
        last = min(first + CHANNEL_BATCH, triangles.shape[0])
        for t in range(first, last):
            lit = visible[t] and not (back[t] and materials[material[t], TWO_SIDED] == 0.0)
            sign = -1.0 if back[t] else 1.0
            for corner in range(3):
                k, vertex = 3 * (t - first) + corner, triangles[t, corner]
                owner[k] = t if lit else -1  # -1: not visible, or black
                if not lit:
                    continue
                for c in range(3):
                    points[k, c] = vertices[vertex, c]
                    point_normals[k, c] = sign * (normals[vertex, c] if has_vertex_normals[t] else face_normal[t, c])
        count = 3 * (last - first)
        light_points(count, points, point_normals, owner, material, perspective, ortho_v, materials, ambient, lights,
                     shadowing, flags, views, lvec, shadow, rgb, terms)
        for k in range(count):  # black and hidden triangles keep the zeros channels starts with
            if owner[k] < 0:
                continue
            t, corner = first + k // 3, k % 3
            channels[t, corner, 0, :] = rgb[k]
            if n_terms > 0:
                channels[t, corner, 1:, :] = terms[k]


@njit(cache=True, error_model="numpy")
def polygon_channels(
    visible, centroid, normal, material, back, perspective, ortho_v,
    materials, ambient, lights, shadowing, flags,
    channels,  # out (P, C, 3)
):
    """Flat: the illumination model once per visible polygon, at its centroid,
    CHANNEL_BATCH polygons at a time."""
    n_terms = channels.shape[1] - 1
    batch = CHANNEL_BATCH
    rgb, signed, _, _, terms, _, points, views, lvec, shadow, owner = sample_buffers(batch, lights.shape[0], n_terms)
    for first in range(0, centroid.shape[0], batch):
        count = min(batch, centroid.shape[0] - first)
        for k in range(count):
            p = first + k
            lit = visible[p] and not (back[p] and materials[material[p], TWO_SIDED] == 0.0)
            owner[k] = p if lit else -1  # -1: not visible, or black
            sign = -1.0 if back[p] else 1.0
            for c in range(3):
                points[k, c] = centroid[p, c]
                signed[k, c] = sign * normal[p, c]
        light_points(count, points, signed, owner, material, perspective, ortho_v, materials, ambient, lights,
                     shadowing, flags, views, lvec, shadow, rgb, terms)
        for k in range(count):  # black and hidden polygons keep the zeros channels starts with
            if owner[k] < 0:
                continue
            channels[first + k, 0, :] = rgb[k]
            if n_terms > 0:
                channels[first + k, 1:, :] = terms[k]


@njit(cache=True, error_model="numpy", nogil=True)
def shade_rows(winner, surfaces, surface_id, background, radiance, depth, normal_image, ids, alpha, terms_image,
               first, step):
    """`shade_pixels` over rows first, first + step, ...; returns the pixels shaded.
    It lets go of Python's lock, so threads can shade rows of one frame at once
    (pipeline.shade_on_threads)."""
    height, width = winner.shape
    n_terms = terms_image.shape[0]
    buffers = sample_buffers(width, surfaces.lights.shape[0], n_terms)
    rgb, normal, sample_depth, source, terms = buffers[0], buffers[1], buffers[2], buffers[3], buffers[4]
    raster = np.empty(width, dtype=np.int64)
    sx = np.empty(width)
    sy = np.empty(width)
    column = np.empty(width, dtype=np.int64)
    shaded = 0
    for j in range(first, height, step):
        count = np.int64(0)  # not the literal 0: Numba would compile shade_samples for Literal[int](0) too
        for i in range(width):
            r = winner[j, i]
            if r < 0:
                ids[j, i] = -1
                depth[j, i] = np.inf
                alpha[j, i] = 0.0
                for c in range(3):
                    radiance[j, i, c] = background[c]
                    normal_image[j, i, c] = 0.0
                for q in range(n_terms):
                    for c in range(3):
                        terms_image[q, j, i, c] = 0.0
                continue
            raster[count], sx[count], sy[count], column[count] = r, i + 0.5, j + 0.5, i
            count += 1
        shade_samples(surfaces, buffers, count, raster, sx, sy)
        shaded += count
        for k in range(count):
            i = column[k]
            ids[j, i] = surface_id[source[k]]
            alpha[j, i] = 1.0
            depth[j, i] = sample_depth[k]
            for c in range(3):
                normal_image[j, i, c] = normal[k, c]
                radiance[j, i, c] = rgb[k, c]
            for q in range(n_terms):
                for c in range(3):
                    terms_image[q, j, i, c] = terms[k, q, c]
    return shaded


def shade_pixels(winner, surfaces, surface_id, background, radiance, depth, normal_image, ids, alpha, terms_image):
    """Shade every pixel's winning surface once at the pixel centre: radiance, exact eye
    depth, the normal used, surface id, alpha; every pixel of every output written (zero
    normal and terms on the background). A row at a time through `shade_samples`.

    terms_image is (C - 1, H, W, 3) when per-term images were asked for, else (0, H, W, 3).

    Plain Python, not a kernel: a kernel that calls another links in everything below it
    and has LLVM optimise it all again, a cost of the cold compile for no code of its own
    (docs/decisions/code-history.md).
    """
    return shade_rows(winner, surfaces, surface_id, background, radiance, depth, normal_image, ids, alpha,
                      terms_image, 0, 1)
