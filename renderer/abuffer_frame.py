"""The A-buffer's frame: the shared stages (stages.py) around its fragment lists, built
by the fast kernel (abuffer.py) or the textbook one (abuffer_textbook.py) as
`render.kernel` says, then resolved and shaded (abuffer.resolve)."""

from __future__ import annotations

import numpy as np
from crossrender.scenes.frame import Frame
from crossrender.scenes.sampling import centre_subsample, subsample_offsets

from .abuffer import (
    BYTES_PER_FRAGMENT,
    BYTES_PER_PIXEL,
    RATE_FRAGMENT,
    RATE_SAMPLE,
    FragmentMemoryError,
    _cover_bounds,
    build_fragments,
    fragment_estimate,
    fragment_memory_limit,
    front_fragments,
    opaque_prepass,
    resolve,
)
from .abuffer_textbook import build_fragments_textbook
from .depth_keys import DEPTH_MODES
from .fast import centre_fragments
from .illumination import KT
from .runtime import scratch
from .stages import (
    _Clock,
    _depth_buffer_workspace,
    assemble,
    polygon_table_in_scratch,
    prepare,
    surface_data,
    term_count,
)


def render_abuffer(scene, settings, with_terms: bool = False, with_subsample_ids: bool = False) -> Frame:
    """The A-buffer's Frame; `with_subsample_ids` also puts the front surface of every
    subsample, (H, W, S) ids, in `Frame.source["subsample_ids"]` (as Embree's subsample
    mode does), for judging visibility at every subsample."""
    clock = _Clock()
    prep = prepare(scene, settings, clock)
    view = prep.view
    samples = settings.resolved_samples
    if "antialiasing" not in prep.simulated and samples > 1:
        samples = 1  # [effects] antialiasing = false: one sample per pixel centre
    offsets = subsample_offsets(samples)
    mode = DEPTH_MODES[settings.depth]
    plane, centre_bounds, vertices, degenerate = polygon_table_in_scratch(prep.screen, prep.q, view.width, view.height)
    bounds = centre_bounds if samples == 1 else _cover_bounds(vertices, plane, view.width, view.height)

    limit_bytes = fragment_memory_limit(settings)
    pixel_bytes = BYTES_PER_PIXEL * view.width * view.height
    estimate = fragment_estimate(prep.screen, view.width, view.height)
    estimate_bytes = estimate * BYTES_PER_FRAGMENT + pixel_bytes
    if estimate_bytes > limit_bytes:
        raise FragmentMemoryError(
            f"the A-buffer needs an estimated {estimate_bytes / 2**30:.2f} GiB ({estimate:,} fragments at "
            f"{samples} samples) but the limit is {limit_bytes / 2**30:.2f} GiB (render.fragment_memory)"
        )
    limit_fragments = max(1, (limit_bytes - pixel_bytes) // BYTES_PER_FRAGMENT)
    clock.lap("setup")

    materials = prep.materials
    kt = materials[prep.soup.material[prep.source], KT : KT + 3] if len(prep.source) else np.zeros((0, 3))
    opaque = np.ascontiguousarray(~np.any(kt > 0.0, axis=1)) if "transparency" in prep.simulated else np.ones(
        len(prep.source), dtype=bool
    )
    if "transparency" not in prep.simulated:
        materials = materials.copy()
        materials[:, KT : KT + 3] = 0.0  # transparency not simulated: every surface opaque
    # the fragment storage, the bound and the lists' heads live only while the frame
    # is drawn: this thread's kept ones (scratch.py)
    bound_buffer = scratch.reused("abuffer opaque bound", (view.height, view.width))
    fragments_from = None
    if samples == 1 and settings.kernel == "fast":
        # a pixel is its centre: the passes are depth-buffer work (fast/centre_fragments.py)
        bound = centre_fragments.opaque_centre_bound(
            prep.screen, prep.q, opaque, view.width, view.height, view.perspective, view.near, view.far, mode,
            bound_buffer, *_depth_buffer_workspace(view.height, view.width, len(prep.screen), 1)[1:])
        fragments_from = centre_fragments.chunked_fragments_from(centre_fragments.chunk_bounds(bound))
    else:
        bound = opaque_prepass(vertices, bounds, plane, opaque, offsets, view.width, view.height,
                               view.perspective, view.near, view.far, mode, bound_buffer)
    capacity = int(min(max(estimate, 1024), limit_fragments))
    if settings.kernel == "textbook":
        # the seed's accumulation buffer and fragment lists, the same lists (abuffer_textbook.py)
        head, length, surface, coverage, link, stored, discarded, status = build_fragments_textbook(
            vertices, bounds, plane, bound, 1.0 - materials[prep.soup.material[prep.source], KT : KT + 3], offsets,
            view.width, view.height, view.perspective, view.near, view.far, mode, capacity, int(limit_fragments),
        )
    else:
        head, length, surface, coverage, link, stored, discarded, status = build_fragments(
            vertices, bounds, plane, bound, offsets, view.width, view.height, view.perspective, view.near,
            view.far, mode, scratch.reused("abuffer list heads", (view.height, view.width), np.int64),
            scratch.reused("abuffer list lengths", (view.height, view.width), np.int64),
            scratch.reused("abuffer fragment surfaces", capacity, np.int64),
            scratch.reused("abuffer fragment coverage", capacity, np.uint64),
            scratch.reused("abuffer fragment links", capacity, np.int64), int(limit_fragments), fragments_from,
        )
    if status != 0:
        raise FragmentMemoryError(
            f"the A-buffer ran past its fragment storage limit of {limit_bytes / 2**30:.2f} GiB "
            f"({limit_fragments:,} fragments at {samples} samples; render.fragment_memory)"
        )
    clock.lap("visibility")

    visible = np.zeros(len(prep.soup.triangles), dtype=bool)
    visible[prep.source[surface]] = True
    prep.materials = materials
    surfaces = surface_data(scene, settings, prep, visible, with_terms, clock)
    height, width = view.height, view.width
    radiance = np.empty((height, width, 3), dtype=np.float32)
    depth = np.empty((height, width))
    normal_image = np.zeros((height, width, 3), dtype=np.float32)
    ids = np.empty((height, width), dtype=np.int64)
    alpha = np.empty((height, width), dtype=np.float32)
    terms_image = np.zeros((term_count(scene) if with_terms else 0, height, width, 3))
    rate = RATE_SAMPLE if settings.shading_rate == "sample" else RATE_FRAGMENT
    single, longest = resolve(
        head, length, surface, coverage, link, vertices, plane, offsets, centre_subsample(samples), rate,
        surfaces, prep.soup.ids, np.asarray(settings.background, dtype=np.float64),
        view.perspective, view.near, view.far, mode, radiance, depth, normal_image, ids, alpha, terms_image,
    )
    clock.lap("shading")
    subsample_ids = None
    if with_subsample_ids:
        subsample_ids = np.empty((height, width, samples), dtype=np.int64)
        front_fragments(head, length, surface, coverage, link, plane, offsets,
                        np.ascontiguousarray(prep.soup.ids[prep.source]), view.perspective, view.near, view.far,
                        mode, subsample_ids)
    frame = assemble(
        scene, settings, prep, clock, ids=ids, depth=depth, radiance=radiance, normal=normal_image, alpha=alpha,
        terms=terms_image.astype(np.float32) if with_terms else None,
        counters={
            **prep.counters, "degenerate": int(degenerate), "samples": samples,
            "fragments_stored": int(stored), "fragments_discarded": int(discarded),
            "single_surface_pixels": int(single), "longest_list": int(longest),
            "bytes_used": int(stored * BYTES_PER_FRAGMENT + pixel_bytes),
            "fragment_estimate": int(estimate), "pixels_covered": int(np.count_nonzero(alpha)),
        },
    )
    frame.source["settings"]["shading_rate"] = settings.shading_rate
    if subsample_ids is not None:
        frame.source["subsample_ids"] = subsample_ids
    return frame
