"""The renderer's methods, as one table: `METHODS[name]` is the method's render function,
what it cannot simulate, how it samples a pixel and which kernels it has. Every
decision that depends on the method reads it from here, never from its name."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .abuffer_frame import render_abuffer
from .pipeline import render_visible_surfaces
from .stages import NOT_SIMULATED


@dataclass(frozen=True)
class Method:
    name: str
    render: Callable  # (scene, settings, with_terms, threads, subsample_ids) -> Frame
    not_simulated: dict  # effect -> why the method leaves it out
    subsamples: bool  # samples a coverage mask of subsamples (render.samples), not the pixel centre
    threads: bool  # its bands, shadow maps and shading can run on threads
    kernels: tuple  # the render.kernel values it has
    shading_rates: bool  # render.shading_rate: shades per fragment or per subsample
    bytes_per_pixel: int  # peak memory a pixel of its frame, with a margin (scenes/frame_memory.py)


def _visible_surfaces(scene, settings, with_terms, threads, subsample_ids):
    return render_visible_surfaces(scene, settings, with_terms=with_terms, threads=threads)


def _fragments(scene, settings, with_terms, threads, subsample_ids):
    return render_abuffer(scene, settings, with_terms, subsample_ids)


METHODS = {
    "zbuffer": Method("zbuffer", _visible_surfaces, NOT_SIMULATED["zbuffer"], subsamples=False, threads=True,
                      kernels=("fast", "textbook"), shading_rates=False, bytes_per_pixel=64),
    "scanline": Method("scanline", _visible_surfaces, NOT_SIMULATED["scanline"], subsamples=False, threads=True,
                       kernels=("fast", "textbook"), shading_rates=False, bytes_per_pixel=64),
    "abuffer": Method("abuffer", _fragments, NOT_SIMULATED["abuffer"], subsamples=True, threads=False,
                      kernels=("fast", "textbook"), shading_rates=True, bytes_per_pixel=96),
}
