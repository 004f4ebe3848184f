"""The two answers the Mitsuba reference gives: pixel-centre radiance and the pixel-area average.

- Pixel-centre mode: one ray through each pixel centre ((i + 0.5)/W, (j + 0.5)/H) of
  the film, built by the camera convention and checked against Mitsuba's sensor
  (camera.py), traced by the classic estimator (estimator.py). To compare with the
  depth buffer and the scan-line method.
- Area mode: the pixel's area average, to compare with the antialiased A-buffer. Each
  pixel gets `repeats` independent renders of k x k jittered stratified samples (box
  filter: a sample counts for the pixel it falls in only); the value is their mean and
  `Frame.variance` is the variance of that mean, estimated from the spread of the
  repeats (stratified samples are not independent, so their own spread would
  overstate it). Where Mitsuba's built-in `direct` integrator computes exactly what the
  classic model asks for (no ambient, no transparency, every light casting shadows, no
  culled back face in view), the renders are `mi.render` with Mitsuba's `stratified`
  sampler and `direct`; otherwise the same sampling drives the classic estimator (on
  Dr.Jit arrays, wide_estimator.py, for opaque scenes in the llvm variant).
  Ids, depth and normals come from a pixel-centre pass.
"""

from __future__ import annotations

import math
import os
import platform
import time

import numpy as np
from crossrender.scenes.frame import Frame, FrameError, term_names

from . import independence, wide_estimator
from .backends import ScalarBackend, WideBackend
from .camera import camera_rays, check_sensor, sensor_grid
from .estimator import DEPARTURES, Estimator
from .translate import translate
from .variant import LLVM_VARIANT, SCALAR_VARIANT, VariantChoice, select_variant

DEFAULT_AREA_SPP = 64
AREA_REPEATS = 4
# The estimator is numpy-bound: batches whose temporaries stay near the caches run
# faster (docs/decisions/code-history.md).
RAYS_PER_BATCH = 1 << 17
# The wide estimator keeps a batch in Dr.Jit: larger batches mean fewer kernel launches
WIDE_RAYS_PER_BATCH = 1 << 20


def _mitsuba(choice):
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(choice.variant)
    return mi, dr


def _backend(choice, mi, dr, tr):
    return WideBackend(mi, dr, tr) if choice.variant == LLVM_VARIANT else ScalarBackend(mi, dr, tr)


def pixel_centres(width: int, height: int) -> np.ndarray:
    jj, ii = np.mgrid[0:height, 0:width]
    return np.stack([(ii.ravel() + 0.5) / width, (jj.ravel() + 0.5) / height], axis=1)


def _trace_all(estimator, camera, film_xy):
    """Trace camera rays through film positions in batches (memory stays bounded)."""
    parts = [estimator.trace(camera_rays(camera, film_xy[start:start + RAYS_PER_BATCH]))
             for start in range(0, len(film_xy), RAYS_PER_BATCH)]
    return parts


def _centre_pass(scene, estimator):
    camera = scene.camera
    parts = _trace_all(estimator, camera, pixel_centres(camera.width, camera.height))
    joined = {name: np.concatenate([getattr(p, name) for p in parts])
              for name in ("radiance", "alpha", "ids", "depth", "normal")}
    joined["terms"] = np.concatenate([p.terms for p in parts]) if parts[0].terms is not None else None
    joined["departures"] = (np.concatenate([p.departures for p in parts]) if parts[0].departures is not None
                            else None)
    joined["layers"] = max(p.layers for p in parts)
    return joined


def builtin_integrator_applies(scene, tr, effects) -> tuple[bool, str]:
    """Whether Mitsuba's `direct` integrator computes exactly the classic sum, and why not."""
    lit = [light for light in scene.lights if np.any(light.intensity > 0)]
    if "ambient" in effects:
        return False, "ambient light (no Mitsuba emitter is ka * Ia)"
    if "transparency" in effects:
        return False, "transparency (the classic rule is not a BSDF)"
    if any(not light.casts_shadows for light in lit) or ("shadows" not in effects and scene.triangle_count >= 2):
        return False, "unshadowed lights (direct always tests visibility)"
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    for mesh in scene.meshes:
        material = scene.materials[mesh.material]
        if mesh.closed and material.opaque and len(mesh.triangles):
            lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
            if np.all(eye >= lo) and np.all(eye <= hi):
                return False, f"the camera may see back faces of culled mesh {mesh.name!r}"
    return True, "direct integrator computes the classic sum for these effects"


