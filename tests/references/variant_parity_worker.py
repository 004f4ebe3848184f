"""Run in a subprocess of its own per variant (a plugin binds to the variant active when
it is registered, and the choice of variant is cached per process): the pixel-centre
Mitsuba reference of each scene given, at most `max_pixels` pixels (the camera scaled
down, its aspect kept), saved as one .npz per scene.

    python -m tests.references.variant_parity_worker OUT_DIR MAX_PIXELS SCENE.toml ...

The variant is the one this process selects: CROSSRENDER_MITSUBA_VARIANT=scalar_rgb
forces the scalar one.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np


def reduced(scene, max_pixels: int):
    """The scene with its camera scaled to at most `max_pixels` pixels (0: as it is)."""
    camera = scene.camera
    pixels = camera.width * camera.height
    if max_pixels <= 0 or pixels <= max_pixels:
        return scene
    scale = math.sqrt(max_pixels / pixels)
    width, height = max(1, int(camera.width * scale)), max(1, int(camera.height * scale))
    return dataclasses.replace(scene, camera=dataclasses.replace(camera, width=width, height=height))


def main(argv: list[str]) -> int:
    from crossrender.references import mitsuba

    from crossrender import scenes

    out, max_pixels, paths = Path(argv[0]), int(argv[1]), argv[2:]
    out.mkdir(parents=True, exist_ok=True)
    variant = mitsuba.select_variant().variant
    for path in paths:
        scene = reduced(scenes.load(path), max_pixels)
        start = time.perf_counter()
        frame = mitsuba.render(scene, mode="center")
        np.savez(out / f"{Path(path).stem}.npz", radiance=frame.radiance, ids=frame.ids, depth=frame.depth,
                 alpha=frame.alpha, normal=frame.normal, seconds=time.perf_counter() - start,
                 variant=np.array(frame.source["variant"]))
    print(variant)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
