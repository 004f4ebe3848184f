"""Warn spotlights: cos(gamma)^p, the cone, the flaps in the light's own frame."""

from __future__ import annotations

import numpy as np
import pytest

from crossrender import renderer

from .conftest import ortho_camera, toml_array
from .test_illumination import PLANE, material, surface_points

CAMERA = ortho_camera(width=24, height=24, ortho_height=8.0, eye=(0.0, 0.0, 5.0))


def spot(position, direction, exponent=1.0, cutoff=90.0, flaps="", attenuation=(1.0, 0.0, 0.0)):
    return f"""
    [[lights]]
    type = "spot"
    position = {toml_array(position)}
    direction = {toml_array(direction)}
    intensity = 2.0
    exponent = {exponent}
    cutoff = {cutoff}
    attenuation = {toml_array(attenuation)}
    casts_shadows = false
    {flaps}
    """


def light_frame(direction):
    a = np.asarray(direction, float) / np.linalg.norm(direction)
    u = np.array([0.0, 1.0, 0.0]) if abs(a[1]) <= 0.999 else np.array([1.0, 0.0, 0.0])
    x = np.cross(u, a)
    x /= np.linalg.norm(x)
    return x, np.cross(a, x), a


def expected(scene, position, direction, exponent, cutoff_deg=90.0, slabs=None):
    p = surface_points(scene)
    d = p - position
    x, y, a = light_frame(direction)
    xp, yp, zp = d @ x, d @ y, d @ a
    cos_gamma = zp / np.linalg.norm(d, axis=-1)
    sp = np.where(zp > 0, np.maximum(cos_gamma, 0.0) ** exponent, 0.0)
    sp = np.where(cos_gamma >= np.cos(np.radians(cutoff_deg)), sp, 0.0)
    for axis, coordinate in zip("xyz", (xp, yp, zp)):
        if slabs and axis in slabs:
            lo, hi = slabs[axis]
            sp = np.where((coordinate >= lo) & (coordinate <= hi), sp, 0.0)
    to_light = -d / np.linalg.norm(d, axis=-1, keepdims=True)
    return 0.5 * 2.0 * sp * np.maximum(to_light[..., 2], 0.0)  # kd I sp (N.L), f = 1


@pytest.mark.parametrize("exponent", [0.0, 1.0, 10.0, 50.0])
def test_warn_intensity_falls_as_cos_gamma_to_the_p(make_scene, exponent):
    position, direction = np.array([0.5, -0.3, 2.0]), np.array([0.3, 0.2, -1.0])
    scene = make_scene(CAMERA, material(kd=0.5), spot(position, direction, exponent=exponent), PLANE)
    frame = renderer.render(scene)
    np.testing.assert_allclose(frame.radiance[..., 0], expected(scene, position, direction, exponent), rtol=1e-6, atol=1e-9)
    assert "spotlights" in frame.effects["simulated"]


def test_the_cone_cuts_light_beyond_the_cutoff(make_scene):
    position, direction = np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, -1.0])
    scene = make_scene(CAMERA, material(kd=0.5), spot(position, direction, exponent=2.0, cutoff=40.0), PLANE)
    frame = renderer.render(scene)
    want = expected(scene, position, direction, 2.0, cutoff_deg=40.0)
    np.testing.assert_allclose(frame.radiance[..., 0], want, rtol=1e-6, atol=1e-9)
    lit = frame.radiance[..., 0] > 0
    assert lit.any() and (~lit).any()
    # the lit disc has radius 2 tan(40 deg) around the axis
    p = surface_points(scene)
    radius = np.hypot(p[..., 0], p[..., 1])
    assert radius[lit].max() <= 2.0 * np.tan(np.radians(40.0)) + 1e-9


def test_flaps_are_slabs_in_the_lights_frame(make_scene):
    position, direction = np.array([0.2, 0.1, 2.0]), np.array([0.1, -0.2, -1.0])
    flaps = "flaps = { x = [-0.6, 1.0], y = [-0.4, 0.3] }"
    scene = make_scene(CAMERA, material(kd=0.5), spot(position, direction, flaps=flaps), PLANE)
    frame = renderer.render(scene)
    want = expected(scene, position, direction, 1.0, slabs={"x": (-0.6, 1.0), "y": (-0.4, 0.3)})
    np.testing.assert_allclose(frame.radiance[..., 0], want, rtol=1e-6, atol=1e-9)
    assert 0 < (frame.radiance[..., 0] > 0).sum() < 0.5 * frame.radiance[..., 0].size


def test_a_z_flap_limits_reach_along_the_axis(make_scene):
    position, direction = np.array([-3.0, 0.0, 1.0]), np.array([1.0, 0.0, -0.3])
    flaps = "flaps = { z = [0.0, 4.0] }"
    scene = make_scene(CAMERA, material(kd=0.5), spot(position, direction, flaps=flaps), PLANE)
    frame = renderer.render(scene)
    want = expected(scene, position, direction, 1.0, slabs={"z": (0.0, 4.0)})
    np.testing.assert_allclose(frame.radiance[..., 0], want, rtol=1e-6, atol=1e-9)
    assert (want == 0).any() and (want > 0).any()