def _stratified(width, height, k, rng):
    """Film positions of k x k jittered strata in every pixel, (W H k^2, 2)."""
    jj, ii = np.mgrid[0:height, 0:width]
    sy, sx = np.mgrid[0:k, 0:k]
    u = rng.random((height, width, k, k, 2))
    x = ii[:, :, None, None] + (sx[None, None] + u[..., 0]) / k
    y = jj[:, :, None, None] + (sy[None, None] + u[..., 1]) / k
    return np.stack([x.ravel() / width, y.ravel() / height], axis=1)


def _area_estimator(scene, estimator, k, repeats, seed, wide=None):
    """The classic estimator's area average; `wide` (a WideEstimator) traces in its place."""
    camera = scene.camera
    pixels = camera.width * camera.height
    means, alphas = [], []
    rng = np.random.default_rng(seed)
    for _ in range(repeats):
        film_xy = _stratified(camera.width, camera.height, k, rng)
        if wide is not None:
            parts = _in_batches(wide.trace, film_xy)
        else:
            parts = [(p.radiance, p.alpha) for p in _trace_all(estimator, camera, film_xy)]
        means.append(_mean_over_samples(np.concatenate([p[0] for p in parts]).reshape(pixels, k * k, 3)))
        alphas.append(_mean_over_samples(np.concatenate([p[1] for p in parts]).reshape(pixels, k * k)))
    return np.stack(means), np.mean(alphas, axis=0)


def _in_batches(trace, film_xy):
    """A WideEstimator's answers for film positions, a batch at a time."""
    return [trace(film_xy[start:start + WIDE_RAYS_PER_BATCH]) for start in range(0, len(film_xy), WIDE_RAYS_PER_BATCH)]


def _mean_over_samples(values: np.ndarray) -> np.ndarray:
    """values.mean(axis=1), summed in the same order, slice by slice: numpy's reduction
    over a short middle axis costs several times as much."""
    total = values[:, 0].copy()
    for s in range(1, values.shape[1]):
        total += values[:, s]
    return total / values.shape[1]


def _area_builtin(scene, mi, dr, effects, k, repeats, seed, analytic_spheres=None):
    camera = scene.camera
    means, alphas = [], []
    background = np.asarray(scene.render.background, dtype=np.float64)
    # translated once: mi.render's seed re-seeds the sampler for every repeat
    sampler = {"type": "stratified", "sample_count": k * k, "jitter": True}
    tr = translate(scene, mi, dr, effects, sampler=sampler, analytic_spheres=analytic_spheres)
    integrator = mi.load_dict({"type": "direct", "emitter_samples": 1, "bsdf_samples": 0})
    for r in range(repeats):
        image = np.asarray(mi.render(tr.mi_scene, integrator=integrator, spp=k * k, seed=seed + r), dtype=np.float64)
        # a non-black background is composited from the film's alpha, never by an emitter
        rgb = image[..., :3] + (1.0 - image[..., 3:4]) * background
        means.append(rgb.reshape(camera.width * camera.height, 3))
        alphas.append(image[..., 3].reshape(-1))
    return np.stack(means), np.mean(alphas, axis=0)


def split_spp(spp: int) -> tuple[int, int]:
    """spp = repeats * k^2 with AREA_REPEATS repeats of k x k strata."""
    per_repeat = spp // AREA_REPEATS
    k = math.isqrt(max(per_repeat, 0))
    if spp <= 0 or per_repeat * AREA_REPEATS != spp or k * k != per_repeat:
        squares = ", ".join(str(AREA_REPEATS * j * j) for j in range(1, 9))
        raise ValueError(f"area mode spp must be {AREA_REPEATS} x a square ({squares}, ...), got {spp}")
    return k, AREA_REPEATS


