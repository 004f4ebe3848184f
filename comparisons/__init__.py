"""Comparisons: the renderer's methods against the references, pixel by pixel.

`compare(scene, methods=..., references=...) -> Result` (harness.py); visibility
classes (visibility.py); radiance metrics (metrics.py); tolerances and verdicts
(tolerances.py); the Result and its JSON form (result.py).
"""

from __future__ import annotations

__all__ = ["compare", "Result", "ImageReference"]


def __getattr__(name):
    # the harness imports the renderer and both references: load them only when asked
    if name in ("compare", "ImageReference"):
        from . import harness

        return getattr(harness, name)
    if name == "Result":
        from .result import Result

        return Result
    raise AttributeError(name)
