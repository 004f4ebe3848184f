"""The references: Embree ray casting (embree.py: which surface is visible at each
sample) and Mitsuba 3 (mitsuba/: what radiance arrives there). Each returns the same
Frame as the renderer and imports nothing of it. `crossrender.references.embree` and
`.mitsuba` load on first use (Mitsuba's JIT start is not free)."""

from __future__ import annotations

import importlib

REFERENCES = ("embree", "mitsuba")
__all__ = list(REFERENCES)


def __getattr__(name: str):
    if name in REFERENCES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