def render(scene, mode: str, spp: int | None, effects: set, seed: int = 0, integrator: str = "auto",
           variant: str | None = None, terms: bool = False, analytic_spheres: dict | None = None,
           samples: int | None = None, builtins: bool = False) -> Frame:
    if terms and mode != "center":
        raise ValueError("per-term images are traced at pixel centres: terms=True needs mode='center'")
    choice = select_variant()
    if variant is not None and variant != choice.variant:
        if variant != SCALAR_VARIANT:
            raise ValueError(f"variant {variant!r} is not available here: {choice.reason}")
        choice = VariantChoice(SCALAR_VARIANT, None, "asked for by the caller")
    timings = {}
    clock = time.perf_counter_ns()
    mi, dr = _mitsuba(choice)
    if builtins and mode != "center":
        raise ValueError("builtins=True renders the pixel-centre mode only")
    tr = translate(scene, mi, dr, effects, analytic_spheres=analytic_spheres, prefer_builtins=builtins)
    timings["translation"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()
    backend = _backend(choice, mi, dr, tr)
    sensor_px = check_sensor(scene.camera, backend.sensor_rays(sensor_grid(scene.camera.width, scene.camera.height)),
                             sensor_grid(scene.camera.width, scene.camera.height))
    estimator = Estimator(scene, tr, backend, effects, with_terms=terms)
    wide = None
    if choice.variant == LLVM_VARIANT and wide_estimator.applies(effects):
        wide = wide_estimator.WideEstimator(scene, tr, mi, dr, effects)
    wide_centre = wide is not None and not terms and tr.departures is None
    if mode == "subsample":
        return _subsample_frame(scene, choice, mi, dr, tr, estimator, wide, samples, effects, timings, clock,
                                sensor_px, analytic_spheres)
    if wide_centre:
        parts = _in_batches(wide.trace_first_hits, pixel_centres(scene.camera.width, scene.camera.height))
        centre = {name: np.concatenate([p[name] for p in parts]) for name in ("radiance", "alpha", "ids", "depth", "normal")}
        centre.update(terms=None, layers=1, departures=None)
    else:  # the term images and transparency are the numpy estimator's
        centre = _centre_pass(scene, estimator)
    timings["pixel_centres"] = (time.perf_counter_ns() - clock) * 1e-9
    camera = scene.camera
    shape = (camera.height, camera.width)
    settings = {"mode": mode, "variant": choice.variant, "camera_rays": "scenes/camera_rays.py, float64 rounded once",
                "sensor_check_px": sensor_px, "builtins": bool(builtins)}
    radiance, alpha, variance = centre["radiance"], centre["alpha"], None
    counters = {"rays": int(len(centre["ids"])), "hits": int((centre["ids"] >= 0).sum()), "layers": centre["layers"]}
    method = "pixel-centre estimator" + (" on Dr.Jit arrays (wide_estimator.py)" if wide_centre else "")
    if mode == "area":
        spp = DEFAULT_AREA_SPP if spp is None else int(spp)
        k, repeats = split_spp(spp)
        applies, why = builtin_integrator_applies(scene, tr, effects)
        if integrator == "direct" and not applies:
            raise ValueError(f"Mitsuba's direct integrator cannot render this scene exactly: {why}")
        use_builtin = integrator == "direct" or (integrator == "auto" and applies)
        clock = time.perf_counter_ns()
        if use_builtin:
            means, alpha = _area_builtin(scene, mi, dr, effects, k, repeats, seed, analytic_spheres)
            method = "mi.render: direct integrator, stratified sampler"
        else:
            means, alpha = _area_estimator(scene, estimator, k, repeats, seed, wide)
            method = ("classic estimator on Dr.Jit arrays (wide_estimator.py)" if wide is not None else
                      "classic estimator") + " at stratified jittered samples"
        timings["area_samples"] = (time.perf_counter_ns() - clock) * 1e-9
        radiance = means.mean(axis=0)
        variance = means.var(axis=0, ddof=1) / repeats
        settings.update(spp=spp, strata=f"{k}x{k}", repeats=repeats, seed=seed, integrator=method,
                        integrator_reason=why)
        counters["samples_per_pixel"] = spp
    timings["total"] = sum(timings.values())
    term_images = None
    if centre["terms"] is not None:
        term_images = {name: centre["terms"][:, k].reshape(shape + (3,)).astype(np.float32)
                       for k, name in enumerate(term_names(len(scene.lights)))}
    frame = Frame(
        ids=centre["ids"].reshape(shape), depth=centre["depth"].reshape(shape),
        radiance=radiance.reshape(shape + (3,)).astype(np.float32),
        normal=centre["normal"].reshape(shape + (3,)).astype(np.float32),
        alpha=alpha.reshape(shape).astype(np.float32),
        variance=None if variance is None else variance.reshape(shape + (3,)).astype(np.float32),
        terms=term_images, timings=timings, counters=counters,
        effects={"simulated": sorted(effects), "skipped": {}, "mode": mode},
        source=_source(scene, choice, mi, dr, tr, method, settings, analytic_spheres, effects),
    )
    if builtins:
        codes = centre["departures"] if centre["departures"] is not None else np.zeros(len(centre["ids"]), np.uint8)
        frame.source["builtin_departures"] = codes.reshape(shape)
        frame.source["builtin_departure_counts"] = {name: int(np.count_nonzero(codes & bit))
                                                    for name, bit in DEPARTURES.items()}
    return frame.check()


def _source(scene, choice, mi, dr, tr, method, settings, analytic_spheres, effects) -> dict:
    terms = independence.statement(scene, tr, effects, settings["mode"], integrator=method)
    return {
        "renderer": "mitsuba", "method": method,
        "analytic_spheres": sorted((analytic_spheres or {}).keys()), "variant": choice.variant,
        "variant_reason": choice.reason, "libllvm": choice.library, "independence": terms,
        "checked": {term["term"]: f"{term['by']}: {term['how']}" for term in terms},
        "plugins": {"materials": tr.material_plugins, "lights": tr.light_plugins},
        "settings": settings,
        "versions": {"mitsuba": mi.__version__, "drjit": dr.__version__, "numpy": np.__version__},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }


def _subsample_frame(scene, choice, mi, dr, tr, estimator, wide, samples, effects, timings, clock, sensor_px,
                     analytic_spheres) -> Frame:
    """The subsample mode's Frame (subsamples.py)."""
    from .subsamples import render_subsamples

    images = render_subsamples(scene, estimator, samples, wide)
    timings["subsamples"] = (time.perf_counter_ns() - clock) * 1e-9
    timings["total"] = sum(timings.values())
    camera = scene.camera
    shape = (camera.height, camera.width)
    method = ("pixel-centre estimator" + (" on Dr.Jit arrays (wide_estimator.py)" if wide is not None else "")
              + f" at the {samples} subsamples of scenes.sampling, box-filtered")
    settings = {"mode": "subsample", "variant": choice.variant, "samples": samples,
                "camera_rays": "scenes/camera_rays.py, float64 rounded once", "sensor_check_px": sensor_px}
    source = _source(scene, choice, mi, dr, tr, method, settings, analytic_spheres, effects)
    source["subsample_ids"] = images["subsample_ids"]
    for name in ("fragment_rate_value", "fragment_rate_slack"):
        source[name] = images[name].reshape(shape + (3,)).astype(np.float32)
    frame = Frame(
        ids=images["ids"].reshape(shape), depth=images["depth"].reshape(shape),
        radiance=images["radiance"].reshape(shape + (3,)).astype(np.float32),
        normal=images["normal"].reshape(shape + (3,)).astype(np.float32),
        alpha=images["alpha"].reshape(shape).astype(np.float32), timings=timings, counters=images["counters"],
        effects={"simulated": sorted(effects), "skipped": {}, "mode": "subsample"}, source=source,
    )
    for name in ("fragment_rate_value", "fragment_rate_slack"):
        if not np.all(np.isfinite(source[name])):
            raise FrameError(f"the subsample mode's {name} holds NaN or Inf")
    return frame.check()
