"""Each illumination term against its closed form at a pixel, the attenuation guards, colour."""

from __future__ import annotations

import numpy as np
import pytest

from crossrender import renderer
from tests.camera_oracle import world_points_on

from .conftest import ortho_camera, toml_array

PLANE = """
[[meshes]]
name = "plane"
material = "m"
vertices = [[-20.0, -20.0, 0.0], [20.0, -20.0, 0.0], [20.0, 20.0, 0.0], [-20.0, 20.0, 0.0]]
faces = [[0, 1, 2, 3]]
"""


def material(ka=0.0, kd=0.0, ks=0.0, shininess=32.0, extra=""):
    return f"""
    [[materials]]
    name = "m"
    ka = {ka}
    kd = {kd}
    ks = {ks}
    shininess = {shininess}
    {extra}
    """


def point_light(position, intensity=1.0, attenuation=None):
    att = f"attenuation = {toml_array(attenuation)}" if attenuation is not None else ""
    return f"""
    [[lights]]
    type = "point"
    position = {toml_array(position)}
    intensity = {toml_array(intensity)}
    {att}
    casts_shadows = false
    """


def surface_points(scene):
    """World position of each pixel centre's hit on the plane z = 0 (orthographic camera down -z)."""
    return world_points_on(scene.camera, 2, 0.0)


CAMERA = ortho_camera(width=16, height=16, ortho_height=8.0, eye=(0.0, 0.0, 5.0))


def test_ambient_term_is_ka_ia(make_scene):
    scene = make_scene(CAMERA, material(ka=[0.5, 0.25, 1.0]), "[ambient]\nintensity = [0.2, 0.4, 0.6]", PLANE)
    frame = renderer.render(scene)
    np.testing.assert_allclose(frame.radiance, np.broadcast_to([0.1, 0.1, 0.6], frame.radiance.shape), rtol=1e-6)


def test_lambertian_plane_under_a_point_light(make_scene):
    light = np.array([0.7, -0.4, 2.0])
    scene = make_scene(CAMERA, material(kd=0.8), point_light(light, intensity=3.0), PLANE)
    frame = renderer.render(scene)
    p = surface_points(scene)
    to_light = light - p
    d = np.linalg.norm(to_light, axis=-1)
    expected = 0.8 * 3.0 * (to_light[..., 2] / d) / d**2  # kd I_l (N.L) / d^2
    np.testing.assert_allclose(frame.radiance[..., 0], expected, rtol=2e-6)
    np.testing.assert_allclose(frame.normal[..., 2], 1.0)


@pytest.mark.parametrize("form", ["phong", "blinn"])
def test_specular_term_closed_form(make_scene, form):
    light = np.array([1.0, 0.5, 3.0])
    ns = 20.0
    scene = make_scene(
        CAMERA, f'[render]\nspecular = "{form}"', material(ks=0.6, shininess=ns),
        point_light(light, attenuation=[1.0, 0.0, 0.0]), PLANE,
    )
    frame = renderer.render(scene)
    p = surface_points(scene)
    lvec = light - p
    lvec /= np.linalg.norm(lvec, axis=-1, keepdims=True)
    n = np.array([0.0, 0.0, 1.0])
    v = np.array([0.0, 0.0, 1.0])  # orthographic: toward the viewer everywhere
    if form == "phong":
        r = 2.0 * lvec[..., 2:3] * n - lvec
        cos_phi = r @ v
    else:
        h = lvec + v
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        cos_phi = h @ n
    expected = 0.6 * np.maximum(cos_phi, 0.0) ** ns
    np.testing.assert_allclose(frame.radiance[..., 1], expected, rtol=1e-5, atol=1e-7)
    # the highlight peaks where the closed form says it does
    assert np.unravel_index(np.argmax(frame.radiance[..., 1]), expected.shape) == np.unravel_index(
        np.argmax(expected), expected.shape
    )


