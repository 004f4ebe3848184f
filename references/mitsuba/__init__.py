"""The radiance reference: Mitsuba 3 direct lighting of the identical scene.

`render(scene, mode="center" | "area", spp=None, effects=None, seed=0) -> Frame`:

- variant.py: `llvm_ad_rgb` when a working libLLVM is found (probed in a subprocess),
  else `scalar_rgb`;
- translate.py: the scene as Mitsuba objects, built-ins where exact, plugins.py's
  Python BSDF and emitter elsewhere;
- estimator.py: the classic sum over every light along camera rays (backends.py asks
  Mitsuba, in either variant);
- modes.py: pixel-centre radiance, the pixel-area average with its variance, and
  (subsamples.py) the box-filtered average at the A-buffer's own subsample positions;
- export.py: the translated scene as Mitsuba XML.
"""

from __future__ import annotations

from crossrender.scenes.frame_memory import check_frame_memory

from .translate import MitsubaUnsupported
from .variant import VariantChoice, select_variant

__all__ = ["MitsubaUnsupported", "VariantChoice", "render", "select_variant", "shadow_factor"]

MODES = ("center", "area", "subsample")


# peak memory a ray, with a margin (scenes/frame_memory.py);
# each term image is float32 RGB twice
BYTES_PER_RAY = 256
TERM_BYTES_PER_PIXEL = 24


def render(scene, mode: str = "center", spp: int | None = None, effects=None, seed: int = 0,
           integrator: str = "auto", variant: str | None = None, terms: bool = False,
           analytic_spheres: dict | None = None, samples: int | None = None, builtins: bool = False):
    """Mitsuba's answer for `scene`, simulating exactly `effects` (default: all the scene calls for).

    `mode="center"`: one deterministic ray through each pixel centre. `mode="area"`: the
    pixel-area average from `spp` jittered stratified samples per pixel (default 64, as
    4 independent renders of 4 x 4), with `Frame.variance` the variance of that average.
    `mode="subsample"`: one deterministic ray through each of the `samples` subsamples
    of every pixel (1, 4, 16, 32 or 64, at scenes.sampling's positions; default the
    scene's own), composited front to back and averaged per pixel; `Frame.source`
    holds `subsample_ids` (H, W, S), and `fragment_rate_value` and `fragment_rate_slack`
    (H, W, 3): what an A-buffer shading once per fragment gives, and to within how much
    (subsamples.py). `builtins=True` (pixel-centre mode) renders with Mitsuba's built-ins
    wherever they are exact but on pixels that can be named, and says which in
    `source["builtin_departures"]` (H, W) (translate.py, estimator.DEPARTURES).
    `integrator` ("auto", "direct", "estimator") picks, in area mode, Mitsuba's built-in
    `direct` integrator or the classic estimator; "auto" takes `direct` wherever it is exact.
    `terms=True` (pixel-centre mode) also fills `Frame.terms`: ambient, and the diffuse
    and specular term of each light, as the renderer names them. `analytic_spheres`
    ({mesh index: (centre, radius)}) renders those meshes as Mitsuba's analytic sphere.
    """
    from .modes import render as render_mode

    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if integrator not in ("auto", "direct", "estimator"):
        raise ValueError(f"integrator must be auto, direct or estimator, got {integrator!r}")
    wanted = set(scene.effects().enabled) if effects is None else set(effects)
    wanted.discard("antialiasing")  # the area mode averages the pixel whatever the scene asks
    if mode == "subsample":
        from crossrender.scenes.sampling import GRIDS

        samples = scene.render.resolved_samples if samples is None else int(samples)
        if samples not in GRIDS:
            raise ValueError(f"samples must be one of {', '.join(map(str, GRIDS))}, got {samples}")
    rays = samples if mode == "subsample" else 1
    check_frame_memory(scene, "Mitsuba", BYTES_PER_RAY * rays + (TERM_BYTES_PER_PIXEL * (1 + 2 * len(scene.lights))
                                                               if terms else 0))
    return render_mode(scene, mode, spp, wanted, seed=seed, integrator=integrator, variant=variant,
                       terms=terms, analytic_spheres=analytic_spheres, samples=samples, builtins=builtins)


def shadow_factor(scene, points, light_index: int, normals, effects=None):
    """S_i of DESIGN.md at world points (N, 3) with geometric normals (N, 3), by
    Mitsuba's shadow rays (estimator.py's `transmittance`, scenes/shadow_rays.py's rule):
    RGB, 0 behind anything opaque, the product of kt of the transparent surfaces between.
    `effects` as `render` (transparency decides whether kt passes light)."""
    import numpy as np

    from .backends import Hits
    from .estimator import Estimator
    from .modes import _backend, _mitsuba
    from .translate import translate

    choice = select_variant()
    mi, dr = _mitsuba(choice)
    wanted = set(scene.effects().enabled) if effects is None else set(effects)
    tr = translate(scene, mi, dr, wanted)
    estimator = Estimator(scene, tr, _backend(choice, mi, dr, tr), wanted)
    rel = np.asarray(points, dtype=np.float64) - tr.origin
    n = len(rel)
    light = scene.lights[light_index]
    if light.type == "directional":
        to_light = np.broadcast_to(-np.asarray(light.direction, dtype=np.float64), rel.shape)
        to_light = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        distance = np.full(n, np.inf)
    else:
        segment = np.asarray(light.position, dtype=np.float64) - tr.origin - rel
        distance = np.linalg.norm(segment, axis=1)
        to_light = segment / np.maximum(distance, 1e-300)[:, None]
    hits = Hits(np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), rel, np.asarray(normals, dtype=np.float64),
                np.asarray(normals, dtype=np.float64), None)
    return estimator.transmittance(hits, light_index, np.ascontiguousarray(to_light), distance, distance > 0.0)
