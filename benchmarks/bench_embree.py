"""Embree reference cost: BVH build and primary rays per second at 1024x1024.

Run: `python benchmarks/bench_embree.py [--repeats 5]`.
Workloads: the ~100k-triangle height field of bench_zbuffer.py and a ~1M-triangle one
(1000 x 1000 vertices). Reports the BVH build (the first, committing call apart), and
the median tracing time of one ray per pixel with 1 thread and with every core, in
Mrays/s, beside the renderer's depth-buffer visibility on the same frame. A
measurement, never a test.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_zbuffer import workload
from crossrender.references import embree

from crossrender import renderer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print(f"{'triangles':>10} {'bvh build s':>11} {'1 thread Mrays/s':>17} {f'{cores} threads Mrays/s':>18} {'zbuffer visibility ms':>22}")
    for grid in (224, 708):
        scene = workload(1024, grid)
        camera = scene.camera
        start = time.perf_counter()
        bvh = embree.EmbreeScene(scene, camera.eye)
        build = bvh.build_seconds
        origins, directions = embree.camera_rays(camera)
        o = origins.reshape(-1, 3)
        d = directions.reshape(-1, 3)
        tfar = np.full(len(o), camera.far - camera.near)
        rates = {}
        for threads in (1, cores):
            bvh.intersect(o, d, tfar, threads)
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                bvh.intersect(o, d, tfar, threads)
                times.append(time.perf_counter() - t0)
            rates[threads] = len(o) / np.median(times) / 1e6
        renderer.render(scene)
        z = np.median([renderer.render(scene).timings["visibility"] for _ in range(args.repeats)])
        del start
        print(f"{scene.triangle_count:>10,} {build:>11.3f} {rates[1]:>17.2f} {rates[cores]:>18.2f} {z * 1e3:>22.1f}")


if __name__ == "__main__":
    main()