def test_phong_and_blinn_differ_away_from_the_mirror_direction(make_scene):
    light = [3.0, 0.0, 3.0]
    images = {}
    for form in ("phong", "blinn"):
        scene = make_scene(CAMERA, f'[render]\nspecular = "{form}"', material(ks=1.0, shininess=10.0),
                           point_light(light, attenuation=[1.0, 0.0, 0.0]), PLANE)
        images[form] = renderer.render(scene).radiance[..., 0]
    assert np.abs(images["phong"] - images["blinn"]).max() > 0.05


def test_fresnel_w_theta_is_schlick_times_ks(make_scene):
    light = np.array([0.0, 0.0, 2.0])
    extra = "fresnel = 0.04"
    scene = make_scene(CAMERA, material(ks=1.0, shininess=1.0, extra=extra), point_light(light, attenuation=[1, 0, 0]), PLANE)
    frame = renderer.render(scene)
    p = surface_points(scene)
    lvec = light - p
    lvec /= np.linalg.norm(lvec, axis=-1, keepdims=True)
    cos_theta = lvec[..., 2]
    h = lvec + np.array([0.0, 0.0, 1.0])
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    w = 0.04 + 0.96 * (1.0 - cos_theta) ** 5
    np.testing.assert_allclose(frame.radiance[..., 0], w * h[..., 2], rtol=1e-5)


@pytest.mark.parametrize(
    "attenuation, f_of_d",
    [
        ([0.0, 0.0, 1.0], lambda d: np.minimum(1.0, 1.0 / d**2)),
        ([1.0, 0.5, 0.25], lambda d: 1.0 / (1.0 + 0.5 * d + 0.25 * d**2)),
        ([0.1, 0.0, 0.0], lambda d: np.ones_like(d)),  # min(1, 1/0.1) = 1: the clamp
        ([0.0, 0.0, 0.0], lambda d: np.ones_like(d)),  # zero denominator: f = 1, never a raise
        ([0.0, 2.0, 0.0], lambda d: np.minimum(1.0, 1.0 / (2.0 * d))),
    ],
)
def test_attenuation_function_and_its_guards(make_scene, attenuation, f_of_d):
    light = np.array([0.3, 0.2, 0.4])  # close to the plane, so the clamp matters
    scene = make_scene(CAMERA, material(kd=1.0), point_light(light, intensity=1.0, attenuation=attenuation), PLANE)
    frame = renderer.render(scene)
    p = surface_points(scene)
    to_light = light - p
    d = np.linalg.norm(to_light, axis=-1)
    np.testing.assert_allclose(frame.radiance[..., 2], f_of_d(d) * to_light[..., 2] / d, rtol=2e-6)


def test_a_light_on_the_surface_contributes_nothing_there_and_nothing_is_nan(make_scene):
    # the pixel centre (7.5, 7.5) samples world (-0.25, 0.25); put the light exactly there
    light = [-0.25, 0.25, 0.0]
    scene = make_scene(CAMERA, material(kd=1.0, ks=1.0), point_light(light, attenuation=[0, 0, 0]), PLANE)
    frame = renderer.render(scene)
    assert np.isfinite(frame.radiance).all()
    np.testing.assert_array_equal(frame.radiance[7, 7], 0.0)


def test_directional_light_is_not_attenuated(make_scene):
    light = """
    [[lights]]
    type = "directional"
    direction = [0.0, -1.0, -1.0]
    intensity = 2.0
    casts_shadows = false
    """
    frame = renderer.render(make_scene(CAMERA, material(kd=0.5), light, PLANE))
    np.testing.assert_allclose(frame.radiance, 0.5 * 2.0 * np.cos(np.radians(45.0)), rtol=1e-6)
    assert "attenuation" not in frame.effects["simulated"]


