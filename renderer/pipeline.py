"""The renderer's pipeline: the shared stages (stages.py) around each method's
visibility stage, chosen by method and `render.kernel` (VISIBILITY): the depth buffer
(depth_buffer.py, its fast kernel fast/banded_depth_buffer.py), the scan-line method
(scanline.py, scanline_textbook.py); the A-buffer, which resolves and shades its own
fragments, has abuffer_frame.py. methods.METHODS says which method takes which."""

from __future__ import annotations

from functools import partial

import numpy as np
from crossrender.scenes.frame import Frame

from . import depth_buffer, depth_keys, geometry, scanline, scanline_textbook
from .fast import banded_depth_buffer
from .runtime import scratch
from .runtime.threads import run as run_on_threads
from .shading import (
    shade_pixels,
    shade_rows,
)
from .stages import (
    _Clock,
    _depth_buffer_workspace,
    assemble,
    polygon_table_in_scratch,
    prepare,
    surface_data,
    term_count,
)


def render_visible_surfaces(scene, settings, with_terms: bool = False, threads: int = 1) -> Frame:
    """One frame by a method that finds one visible surface per pixel centre (the depth
    buffer, the scan-line method), then shades it. With threads > 1 the depth buffer (its
    bands), the shadow maps (their faces) and the shading pass run on that many threads,
    with the same images; the set-up, the geometry stage and the scan-line method's
    visibility stay on one."""
    clock = _Clock()
    prep = prepare(scene, settings, clock)
    mode = depth_keys.DEPTH_MODES[settings.depth]
    winner, degenerate, visibility_counters = VISIBILITY[settings.method, settings.kernel](prep, mode, threads)
    clock.lap("visibility")

    visible = geometry.visible_sources(winner, prep.source, len(prep.soup.triangles))
    surfaces = surface_data(scene, settings, prep, visible, with_terms, clock, threads)
    height, width = winner.shape
    # the Frame's own arrays, every pixel of them written by the shading pass
    radiance = scratch.recycled("frame radiance", (height, width, 3), np.float32)
    depth = scratch.recycled("frame depth", (height, width))
    normal_image = scratch.recycled("frame normal", (height, width, 3), np.float32)
    ids = scratch.recycled("frame ids", (height, width), np.int64)
    alpha = scratch.recycled("frame alpha", (height, width), np.float32)
    terms_image = scratch.recycled("frame terms", (term_count(scene) if with_terms else 0, height, width, 3), np.float32)
    background = np.asarray(settings.background, dtype=np.float64)
    if threads > 1:
        shaded = shade_on_threads(threads, winner, surfaces, prep.soup.ids, background, radiance, depth, normal_image,
                                  ids, alpha, terms_image)
    else:
        shaded = shade_pixels(winner, surfaces, prep.soup.ids, background, radiance, depth, normal_image, ids, alpha,
                              terms_image)
    clock.lap("shading")
    return assemble(
        scene, settings, prep, clock,
        ids=ids, depth=depth, radiance=radiance, normal=normal_image, alpha=alpha,
        terms=terms_image if with_terms else None,
        counters={**prep.counters, "degenerate": int(degenerate), **visibility_counters,
                  "pixels_covered": int(np.count_nonzero(alpha)), "shaded": int(shaded), "threads": threads},
    )


def _depth_buffer_fast(prep, mode, threads):
    view = prep.view
    draw = partial(depth_buffer_on_threads, threads)  # on one thread too: one kernel fewer to compile
    _, winner, fragments, writes, degenerate, bounded = draw(
        *_depth_buffer_workspace(view.height, view.width, len(prep.screen), threads),
        prep.screen, prep.q, view.width, view.height, view.perspective, view.near, view.far, mode,
        banded_depth_buffer.BAND_SHIFT,
    )
    return winner, degenerate, dict(fragments=int(fragments), depth_writes=int(writes), fragments_bounded=int(bounded))


def _depth_buffer_textbook(prep, mode, threads):
    view = prep.view
    _, winner, fragments, writes, degenerate = depth_buffer.depth_buffer(
        prep.screen, prep.q, view.width, view.height, view.perspective, view.near, view.far, mode)
    return winner, degenerate, dict(fragments=int(fragments), depth_writes=int(writes))


