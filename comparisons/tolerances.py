"""The accuracy tolerances of comparisons, all in one place, and how a scene overrides them.

Each metric a verdict reads has a default here, with the direction that passes. A
scene's `[tolerances]` table overrides them (SCENE_FORMAT.md): a key at the top level
applies to every reference, a sub-table `[tolerances.embree]` or `[tolerances.mitsuba]`
(or `[tolerances.image]`) to that reference only, and wins over the top level.

Metrics without a default here are reported but not judged unless a scene names them.
"""

from __future__ import annotations

from dataclasses import dataclass

from crossrender.scenes.errors import BadInput
from crossrender.scenes.tolerances import METRIC_NAMES, TOLERANCE_REFERENCES


@dataclass(frozen=True)
class Tolerance:
    value: float
    passes_when: str  # "<=" or ">="
    why: str


DEFAULTS: dict[str, Tolerance] = {
    # DESIGN.md: zbuffer and scanline agree with Embree up to ties on every covered pixel
    "visibility_agreement": Tolerance(1.0, ">=", "fraction of covered pixels whose ids agree up to ties"),
    # float32 references against float64 shading: a few 1e-6 typically; 1e-4 leaves room
    # for float32 hit points on grazing surfaces (issue 8)
    "radiance_rel_p999": Tolerance(1e-4, "<=", "99.9th percentile of relative radiance error, agreeing pixels"),
    # Embree and Mitsuba measure float32 distances along the ray
    "depth_rel_max": Tolerance(1e-4, "<=", "largest relative eye-depth error, agreeing pixels"),
    # shadow maps misclassify points near shadow boundaries (the renderer's shadow
    # benchmark: 0.6% of pixels at 64^2 texels, 0.01% at 4096^2); where a Frame's
    # shadows come from maps, its radiance is judged by the share of agreeing pixels off
    # by more than 1% (and its illumination at 1e-4 in a pairing without shadows)
    "shadow_outlier_fraction": Tolerance(0.01, "<=", "agreeing pixels with relative error > 1e-2, shadowed"),
    # the shadow maps against Embree's exact shadow rays, per lit (pixel, light) pair, what
    # no class explains (comparisons/shadows.py); the pixel-centre pairings judge this, not
    # shadow_outlier_fraction (docs/comparisons.md)
    "shadow_unexplained_fraction": Tolerance(0.01, "<=", "lit (pixel, light) pairs misclassified and unexplained"),
    # Mitsuba's own render tests: 99.75% of pixels pass the Sidak-corrected z-test
    "ztest_fraction": Tolerance(0.9975, ">=", "fraction of pixels passing Mitsuba's z-test"),
}

KNOWN_METRICS = METRIC_NAMES
REFERENCES = TOLERANCE_REFERENCES


def resolve(scene_tolerances: dict | None, reference: str) -> dict[str, Tolerance]:
    """The tolerances for one reference: defaults, then the scene's top level, then its
    sub-table for that reference. Unknown keys raise BadInput naming the key."""
    table = dict(DEFAULTS)
    scene_tolerances = scene_tolerances or {}
    for key in scene_tolerances:
        if key not in KNOWN_METRICS and key not in REFERENCES:
            raise BadInput(f"tolerances.{key}: not a metric crossrender reports "
                             f"(known: {', '.join(KNOWN_METRICS)})")
    layers = [{k: v for k, v in scene_tolerances.items() if k not in REFERENCES},
              dict(scene_tolerances.get(reference, {}) or {})]
    for layer_index, layer in enumerate(layers):
        for key, value in layer.items():
            if key not in KNOWN_METRICS:
                where = f"tolerances.{reference}.{key}" if layer_index else f"tolerances.{key}"
                raise BadInput(f"{where}: not a metric crossrender reports")
            direction = better_when(key)
            table[key] = Tolerance(float(value), direction, "set by the scene")
    if "radiance_excess_p999" not in table:
        # an A-buffer shading once per fragment, beyond its slack, is held to the
        # pixel-centre tolerance (a scene's radiance_rel_p999 included)
        rel = table["radiance_rel_p999"]
        table["radiance_excess_p999"] = Tolerance(rel.value, "<=", "radiance_rel_p999's, beyond the fragment-rate slack"
                                                  + (" (set by the scene)" if rel.why == "set by the scene" else ""))
    if "shadow_agreeing_rel_p999" not in table:
        # where a method's shadow factors are the exact ones, its radiance is held to the
        # pixel-centre tolerance (a scene's radiance_rel_p999 included)
        rel = table["radiance_rel_p999"]
        table["shadow_agreeing_rel_p999"] = Tolerance(rel.value, "<=", "radiance_rel_p999's, where the shadow factors "
                                                      "are the exact ones"
                                                      + (" (set by the scene)" if rel.why == "set by the scene" else ""))
    return table


HIGHER_IS_BETTER = ("visibility_agreement", "visibility_strict", "radiance_psnr", "ztest_fraction")


def better_when(metric: str) -> str:
    """The direction that passes, and in which a change is an improvement: "<=" where
    lower is better (errors), ">=" where higher is (agreement, PSNR, z-test)."""
    return ">=" if metric in HIGHER_IS_BETTER else "<="


def judge(value, tolerance: Tolerance | None) -> bool | None:
    """Pass (True), fail (False), or not judged (None: no tolerance, or no value)."""
    if tolerance is None or value is None:
        return None
    return value <= tolerance.value if tolerance.passes_when == "<=" else value >= tolerance.value
