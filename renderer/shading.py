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

from .illumination import TWO_SIDED, illuminate, shadow_factors

FLAT, FACETED, GOURAUD, PHONG = 0, 1, 2, 3
SHADING_MODES = {"flat": FLAT, "faceted": FACETED, "gouraud": GOURAUD, "phong": PHONG}


@njit(cache=True, error_model="numpy")
def interpolation_planes(screen, q, perspective):
    """Per raster triangle, three planes P_k(x, y) = A x + B y + C, one per vertex.

    Screen-space barycentric lambda_k is affine in (x, y); under perspective the plane
    holds lambda_k / z_k, whose normalised values are the perspective-correct
    barycentrics. (R, 3, 3) rows (A, B, C) in the raster triangle's own vertex order.
    """
    planes = np.zeros((screen.shape[0], 3, 3))
    for r in range(screen.shape[0]):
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
    return planes


@njit(cache=True, error_model="numpy", inline="always")
def source_barycentrics(planes, clip_slot, clip_weights, r, perspective, px, py):
    """Barycentrics, with respect to its source triangle, of screen point (px, py) in raster triangle r."""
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
        return la, lb, lc
    return (
        la * clip_weights[slot, 0, 0] + lb * clip_weights[slot, 1, 0] + lc * clip_weights[slot, 2, 0],
        la * clip_weights[slot, 0, 1] + lb * clip_weights[slot, 1, 1] + lc * clip_weights[slot, 2, 1],
        la * clip_weights[slot, 0, 2] + lb * clip_weights[slot, 1, 2] + lc * clip_weights[slot, 2, 2],
    )


@njit(cache=True, error_model="numpy")
def _toward_viewer(px, py, pz, perspective, ox, oy, oz):
    """Unit V from the point to the eye (at the origin); (ox, oy, oz) under orthographic projection."""
    if perspective:
        length = np.sqrt(px * px + py * py + pz * pz)
        if length > 0.0:
            return -px / length, -py / length, -pz / length
    return ox, oy, oz


@njit(cache=True, error_model="numpy")
def vertex_channels(
    visible, vertices, triangles, face_normal, normals, has_vertex_normals, material, back,
    perspective, ortho_v,
    materials, ambient, lights, shadowing,
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows,
    channels,  # out (T, 3, C, 3): total, then (if C > 1) the terms
):
    """Gouraud: the illumination model at the three vertices of every visible triangle."""
    n_lights = lights.shape[0]
    with_terms = channels.shape[2] > 1
    terms = np.zeros(((1 + 2 * n_lights) if with_terms else 0, 3))
    shadow_s = np.ones((n_lights, 3))
    for t in range(triangles.shape[0]):
        if not visible[t]:
            continue
        m = material[t]
        if back[t] and materials[m, TWO_SIDED] == 0.0:
            channels[t] = 0.0
            continue
        sign = -1.0 if back[t] else 1.0
        for k in range(3):
            vertex = triangles[t, k]
            px, py, pz = vertices[vertex, 0], vertices[vertex, 1], vertices[vertex, 2]
            if has_vertex_normals[t]:
                nx, ny, nz = normals[vertex, 0], normals[vertex, 1], normals[vertex, 2]
            else:
                nx, ny, nz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
            vx, vy, vz = _toward_viewer(px, py, pz, perspective, ortho_v[0], ortho_v[1], ortho_v[2])
            if do_shadows:
                shadow_factors(shadowing, lights, px, py, pz, sign * nx, sign * ny, sign * nz, do_attenuation, do_spot,
                               shadow_s)
            red, green, blue = illuminate(
                px, py, pz, sign * nx, sign * ny, sign * nz, vx, vy, vz,
                m, materials, ambient, lights, shadow_s, do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows, terms,
            )
            channels[t, k, 0, 0], channels[t, k, 0, 1], channels[t, k, 0, 2] = red, green, blue
            if with_terms:
                channels[t, k, 1:, :] = terms


@njit(cache=True, error_model="numpy")
def polygon_channels(
    visible, centroid, normal, material, back, perspective, ortho_v,
    materials, ambient, lights, shadowing,
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows,
    channels,  # out (P, C, 3)
):
    """Flat: the illumination model once per visible polygon, at its centroid."""
    n_lights = lights.shape[0]
    with_terms = channels.shape[1] > 1
    terms = np.zeros(((1 + 2 * n_lights) if with_terms else 0, 3))
    shadow_s = np.ones((n_lights, 3))
    for p in range(centroid.shape[0]):
        if not visible[p]:
            continue
        m = material[p]
        if back[p] and materials[m, TWO_SIDED] == 0.0:
            channels[p] = 0.0
            continue
        sign = -1.0 if back[p] else 1.0
        px, py, pz = centroid[p, 0], centroid[p, 1], centroid[p, 2]
        vx, vy, vz = _toward_viewer(px, py, pz, perspective, ortho_v[0], ortho_v[1], ortho_v[2])
        if do_shadows:
            shadow_factors(shadowing, lights, px, py, pz, sign * normal[p, 0], sign * normal[p, 1], sign * normal[p, 2],
                           do_attenuation, do_spot, shadow_s)
        red, green, blue = illuminate(
            px, py, pz, sign * normal[p, 0], sign * normal[p, 1], sign * normal[p, 2], vx, vy, vz,
            m, materials, ambient, lights, shadow_s, do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows, terms,
        )
        channels[p, 0, 0], channels[p, 0, 1], channels[p, 0, 2] = red, green, blue
        if with_terms:
            channels[p, 1:, :] = terms