def _scan_lines_fast(prep, mode, threads):
    view = prep.view
    table = polygon_table_in_scratch(prep.screen, prep.q, view.width, view.height)
    winner, spans, coherent, depth_calculations, splits, degenerate = scanline.scan_lines_of_table(
        *table, view.width, view.height, view.perspective, view.near, view.far, mode,
    )
    return winner, degenerate, dict(spans=int(spans), pixels_without_depth=int(coherent),
                                    depth_calculations=int(depth_calculations), span_splits=int(splits))


def _scan_lines_textbook(prep, mode, threads):
    view = prep.view
    winner, spans, coherent, depth_calculations, degenerate = scanline_textbook.scan_lines_textbook(
        prep.screen, prep.q, view.width, view.height, view.perspective, view.near, view.far, mode,
    )
    # the textbook loop compares depth at every pixel of an overlap: it splits no span
    return winner, degenerate, dict(spans=int(spans), pixels_without_depth=int(coherent),
                                    depth_calculations=int(depth_calculations), span_splits=0)


# (method, render.kernel) -> the visibility stage: (prepared, depth mode, threads) ->
# (winner int32 raster index or -1, degenerate triangles, counters). The A-buffer
# resolves and shades its own fragments (abuffer_frame.render_abuffer).
VISIBILITY = {
    ("zbuffer", "fast"): _depth_buffer_fast,
    ("zbuffer", "textbook"): _depth_buffer_textbook,
    ("scanline", "fast"): _scan_lines_fast,
    ("scanline", "textbook"): _scan_lines_textbook,
}


# where surface_data's tuple holds the shadow maps' tuple, whose last array counts lookups
def depth_buffer_on_threads(threads, depth, winner, band_range, listed, screen, q, width, height, perspective, near,
                            far, mode, band_shift) -> tuple:
    """`banded_depth_buffer.depth_buffer_into` with its bands drawn on `threads` threads
    (threads.py), thread t taking bands t, t + threads, ...: each band's rows are its own, and
    each is drawn as on one thread, so the winners and counters are the same. `depth` is
    either the frame's (height, width) or `threads` bands' rows, thread t drawing into
    the t-th (banded_depth_buffer.draw_bands).

    The renderer draws this way on one thread as well, so `depth_buffer_into` is never
    compiled for a render: as a kernel that calls `draw_bands`, it had LLVM optimise the
    whole drawing loop again (docs/decisions/code-history.md)."""
    degenerate, start, listed, farthest = banded_depth_buffer.depth_buffer_setup(band_range, listed, screen, width, height,
                                                                     band_shift)

    rows = depth.shape[0] // threads

    def own(t):
        return depth[t * rows:(t + 1) * rows] if depth.shape[0] < height else depth

    if mode == depth_keys.DEPTH_FLOAT64:
        def bands(t):
            return banded_depth_buffer.draw_bands_float64(own(t), winner, farthest, start, listed, screen, q, width, height,
                                              perspective, near, far, band_shift, t, threads)
    else:
        def bands(t):
            return banded_depth_buffer.draw_bands(own(t), winner, farthest, start, listed, screen, q, width, height, perspective,
                                      near, far, mode, band_shift, t, threads)

    parts = run_on_threads(threads, bands, range(threads))
    fragments, writes, bounded = (sum(part[k] for part in parts) for k in range(3))
    return depth, winner, fragments, writes, degenerate, bounded


def shade_on_threads(threads, winner, surfaces, surface_id, background, radiance, depth, normal_image, ids, alpha,
                     terms_image) -> int:
    """`shading.shade_pixels` on `threads` threads (threads.py), thread
    t taking rows t, t + threads, ... (so that a frame whose surfaces fill part of it
    still shares out evenly). Each pixel is shaded as on one thread, so the images are
    the same to the bit; the shadow lookups are counted per thread and summed."""
    shadowing = surfaces.shadowing
    counts = [np.zeros_like(shadowing.lookups) for _ in range(threads)]

    def rows(t):
        own = surfaces._replace(shadowing=shadowing._replace(lookups=counts[t]))
        return shade_rows(winner, own, surface_id, background, radiance, depth, normal_image, ids, alpha, terms_image,
                          t, threads)

    shaded = sum(run_on_threads(threads, rows, range(threads)))
    shadowing.lookups[:] += sum(counts)
    return shaded
