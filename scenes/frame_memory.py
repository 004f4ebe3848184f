"""How much memory a renderer's or a reference's frame may take, checked before it is
allocated: a camera of 32768 x 32768 pixels (which the format allows) would otherwise
end in the OOM killer, not in a message.

Each renderer and reference states its own bytes a pixel (its frame, the buffers it
keeps while it renders, and per subsample where it traces subsamples), measured as the
peak resident memory of a 2048 x 2048 render with a margin (the figures are in the
reliability decision record under docs/decisions/); the limit is
`[render] frame_memory` GiB, else the environment variable CROSSRENDER_FRAME_MEMORY,
else DEFAULT_FRAME_MEMORY_GIB. Past it the render is refused as bad input naming
camera.width and camera.height.
"""

from __future__ import annotations

import os

from .errors import BadInput, SceneError

DEFAULT_FRAME_MEMORY_GIB = 8.0
# the largest memory limit a scene or the environment may state (1 PiB): past it, no
# machine has the memory, and its bytes would overflow a float's integer range
MAX_MEMORY_GIB = 2.0**20


def memory_setting(value, variable: str, default: float) -> float:
    """A limit in GiB: `value` (the scene's), else the environment `variable`, else `default`."""
    if value is not None:
        return float(value)
    text = os.environ.get(variable)
    if text is None:
        return default
    try:
        gib = float(text)
    except ValueError:
        raise BadInput(f"{variable}: expected a number of GiB, got {text!r}") from None
    if not 0.0 < gib <= MAX_MEMORY_GIB:
        raise BadInput(f"{variable}: must be more than 0 and at most {MAX_MEMORY_GIB:g} GiB, got {text}")
    return gib


def frame_memory_limit(scene) -> int:
    """Bytes one frame may take."""
    gib = memory_setting(getattr(scene.render, "frame_memory", None), "CROSSRENDER_FRAME_MEMORY",
                         DEFAULT_FRAME_MEMORY_GIB)
    return int(gib * 2**30)


def check_frame_memory(scene, who: str, bytes_per_pixel: float) -> None:
    """SceneError naming camera.width where `who`'s frame of the scene's camera would
    take more than the limit."""
    width, height = scene.camera.width, scene.camera.height
    needed = float(bytes_per_pixel) * width * height
    limit = frame_memory_limit(scene)
    if needed > limit:
        raise SceneError(getattr(scene, "path", None), "camera.width",
                         f"{width} x {height} pixels (camera.width, camera.height): {who} needs an estimated "
                         f"{needed / 2**30:.1f} GiB for its frame ({bytes_per_pixel:g} bytes a pixel), more than the "
                         f"{limit / 2**30:.1f} GiB allowed (render.frame_memory, or CROSSRENDER_FRAME_MEMORY)")
