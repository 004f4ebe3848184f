"""The pixel-centre estimator: deterministic direct lighting at every pixel centre, by Mitsuba.

For each pixel centre, a camera ray from Mitsuba's own sensor (`sample_ray` at
((i + 0.5)/W, (j + 0.5)/H)), Mitsuba's `ray_intersect`, and for *every* light (summed:
Mitsuba's built-in `direct` integrator samples one light per sample, which is not the
classic sum) the emitter's `sample_direction`, a shadow ray (`ray_test`), and the
diffuse term from the built-in `diffuse` BSDF's `eval` where it is exact (meshes
without vertex normals: DESIGN.md). No sampler, no randomness.

What the estimator computes itself, from Mitsuba's intersection data, because Mitsuba's
built-ins cannot express it: ka * I_a; the classic attenuation min(1, 1/(a0 + a1 d +
a2 d^2)) (the built-in point light is 1/d^2 without the clamp); Warn's spot factor
(cos^p, cone and flaps in SCENE_FORMAT.md's light frame); Phong and Blinn-Phong
specular with Schlick's W(theta); the diffuse term on meshes with vertex normals (the
built-in would test V.N); the two-sided flip. `Frame.source["checked"]` says, term by
term, which is which.

Back-face hits on culled meshes (closed, opaque) are skipped and the ray continues, per
DESIGN.md's table. Transparency (continuing camera rays and filtering shadow rays by kt)
is not implemented yet: a Frame whose effects include it is refused.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from scenes.frame import Frame

from .translate import MitsubaUnsupported, translate
from .variant import LLVM_VARIANT, select_variant


def _mitsuba(choice):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(choice.variant)
    return mi, dr


def _soa(value) -> np.ndarray:
    """A Dr.Jit 3-vector array as numpy (N, 3)."""
    array = np.asarray(value.numpy() if hasattr(value, "numpy") else value, dtype=np.float64)
    return array.T if array.ndim == 2 and array.shape[0] == 3 else array.reshape(-1, 3)


def _flat(value) -> np.ndarray:
    return np.asarray(value.numpy() if hasattr(value, "numpy") else value).reshape(-1)


def warn_factor(light, to_point: np.ndarray) -> np.ndarray:
    """Warn's cos(gamma)^p with cone and flaps in SCENE_FORMAT.md's light frame, for (N, 3)
    vectors from the light to the points."""
    a = light.direction / np.linalg.norm(light.direction)
    u = np.array([0.0, 1.0, 0.0]) if abs(a[1]) <= 0.999 else np.array([1.0, 0.0, 0.0])
    x = np.cross(u, a)
    x /= np.linalg.norm(x)
    y = np.cross(a, x)
    xp, yp, zp = to_point @ x, to_point @ y, to_point @ a
    length = np.linalg.norm(to_point, axis=1)
    cos_gamma = np.divide(zp, length, out=np.zeros_like(zp), where=length > 0)
    factor = np.where(zp > 0, np.maximum(cos_gamma, 0.0) ** light.exponent, 0.0)
    if light.cutoff < 90.0:
        factor = np.where(cos_gamma >= np.cos(np.radians(light.cutoff)), factor, 0.0)
    if light.flaps is not None:
        for slab, coordinate in ((light.flaps.x, xp), (light.flaps.y, yp), (light.flaps.z, zp)):
            if slab is not None:
                factor = np.where((coordinate >= slab[0]) & (coordinate <= slab[1]), factor, 0.0)
    return factor


def attenuation(light, distance: np.ndarray) -> np.ndarray:
    a0, a1, a2 = light.attenuation
    denominator = a0 + a1 * distance + a2 * distance * distance
    return np.where(denominator > 0, np.minimum(1.0, 1.0 / np.where(denominator > 0, denominator, 1.0)), 1.0)


def render_center(scene, effects: set) -> Frame:
    if "transparency" in effects:
        raise MitsubaUnsupported("transparency is not simulated by the Mitsuba pixel-centre estimator yet")
    choice = select_variant()
    if choice.variant != LLVM_VARIANT:
        raise MitsubaUnsupported(f"the pixel-centre estimator needs {LLVM_VARIANT} ({choice.reason})")
    timings = {}
    clock = time.perf_counter_ns()
    mi, dr = _mitsuba(choice)
    tr = translate(scene, mi, dr)
    timings["translation"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()
    camera = scene.camera
    width, height = camera.width, camera.height
    sensor = tr.mi_scene.sensors()[0]
    index = dr.arange(mi.UInt32, width * height)
    film_x = (mi.Float(index % width) + 0.5) / width
    film_y = (mi.Float(index // width) + 0.5) / height
    ray, _ = sensor.sample_ray(0.0, 0.0, mi.Point2f(film_x, film_y), mi.Point2f(0.5, 0.5))
    pointers = [mi.ShapePtr(m) for m in tr.meshes]
    forward = np.asarray(camera.target, dtype=np.float64) - camera.eye
    forward /= np.linalg.norm(forward)

    # first hit that counts: past back faces of closed opaque meshes
    cullable = [bool(m.closed and scene.materials[m.material].opaque) for m in scene.meshes]
    si = tr.mi_scene.ray_intersect(ray)
    for _ in range(64):
        mesh_of = _mesh_index(si, pointers)
        back = _flat(dr.dot(si.n, ray.d)) >= 0.0
        culled = back & np.isin(mesh_of, np.flatnonzero(cullable)) & (mesh_of >= 0)
        if not culled.any():
            break
        mask = mi.Bool(culled)
        next_ray = si.spawn_ray(ray.d)
        ray = dr.select(mask, next_ray, ray)
        si = dr.select(mask, tr.mi_scene.ray_intersect(ray, mask), si)
    timings["intersection"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()

    mesh_of = _mesh_index(si, pointers)
    hit = mesh_of >= 0
    p = _soa(si.p)
    d = _soa(ray.d)
    geometric = _soa(si.n)
    shading = _soa(si.sh_frame.n)
    has_normals = np.array([m.normals is not None for m in scene.meshes] + [False])[mesh_of]
    normal = np.where(has_normals[:, None], shading, geometric)
    view = -d / np.linalg.norm(d, axis=1, keepdims=True)
    from_back = np.einsum("ij,ij->i", geometric, view) < 0.0
    materials = [scene.materials[m.material] for m in scene.meshes]
    two_sided = np.array([m.two_sided for m in materials] + [True])[mesh_of]
    normal = np.where(from_back[:, None], -normal, normal)
    black = hit & from_back & ~two_sided

    def per_hit(attribute):
        table = np.array([np.broadcast_to(getattr(m, attribute), 3) for m in materials] + [np.zeros(3)], dtype=np.float64)
        return table[mesh_of]

    ka, kd, ks = per_hit("ka"), per_hit("kd"), per_hit("ks")
    shininess = np.array([m.shininess for m in materials] + [1.0])[mesh_of]
    f0 = np.array([-1.0 if m.fresnel is None else m.fresnel for m in materials] + [-1.0])[mesh_of]
    builtin = np.array(tr.builtin_diffuse + [False])[mesh_of]

    radiance = np.zeros((len(p), 3))
    if "ambient" in effects:
        radiance += ka * np.asarray(scene.ambient)
    ctx = mi.BSDFContext()
    bsdf = si.bsdf(ray)
    specular_form = scene.render.specular
    valid = mi.Bool(hit)
    for light, emitter in zip(scene.lights, tr.emitters):
        if not np.any(light.intensity > 0):
            continue
        ds, value = emitter.sample_direction(si, mi.Point2f(0.5, 0.5), valid)
        to_light = _soa(ds.d)
        distance = _flat(ds.dist)
        intensity = _soa(value) / np.pi  # the translation carries pi * I_l
        if light.type != "directional":
            intensity = intensity * distance[:, None] ** 2  # undo the built-in 1/d^2 ...
            if "attenuation" in effects:
                intensity = intensity * attenuation(light, distance)[:, None]  # ... for the classic f(d)
            if light.type == "spot" and "spotlights" in effects:
                intensity = intensity * warn_factor(light, -to_light * distance[:, None])[:, None]
        visible = hit & (distance > 0)
        if "shadows" in effects and light.casts_shadows:
            if light.type == "directional":
                shadow_ray = si.spawn_ray(ds.d)
            else:
                shadow_ray = si.spawn_ray_to(ds.p)
            visible &= ~_flat(tr.mi_scene.ray_test(shadow_ray, valid)).astype(bool)
        n_dot_l = np.einsum("ij,ij->i", normal, to_light)
        lit = visible & (n_dot_l > 0.0) & ~black
        if "diffuse" in effects:
            builtin_value = _soa(bsdf.eval(ctx, si, si.to_local(ds.d), valid)) * np.pi  # kd (N.L)
            diffuse = np.where(builtin[:, None], builtin_value, kd * n_dot_l[:, None])
            radiance += np.where(lit[:, None], intensity * diffuse, 0.0)
        if "specular" in effects:
            if specular_form == "phong":
                reflected = 2.0 * n_dot_l[:, None] * normal - to_light
                cos_phi = np.einsum("ij,ij->i", view, reflected)
            else:
                half = to_light + view
                length = np.linalg.norm(half, axis=1)
                cos_phi = np.divide(np.einsum("ij,ij->i", normal, half), length, out=np.zeros_like(length),
                                    where=length > 0)
            spec = np.where(cos_phi > 0, np.maximum(cos_phi, 0.0) ** shininess, 0.0)
            w = np.where(f0 >= 0, f0 + (1 - f0) * (1 - np.clip(n_dot_l, 0, 1)) ** 5, 1.0)
            radiance += np.where(lit[:, None], intensity * ks * (w * spec)[:, None], 0.0)
    radiance[black] = 0.0
    radiance[~hit] = np.asarray(scene.render.background)
    timings["shading"] = (time.perf_counter_ns() - clock) * 1e-9
    timings["total"] = sum(timings.values())

    prim = _flat(si.prim_index).astype(np.int64)
    ids = np.where(hit, (mesh_of.astype(np.int64) << 32) | prim, -1)
    depth = np.where(hit, p @ forward, np.inf)
    shape = (height, width)
    checked = {
        "visibility": "Mitsuba ray_intersect (back faces of culled meshes skipped by the estimator)",
        "ambient": "estimator (ka * Ia)",
        "diffuse": "Mitsuba built-in diffuse BSDF eval on meshes without vertex normals; estimator elsewhere",
        "specular": "estimator (Phong / Blinn-Phong, Schlick W)",
        "attenuation": "estimator (classic f(d) with its clamp) on Mitsuba point emitters",
        "spotlights": "estimator (Warn factor) on Mitsuba point emitters",
        "shadows": "Mitsuba ray_test shadow rays",
    }
    frame = Frame(
        ids=ids.reshape(shape), depth=depth.reshape(shape), radiance=radiance.reshape(shape + (3,)).astype(np.float32),
        normal=np.where(hit[:, None], normal, 0.0).reshape(shape + (3,)).astype(np.float32),
        alpha=hit.reshape(shape).astype(np.float32), timings=timings,
        counters={"rays": int(len(p)), "hits": int(hit.sum())},
        effects={"simulated": sorted(effects), "skipped": {}, "mode": "center"},
        source={
            "renderer": "mitsuba", "method": "pixel-centre estimator", "variant": choice.variant,
            "variant_reason": choice.reason, "libllvm": choice.library, "checked": checked,
            "settings": {"mode": "center"},
            "versions": {"mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__},
            "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        },
    )
    return frame.check()


def _mesh_index(si, pointers) -> np.ndarray:
    """Scene mesh index of each hit (-1 for a miss): Mitsuba's shape ids are registry ids."""
    valid = _flat(si.is_valid()).astype(bool)
    out = np.full(len(valid), -1, dtype=np.int64)
    for k, pointer in enumerate(pointers):
        out[_flat(si.shape == pointer).astype(bool) & valid] = k
    return out
