"""The from-scratch classic renderer under test.

Public API: `render(scene, method=None, **settings) -> Frame`, with method None meaning
the scene's own `[render].method` and settings any `[render]` key (shading, specular,
depth, background, ...). `terms=True` also returns the per-term images (ambient, and
diffuse and specular per light) in `Frame.terms`; `subsample_ids=True` (A-buffer) the
front surface of every subsample in `Frame.source["subsample_ids"]`, (H, W, S).

The first call in a process for a method and shading mode compiles (or loads from
Numba's cache) the kernels it needs on a tiny scene; that time is reported as
`Frame.timings["warmup"]` and is never part of `Frame.timings["total"]`.

`threads=N` (at most the machine's cores) draws the depth buffer's bands, renders the
shadow maps' faces and shades the rows of the depth buffer's and the scan-line
method's frames on N threads, with the same images; the set-up, the geometry stage,
the scan-line method's visibility and the A-buffer run on one.
"""

from __future__ import annotations

import dataclasses
import numbers
import os
import time
from pathlib import Path

from crossrender.scenes.errors import BadInput
from crossrender.scenes.frame import Frame
from crossrender.scenes.frame_memory import check_frame_memory

from .runtime import kernel_cache

# before any kernel is defined: Numba picks a kernel's cache locator when it is decorated
CONTENT_KEYED_CACHE = kernel_cache.install()

from . import scanline  # noqa: E402
from .camera import view_of  # noqa: E402
from .depth_keys import DEPTH_MODES  # noqa: E402
from .fast import banded_depth_buffer  # noqa: E402
from .methods import METHODS, Method  # noqa: E402
from .shading import SHADING_MODES  # noqa: E402
from .stages import resolve_settings, term_count, triangle_soup  # noqa: E402

KERNEL_FOLDERS = {"renderer": scanline.scan_lines, "renderer/fast": banded_depth_buffer.draw_bands}  # one kernel of each
if not CONTENT_KEYED_CACHE:
    # Numba's own locators: before any kernel is loaded, drop those cached before an edit
    # of a file they call into, which would run the old code (kernel_cache.py)
    kernel_cache.drop_stale_kernels(Path(__file__).parent,
                                    [kernel_cache.cache_directory(k) for k in KERNEL_FOLDERS.values()], __name__)

__all__ = ["render", "METHODS", "Method", "KERNELS", "warm_up"]

# render.kernel: every method's fast kernel, or its textbook one (the seed's loop), with the same images
KERNELS = ("fast", "textbook")

# each term image is float32 RGB twice (scenes/frame_memory.py)
TERM_BYTES_PER_PIXEL = 24
SUBSAMPLE_BYTES_PER_PIXEL = 16  # an id and a depth

_warm: set = set()  # (method, shading, terms, 1 or 2 threads, kernel, shadows) already compiled in this process
_ALLOWED = {
    "method": tuple(METHODS),
    "shading": tuple(SHADING_MODES),
    "specular": ("phong", "blinn"),
    "shading_rate": ("fragment", "sample"),
    "depth": tuple(DEPTH_MODES),
    "kernel": KERNELS,
}


def render(scene, method: str | None = None, *, terms: bool = False, threads: int = 1, subsample_ids: bool = False,
           **settings) -> Frame:
    cores = os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or not 1 <= threads <= cores:
        raise BadInput(f"threads = {threads!r}: expected a whole number from 1 to {cores} (this machine's cores)")
    resolved = resolve_settings(scene, method, **settings)
    for name, allowed in _ALLOWED.items():
        value = getattr(resolved, name)
        if value not in allowed:
            raise BadInput(f"render setting {name} = {value!r}: expected one of {', '.join(allowed)}")
    if resolved.method not in METHODS:
        raise BadInput(f"method {resolved.method!r} is not implemented yet (available: {', '.join(METHODS)})")
    chosen = METHODS[resolved.method]
    if resolved.kernel not in chosen.kernels:
        raise BadInput(f"render setting kernel = {resolved.kernel!r}: the {resolved.method} method has no such kernel")
    if subsample_ids and not chosen.subsamples:
        raise BadInput(f"subsample_ids: the {resolved.method} method has no subsamples")
    threads = int(threads) if chosen.threads else 1
    pixel_bytes = (chosen.bytes_per_pixel + (TERM_BYTES_PER_PIXEL * term_count(scene) if terms else 0)
                   + (SUBSAMPLE_BYTES_PER_PIXEL * resolved.resolved_samples if subsample_ids else 0))
    check_frame_memory(scene, f"the {resolved.method} method", pixel_bytes)
    # a scene without shadows compiles none of the shadow maps' kernels
    warmup = warm_up(resolved, terms, threads, subsample_ids, shadows="shadows" in scene.effects().enabled)
    frame = chosen.render(scene, resolved, terms, threads, subsample_ids)
    if warmup is not None:
        frame.timings["warmup"] = warmup
    return frame.check()


def warm_up(settings=None, with_terms: bool = False, threads: int = 1, subsample_ids: bool = False,
            shadows: bool = True, methods=None) -> float | None:
    """Compile (or load from Numba's cache) the kernels a render with these settings
    needs, once per process, on a tiny scene; returns the seconds it took, or None if
    they were ready. `settings` None warms every method and mode on one thread, shadows
    included; threads > 1 also the kernels the threads call (pipeline.depth_buffer_on_threads,
    shade_on_threads, shadows._render_face); `shadows` False leaves out the kernels that
    build shadow maps. `methods` narrows `settings` None to those methods."""
    from .runtime.warmup import tiny_scene

    if settings is None:
        shadows = True
        wanted = [(m, sh, t, 1, "fast", True) for m in (METHODS if methods is None else methods) for sh in SHADING_MODES
                  for t in ((False, True) if not METHODS[m].subsamples else (False,))]
    else:
        wanted = [(settings.method, settings.shading, with_terms, 1 if threads == 1 else 2, settings.kernel, shadows)]
        if subsample_ids:
            wanted.append((settings.method, "subsample ids", False, 1, settings.kernel, shadows))
    # kernels warmed with shadows serve a render without them too
    todo = [w for w in wanted if w not in _warm and (*w[:5], True) not in _warm]
    scene = tiny_scene(shadows)
    if not todo:
        return None
    start = time.perf_counter_ns()
    if not _warm:  # a scene of one mesh takes its own way into the soup (camera_space alone)
        triangle_soup(dataclasses.replace(scene, meshes=scene.meshes[:1]), view_of(scene.camera))
    for method, shading, terms, threads, kernel, _ in todo:
        render = METHODS[method].render
        if shading == "subsample ids":  # the front fragment at every subsample
            render(scene, resolve_settings(scene, method=method, kernel=kernel), False, 1, True)
            _warm.add((method, shading, terms, threads, kernel, shadows))
            continue
        render(scene, resolve_settings(scene, method=method, shading=shading, kernel=kernel), terms, threads, False)
        if METHODS[method].subsamples and not terms:
            # one sample, the pixel centre, takes kernels of its own (fast/centre_fragments.py)
            render(scene, resolve_settings(scene, method=method, shading=shading, samples=1, kernel=kernel), False, 1,
                   False)
        if METHODS[method].shading_rates:
            render(scene, resolve_settings(scene, method=method, shading=shading, shading_rate="sample", kernel=kernel),
                   False, 1, False)
        _warm.add((method, shading, terms, threads, kernel, shadows))
    return (time.perf_counter_ns() - start) * 1e-9
