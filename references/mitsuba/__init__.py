"""The radiance reference: Mitsuba 3 direct lighting of the identical scene (in progress).

What exists: `variant.py`, which picks `llvm_ad_rgb` when a libLLVM that works is found
(probed in a subprocess: LLVM 14 disables Dr.Jit's backend and LLVM 15 aborts the whole
process) and `scalar_rgb` otherwise. The translation, the pixel-centre estimator and the
area mode are still to come (issue 7).
"""

from .variant import VariantChoice, select_variant

__all__ = ["VariantChoice", "select_variant"]