@njit(cache=True, error_model="numpy", inline="always")
def surface_point(
    planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode,
    vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back,
    triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags,
    r, sx, sy,
):
    """The surface of raster triangle r under screen point (sx, sy).

    Returns (b0, b1, b2 barycentrics of the source triangle, px, py, pz camera-relative
    position, nx, ny, nz the normal as used (after the two-sided flip), eye depth,
    source triangle).
    """
    t = raster_source[r]
    b0, b1, b2 = source_barycentrics(planes, clip_slot, clip_weights, r, perspective, sx, sy)
    v0, v1, v2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
    px = b0 * vertices[v0, 0] + b1 * vertices[v1, 0] + b2 * vertices[v2, 0]
    py = b0 * vertices[v0, 1] + b1 * vertices[v1, 1] + b2 * vertices[v2, 1]
    pz = b0 * vertices[v0, 2] + b1 * vertices[v1, 2] + b2 * vertices[v2, 2]
    depth = b0 * vertex_depth[v0] + b1 * vertex_depth[v1] + b2 * vertex_depth[v2]
    sign = -1.0 if back[t] else 1.0
    if (mode == PHONG or mode == GOURAUD) and has_vertex_normals[t]:
        nx = b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0]
        ny = b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1]
        nz = b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2]
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0.0:
            nx, ny, nz = nx / length, ny / length, nz / length
        else:
            nx, ny, nz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
    else:
        nx, ny, nz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
    return b0, b1, b2, px, py, pz, sign * nx, sign * ny, sign * nz, depth, t


@njit(cache=True, error_model="numpy", inline="always")
def shade_sample(
    planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode,
    vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back,
    triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags,
    r, sx, sy, terms, shadow_s,
):
    """The shading of raster triangle r at screen point (sx, sy).

    The surface arrays are the members of the tuple `pipeline.surface_data` builds,
    passed one by one: a kernel unpacks that tuple once, outside its loops, because
    taking arrays out of a tuple per pixel costs Numba reference counting per array.
    Returns (red, green, blue,
    nx, ny, nz, eye depth, source triangle): the normal as used (after the two-sided
    flip). Fills `terms` (C - 1, 3) with the per-term values when it is not empty;
    `shadow_s` (L, 3) is scratch for the lights' shadow factors.
    Every visible-surface method shades through this one function, so where two methods
    pick the same surface at the same point their radiance is identical to the bit.
    """
    with_terms = terms.shape[0] > 0
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows = flags
    b0, b1, b2, px, py, pz, nx, ny, nz, depth, t = surface_point(planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode, vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back, triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags, r, sx, sy)
    m = material[t]
    # one exit point: an inlined function with several returns compiles to slower code
    if back[t] and materials[m, TWO_SIDED] == 0.0:
        red, green, blue = 0.0, 0.0, 0.0  # black, but it occludes
        if with_terms:
            terms[:, :] = 0.0
    elif mode == FLAT:
        p = triangle_polygon[t]
        red, green, blue = polygon_ch[p, 0, 0], polygon_ch[p, 0, 1], polygon_ch[p, 0, 2]
        if with_terms:
            terms[:, :] = polygon_ch[p, 1:, :]
    elif mode == GOURAUD:
        red = b0 * vertex_ch[t, 0, 0, 0] + b1 * vertex_ch[t, 1, 0, 0] + b2 * vertex_ch[t, 2, 0, 0]
        green = b0 * vertex_ch[t, 0, 0, 1] + b1 * vertex_ch[t, 1, 0, 1] + b2 * vertex_ch[t, 2, 0, 1]
        blue = b0 * vertex_ch[t, 0, 0, 2] + b1 * vertex_ch[t, 1, 0, 2] + b2 * vertex_ch[t, 2, 0, 2]
        if with_terms:
            for k in range(terms.shape[0]):
                for c in range(3):
                    terms[k, c] = b0 * vertex_ch[t, 0, 1 + k, c] + b1 * vertex_ch[t, 1, 1 + k, c] + b2 * vertex_ch[t, 2, 1 + k, c]
    else:
        vx, vy, vz = _toward_viewer(px, py, pz, perspective, ortho_v[0], ortho_v[1], ortho_v[2])
        if do_shadows:
            shadow_factors(shadowing, lights, px, py, pz, nx, ny, nz, do_attenuation, do_spot, shadow_s)
        red, green, blue = illuminate(
            px, py, pz, nx, ny, nz, vx, vy, vz,
            m, materials, ambient, lights, shadow_s, do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows,
            terms,
        )
    return red, green, blue, nx, ny, nz, depth, t