def test_several_lights_add_and_terms_trace_each_light(make_scene):
    lights = point_light([1.0, 1.0, 2.0], intensity=2.0) + point_light([-2.0, 0.0, 3.0], intensity=[0.0, 1.0, 3.0])
    scene = make_scene(CAMERA, material(ka=1.0, kd=0.7, ks=0.3), "[ambient]\nintensity = 0.05", lights, PLANE)
    frame = renderer.render(scene, terms=True)
    assert set(frame.terms) == {"ambient", "light0.diffuse", "light0.specular", "light1.diffuse", "light1.specular"}
    total = sum(frame.terms.values())
    np.testing.assert_allclose(frame.radiance, total, rtol=1e-5)
    assert frame.terms["light1.diffuse"][..., 0].max() == 0.0  # light 1 has no red
    single = make_scene(CAMERA, material(ka=1.0, kd=0.7, ks=0.3), point_light([1.0, 1.0, 2.0], intensity=2.0), PLANE)
    alone = renderer.render(single)
    np.testing.assert_allclose(alone.radiance, frame.terms["light0.diffuse"] + frame.terms["light0.specular"], rtol=1e-5)


def test_blue_surface_reflects_only_blue(make_scene):
    scene = make_scene(CAMERA, material(ka=[0.0, 0.0, 0.3], kd=[0.0, 0.0, 0.8], ks=0.0), "[ambient]\nintensity = 0.5",
                       point_light([0.0, 0.0, 2.0], intensity=4.0), PLANE)
    frame = renderer.render(scene)
    assert (frame.radiance[..., :2] == 0.0).all()
    assert (frame.radiance[..., 2] > 0.15).all()


def test_switched_off_effects_do_not_run(make_scene):
    base = (CAMERA, material(kd=0.5, ks=0.5), point_light([0.5, 0.5, 1.5], attenuation=[0, 0, 1]), PLANE)
    with_all = renderer.render(make_scene(*base))
    assert {"diffuse", "specular", "attenuation"} <= set(with_all.effects["simulated"])
    off = renderer.render(make_scene(*base, "[effects]\nspecular = false\nattenuation = false"))
    assert "specular" not in off.effects["simulated"]
    assert off.effects["skipped"]["specular"] == "switched off in [effects]"
    # the same picture as a scene without specular and with f(d) = 1
    plain = renderer.render(make_scene(CAMERA, material(kd=0.5), point_light([0.5, 0.5, 1.5], attenuation=[1, 0, 0]), PLANE))
    np.testing.assert_array_equal(off.radiance, plain.radiance)
    assert not np.array_equal(off.radiance, with_all.radiance)


def test_depth_buffer_frames_say_what_they_did_not_simulate(make_scene):
    glass = material(kd=0.5, extra="kt = 0.5")
    light = """
    [[lights]]
    type = "point"
    position = [0.0, 0.0, 3.0]
    """
    frame = renderer.render(make_scene(CAMERA, glass, light, PLANE, PLANE.replace('"plane"', '"second"')))
    skipped = frame.effects["skipped"]
    assert "transparency" in skipped and "opaque" in skipped["transparency"]
    assert "transparency" not in frame.effects["simulated"]
    assert "shadows" in frame.effects["simulated"]
    assert frame.counters["shadow_maps"] == 6  # a point light: a cube map


@pytest.mark.parametrize("n", [0.0, 1.0, 2.0, 5.0, 32.0, 100.0, 255.0, 4096.0, 2.5, 4097.0, 0.25])
def test_specular_power_agrees_with_pow(n):
    # repeated squaring for whole exponents must stay within a few ulps of pow; the
    # others fall back to pow itself
    from crossrender.renderer.illumination import specular_power

    x = np.concatenate([np.linspace(0.0, 1.0, 1001), [1e-3, 0.999999, 0.5 ** 0.5]])
    ours = np.array([specular_power(v, n) for v in x])
    expected = np.array([float(v) ** n for v in x])  # libm's pow, as the kernels' fallback calls it
    tiny = expected < 1e-290  # near underflow the ulp is not relative
    np.testing.assert_allclose(ours[~tiny], expected[~tiny], rtol=1e-12 if n <= 255 else 1e-11)
    assert np.all(np.abs(ours[tiny] - expected[tiny]) < 1e-290)
    if n != np.floor(n) or n > 4096:
        assert np.array_equal(ours, expected)


