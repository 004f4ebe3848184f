"""The basic illumination model: ambient, diffuse, Phong / Blinn-Phong specular, many lights.

Source: the seed, "Basic Illumination Models": ambient k_a I_a; diffuse
k_d I_l (N.L) (Lambert); specular k_s I_l (V.R)^ns with R = 2(N.L)N - L (Phong) or
(N.H)^ns with H = (L + V)/|L + V| (the seed's simplified Phong model, Blinn);
the combined multi-light model with attenuation (Eq. 14-13) and RGB coefficients
("Color consideration"). DESIGN.md fixes the exact formula:

    I = ka*Ia + sum_i S_i * f_i(d_i) * sp_i * I_li * (kd*max(N.L_i, 0) + ks*W(theta)*spec_i)

with spec_i = 0 where N.L_i <= 0, W(theta) = 1 unless the material sets `fresnel`
(Schlick: f0 + (1 - f0)(1 - cos theta)^5, theta the angle of incidence, cos theta = N.L).
The classic model does not test V.N. S_i (shadows, RGB where transparent surfaces
filter the light) comes from the shadow maps (shadows.py), looked up only where a light
could contribute (N.L > 0).

All vectors are camera-relative (the eye at the origin). N and V must be unit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .lights import (
    ATTENUATION,
    DIRECTION,
    DIRECTIONAL,
    INTENSITY,
    KIND,
    POSITION,
    SPOT,
    attenuation_factor,
    warn_factor,
)

SPECULAR_PHONG, SPECULAR_BLINN = 0, 1

# Columns of the material table (one row per material, in scene order).
KA = 0  # 3 columns
KD = 3  # 3 columns
KS = 6  # 3 columns
SHININESS = 9
FRESNEL = 10  # f0 of Schlick's W(theta); -1: constant ks
TWO_SIDED = 11  # 1.0 or 0.0
KT = 12  # 3 columns: transparency, RGB
MATERIAL_COLUMNS = 15


def pack_materials(materials) -> np.ndarray:
    table = np.zeros((len(materials), MATERIAL_COLUMNS))
    for k, m in enumerate(materials):
        table[k, KA : KA + 3] = m.ka
        table[k, KD : KD + 3] = m.kd
        table[k, KS : KS + 3] = m.ks
        table[k, SHININESS] = m.shininess
        table[k, FRESNEL] = -1.0 if m.fresnel is None else m.fresnel
        table[k, TWO_SIDED] = 1.0 if m.two_sided else 0.0
        table[k, KT : KT + 3] = m.kt
    return table


# The model works on batches of points, its arrays passed once per batch: a call that
# passes an array costs Numba an atomic reference-count pair per array, a large share
# of the pass when paid per point
# (docs/decisions/code-history.md). The per-point arithmetic is written once,
# inside each batch loop, and every method shades through these functions, so where two
# methods pick the same surface at the same point their radiance is identical to the bit.
# A normalisation is one division and three multiplications, not three divisions: the
# divider, not the arithmetic, bounded the pass.


@njit(cache=True, error_model="numpy")
def specular_power(x, n):
    """x**n, for a whole n up to 4096 (every bundled shininess) by repeated squaring:
    within a few ulps of pow, and 1.5x faster over the whole shading pass at n = 32
    (libm's pow was a third of it); pow for any other n."""
    if 0.0 <= n <= 4096.0 and n == np.floor(n):
        e = int(n)
        result = 1.0
        while e > 0:
            if e & 1:
                result *= x
            x *= x
            e >>= 1
        return result
    return x**n


@njit(cache=True, error_model="numpy", inline="always")
def specular_cosine(nx, ny, nz, lx, ly, lz, vx, vy, vz, n_dot_l, specular_model):
    """cos phi of the specular term: V.R with R = 2(N.L)N - L (Phong), or N.H with
    H = (L + V)/|L + V| (Blinn; 0 where L + V = 0)."""
    if specular_model == SPECULAR_PHONG:
        rx = 2.0 * n_dot_l * nx - lx
        ry = 2.0 * n_dot_l * ny - ly
        rz = 2.0 * n_dot_l * nz - lz
        return vx * rx + vy * ry + vz * rz
    hx = lx + vx
    hy = ly + vy
    hz = lz + vz
    h_length = np.sqrt(hx * hx + hy * hy + hz * hz)
    return (nx * hx + ny * hy + nz * hz) / h_length if h_length > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def light_vectors(count, points, owner, lights, do_attenuation, do_spot, out):
    """out[k, i] = (Lx, Ly, Lz, f(d) sp_i): unit L toward light i from point k, and its
    scale; scale 0 where the light contributes nothing (outside a spot's cone, or the
    light exactly on the point). out is (>= count, L, 4); points with owner < 0 are skipped."""
    for k in range(count):
        if owner[k] < 0:
            continue
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        for i in range(lights.shape[0]):
            if lights[i, KIND] == DIRECTIONAL:
                out[k, i, 0] = -lights[i, DIRECTION]
                out[k, i, 1] = -lights[i, DIRECTION + 1]
                out[k, i, 2] = -lights[i, DIRECTION + 2]
                out[k, i, 3] = 1.0
                continue
            dx = lights[i, POSITION] - px
            dy = lights[i, POSITION + 1] - py
            dz = lights[i, POSITION + 2] - pz
            distance = np.sqrt(dx * dx + dy * dy + dz * dz)
            if distance == 0.0:
                out[k, i, 0], out[k, i, 1], out[k, i, 2], out[k, i, 3] = 0.0, 0.0, 0.0, 0.0
                continue
            scale = 1.0
            if do_attenuation:
                scale = attenuation_factor(lights[i, ATTENUATION], lights[i, ATTENUATION + 1],
                                           lights[i, ATTENUATION + 2], distance)
            if do_spot and lights[i, KIND] == SPOT:
                scale *= warn_factor(lights, i, -dx, -dy, -dz)
            inverse = 1.0 / distance
            out[k, i, 0] = dx * inverse
            out[k, i, 1] = dy * inverse
            out[k, i, 2] = dz * inverse
            out[k, i, 3] = scale


# Batches smaller than this stay point by point: the light-by-light path's scratch and
# its extra loops cost more than they save on one pixel's subsample pairs (the
# A-buffer's `sample` rate), where rows of pixels gain.
LIGHT_BY_LIGHT_BATCH = 64


@njit(cache=True, error_model="numpy")
def _whole_power(n):
    """Whether specular_power takes x**n by repeated squaring."""
    return 0.0 <= n <= 4096.0 and n == np.floor(n)


@njit(cache=True, error_model="numpy")
def _one_material(count, owner, material):
    """The material every point that is lit has (owner >= 0), or -1 where they differ."""
    m0 = -1
    for k in range(count):
        if owner[k] >= 0:
            m = material[owner[k]]
            if m0 < 0:
                m0 = m
            elif m != m0:
                return -1
    return m0


# A batch's points of one material go light by light (`_illuminate_one_material`)
# where there are at least this many of them, and point by point otherwise.
MATERIAL_GROUP = 32


@njit(cache=True, error_model="numpy")
def _material_groups(count, owner, material, materials, do_specular):
    """The batch positions of the lit points (owner >= 0) whose material takes the
    light-by-light path (any, without the specular term; else one whose exponent is
    whole), grouped by material in batch order: (which, bounds), material m's points
    which[bounds[m]:bounds[m + 1]]. A counting sort."""
    n_materials = materials.shape[0]
    bounds = np.zeros(n_materials + 1, dtype=np.int64)
    taken = np.empty(n_materials, dtype=np.bool_)
    for m in range(n_materials):
        taken[m] = not do_specular or _whole_power(materials[m, SHININESS])
    for k in range(count):
        if owner[k] >= 0 and taken[material[owner[k]]]:
            bounds[material[owner[k]] + 1] += 1
    for m in range(n_materials):
        bounds[m + 1] += bounds[m]
    fill = bounds[:-1].copy()
    which = np.empty(bounds[n_materials], dtype=np.int64)
    for k in range(count):
        if owner[k] >= 0 and taken[material[owner[k]]]:
            m = material[owner[k]]
            which[fill[m]] = k
            fill[m] += 1
    return which, bounds


@njit(cache=True, error_model="numpy")
def toward_viewer(px, py, pz, perspective, ox, oy, oz):
    """Unit V from the point to the eye (at the origin); (ox, oy, oz) under orthographic projection."""
    if perspective:
        length = np.sqrt(px * px + py * py + pz * pz)
        if length > 0.0:
            inverse = 1.0 / length
            return -px * inverse, -py * inverse, -pz * inverse
    return ox, oy, oz


# `_illuminate_one_material` takes the points CHUNK at a time, each quantity a row of
# one scratch buffer (the row's first CHUNK numbers), the rows ROW_STRIDE numbers
# apart. The loops run over all CHUNK lanes whatever the count, the lanes past it
# computed from zeros and never stored.
CHUNK = 128
# The rows packed: padding them against 4K aliasing bought nothing
# (docs/decisions/code-history.md).
ROW_STRIDE = CHUNK
(_PX, _PY, _PZ, _NX, _NY, _NZ, _VX, _VY, _VZ, _LX, _LY, _LZ, _SCALE, _SR, _SG, _SB, _NDL, _ON, _POWER, _BASE,
 _RED, _GREEN, _BLUE, _ROWS) = range(24)


@njit(cache=True, error_model="numpy", inline="always")
def _lit_lanes(b, in_r, in_g, in_b, do_shadows):
    """N.L of one light on every lane of `_illuminate_one_material`'s buffer, whether
    the light reaches the lane's point (its scale is not 0 and N.L > 0), and the
    light's intensity there, ir = scale * S * I (S = 1 without shadows). Where S = 0
    `illuminate` skips the light; here its terms are zeros, added: the same radiance.
    A lane whose point is not lit (owner < 0) is computed too, and never stored."""
    if do_shadows:
        for k in range(CHUNK):
            b[_SR * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * b[_SR * ROW_STRIDE + k] * in_r
            b[_SG * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * b[_SG * ROW_STRIDE + k] * in_g
            b[_SB * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * b[_SB * ROW_STRIDE + k] * in_b
    else:
        for k in range(CHUNK):
            b[_SR * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * 1.0 * in_r
            b[_SG * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * 1.0 * in_g
            b[_SB * ROW_STRIDE + k] = b[_SCALE * ROW_STRIDE + k] * 1.0 * in_b
    for k in range(CHUNK):
        scale = b[_SCALE * ROW_STRIDE + k]
        n_dot_l = (b[_NX * ROW_STRIDE + k] * b[_LX * ROW_STRIDE + k] + b[_NY * ROW_STRIDE + k] * b[_LY * ROW_STRIDE + k]
                   + b[_NZ * ROW_STRIDE + k] * b[_LZ * ROW_STRIDE + k])
        b[_NDL * ROW_STRIDE + k] = n_dot_l
        b[_ON * ROW_STRIDE + k] = 1.0 if (scale != 0.0) & (n_dot_l > 0.0) else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _add_where_lit(b, factor, kr, kg, kb):
    """One light's term, diffuse or specular, added to the radiance on every lane of
    `_illuminate_one_material`'s buffer where the light reaches the point (row _ON), in
    `illuminate`'s order: channel + ir * k * the lane's factor (row `factor`)."""
    for k in range(CHUNK):
        on = b[_ON * ROW_STRIDE + k] != 0.0
        f = b[factor * ROW_STRIDE + k]
        red, green, blue = b[_RED * ROW_STRIDE + k], b[_GREEN * ROW_STRIDE + k], b[_BLUE * ROW_STRIDE + k]
        b[_RED * ROW_STRIDE + k] = red + b[_SR * ROW_STRIDE + k] * kr * f if on else red
        b[_GREEN * ROW_STRIDE + k] = green + b[_SG * ROW_STRIDE + k] * kg * f if on else green
        b[_BLUE * ROW_STRIDE + k] = blue + b[_SB * ROW_STRIDE + k] * kb * f if on else blue


@njit(cache=True, error_model="numpy")
def _illuminate_one_material(count, which, points, normals, owner, m, perspective, ortho_v, lvec, shadow, materials,
                             ambient, lights, do_diffuse, do_specular, specular_model, do_attenuation, do_spot,
                             do_shadows, out):
    """`illuminate` at the points which[:count] of the batch (its first count points
    where `which` is empty), each of material m, where no terms are asked for and m's
    exponent is whole (_whole_power), with V and (unless do_shadows, where lvec and
    shadow come filled) the light vectors computed here: the same operations on every
    point, in the same order, as toward_viewer, light_vectors and `illuminate`, so the
    same radiance to the bit.

    Light by light over a chunk of points at a time, in loops over rows of numbers, one
    row per quantity (x, y and z apart), each term taken or left by a select instead of
    a branch, and the specular power's repeated squaring a bit of the exponent at a
    time for every point. So LLVM runs every loop on vectors, the square roots and
    divisions included.

    The rows are one buffer's, at offsets known when the kernel compiles, and every loop
    runs over CHUNK lanes, a constant: so LLVM proves that no row a loop writes overlaps
    another, and needs no run-time checks. Where every row was an allocation of its own
    and the loops ran to the count, LLVM vectorised a loop only after checking at run
    time that the rows it wrote overlapped none of the others, and gave up beyond 8 such
    checks. Now a point light's vector, distance and attenuation are one loop, and the
    buffer, 24 KiB, stays in L1 (docs/decisions/code-history.md)."""
    b = np.empty(_ROWS * ROW_STRIDE)
    whole_batch = which.shape[0] == 0
    ka_r, ka_g, ka_b = materials[m, KA] * ambient[0], materials[m, KA + 1] * ambient[1], materials[m, KA + 2] * ambient[2]
    kd_r, kd_g, kd_b = materials[m, KD], materials[m, KD + 1], materials[m, KD + 2]
    ks_r, ks_g, ks_b = materials[m, KS], materials[m, KS + 1], materials[m, KS + 2]
    shininess = materials[m, SHININESS]
    f0 = materials[m, FRESNEL]
    ox, oy, oz = ortho_v[0], ortho_v[1], ortho_v[2]
    for c0 in range(0, count, CHUNK):
        c = min(CHUNK, count - c0)
        for k in range(c):
            w = c0 + k if whole_batch else which[c0 + k]
            b[_PX * ROW_STRIDE + k] = points[w, 0]
            b[_PY * ROW_STRIDE + k] = points[w, 1]
            b[_PZ * ROW_STRIDE + k] = points[w, 2]
            b[_NX * ROW_STRIDE + k] = normals[w, 0]
            b[_NY * ROW_STRIDE + k] = normals[w, 1]
            b[_NZ * ROW_STRIDE + k] = normals[w, 2]
        for row in (_PX, _PY, _PZ, _NX, _NY, _NZ):
            b[row * ROW_STRIDE + c: row * ROW_STRIDE + CHUNK] = 0.0
        if do_specular:  # only the specular term reads V
            if perspective:  # toward_viewer, lane by lane
                for k in range(CHUNK):
                    px, py, pz = b[_PX * ROW_STRIDE + k], b[_PY * ROW_STRIDE + k], b[_PZ * ROW_STRIDE + k]
                    distance = np.sqrt(px * px + py * py + pz * pz)
                    inverse = 1.0 / distance
                    b[_VX * ROW_STRIDE + k] = -px * inverse if distance > 0.0 else ox
                    b[_VY * ROW_STRIDE + k] = -py * inverse if distance > 0.0 else oy
                    b[_VZ * ROW_STRIDE + k] = -pz * inverse if distance > 0.0 else oz
            else:
                for k in range(CHUNK):
                    b[_VX * ROW_STRIDE + k], b[_VY * ROW_STRIDE + k], b[_VZ * ROW_STRIDE + k] = ox, oy, oz
        for k in range(CHUNK):
            b[_RED * ROW_STRIDE + k], b[_GREEN * ROW_STRIDE + k], b[_BLUE * ROW_STRIDE + k] = ka_r, ka_g, ka_b
        for i in range(lights.shape[0]):
            in_r, in_g, in_b = lights[i, INTENSITY], lights[i, INTENSITY + 1], lights[i, INTENSITY + 2]
            if do_shadows:  # light_vectors and shadow_factors filled lvec and shadow
                for k in range(c):
                    w = c0 + k if whole_batch else which[c0 + k]
                    b[_LX * ROW_STRIDE + k], b[_LY * ROW_STRIDE + k] = lvec[w, i, 0], lvec[w, i, 1]
                    b[_LZ * ROW_STRIDE + k], b[_SCALE * ROW_STRIDE + k] = lvec[w, i, 2], lvec[w, i, 3]
                    b[_SR * ROW_STRIDE + k], b[_SG * ROW_STRIDE + k] = shadow[w, i, 0], shadow[w, i, 1]
                    b[_SB * ROW_STRIDE + k] = shadow[w, i, 2]
                for row in (_LX, _LY, _LZ, _SCALE, _SR, _SG, _SB):
                    b[row * ROW_STRIDE + c: row * ROW_STRIDE + CHUNK] = 0.0
            elif lights[i, KIND] == DIRECTIONAL:  # light_vectors, lane by lane
                for k in range(CHUNK):
                    b[_LX * ROW_STRIDE + k] = -lights[i, DIRECTION]
                    b[_LY * ROW_STRIDE + k] = -lights[i, DIRECTION + 1]
                    b[_LZ * ROW_STRIDE + k] = -lights[i, DIRECTION + 2]
                    b[_SCALE * ROW_STRIDE + k] = 1.0
            else:
                x, y, z = lights[i, POSITION], lights[i, POSITION + 1], lights[i, POSITION + 2]
                a0, a1, a2 = lights[i, ATTENUATION], lights[i, ATTENUATION + 1], lights[i, ATTENUATION + 2]
                for k in range(CHUNK):
                    px, py, pz = b[_PX * ROW_STRIDE + k], b[_PY * ROW_STRIDE + k], b[_PZ * ROW_STRIDE + k]
                    dx, dy, dz = x - px, y - py, z - pz
                    d = np.sqrt(dx * dx + dy * dy + dz * dz)
                    inverse = 1.0 / d
                    # at distance 0 these are NaN, and scale 0 leaves the point unlit
                    b[_LX * ROW_STRIDE + k] = (x - px) * inverse
                    b[_LY * ROW_STRIDE + k] = (y - py) * inverse
                    b[_LZ * ROW_STRIDE + k] = (z - pz) * inverse
                    if do_attenuation:  # lights.attenuation_factor, as selects
                        denominator = a0 + a1 * d + a2 * d * d
                        f = 1.0 / denominator
                        f = f if f < 1.0 else 1.0  # min(1.0, f)
                        f = 1.0 if denominator <= 0.0 else f
                        b[_SCALE * ROW_STRIDE + k] = 0.0 if d == 0.0 else f
                    else:
                        b[_SCALE * ROW_STRIDE + k] = 0.0 if d == 0.0 else 1.0
                if do_spot and lights[i, KIND] == SPOT:
                    for k in range(c):
                        if b[_SCALE * ROW_STRIDE + k] != 0.0:
                            px, py, pz = b[_PX * ROW_STRIDE + k], b[_PY * ROW_STRIDE + k], b[_PZ * ROW_STRIDE + k]
                            b[_SCALE * ROW_STRIDE + k] *= warn_factor(lights, i, -(x - px), -(y - py), -(z - pz))
            _lit_lanes(b, in_r, in_g, in_b, do_shadows)
            if do_diffuse:
                _add_where_lit(b, _NDL, kd_r, kd_g, kd_b)
            if not do_specular:
                continue
            if specular_model == SPECULAR_PHONG:  # V.R, R = 2(N.L)N - L
                for k in range(CHUNK):
                    nx, ny, nz = b[_NX * ROW_STRIDE + k], b[_NY * ROW_STRIDE + k], b[_NZ * ROW_STRIDE + k]
                    lx, ly, lz = b[_LX * ROW_STRIDE + k], b[_LY * ROW_STRIDE + k], b[_LZ * ROW_STRIDE + k]
                    vx, vy, vz = b[_VX * ROW_STRIDE + k], b[_VY * ROW_STRIDE + k], b[_VZ * ROW_STRIDE + k]
                    d = b[_NDL * ROW_STRIDE + k]
                    cos_phi = vx * (2.0 * d * nx - lx) + vy * (2.0 * d * ny - ly) + vz * (2.0 * d * nz - lz)
                    b[_ON * ROW_STRIDE + k] = 1.0 if (b[_ON * ROW_STRIDE + k] != 0.0) & (cos_phi > 0.0) else 0.0
                    b[_BASE * ROW_STRIDE + k] = cos_phi
                    b[_POWER * ROW_STRIDE + k] = 1.0
            else:  # N.H, H = L + V
                for k in range(CHUNK):
                    nx, ny, nz = b[_NX * ROW_STRIDE + k], b[_NY * ROW_STRIDE + k], b[_NZ * ROW_STRIDE + k]
                    hx = b[_LX * ROW_STRIDE + k] + b[_VX * ROW_STRIDE + k]
                    hy = b[_LY * ROW_STRIDE + k] + b[_VY * ROW_STRIDE + k]
                    hz = b[_LZ * ROW_STRIDE + k] + b[_VZ * ROW_STRIDE + k]
                    h_length = np.sqrt(hx * hx + hy * hy + hz * hz)
                    dot = nx * hx + ny * hy + nz * hz
                    cos_phi = dot / h_length if h_length > 0.0 else 0.0
                    b[_ON * ROW_STRIDE + k] = 1.0 if (b[_ON * ROW_STRIDE + k] != 0.0) & (cos_phi > 0.0) else 0.0
                    b[_BASE * ROW_STRIDE + k] = cos_phi
                    b[_POWER * ROW_STRIDE + k] = 1.0
            # specular_power's repeated squaring, the same products in the same order
            e = int(shininess)
            while e > 0:
                if e & 1:
                    for k in range(CHUNK):
                        b[_POWER * ROW_STRIDE + k] *= b[_BASE * ROW_STRIDE + k]
                for k in range(CHUNK):
                    b[_BASE * ROW_STRIDE + k] *= b[_BASE * ROW_STRIDE + k]
                e >>= 1
            if f0 >= 0.0:
                for k in range(CHUNK):
                    b[_POWER * ROW_STRIDE + k] *= f0 + (1.0 - f0) * (1.0 - b[_NDL * ROW_STRIDE + k]) ** 5
            _add_where_lit(b, _POWER, ks_r, ks_g, ks_b)
        for k in range(c):
            w = c0 + k if whole_batch else which[c0 + k]
            if owner[w] >= 0:
                out[w, 0] = b[_RED * ROW_STRIDE + k]
                out[w, 1] = b[_GREEN * ROW_STRIDE + k]
                out[w, 2] = b[_BLUE * ROW_STRIDE + k]


@njit(cache=True, error_model="numpy")
def illuminate(
    count,
    normals,  # (n, 3) unit shading normals, after any two-sided flip
    views,  # (n, 3) unit vectors toward the viewer
    owner, material,  # point k has material material[owner[k]]; skipped (out and terms untouched) where owner < 0
    lvec,  # (n, L, 4) from light_vectors
    shadow,  # (n, L, 3) S_i from shadow_factors (read only with do_shadows)
    materials,  # the material table
    ambient,  # (3,) I_a, already zero when the ambient effect is off
    lights,  # (L, LIGHT_COLUMNS) light table
    do_diffuse, do_specular, specular_model, do_shadows,
    out,  # (n, 3) radiance
    terms,  # (n, 1 + 2L, 3): ambient, then diffuse and specular of each light; or (n, 0, 3)
):
    """The radiance (r, g, b) at each of `count` surface points."""
    with_terms = terms.shape[1] > 0
    for k in range(count):
        if owner[k] < 0:
            continue
        m = material[owner[k]]
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        vx, vy, vz = views[k, 0], views[k, 1], views[k, 2]
        red = materials[m, KA] * ambient[0]
        green = materials[m, KA + 1] * ambient[1]
        blue = materials[m, KA + 2] * ambient[2]
        if with_terms:
            terms[k, :, :] = 0.0
            terms[k, 0, 0], terms[k, 0, 1], terms[k, 0, 2] = red, green, blue
        shininess = materials[m, SHININESS]
        f0 = materials[m, FRESNEL]
        for i in range(lights.shape[0]):
            lx, ly, lz, scale = lvec[k, i, 0], lvec[k, i, 1], lvec[k, i, 2], lvec[k, i, 3]
            if scale == 0.0:
                continue  # outside a spot's cone, or L undefined (the light on the point)
            n_dot_l = nx * lx + ny * ly + nz * lz
            if n_dot_l <= 0.0:
                continue  # no diffuse, and spec_i = 0 where N.L <= 0
            sr, sg, sb = 1.0, 1.0, 1.0
            if do_shadows:
                sr, sg, sb = shadow[k, i, 0], shadow[k, i, 1], shadow[k, i, 2]
                if sr == 0.0 and sg == 0.0 and sb == 0.0:
                    continue
            ir = scale * sr * lights[i, INTENSITY]
            ig = scale * sg * lights[i, INTENSITY + 1]
            ib = scale * sb * lights[i, INTENSITY + 2]
            if do_diffuse:
                dr = ir * materials[m, KD] * n_dot_l
                dg = ig * materials[m, KD + 1] * n_dot_l
                db = ib * materials[m, KD + 2] * n_dot_l
                red += dr
                green += dg
                blue += db
                if with_terms:
                    terms[k, 1 + 2 * i, 0], terms[k, 1 + 2 * i, 1], terms[k, 1 + 2 * i, 2] = dr, dg, db
            if do_specular:
                cos_phi = specular_cosine(nx, ny, nz, lx, ly, lz, vx, vy, vz, n_dot_l, specular_model)
                if cos_phi > 0.0:
                    spec = specular_power(cos_phi, shininess)
                    if f0 >= 0.0:
                        spec *= f0 + (1.0 - f0) * (1.0 - n_dot_l) ** 5
                    sr = ir * materials[m, KS] * spec
                    sg = ig * materials[m, KS + 1] * spec
                    sb = ib * materials[m, KS + 2] * spec
                    red += sr
                    green += sg
                    blue += sb
                    if with_terms:
                        terms[k, 2 + 2 * i, 0], terms[k, 2 + 2 * i, 1], terms[k, 2 + 2 * i, 2] = sr, sg, sb
        out[k, 0], out[k, 1], out[k, 2] = red, green, blue


@njit(cache=True, error_model="numpy")
def illuminate_batch(count, points, normals, owner, material, perspective, ortho_v, views, lvec, shadow, materials,
                     ambient, lights, do_diffuse, do_specular, specular_model, do_attenuation, do_spot, do_shadows,
                     out, terms):
    """The radiance (and terms, where `terms` has room for them) at `count` camera-relative
    points with unit normals: light by light over the whole batch where its points
    share one material (`_illuminate_one_material`); without shadows, light by light
    over each material's points where there are MATERIAL_GROUP of them or more; point by
    point otherwise (V, `light_vectors`, `illuminate`): the same radiance to the bit
    either way. With do_shadows, lvec and shadow come filled (light_vectors, then
    shadows.shadow_factors); otherwise views and lvec are scratch. The choice is made
    here, not inside `illuminate`: there, the untaken branch alone made the A-buffer's
    `sample`-rate shading (a batch per pixel) 7% slower."""
    if terms.shape[1] == 0 and count >= LIGHT_BY_LIGHT_BATCH:
        m0 = _one_material(count, owner, material)
        if m0 >= 0 and (not do_specular or _whole_power(materials[m0, SHININESS])):
            whole_batch = np.empty(0, dtype=np.int64)
            _illuminate_one_material(count, whole_batch, points, normals, owner, m0, perspective, ortho_v, lvec, shadow,
                                     materials, ambient, lights, do_diffuse, do_specular, specular_model,
                                     do_attenuation, do_spot, do_shadows, out)
            return
        # With shadows the light vectors and shadow factors come filled, and copying them
        # into the rows costs what the rows save (docs/decisions/code-history.md).
        if m0 < 0 and not do_shadows:
            which, bounds = _material_groups(count, owner, material, materials, do_specular)
            rest = owner.copy()
            for m in range(materials.shape[0]):
                size = bounds[m + 1] - bounds[m]
                if size < MATERIAL_GROUP:
                    continue
                group = which[bounds[m]:bounds[m + 1]]
                _illuminate_one_material(size, group, points, normals, owner, m, perspective, ortho_v, lvec, shadow,
                                         materials, ambient, lights, do_diffuse, do_specular, specular_model,
                                         do_attenuation, do_spot, do_shadows, out)
                for k in range(size):
                    rest[group[k]] = -1
            owner = rest  # what is left goes point by point
    for k in range(count if do_specular else 0):  # only the specular term reads V
        if owner[k] < 0:
            continue
        views[k, 0], views[k, 1], views[k, 2] = toward_viewer(points[k, 0], points[k, 1], points[k, 2], perspective,
                                                              ortho_v[0], ortho_v[1], ortho_v[2])
    if not do_shadows:
        light_vectors(count, points, owner, lights, do_attenuation, do_spot, lvec)
    illuminate(count, normals, views, owner, material, lvec, shadow, materials, ambient, lights,
               do_diffuse, do_specular, specular_model, do_shadows, out, terms)
