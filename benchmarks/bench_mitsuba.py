"""Mitsuba reference cost: translation, first-call JIT and steady state of the pixel-centre mode.

Run: `python benchmarks/bench_mitsuba.py [--repeats 3]`.
The ~100k-triangle height field of bench_zbuffer.py with its 4 point lights, at 512x512
and 1024x1024, in the variant this machine selects (`crossrender doctor`; the
pixel-centre estimator needs llvm_ad_rgb). The first render in a process pays for
Dr.Jit's kernel compilation and is reported apart; then the median of the repeats, beside
the renderer's depth-buffer render of the same frame. Area mode: not built yet. A
measurement, never a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import renderer  # noqa: E402
from bench_zbuffer import workload  # noqa: E402
from references import mitsuba  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    choice = mitsuba.select_variant()
    print(f"variant {choice.variant} ({choice.reason})")
    print(f"{'size':>6} {'first call s':>13} {'translation ms':>15} {'steady ms':>10} {'zbuffer ms':>11}")
    for size in (512, 1024):
        scene = workload(size, 224)
        scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=True))
        effects = renderer.render(scene).effects["simulated"]
        start = time.perf_counter()
        mitsuba.render(scene, effects=effects)
        first = time.perf_counter() - start
        frames = [mitsuba.render(scene, effects=effects) for _ in range(args.repeats)]
        steady = np.median([f.timings["total"] for f in frames])
        translation = np.median([f.timings["translation"] for f in frames])
        z = np.median([renderer.render(scene).timings["total"] for _ in range(args.repeats)])
        print(f"{size:>6} {first:>13.2f} {translation * 1e3:>15.1f} {steady * 1e3:>10.1f} {z * 1e3:>11.1f}")


if __name__ == "__main__":
    main()
