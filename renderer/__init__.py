"""The from-scratch classic renderer under test.

Public API: `render(scene, method=None, **settings) -> Frame`, with method None meaning
the scene's own `[render].method` and settings any `[render]` key (shading, specular,
depth, background, ...). `terms=True` also returns the per-term images (ambient, and
diffuse and specular per light) in `Frame.terms`.

The first call in a process compiles (or loads from Numba's cache) every kernel on a
tiny scene; that time is reported as `Frame.timings["warmup"]` and is never part of
`Frame.timings["total"]`.
"""

from __future__ import annotations

import time

from scenes.frame import Frame

from .pipeline import METHODS, render_frame, resolve_settings
from .shading import SHADING_MODES
from .zbuffer import DEPTH_MODES

__all__ = ["render", "METHODS", "warm_up"]

_warm = False
_ALLOWED = {
    "method": ("zbuffer", "scanline", "abuffer"),
    "shading": tuple(SHADING_MODES),
    "specular": ("phong", "blinn"),
    "shading_rate": ("fragment", "sample"),
    "depth": tuple(DEPTH_MODES),
}


def render(scene, method: str | None = None, *, terms: bool = False, **settings) -> Frame:
    resolved = resolve_settings(scene, method, **settings)
    for name, allowed in _ALLOWED.items():
        value = getattr(resolved, name)
        if value not in allowed:
            raise ValueError(f"render setting {name} = {value!r}: expected one of {', '.join(allowed)}")
    if resolved.method not in METHODS:
        raise NotImplementedError(f"method {resolved.method!r} is not implemented yet (available: {', '.join(METHODS)})")
    warmup = warm_up()
    frame = render_frame(scene, resolved, with_terms=terms)
    if warmup is not None:
        frame.timings["warmup"] = warmup
    return frame.check()


def warm_up() -> float | None:
    """Compile every kernel once per process; returns the seconds it took, or None if done."""
    global _warm
    if _warm:
        return None
    _warm = True
    from .warmup import tiny_scene

    start = time.perf_counter_ns()
    scene = tiny_scene()
    for method in METHODS:
        for shading in ("flat", "faceted", "gouraud", "phong"):
            for with_terms in (False, True) if method != "abuffer" else (False,):
                render_frame(scene, resolve_settings(scene, method=method, shading=shading), with_terms=with_terms)
    for samples in (1, 16):
        for rate in ("fragment", "sample"):
            render_frame(scene, resolve_settings(scene, method="abuffer", samples=samples, shading_rate=rate))
    return (time.perf_counter_ns() - start) * 1e-9
