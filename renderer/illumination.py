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

from .shadows import shadow_factor
from .lights import ATTENUATION, DIRECTION, DIRECTIONAL, INTENSITY, KIND, POSITION, SPOT, attenuation_factor, warn_factor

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


@njit(cache=True, error_model="numpy", inline="always")
def light_vector(lights, i, px, py, pz, do_attenuation, do_spot):
    """Unit L toward light i from the point, and f(d) sp_i; scale 0 where the light
    contributes nothing (outside a spot's cone, or the light exactly on the point)."""
    if lights[i, KIND] == DIRECTIONAL:
        return -lights[i, DIRECTION], -lights[i, DIRECTION + 1], -lights[i, DIRECTION + 2], 1.0
    dx = lights[i, POSITION] - px
    dy = lights[i, POSITION + 1] - py
    dz = lights[i, POSITION + 2] - pz
    distance = np.sqrt(dx * dx + dy * dy + dz * dz)
    if distance == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    scale = 1.0
    if do_attenuation:
        scale = attenuation_factor(lights[i, ATTENUATION], lights[i, ATTENUATION + 1], lights[i, ATTENUATION + 2],
                                   distance)
    if do_spot and lights[i, KIND] == SPOT:
        scale *= warn_factor(lights, i, -dx, -dy, -dz)
    return dx / distance, dy / distance, dz / distance, scale


@njit(cache=True, error_model="numpy")
def shadow_factors(shadowing, lights, px, py, pz, nx, ny, nz, do_attenuation, do_spot, out):
    """S_i of every light at one point into out (L, 3), looked up only where the light
    could contribute (the tests `illuminate` makes before it reads them).

    Kept apart from `illuminate` and called by the kernels only when shadows are on:
    the shadow maps' tuple of arrays, passed through the inlined per-pixel model, cost
    Numba reference counting at every pixel even with shadows off (measured: 90 of the
    117 ms of a 1024x1024 frame with no light)."""
    for i in range(lights.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = 1.0, 1.0, 1.0
        lx, ly, lz, scale = light_vector(lights, i, px, py, pz, do_attenuation, do_spot)
        if scale == 0.0 or nx * lx + ny * ly + nz * lz <= 0.0:
            continue
        out[i, 0], out[i, 1], out[i, 2] = shadow_factor(shadowing, i, px, py, pz, nx, ny, nz, lx, ly, lz)


# inline: a call that passes arrays costs Numba reference counting per argument, more
# than the whole model costs for a pixel with no light
@njit(cache=True, error_model="numpy", inline="always")
def illuminate(
    px, py, pz,  # the surface point
    nx, ny, nz,  # unit shading normal, after any two-sided flip
    vx, vy, vz,  # unit vector toward the viewer
    m, materials,  # material index into the material table
    ambient,  # (3,) I_a, already zero when the ambient effect is off
    lights,  # (L, LIGHT_COLUMNS) light table
    shadow_s,  # (L, 3) S_i of each light at this point, from shadow_factors (read only with do_shadows)
    do_diffuse, do_specular, do_attenuation, do_spot, specular_model, do_shadows,
    terms,  # (1 + 2L, 3) filled with ambient, then diffuse and specular of each light; or (0, 3)
):
    """The radiance (r, g, b) at one surface point."""
    with_terms = terms.shape[0] > 0
    red = materials[m, KA] * ambient[0]
    green = materials[m, KA + 1] * ambient[1]
    blue = materials[m, KA + 2] * ambient[2]
    if with_terms:
        terms[:, :] = 0.0
        terms[0, 0], terms[0, 1], terms[0, 2] = red, green, blue
    shininess = materials[m, SHININESS]
    f0 = materials[m, FRESNEL]
    for i in range(lights.shape[0]):
        lx, ly, lz, scale = light_vector(lights, i, px, py, pz, do_attenuation, do_spot)
        if scale == 0.0:
            continue  # outside a spot's cone, or L undefined (the light on the point)
        n_dot_l = nx * lx + ny * ly + nz * lz
        if n_dot_l <= 0.0:
            continue  # no diffuse, and spec_i = 0 where N.L <= 0
        sr, sg, sb = 1.0, 1.0, 1.0
        if do_shadows:
            sr, sg, sb = shadow_s[i, 0], shadow_s[i, 1], shadow_s[i, 2]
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
                terms[1 + 2 * i, 0], terms[1 + 2 * i, 1], terms[1 + 2 * i, 2] = dr, dg, db
        if do_specular:
            if specular_model == SPECULAR_PHONG:
                rx = 2.0 * n_dot_l * nx - lx
                ry = 2.0 * n_dot_l * ny - ly
                rz = 2.0 * n_dot_l * nz - lz
                cos_phi = vx * rx + vy * ry + vz * rz
            else:
                hx = lx + vx
                hy = ly + vy
                hz = lz + vz
                h_length = np.sqrt(hx * hx + hy * hy + hz * hz)
                cos_phi = 0.0
                if h_length > 0.0:
                    cos_phi = (nx * hx + ny * hy + nz * hz) / h_length
            if cos_phi > 0.0:
                spec = cos_phi**shininess
                if f0 >= 0.0:
                    spec *= f0 + (1.0 - f0) * (1.0 - n_dot_l) ** 5
                sr = ir * materials[m, KS] * spec
                sg = ig * materials[m, KS + 1] * spec
                sb = ib * materials[m, KS + 2] * spec
                red += sr
                green += sg
                blue += sb
                if with_terms:
                    terms[2 + 2 * i, 0], terms[2 + 2 * i, 1], terms[2 + 2 * i, 2] = sr, sg, sb
    return red, green, blue