def _model_inputs(seed, count):
    """Camera-relative points with unit normals, lit by a point light (one of the points
    exactly on it), a directional light and a spot light; the tables and shadow factors."""
    from crossrender.renderer.illumination import (
        FRESNEL,
        KA,
        KD,
        KS,
        MATERIAL_COLUMNS,
        SHININESS,
    )
    from crossrender.renderer.lights import pack_lights
    from crossrender.scenes.model import Light

    rng = np.random.default_rng(seed)
    points = rng.uniform(-1.0, 1.0, (count, 3)) + np.array([0.0, 0.0, -3.0])
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lights = [
        Light(type="point", intensity=rng.uniform(0, 2, 3), position=np.array([0.3, 0.8, -2.5]),
              attenuation=(1.0, 0.2, 0.05)),
        Light(type="directional", intensity=rng.uniform(0, 2, 3), direction=np.array([0.2, -1.0, -0.3])),
        Light(type="spot", intensity=rng.uniform(0, 2, 3), position=np.array([0.0, 2.0, -3.0]),
              direction=np.array([0.0, -1.0, 0.0]), exponent=4.0, cutoff=40.0, attenuation=(0.5, 0.0, 0.1)),
    ]
    table = pack_lights(lights, np.zeros(3))
    points[3] = lights[0].position  # the light on the point: L undefined, no contribution
    shadow = rng.uniform(0.0, 1.0, (count, len(lights), 3))
    shadow[::5] = 0.0  # wholly in shadow
    owner = np.arange(count, dtype=np.int64)
    owner[::9] = -1  # a one-sided surface seen from behind: left as it was
    materials = np.zeros((2, MATERIAL_COLUMNS))
    materials[:, KA:KA + 3] = rng.uniform(0, 1, (2, 3))
    materials[:, KD:KD + 3] = rng.uniform(0, 1, (2, 3))
    materials[:, KS:KS + 3] = rng.uniform(0, 1, (2, 3))
    return points, normals, owner, shadow, materials, rng.uniform(0, 0.3, 3), table, SHININESS, FRESNEL


@pytest.mark.parametrize("shininess", [0.0, 1.0, 32.0, 127.0, 4096.0])
@pytest.mark.parametrize("fresnel", [-1.0, 0.04])
def test_one_material_batches_on_vectors_are_the_point_by_point_model(shininess, fresnel):
    """A batch of one material takes illuminate_batch's light-by-light path on vectors,
    which finds V and the light vectors itself; asking for the terms takes the
    point-by-point loop (toward_viewer, light_vectors, illuminate). Their radiance must
    be the same to the bit, for both specular models and projections, with and without
    shadows, attenuation and spots, either term alone, and the points that are not lit
    must be left as they were."""
    from crossrender.renderer.illumination import (
        SPECULAR_BLINN,
        SPECULAR_PHONG,
        illuminate_batch,
        light_vectors,
        toward_viewer,
    )

    count = 301
    points, normals, owner, shadow, materials, ambient, lights, shininess_column, fresnel_column = (
        _model_inputs(int(shininess) + 7, count))
    materials[:, shininess_column] = shininess
    materials[:, fresnel_column] = fresnel
    material = np.zeros(count, dtype=np.int64)  # every point material 0: the vector path
    ortho_v = np.array([0.0, 0.0, 1.0])
    n_lights = lights.shape[0]
    cases = 0
    for model in (SPECULAR_PHONG, SPECULAR_BLINN):
        for perspective in (True, False):
            for do_diffuse, do_specular, do_shadows in ((True, True, False), (True, True, True), (False, True, True),
                                                        (True, False, False), (False, True, False)):
                for do_attenuation, do_spot in ((True, True), (False, False)):
                    lvec = np.full((count, n_lights, 4), np.nan)
                    if do_shadows:  # as shading.light_points fills them before the model
                        light_vectors(count, points, owner, lights, do_attenuation, do_spot, lvec)
                        if model == SPECULAR_BLINN:  # H = L + V = 0: Blinn's cos_phi is 0, not NaN
                            for k in range(0, count, 11):
                                v = toward_viewer(*points[k], perspective, *ortho_v)
                                lvec[k, 0, :3] = -np.array(v)
                    flags = (do_diffuse, do_specular, model, do_attenuation, do_spot, do_shadows)
                    fast = np.full((count, 3), -7.0)
                    loop = np.full((count, 3), -7.0)
                    for out, terms in ((fast, np.zeros((count, 0, 3))), (loop, np.zeros((count, 1 + 2 * n_lights, 3)))):
                        illuminate_batch(count, points, normals, owner, material, perspective, ortho_v,
                                         np.full((count, 3), np.nan), lvec.copy(), shadow, materials, ambient, lights,
                                         *flags, out, terms)
                    np.testing.assert_array_equal(fast, loop)
                    assert (fast[owner < 0] == -7.0).all() and (fast[owner >= 0] != -7.0).all()
                    assert np.isfinite(fast).all()
                    cases += 1
    assert cases == 2 * 2 * 5 * 2


