"""Light sources: point, directional and Warn spotlights, with intensity attenuation.

Sources: the seed's "Intensity Attenuation" (Eq. 14-12, f(d) = min(1, 1/(a0 + a1 d +
a2 d^2))) and "Warn model" (studio lighting: a Phong-like exponent on the angle from
the spot's axis, cones and barn-door flaps); D. R. Warn, "Lighting Controls for
Synthetic Images", SIGGRAPH 1983. Conventions: DESIGN.md ("Attenuation", "Warn
spotlights") and SCENE_FORMAT.md (the light frame x', y', a).

The kernels never raise: a zero denominator gives f = 1, a light at distance 0 from a
point contributes nothing there (L is undefined), and Numba is told
error_model='numpy' so no division can raise ZeroDivisionError.
"""

from __future__ import annotations

import numpy as np
from numba import njit

POINT, DIRECTIONAL, SPOT = 0, 1, 2
_TYPE_CODES = {"point": POINT, "directional": DIRECTIONAL, "spot": SPOT}


# Columns of the light table: one row per light, so a kernel receives one array
# (Numba passes every array argument with reference counting, which costs more per
# call than the lighting itself when there are a dozen of them).
KIND = 0
POSITION = 1  # 3 columns, camera-relative
DIRECTION = 4  # 3 columns, unit: directional travel direction, spot axis a
INTENSITY = 7  # 3 columns, RGB I_l
ATTENUATION = 10  # 3 columns a0, a1, a2
EXPONENT = 13  # spot p
COS_CUTOFF = 14  # cos of the cone half-angle (0 for 90 degrees: no cone)
FRAME = 15  # 9 columns: rows x', y', a of the spot's frame
FLAPS = 24  # 6 columns: [lo, hi] for x', y', z'; -inf / inf where open
LIGHT_COLUMNS = 30


def pack_lights(lights, eye: np.ndarray) -> np.ndarray:
    """Every light of a scene as one (L, LIGHT_COLUMNS) float64 table, positions camera-relative."""
    table = np.zeros((len(lights), LIGHT_COLUMNS))
    table[:, FLAPS : FLAPS + 6 : 2] = -np.inf
    table[:, FLAPS + 1 : FLAPS + 6 : 2] = np.inf
    for k, light in enumerate(lights):
        row = table[k]
        row[KIND] = _TYPE_CODES[light.type]
        row[INTENSITY : INTENSITY + 3] = light.intensity
        row[ATTENUATION : ATTENUATION + 3] = light.attenuation
        if light.position is not None:
            row[POSITION : POSITION + 3] = np.asarray(light.position, dtype=np.float64) - eye
        if light.direction is not None:
            row[DIRECTION : DIRECTION + 3] = light.direction / np.linalg.norm(light.direction)
        if light.type == "spot":
            row[EXPONENT] = light.exponent
            row[COS_CUTOFF] = np.cos(np.radians(light.cutoff)) if light.cutoff < 90.0 else 0.0
            row[FRAME : FRAME + 9] = np.concatenate(light.frame())
            if light.flaps is not None:
                for axis, slab in enumerate((light.flaps.x, light.flaps.y, light.flaps.z)):
                    if slab is not None:
                        row[FLAPS + 2 * axis : FLAPS + 2 * axis + 2] = slab
    return table


@njit(cache=True, error_model="numpy")
def attenuation_factor(a0, a1, a2, d):
    """f(d) = min(1, 1/(a0 + a1 d + a2 d^2)); f = 1 where the denominator is 0."""
    denominator = a0 + a1 * d + a2 * d * d
    if denominator <= 0.0:
        return 1.0
    return min(1.0, 1.0 / denominator)


@njit(cache=True, error_model="numpy")
def warn_factor(lights, i, d0, d1, d2):
    """Warn's sp = cos(gamma)^p of light i for the vector d from the light to the point.

    0 outside the cone (gamma > cutoff), outside any flap slab, and behind the light
    (z' <= 0). d need not be normalised.
    """
    f = FRAME
    xp = d0 * lights[i, f + 0] + d1 * lights[i, f + 1] + d2 * lights[i, f + 2]
    yp = d0 * lights[i, f + 3] + d1 * lights[i, f + 4] + d2 * lights[i, f + 5]
    zp = d0 * lights[i, f + 6] + d1 * lights[i, f + 7] + d2 * lights[i, f + 8]
    if zp <= 0.0:
        return 0.0
    if xp < lights[i, FLAPS] or xp > lights[i, FLAPS + 1]:
        return 0.0
    if yp < lights[i, FLAPS + 2] or yp > lights[i, FLAPS + 3]:
        return 0.0
    if zp < lights[i, FLAPS + 4] or zp > lights[i, FLAPS + 5]:
        return 0.0
    length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    cos_gamma = zp / length
    if cos_gamma < lights[i, COS_CUTOFF]:
        return 0.0
    if lights[i, EXPONENT] == 0.0:
        return 1.0
    return cos_gamma ** lights[i, EXPONENT]
