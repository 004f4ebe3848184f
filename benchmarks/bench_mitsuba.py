"""Mitsuba reference cost: translation, first-call JIT and steady state, both modes, both variants.

Run: `python benchmarks/bench_mitsuba.py [--repeats 3] [--area-spp 16] [--scalar-sizes 128]`.
The ~100k-triangle height field of bench_zbuffer.py with its 4 point lights and
shadows, at 512x512 and 1024x1024, beside the renderer's depth-buffer render of the
same frame:

- pixel-centre mode and area mode (`--area-spp` samples per pixel), llvm_ad_rgb;
- the same in scalar_rgb, which asks Mitsuba one ray at a time from Python (about 20 us
  a call): at the sizes `--scalar-sizes` gives (default 128 only, since 512x512 takes
  minutes a render there; pass `--scalar-sizes 128,512,1024` for the full table).

The first render in a process pays for Dr.Jit's kernel compilation and is reported
apart; then the median of the repeats. A measurement, never a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_zbuffer import workload
from crossrender.references import mitsuba

from crossrender import renderer


def measure(scene, effects, repeats, **options):
    start = time.perf_counter()
    mitsuba.render(scene, effects=effects, **options)
    first = time.perf_counter() - start
    frames = [mitsuba.render(scene, effects=effects, **options) for _ in range(repeats)]
    steady = float(np.median([f.timings["total"] for f in frames]))
    translation = float(np.median([f.timings["translation"] for f in frames]))
    return first, translation, steady, frames[-1].source["method"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--area-spp", type=int, default=16)
    parser.add_argument("--scalar-sizes", default="128")
    args = parser.parse_args()
    choice = mitsuba.select_variant()
    print(f"selected variant {choice.variant} ({choice.reason})")
    print(f"{'variant':>12} {'mode':>7} {'size':>5} {'first s':>8} {'transl. ms':>10} {'steady ms':>10} "
          f"{'zbuffer ms':>10}  method")
    rows = [("llvm_ad_rgb", size) for size in (512, 1024)] if choice.variant == "llvm_ad_rgb" else []
    rows += [("scalar_rgb", int(size)) for size in args.scalar_sizes.split(",") if size]
    for variant, size in rows:
        scene = workload(size, 224)
        scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=True))
        effects = renderer.render(scene).effects["simulated"]
        z = float(np.median([renderer.render(scene).timings["total"] for _ in range(args.repeats)]))
        repeats = args.repeats if variant == "llvm_ad_rgb" else 1
        for mode in ("center", "area"):
            options = {"mode": mode, "variant": variant}
            if mode == "area":
                options["spp"] = args.area_spp
            first, translation, steady, method = measure(scene, effects, repeats, **options)
            print(f"{variant:>12} {mode:>7} {size:>5} {first:>8.2f} {translation * 1e3:>10.1f} "
                  f"{steady * 1e3:>10.1f} {z * 1e3:>10.1f}  {method}", flush=True)


if __name__ == "__main__":
    main()