@pytest.mark.parametrize("layout", ["runs", "interleaved"])
def test_batches_of_several_materials_go_light_by_light_a_material_at_a_time(layout):
    """Without shadows, a batch whose points have several materials takes the
    light-by-light path for each material with enough points and a whole exponent, and
    the point-by-point loop for the rest: a material of few points, one whose exponent
    is not whole, the points not lit. Their radiance must be the point-by-point loop's to
    the bit (as there, by asking it for the terms), with the points that are not lit
    left as they were."""
    from crossrender.renderer.illumination import (
        FRESNEL,
        KA,
        KD,
        KS,
        MATERIAL_COLUMNS,
        MATERIAL_GROUP,
        SHININESS,
        SPECULAR_BLINN,
        SPECULAR_PHONG,
        _material_groups,
        illuminate_batch,
    )

    count = 700
    points, normals, owner, shadow, _, ambient, lights, _, _ = _model_inputs(23, count)
    rng = np.random.default_rng(5)
    materials = np.zeros((5, MATERIAL_COLUMNS))
    for column in (KA, KD, KS):
        materials[:, column:column + 3] = rng.uniform(0, 1, (5, 3))
    materials[:, SHININESS] = [32.0, 7.5, 4096.0, 1.0, 64.0]
    materials[:, FRESNEL] = [-1.0, -1.0, 0.04, -1.0, -1.0]
    few = MATERIAL_GROUP - 1  # material 3: too few points for the rows
    if layout == "runs":
        material = np.concatenate([np.full(250, 0), np.full(100, 1), np.full(200, 2), np.full(few, 3),
                                   np.full(count - 550 - few, 4)])
    else:
        material = np.array([0, 2, 4, 1] * (count // 4 + 1))[:count]
        material[rng.choice(count, few, replace=False)] = 3
    which, bounds = _material_groups(count, owner, material, materials, True)
    for m in range(5):  # each material's lit points in batch order, those of 7.5 left out
        expected = np.flatnonzero((owner >= 0) & (material == m)) if m != 1 else []
        np.testing.assert_array_equal(which[bounds[m]:bounds[m + 1]], expected)
    assert bounds[4] - bounds[3] == np.count_nonzero(owner[material == 3] >= 0) < MATERIAL_GROUP
    ortho_v = np.array([0.0, 0.0, 1.0])
    n_lights = lights.shape[0]
    for model in (SPECULAR_PHONG, SPECULAR_BLINN):
        for perspective in (True, False):
            for do_diffuse, do_specular in ((True, True), (True, False), (False, True)):
                flags = (do_diffuse, do_specular, model, True, True, False)
                fast = np.full((count, 3), -7.0)
                loop = np.full((count, 3), -7.0)
                for out, terms in ((fast, np.zeros((count, 0, 3))), (loop, np.zeros((count, 1 + 2 * n_lights, 3)))):
                    illuminate_batch(count, points, normals, owner, material, perspective, ortho_v,
                                     np.full((count, 3), np.nan), np.full((count, n_lights, 4), np.nan), shadow,
                                     materials, ambient, lights, *flags, out, terms)
                np.testing.assert_array_equal(fast, loop)
                assert (fast[owner < 0] == -7.0).all() and (fast[owner >= 0] != -7.0).all()
                assert np.isfinite(fast).all()
