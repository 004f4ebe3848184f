"""The radiance reference: Mitsuba 3 direct lighting of the identical scene.

`render(scene, mode="center", spp=None, effects=None) -> Frame`. Built so far: variant
selection (variant.py: `llvm_ad_rgb` when a libLLVM that works is found, probed in a
subprocess, else `scalar_rgb`), the translation (translate.py) and the deterministic
pixel-centre estimator (estimator.py), transparency and shadows through transparent
surfaces included, for perspective cameras in the llvm variant. Not yet: the area mode,
the scalar-variant estimator, orthographic cameras, the Python BSDF and emitter plugins,
the XML import and export (issue 7).
"""

from __future__ import annotations

from .translate import MitsubaUnsupported
from .variant import VariantChoice, select_variant

__all__ = ["MitsubaUnsupported", "VariantChoice", "render", "select_variant"]


def render(scene, mode: str = "center", spp: int | None = None, effects=None):
    """Mitsuba's answer for `scene`, simulating exactly `effects` (default: all the scene calls for)."""
    from .estimator import render_center

    if mode != "center":
        raise MitsubaUnsupported(f"mode {mode!r}: only the pixel-centre mode exists yet")
    wanted = set(scene.effects().enabled) if effects is None else set(effects)
    wanted.discard("antialiasing")  # one ray through each pixel centre
    return render_center(scene, wanted)
