"""`Frame`: the one currency between every renderer (ours and the references) and the harness.

Attribute names are public API (DESIGN.md). `check()` enforces the invariants the
harness relies on: radiance finite float32 (H, W, 3); ids int64 with -1 for background;
depth float64 eye depth with +inf exactly where nothing is visible (the only non-finite
value a Frame may hold).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def term_names(light_count: int) -> list[str]:
    """The names of `Frame.terms`, in the order every renderer fills them: the ambient
    term, then the diffuse and the specular term of each light (its index in the scene)."""
    names = ["ambient"]
    for k in range(light_count):
        names += [f"light{k}.diffuse", f"light{k}.specular"]
    return names


class FrameError(ValueError):
    """A renderer produced an invalid Frame (NaN, wrong shape, inconsistent background)."""


@dataclass
class Frame:
    ids: np.ndarray
    depth: np.ndarray
    radiance: np.ndarray | None = None
    normal: np.ndarray | None = None
    alpha: np.ndarray | None = None
    variance: np.ndarray | None = None
    terms: dict[str, np.ndarray] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)
    effects: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.ids.shape

    def check(self) -> "Frame":
        """Raise FrameError unless every invariant of DESIGN.md holds; returns self."""
        h, w = self.ids.shape
        if self.ids.dtype != np.int64:
            raise FrameError(f"ids must be int64, got {self.ids.dtype}")
        if self.depth.shape != (h, w) or self.depth.dtype != np.float64:
            raise FrameError("depth must be (H, W) float64")
        background = self.ids == -1
        if np.any(np.isnan(self.depth)) or np.any(np.isneginf(self.depth)):
            raise FrameError("depth holds NaN or -inf")
        if not np.array_equal(np.isposinf(self.depth), background):
            raise FrameError("depth must be +inf exactly where ids == -1")
        if np.any(self.ids < -1):
            raise FrameError("ids below -1")
        for name in ("radiance", "normal", "variance"):
            image = getattr(self, name)
            if image is None:
                continue
            if image.shape != (h, w, 3) or image.dtype != np.float32:
                raise FrameError(f"{name} must be (H, W, 3) float32, got {image.shape} {image.dtype}")
            if not np.all(np.isfinite(image)):
                raise FrameError(f"{name} holds NaN or Inf")
        if self.alpha is not None:
            if self.alpha.shape != (h, w) or self.alpha.dtype != np.float32:
                raise FrameError("alpha must be (H, W) float32")
            if not np.all(np.isfinite(self.alpha)):
                raise FrameError("alpha holds NaN or Inf")
        for name, image in (self.terms or {}).items():
            if not np.all(np.isfinite(image)):
                raise FrameError(f"term {name!r} holds NaN or Inf")
        return self
