"""What a comparison costs, and how much of it is the harness's own work.

Run: `python benchmarks/bench_compare.py [--size 512] [--repeats 3] [--methods zbuffer,scanline,abuffer]
[scene ...]` (default scenes: spheres-ka-kd, cornell-box, warn-studio).

Each bundled scene is resized to SIZE x SIZE and compared with both references, after
one warm-up comparison in the same process (JIT compilation of the renderer and of
Dr.Jit's kernels apart). Then, interleaved per repeat, `compare` with the default
`flip="auto"` (FLIP only where a tolerance judges it: nowhere in these scenes) and with
FLIP on every primary pairing, so that machine drift affects both alike. Printed
per scene and policy: medians (and min-max) of the wall time, the renderers' time (the
sum of every run's stages), the harness's own time split into visibility
classification, metrics, FLIP and images (the time the comparison waited for them), the
harness's share of the wall time, and the background image writer's own time.
A measurement, never a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile

import numpy as np
from crossrender.comparisons.harness import compare
from crossrender.reports.pairing_images import PairingImages

from crossrender import scenes

POLICIES = ("auto", "primary")


def resized(name: str, size: int):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=size, height=size))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=["spheres-ka-kd", "cornell-box", "warn-studio"])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--methods", default="zbuffer,scanline,abuffer")
    args = parser.parse_args()
    methods = tuple(args.methods.split(","))
    print(f"{os.cpu_count()} CPUs; {args.size}x{args.size}; methods {', '.join(methods)}; "
          f"median (min-max) of {args.repeats} after one warm-up comparison")
    header = (f"{'scene':<16} {'flip':<8} {'wall s':>16} {'renders s':>10} {'harness s':>10} {'share':>6}  "
              "visibility / metrics / flip / images (s); image writer beside the renders (s)")
    print(header)
    with tempfile.TemporaryDirectory() as out:
        for name in args.scenes:
            scene = resized(name, args.size)
            compare(scene, methods, images=PairingImages(out))  # warm-up
            results = {policy: [] for policy in POLICIES}
            for _ in range(args.repeats):
                for policy in POLICIES:
                    results[policy].append(compare(scene, methods, images=PairingImages(out), flip=policy))
            for policy in POLICIES:
                runs = results[policy]
                wall = np.array([r.wall_seconds for r in runs])
                renders = np.median([sum(run.timings.get("total", 0.0) for run in r.runs) for r in runs])
                harness = np.median([r.harness_seconds for r in runs])
                stages = " / ".join(f"{np.median([r.harness_stages[k] for r in runs]):.2f}"
                                    for k in ("visibility", "metrics", "flip", "images"))
                background = np.median([r.harness_background.get("images", 0.0) for r in runs])
                print(f"{name:<16} {policy:<8} {np.median(wall):6.2f} ({wall.min():.2f}-{wall.max():.2f}) "
                      f"{renders:10.2f} {harness:10.2f} {harness / np.median(wall):6.0%}  {stages}; {background:.2f}")


if __name__ == "__main__":
    main()
