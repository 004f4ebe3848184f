"""The radiance reference: Mitsuba 3 direct lighting of the identical scene.

`render(scene, mode="center" | "area", spp=None, effects=None, seed=0) -> Frame`:

- variant.py: `llvm_ad_rgb` when a working libLLVM is found (probed in a subprocess),
  else `scalar_rgb`;
- translate.py: the scene as Mitsuba objects, built-ins where exact, plugins.py's
  Python BSDF and emitter elsewhere;
- estimator.py: the classic sum over every light along camera rays (backends.py asks
  Mitsuba, in either variant);
- modes.py: pixel-centre radiance, and the pixel-area average with its variance;
- export.py: the translated scene as Mitsuba XML.
"""

from __future__ import annotations

from .translate import MitsubaUnsupported
from .variant import VariantChoice, select_variant

__all__ = ["MitsubaUnsupported", "VariantChoice", "render", "select_variant"]

MODES = ("center", "area")


def render(scene, mode: str = "center", spp: int | None = None, effects=None, seed: int = 0,
           integrator: str = "auto", variant: str | None = None, terms: bool = False,
           analytic_spheres: dict | None = None):
    """Mitsuba's answer for `scene`, simulating exactly `effects` (default: all the scene calls for).

    `mode="center"`: one deterministic ray through each pixel centre. `mode="area"`: the
    pixel-area average from `spp` jittered stratified samples per pixel (default 64, as
    4 independent renders of 4 x 4), with `Frame.variance` the variance of that average.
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
    return render_mode(scene, mode, spp, wanted, seed=seed, integrator=integrator, variant=variant,
                       terms=terms, analytic_spheres=analytic_spheres)