@njit(cache=True, error_model="numpy")
def shade_pixels(
    winner,
    planes, raster_source, clip_slot, clip_weights, perspective, ortho_v, mode,
    vertices, triangles, vertex_depth, face_normal, normals, has_vertex_normals, material, back,
    triangle_polygon, vertex_ch, polygon_ch, materials, ambient, lights, shadowing, flags,
    surface_id, background, radiance, depth, normal_image, ids, alpha, terms_image,
):
    """Shade every pixel's winning surface once at the pixel centre: radiance, exact eye
    depth, the normal used, surface id, alpha.

    terms_image is (C - 1, H, W, 3) when per-term images were asked for, else (0, H, W, 3).
    """
    height, width = winner.shape
    with_terms = terms_image.shape[0] > 0
    terms = np.zeros((terms_image.shape[0], 3))
    shadow_s = np.ones((lights.shape[0], 3))
    shaded = 0
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows = flags
    # This loop repeats shade_sample's arithmetic, in the same order (the A-buffer's
    # one-sample test holds the two to identical bits), instead of calling it: written
    # out here it measured 1.5x faster on the 1024x1024 benchmark, and this loop is the
    # renderer's hottest.
    for j in range(height):
        for i in range(width):
            r = winner[j, i]
            if r < 0:
                ids[j, i] = -1
                depth[j, i] = np.inf
                alpha[j, i] = 0.0
                for c in range(3):
                    radiance[j, i, c] = background[c]
                continue
            t = raster_source[r]
            ids[j, i] = surface_id[t]
            alpha[j, i] = 1.0
            b0, b1, b2 = source_barycentrics(planes, clip_slot, clip_weights, r, perspective, i + 0.5, j + 0.5)
            v0, v1, v2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            px = b0 * vertices[v0, 0] + b1 * vertices[v1, 0] + b2 * vertices[v2, 0]
            py = b0 * vertices[v0, 1] + b1 * vertices[v1, 1] + b2 * vertices[v2, 1]
            pz = b0 * vertices[v0, 2] + b1 * vertices[v1, 2] + b2 * vertices[v2, 2]
            depth[j, i] = b0 * vertex_depth[v0] + b1 * vertex_depth[v1] + b2 * vertex_depth[v2]
            sign = -1.0 if back[t] else 1.0
            if (mode == PHONG or mode == GOURAUD) and has_vertex_normals[t]:
                nx = b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0]
                ny = b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1]
                nz = b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2]
                length = np.sqrt(nx * nx + ny * ny + nz * nz)
                if length > 0.0:
                    nx, ny, nz = nx / length, ny / length, nz / length
                else:
                    nx, ny, nz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
            else:
                nx, ny, nz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
            nx, ny, nz = sign * nx, sign * ny, sign * nz
            normal_image[j, i, 0] = nx
            normal_image[j, i, 1] = ny
            normal_image[j, i, 2] = nz
            m = material[t]
            shaded += 1
            if back[t] and materials[m, TWO_SIDED] == 0.0:
                for c in range(3):
                    radiance[j, i, c] = 0.0  # black, but it occludes
                continue
            if mode == FLAT:
                p = triangle_polygon[t]
                for c in range(3):
                    radiance[j, i, c] = polygon_ch[p, 0, c]
                if with_terms:
                    for k in range(terms_image.shape[0]):
                        for c in range(3):
                            terms_image[k, j, i, c] = polygon_ch[p, 1 + k, c]
            elif mode == GOURAUD:
                for c in range(3):
                    radiance[j, i, c] = b0 * vertex_ch[t, 0, 0, c] + b1 * vertex_ch[t, 1, 0, c] + b2 * vertex_ch[t, 2, 0, c]
                if with_terms:
                    for k in range(terms_image.shape[0]):
                        for c in range(3):
                            terms_image[k, j, i, c] = (
                                b0 * vertex_ch[t, 0, 1 + k, c]
                                + b1 * vertex_ch[t, 1, 1 + k, c]
                                + b2 * vertex_ch[t, 2, 1 + k, c]
                            )
            else:
                vx, vy, vz = _toward_viewer(px, py, pz, perspective, ortho_v[0], ortho_v[1], ortho_v[2])
                if do_shadows:
                    shadow_factors(shadowing, lights, px, py, pz, nx, ny, nz, do_attenuation, do_spot, shadow_s)
                red, green, blue = illuminate(
                    px, py, pz, nx, ny, nz, vx, vy, vz,
                    m, materials, ambient, lights, shadow_s, do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows, terms,
                )
                radiance[j, i, 0], radiance[j, i, 1], radiance[j, i, 2] = red, green, blue
                if with_terms:
                    for k in range(terms_image.shape[0]):
                        for c in range(3):
                            terms_image[k, j, i, c] = terms[k, c]
    return shaded
