"""Shadow-map lookups: whether what a light's maps saw lies between a receiver and the light.

The maps (shadows.py) keep per texel the two nearest opaque surfaces the light sees
through the texel's centre (their triangles, and those triangles' depth planes), and the
transparent surfaces in front of the nearest. A lookup finds the receiver's map face
and its position (tx, ty) there, then decides by one of four rules (`shadows.rule`):

- triangles (the default): the surfaces that the four texels around (tx, ty) see,
  the nearest and the second nearest of each, are tested exactly against the receiver's
  own segment to the light, by scenes/shadow_rays.py's rule (the one both references'
  shadow rays follow): in shadow where one of them lies between. The depth buffer from
  the light (the seed's "hidden-surface method with a light source at the view
  position") chooses the candidates; keeping surface identifiers in the shadow buffer in
  place of depths is Hourcade and Nicolas's ("Algorithms for Antialiased Cast Shadows",
  Computers & Graphics 1985). No bias: the receiver's own plane is never between, at
  any angle to the light. Where none is between, the receiver is lit if its line to the
  light meets one of them elsewhere (its own surface, or one beyond it) and passes
  beside none nearer the light that is too small for the map to resolve; else (a mesh
  finer than the texels, or no candidate on the line) Woo's midpoint below decides, with both
  surfaces' planes taken along the receiver's own direction (exact at any angle, where
  depths at the texel's centre are not). It misses only an occluder that none of the four texel centres
  sees (finer than a texel, or behind two other surfaces there) over a surface they do.
- midpoint: A. Woo's (Graphics Gems III, 1992): in shadow where the receiver's depth z,
  less the bias, lies beyond the midpoint of the two nearest depths at the texel's
  centre; a texel seeing fewer than two surfaces does not shadow.
- depth: L. Williams's (SIGGRAPH 1978): z less the constant and the slope-scaled bias
  beyond the nearest depth at the texel's centre.
- receiver_plane: the receiver's plane carried to the texel centre's ray (the depth the
  receiver would have there; receiver-plane depth bias, Isidoro, GDC 2006) beyond the
  nearest depth there by more than the constant bias.

`normal_offset` first moves the receiver along its normal by that many texel widths at
its depth (normal-offset shadows, Holbert, GDC 2011). `filter` > 1 averages over a
filter x filter block of texels (percentage-closer filtering, Reeves, Salesin and Cook
1987): the depth rules compare the receiver's depth with each block texel's; the
triangles rule tests the points of the receiver's plane that the block's offsets see.
Transparent surfaces nearer than z less the bias and TRANSPARENT_SLOPE texels of depth
slope filter the light under every rule.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.shadow_rays import FLOAT32_ULP, SHADOW_ULPS
from numba import njit

from .shadows import (
    BIAS,
    COPLANAR_REL,
    CORNER,
    EDGE_1,
    EDGE_2,
    FILTER,
    LONGEST,
    NEARNESS,
    NORMAL_OFFSET,
    OFFSET,
    ORIGIN,
    PERSPECTIVE,
    PLANES,
    RESOLUTION,
    RULE,
    RULES,
    SCALE_X,
    SCALE_Y,
    SLOPE_BIAS,
    TRANSPARENT_SLOPE,
)

TRIANGLES, MIDPOINT, DEPTH, RECEIVER_PLANE = (RULES[name] for name in ("triangles", "midpoint", "depth",
                                                                       "receiver_plane"))
SLACK = SHADOW_ULPS * FLOAT32_ULP  # scenes/shadow_rays.plane_slack, per unit distance from the eye
CANDIDATES = 8  # two surfaces in each of four texels
# a triangle the map resolves spans more texel footprints than this along its longest
# edge: twice the four texels' width, so that a surface beside it past one of its edges
# is seen at one of their centres (the decision record has the figures for 2 and 4)
RESOLVED_TEXELS = 4.0


@njit(cache=True, error_model="numpy", inline="always")
def face_for(first, count, dx, dy, dz):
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


@njit(cache=True, error_model="numpy", inline="always")
def _on_face(faces, f, px, py, pz):
    """(view x, view y, depth along the face's axis, tx, ty) of camera-relative point p."""
    ox, oy, oz = px - faces[f, ORIGIN], py - faces[f, ORIGIN + 1], pz - faces[f, ORIGIN + 2]
    vx = faces[f, 0] * ox + faces[f, 1] * oy + faces[f, 2] * oz
    vy = faces[f, 3] * ox + faces[f, 4] * oy + faces[f, 5] * oz
    z = -(faces[f, 6] * ox + faces[f, 7] * oy + faces[f, 8] * oz)
    w = z if faces[f, PERSPECTIVE] > 0.0 else 1.0
    resolution = faces[f, RESOLUTION]
    tx = (faces[f, SCALE_X] * vx / w + 1.0) * 0.5 * resolution
    ty = (1.0 - faces[f, SCALE_Y] * vy / w) * 0.5 * resolution
    return vx, vy, z, tx, ty


@njit(cache=True, error_model="numpy", inline="always")
def _plane_depth(planes, row, tx, ty, perspective):
    """Depth of plane `row` along the map direction at texel coordinates (tx, ty); +inf
    where the plane does not lie in front along it."""
    qp = planes[row, 0] + planes[row, 1] * tx + planes[row, 2] * ty
    depth = 1.0 / qp if perspective else qp
    return depth if depth > 0.0 and np.isfinite(depth) else np.inf


@njit(cache=True, error_model="numpy", inline="always")
def _ray_through(faces, f, tx, ty):
    """The map's ray through texel coordinates (tx, ty): camera-relative origin and
    direction (unit along the face's axis in depth: a point at depth s is o + s d)."""
    resolution = faces[f, RESOLUTION]
    sx = (2.0 * tx / resolution - 1.0) / faces[f, SCALE_X]
    sy = (1.0 - 2.0 * ty / resolution) / faces[f, SCALE_Y]
    # view = R (P - origin): P = origin + R^T view, rows of R at faces[f, 0:9]
    if faces[f, PERSPECTIVE] > 0.0:
        ax, ay, az, bx, by, bz = 0.0, 0.0, 0.0, sx, sy, -1.0
    else:
        ax, ay, az, bx, by, bz = sx, sy, 0.0, 0.0, 0.0, -1.0
    ox = faces[f, ORIGIN] + faces[f, 0] * ax + faces[f, 3] * ay + faces[f, 6] * az
    oy = faces[f, ORIGIN + 1] + faces[f, 1] * ax + faces[f, 4] * ay + faces[f, 7] * az
    oz = faces[f, ORIGIN + 2] + faces[f, 2] * ax + faces[f, 5] * ay + faces[f, 8] * az
    dx = faces[f, 0] * bx + faces[f, 3] * by + faces[f, 6] * bz
    dy = faces[f, 1] * bx + faces[f, 4] * by + faces[f, 7] * bz
    dz = faces[f, 2] * bx + faces[f, 5] * by + faces[f, 8] * bz
    return ox, oy, oz, dx, dy, dz


@njit(cache=True, error_model="numpy", inline="always")
def _depth_on_plane(faces, f, tx, ty, px, py, pz, nx, ny, nz, fallback):
    """The depth at which the map's ray through (tx, ty) meets the plane through p with
    normal n; `fallback` where it does not meet it in front."""
    ox, oy, oz, dx, dy, dz = _ray_through(faces, f, tx, ty)
    along = nx * dx + ny * dy + nz * dz
    if along == 0.0:
        return fallback
    s = (nx * (px - ox) + ny * (py - oy) + nz * (pz - oz)) / along
    return s if s > 0.0 and np.isfinite(s) else fallback


BETWEEN, PASSED, UNSEEN = 1, 0, -1  # what the candidate surfaces say of a receiver's segment


@njit(cache=True, error_model="numpy", inline="always")
def shadow_segment(px, py, pz, nx, ny, nz, lx, ly, lz, point_light):
    """scenes/shadow_rays.py's shadow ray from camera-relative point p (unit normal n, on
    the light's side) toward the light at l (point_light) or along the unit direction l
    toward a directional light: (start, raised by the slack along n; unit direction;
    length to the light, inf for a directional one; |p|), length 0 where p is the light."""
    size_p = np.sqrt(px * px + py * py + pz * pz)
    slack_p = SLACK * size_p
    sx, sy, sz = px + nx * slack_p, py + ny * slack_p, pz + nz * slack_p
    if not point_light:
        return sx, sy, sz, lx, ly, lz, np.inf, size_p
    dx, dy, dz = lx - px, ly - py, lz - pz
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    if length == 0.0:
        return sx, sy, sz, 0.0, 0.0, 0.0, 0.0, size_p
    ex, ey, ez = lx - sx, ly - sy, lz - sz
    return sx, sy, sz, dx / length, dy / length, dz / length, np.sqrt(ex * ex + ey * ey + ez * ez), size_p


@njit(cache=True, error_model="numpy", inline="always")
def _meets(candidates, t, sx, sy, sz, dx, dy, dz, limit, size_p, px, py, pz, nx, ny, nz, lx, ly, lz, point_light):
    """segment_meets along a shadow_segment set up once for all the candidates."""
    if limit == 0.0:
        return UNSEEN
    ax, ay, az = candidates[t, CORNER], candidates[t, CORNER + 1], candidates[t, CORNER + 2]
    e1x, e1y, e1z = candidates[t, EDGE_1], candidates[t, EDGE_1 + 1], candidates[t, EDGE_1 + 2]
    e2x, e2y, e2z = candidates[t, EDGE_2], candidates[t, EDGE_2 + 1], candidates[t, EDGE_2 + 2]
    qx, qy, qz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * qx + e1y * qy + e1z * qz
    if det == 0.0:
        return UNSEEN  # the line runs in the triangle's plane
    inverse = 1.0 / det
    tx, ty, tz = sx - ax, sy - ay, sz - az
    u = (tx * qx + ty * qy + tz * qz) * inverse
    if u < 0.0 or u > 1.0:
        return UNSEEN
    rx, ry, rz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
    v = (dx * rx + dy * ry + dz * rz) * inverse
    if v < 0.0 or u + v > 1.0:
        return UNSEEN
    s = (e2x * rx + e2y * ry + e2z * rz) * inverse
    if not np.isfinite(s) or s <= 0.0 or s >= limit:
        return PASSED
    hx, hy, hz = sx + s * dx, sy + s * dy, sz + s * dz
    slack = SLACK * max(size_p, np.sqrt(hx * hx + hy * hy + hz * hz))
    if (hx - px) * nx + (hy - py) * ny + (hz - pz) * nz <= slack:
        return PASSED  # in the receiver's own plane: not between
    if point_light:
        fx, fy, fz = hx - lx, hy - ly, hz - lz
        if fx * fx + fy * fy + fz * fz <= slack * slack:
            return PASSED  # the light itself
    return BETWEEN


@njit(cache=True, error_model="numpy")
def segment_meets(candidates, t, px, py, pz, nx, ny, nz, lx, ly, lz, point_light):
    """What triangle t (a row of `candidates`, shadows.candidate_rows) is to
    camera-relative point p (unit normal n, on the light's side) and the light, by
    scenes/shadow_rays.py's rule. The line from p, raised by the slack along n, toward
    the light at l (point_light) or along the unit direction l toward a directional
    light: BETWEEN where it meets t between p and the light (more than the slack above
    p's plane and, for a point light, more than the slack from the light); PASSED where
    it meets t but not between (in p's plane, behind p, or past the light); UNSEEN
    where it misses t. Moller and Trumbore's ray-triangle test (JGT 1997), in float64,
    edges included, along the whole line."""
    sx, sy, sz, dx, dy, dz, limit, size_p = shadow_segment(px, py, pz, nx, ny, nz, lx, ly, lz, point_light)
    return _meets(candidates, t, sx, sy, sz, dx, dy, dz, limit, size_p, px, py, pz, nx, ny, nz, lx, ly, lz,
                  point_light)


@njit(cache=True, error_model="numpy", inline="always")
def _unresolved(faces, f, candidates, nearness, t, reach):
    """Whether scene triangle t comes nearer the light than a receiver at `reach` (its
    shadows.light_nearness) and spans no more than RESOLVED_TEXELS texel footprints
    there: part of a mesh finer than the map, whose other triangles may cover the
    receiver's line where the texel centres saw this one."""
    near = nearness[int(faces[f, NEARNESS]), t]
    if near >= reach:
        return False
    w = max(near, 0.0) if faces[f, PERSPECTIVE] > 0.0 else 1.0
    return candidates[t, LONGEST] <= RESOLVED_TEXELS * 2.0 * w / (faces[f, SCALE_X] * faces[f, RESOLUTION])


@njit(cache=True, error_model="numpy", inline="always")
def _candidates_say(faces, f, opaque_depth, nearest, sources, candidates, nearness, tx, ty, px, py, pz, nx, ny, nz,
                    lx, ly, lz, point_light, tested):
    """The triangles rule's candidates at one position: BETWEEN where a surface that one
    of the four texels around (tx, ty) sees lies between p and the light; else PASSED
    where p's line to the light meets one of them elsewhere (in p's plane, or beyond p)
    and every one it misses nearer the light than p is larger than the map resolves
    (_unresolved), so that the candidates account for the line; UNSEEN where they do not,
    and the planes decide."""
    resolution = int(faces[f, RESOLUTION])
    offset, base = int(faces[f, OFFSET]), int(faces[f, PLANES])
    i0, j0 = int(np.floor(tx - 0.5)), int(np.floor(ty - 0.5))
    count = 0
    met_one = False
    fine = False
    if point_light:
        reach = np.sqrt((px - lx) ** 2 + (py - ly) ** 2 + (pz - lz) ** 2)
    else:
        reach = -(px * lx + py * ly + pz * lz)
    sx, sy, sz, dx, dy, dz, limit, size_p = shadow_segment(px, py, pz, nx, ny, nz, lx, ly, lz, point_light)
    for dj in range(2):
        tj = min(max(j0 + dj, 0), resolution - 1)
        for di in range(2):
            ti = min(max(i0 + di, 0), resolution - 1)
            texel = offset + tj * resolution + ti
            for row in (nearest[texel], opaque_depth[texel]):
                if row < 0:
                    continue
                t = sources[base + row]
                seen = False
                for k in range(count):
                    seen = seen or tested[k] == t
                if seen:
                    continue
                tested[count] = t
                count += 1
                met = _meets(candidates, t, sx, sy, sz, dx, dy, dz, limit, size_p, px, py, pz, nx, ny, nz, lx, ly, lz,
                             point_light)
                if met == BETWEEN:
                    return BETWEEN
                if met == PASSED:
                    met_one = True
                elif not fine:
                    fine = _unresolved(faces, f, candidates, nearness, t, reach)
    return PASSED if met_one and not fine else UNSEEN


@njit(cache=True, error_model="numpy", inline="always")
def _behind_planes(planes, opaque_depth, nearest, base, texel_index, tx, ty, z, perspective, bias):
    """Woo's midpoint of a texel's two nearest surfaces, each taken along the receiver's
    own direction (their planes there, exact at any angle where depths at the texel's
    centre are not): whether a receiver at depth z lies beyond it. A texel with fewer
    than two surfaces does not shadow: one surface's plane carried past its triangle
    lies above a curved open surface (a height field) and would shadow the surface itself."""
    if nearest[texel_index] < 0 or opaque_depth[texel_index] < 0:
        return False
    first = _plane_depth(planes, base + nearest[texel_index], tx, ty, perspective)
    second = _plane_depth(planes, base + opaque_depth[texel_index], tx, ty, perspective)
    return z - bias > 0.5 * (first + second)


@njit(cache=True, error_model="numpy")
def shadow_factors(count, points, normals, owner, lvec, shadowing, out):
    """out[k, i] = S_i of light i at camera-relative point k (RGB), with unit normal
    normals[k] and lvec[k, i] = (unit L toward light i, scale) from
    `illumination.light_vectors`. Looked up only where the light could contribute (the
    tests `illumination.illuminate` makes before it reads them); 1 elsewhere. Points
    with owner < 0 are skipped.

    A batch at a time, the maps' tuple unpacked once: a call that passes arrays costs
    Numba reference counting on each, and a lookup per call paid it on all of them.
    lookups[1] counts the lookups undecided by the maps' precision: for the depth rules
    a receiver the light meets within one texel's angle of edge-on, for the triangles
    rule one whose plane the light lies within float32's slack of; lookups[2] the
    triangles rule's (block) lookups that its candidates did not decide.
    """
    (faces, light_faces, opaque_depth, nearest, planes, sources, candidates, nearness, head, link, depth, kt,
     lookups) = shadowing
    tested = np.empty(CANDIDATES, dtype=np.int64)
    for k in range(count):
        if owner[k] < 0:
            continue
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        for i in range(lvec.shape[1]):
            out[k, i, 0], out[k, i, 1], out[k, i, 2] = 1.0, 1.0, 1.0
            lx, ly, lz, scale = lvec[k, i, 0], lvec[k, i, 1], lvec[k, i, 2], lvec[k, i, 3]
            cos_theta = nx * lx + ny * ly + nz * lz
            if scale == 0.0 or cos_theta <= 0.0:
                continue
            maps = light_faces[i, 1]
            if maps == 0:
                continue
            lookups[0] += 1
            first = light_faces[i, 0]
            perspective = faces[first, PERSPECTIVE] > 0.0
            rule = int(faces[first, RULE])
            px, py, pz = points[k, 0], points[k, 1], points[k, 2]
            if rule == TRIANGLES:
                if perspective:
                    dx, dy, dz = faces[first, ORIGIN] - px, faces[first, ORIGIN + 1] - py, faces[first, ORIGIN + 2] - pz
                    if np.sqrt(dx * dx + dy * dy + dz * dz) * cos_theta <= SLACK * np.sqrt(px * px + py * py + pz * pz):
                        lookups[1] += 1
                elif cos_theta <= SLACK:
                    lookups[1] += 1
            elif perspective and cos_theta < 2.0 / (faces[first, SCALE_X] * faces[first, RESOLUTION]):
                # a perspective face's texel spans 2 / (scale resolution) in tan(angle) at
                # its centre: a receiver the light meets at a shallower angle lies within
                # one texel of edge-on, where no depth comparison places it
                lookups[1] += 1
            f = face_for(first, maps, px - faces[first, ORIGIN], py - faces[first, ORIGIN + 1],
                         pz - faces[first, ORIGIN + 2])
            vx, vy, z, tx, ty = _on_face(faces, f, px, py, pz)
            if perspective and z <= 0.0:
                continue  # behind the light: no map covers it
            resolution = int(faces[f, RESOLUTION])
            w = z if perspective else 1.0
            texel = 2.0 * w / (faces[f, SCALE_X] * resolution)  # a texel's width at the receiver
            if faces[f, NORMAL_OFFSET] > 0.0:
                step = faces[f, NORMAL_OFFSET] * texel
                px, py, pz = px + nx * step, py + ny * step, pz + nz * step
                f = face_for(first, maps, px - faces[first, ORIGIN], py - faces[first, ORIGIN + 1],
                             pz - faces[first, ORIGIN + 2])
                vx, vy, z, tx, ty = _on_face(faces, f, px, py, pz)
                if perspective and z <= 0.0:
                    continue
            # the light for the triangles rule: its position, or the unit direction toward it
            if perspective:
                gx, gy, gz = faces[first, ORIGIN], faces[first, ORIGIN + 1], faces[first, ORIGIN + 2]
            else:
                gx, gy, gz = lx, ly, lz
            # bias: constant, plus the depth the surface gains across one texel at its slope
            cos_clamped = max(cos_theta, 0.05)
            tan_theta = min(np.sqrt(max(1.0 - cos_clamped * cos_clamped, 0.0)) / cos_clamped, 20.0)
            bias = faces[f, BIAS]
            opaque_limit = z - bias - faces[f, SLOPE_BIAS] * texel * tan_theta
            limit = z - bias - max(faces[f, SLOPE_BIAS], TRANSPARENT_SLOPE) * texel * tan_theta
            width = int(faces[f, FILTER])
            ci = int(np.floor(tx))
            cj = int(np.floor(ty))
            offset, base = int(faces[f, OFFSET]), int(faces[f, PLANES])
            total_r = 0.0
            total_g = 0.0
            total_b = 0.0
            for dj in range(-(width // 2), width // 2 + 1):
                for di in range(-(width // 2), width // 2 + 1):
                    ti = min(max(ci + di, 0), resolution - 1)
                    tj = min(max(cj + dj, 0), resolution - 1)
                    texel_index = offset + tj * resolution + ti
                    if rule == TRIANGLES:
                        qx, qy, qz, sx, sy, qz_depth = px, py, pz, tx, ty, z
                        if di != 0 or dj != 0:
                            # the point of the receiver's plane that this block offset sees
                            sx, sy = tx + di, ty + dj
                            s = _depth_on_plane(faces, f, sx, sy, px, py, pz, nx, ny, nz, -1.0)
                            if s > 0.0:
                                ox, oy, oz, rx, ry, rz = _ray_through(faces, f, sx, sy)
                                qx, qy, qz, qz_depth = ox + s * rx, oy + s * ry, oz + s * rz, s
                            else:
                                sx, sy = tx, ty
                        said = _candidates_say(faces, f, opaque_depth, nearest, sources, candidates, nearness, sx, sy,
                                               qx, qy, qz, nx, ny, nz, gx, gy, gz, perspective, tested)
                        if said == BETWEEN:
                            continue
                        if said == UNSEEN:
                            lookups[2] += 1
                            # no candidate on the line (a mesh finer than the texels): Woo's
                            # midpoint of the texel's planes along it decides
                            at = offset + min(max(int(np.floor(sy)), 0), resolution - 1) * resolution + \
                                min(max(int(np.floor(sx)), 0), resolution - 1)
                            if _behind_planes(planes, opaque_depth, nearest, base, at, sx, sy, qz_depth, perspective,
                                              bias):
                                continue
                    elif nearest[texel_index] >= 0:
                        cx, cy = ti + 0.5, tj + 0.5
                        d1 = _plane_depth(planes, base + nearest[texel_index], cx, cy, perspective)
                        if rule == DEPTH:
                            if opaque_limit > d1:
                                continue
                        elif rule == RECEIVER_PLANE:
                            if _depth_on_plane(faces, f, cx, cy, px, py, pz, nx, ny, nz, z) - bias > \
                                    d1 * (1.0 + COPLANAR_REL):
                                continue
                        elif opaque_depth[texel_index] >= 0:  # midpoint
                            d2 = _plane_depth(planes, base + opaque_depth[texel_index], cx, cy, perspective)
                            if opaque_limit > 0.5 * (d1 + d2):
                                continue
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
