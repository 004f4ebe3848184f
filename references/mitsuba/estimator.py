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
DESIGN.md's table. Transparency: the camera ray continues through transparent surfaces
and the layers are composited front to back with the seed's rule; shadow rays re-cast
past transparent surfaces and multiply their kt (the receiver itself excluded: Mitsuba's
`spawn_ray_to` stops short of the light, and starts past the receiver).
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
    forward = np.asarray(camera.target, dtype=np.float64) - camera.eye
    forward /= np.linalg.norm(forward)
    context = _Context(scene, tr, mi, dr, effects)
    si, mesh_of = context.first_counting_hit(ray)
    timings["intersection"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()

    # the nearest surface gives ids, depth and normal; transparent ones let the ray go on
    # and are composited front to back by the seed's rule I = (1 - kt) I_refl + kt I_trans
    first_hit = mesh_of >= 0
    prim = _flat(si.prim_index).astype(np.int64)
    ids = np.where(first_hit, (mesh_of.astype(np.int64) << 32) | prim, -1)
    depth = np.where(first_hit, _soa(si.p) @ forward, np.inf)
    layer_radiance, first_normal = context.shade(si, ray, mesh_of)
    kt = context.per_hit("kt", mesh_of) if "transparency" in effects else np.zeros((len(mesh_of), 3))
    total = np.zeros((len(mesh_of), 3))
    through = np.ones((len(mesh_of), 3))
    alive = first_hit.copy()
    layers = 0
    while alive.any():
        layers += 1
        total += np.where(alive[:, None], through * (1.0 - kt) * layer_radiance, 0.0)
        through = np.where(alive[:, None], through * kt, through)
        alive &= np.any(kt > 0.0, axis=1)
        if not alive.any() or layers >= 4096:
            break
        ray = dr.select(mi.Bool(alive), _continue_ray(mi, dr, si, ray.d), ray)
        si_next, mesh_next = context.first_counting_hit(ray, mi.Bool(alive))
        si = dr.select(mi.Bool(alive), si_next, si)
        dr.eval(ray, si)
        mesh_of = np.where(alive, mesh_next, -1)
        ended = alive & (mesh_of < 0)
        alive &= mesh_of >= 0
        total += np.where(ended[:, None], through * np.asarray(scene.render.background), 0.0)
        through = np.where(ended[:, None], 0.0, through)
        layer_radiance, _ = context.shade(si, ray, mesh_of)
        kt = context.per_hit("kt", mesh_of) if "transparency" in effects else np.zeros((len(mesh_of), 3))
    # rays that missed at once see the background; those cut off after the last layer
    # allowed (4096) see it through what they passed
    background = np.asarray(scene.render.background)
    total += np.where((first_hit & np.any(through > 0, axis=1))[:, None], through * background, 0.0)
    total = np.where(first_hit[:, None], total, background)
    alpha = np.where(first_hit, 1.0 - through.mean(axis=1), 0.0)
    timings["shading"] = (time.perf_counter_ns() - clock) * 1e-9
    timings["total"] = sum(timings.values())
    shape = (height, width)
    checked = {
        "visibility": "Mitsuba ray_intersect (back faces of culled meshes skipped by the estimator)",
        "ambient": "estimator (ka * Ia)",
        "diffuse": "Mitsuba built-in diffuse BSDF eval on meshes without vertex normals; estimator elsewhere",
        "specular": "estimator (Phong / Blinn-Phong, Schlick W)",
        "attenuation": "estimator (classic f(d) with its clamp) on Mitsuba point emitters",
        "spotlights": "estimator (Warn factor) on Mitsuba point emitters",
        "shadows": "Mitsuba shadow rays (ray_intersect, re-cast past transparent surfaces, kt multiplied)",
        "transparency": "estimator (camera rays continued through transparent surfaces, the seed's rule)",
    }
    frame = Frame(
        ids=ids.reshape(shape), depth=depth.reshape(shape), radiance=total.reshape(shape + (3,)).astype(np.float32),
        normal=np.where(first_hit[:, None], first_normal, 0.0).reshape(shape + (3,)).astype(np.float32),
        alpha=alpha.reshape(shape).astype(np.float32), timings=timings,
        counters={"rays": int(len(ids)), "hits": int(first_hit.sum()), "layers": int(layers)},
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


class _Context:
    """The translated scene and what shading a batch of hits needs."""

    def __init__(self, scene, tr, mi, dr, effects):
        self.scene, self.tr, self.mi, self.dr, self.effects = scene, tr, mi, dr, effects
        self.pointers = [mi.ShapePtr(m) for m in tr.meshes]
        self.materials = [scene.materials[m.material] for m in scene.meshes]
        transparency = "transparency" in effects
        self.cullable = [bool(m.closed and (scene.materials[m.material].opaque or not transparency))
                         for m in scene.meshes]
        self.transparent = np.array([transparency and not m.opaque for m in self.materials] + [False])

    def per_hit(self, attribute, mesh_of):
        table = [np.broadcast_to(np.asarray(getattr(m, attribute), dtype=np.float64), 3) for m in self.materials]
        return np.array(table + [np.zeros(3)], dtype=np.float64)[mesh_of]

    def first_counting_hit(self, ray, active=None):
        """The first hit that counts: past back faces of closed opaque meshes."""
        mi, dr = self.mi, self.dr
        active = mi.Bool(True) if active is None else active
        si = self.tr.mi_scene.ray_intersect(ray, active)
        for _ in range(64):
            mesh_of = _mesh_index(si, self.pointers)
            back = _flat(dr.dot(si.n, ray.d)) >= 0.0
            culled = back & np.isin(mesh_of, np.flatnonzero(self.cullable)) & (mesh_of >= 0)
            if not culled.any():
                return si, mesh_of
            mask = mi.Bool(culled)
            ray = dr.select(mask, _continue_ray(mi, dr, si, ray.d), ray)
            si = dr.select(mask, self.tr.mi_scene.ray_intersect(ray, mask), si)
            dr.eval(ray, si)  # keep Dr.Jit's traced graph from growing with every pass
        return si, _mesh_index(si, self.pointers)

    def transmittance(self, si, ds, light, valid):
        """S_i along the shadow ray: 0 behind anything opaque, the product of kt otherwise."""
        mi, dr = self.mi, self.dr
        n = len(_flat(si.t))
        s = np.ones((n, 3))
        ray = si.spawn_ray(ds.d) if light.type == "directional" else si.spawn_ray_to(ds.p)
        alive = _flat(valid).astype(bool)
        for _ in range(256):
            if not alive.any():
                break
            hit = self.tr.mi_scene.ray_intersect(ray, mi.Bool(alive))
            mesh_of = np.where(alive, _mesh_index(hit, self.pointers), -1)
            blocked = mesh_of >= 0
            clear = blocked & self.transparent[mesh_of]
            s[blocked & ~clear] = 0.0
            s[clear] *= self.per_hit("kt", mesh_of)[clear]
            alive = clear & np.any(s > 0, axis=1)
            if not alive.any():
                break
            # continue past the transparent surface toward the light, on the same line
            if light.type == "directional":
                next_ray = _continue_ray(mi, dr, hit, ray.d)
            else:
                next_ray = _continue_ray(mi, dr, hit, ray.d, dr.norm(ds.p - hit.p))
            ray = dr.select(mi.Bool(alive), next_ray, ray)
            dr.eval(ray)
        return s

    def shade(self, si, ray, mesh_of):
        """Reflected radiance I_refl of each hit (all lights summed) and the normal used."""
        mi, dr, scene, effects = self.mi, self.dr, self.scene, self.effects
        hit = mesh_of >= 0
        d = _soa(ray.d)
        geometric = _soa(si.n)
        shading = _soa(si.sh_frame.n)
        has_normals = np.array([m.normals is not None for m in scene.meshes] + [False])[mesh_of]
        normal = np.where(has_normals[:, None], shading, geometric)
        view = -d / np.linalg.norm(d, axis=1, keepdims=True)
        from_back = np.einsum("ij,ij->i", geometric, view) < 0.0
        two_sided = np.array([m.two_sided for m in self.materials] + [True])[mesh_of]
        normal = np.where(from_back[:, None], -normal, normal)
        black = hit & from_back & ~two_sided
        ka, kd, ks = self.per_hit("ka", mesh_of), self.per_hit("kd", mesh_of), self.per_hit("ks", mesh_of)
        shininess = np.array([m.shininess for m in self.materials] + [1.0])[mesh_of]
        f0 = np.array([-1.0 if m.fresnel is None else m.fresnel for m in self.materials] + [-1.0])[mesh_of]
        builtin = np.array(self.tr.builtin_diffuse + [False])[mesh_of]
        radiance = np.zeros((len(mesh_of), 3))
        if "ambient" in effects:
            radiance += ka * np.asarray(scene.ambient)
        ctx = mi.BSDFContext()
        bsdf = si.bsdf(ray)
        valid = mi.Bool(hit)
        for light, emitter in zip(scene.lights, self.tr.emitters):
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
            n_dot_l = np.einsum("ij,ij->i", normal, to_light)
            lit = visible & (n_dot_l > 0.0) & ~black
            if "shadows" in effects and light.casts_shadows:
                intensity = intensity * self.transmittance(si, ds, light, mi.Bool(lit))
            if "diffuse" in effects:
                builtin_value = _soa(bsdf.eval(ctx, si, si.to_local(ds.d), valid)) * np.pi  # kd (N.L)
                diffuse = np.where(builtin[:, None], builtin_value, kd * n_dot_l[:, None])
                radiance += np.where(lit[:, None], intensity * diffuse, 0.0)
            if "specular" in effects:
                if scene.render.specular == "phong":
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
        radiance[~hit] = 0.0
        return radiance, normal


def _continue_ray(mi, dr, si, d, maxt=None):
    """A ray that goes on along d from just past the hit `si`.

    Mitsuba's `spawn_ray` offsets the origin along the surface normal (by about 1e-4 of
    the coordinates' magnitude): at oblique incidence that moves the ray's *line* sideways
    on every layer it passes, enough for a ray through 100 panes to gain or lose one. Here
    the offset is along the ray itself, so the line stays the line.
    """
    magnitude = (dr.max(dr.abs(si.p)) + 1.0) * 2.0**-16
    origin = si.p + d * magnitude
    if maxt is None:
        return mi.Ray3f(origin, d)
    return mi.Ray3f(origin, d, dr.maximum(maxt - magnitude, 0.0), 0.0, mi.Color0f())


def _mesh_index(si, pointers) -> np.ndarray:
    """Scene mesh index of each hit (-1 for a miss): Mitsuba's shape ids are registry ids."""
    valid = _flat(si.is_valid()).astype(bool)
    out = np.full(len(valid), -1, dtype=np.int64)
    for k, pointer in enumerate(pointers):
        out[_flat(si.shape == pointer).astype(bool) & valid] = k
    return out
