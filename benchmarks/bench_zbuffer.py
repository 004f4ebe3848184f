"""Depth-buffer throughput: a 1024x1024 frame of a ~100k-triangle mesh with 4 point lights.

Run: `python benchmarks/bench_zbuffer.py [--repeats 15] [--size 1024] [--grid 224]`.
Prints the median (and interquartile range) of each stage after a warm-up render that
is reported apart, with triangles/s and fragments/s. Single-threaded: the kernels are
serial Numba loops. A measurement, never a test: these machines are shared and noisy.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from crossrender.scenes.model import (
    Camera,
    EffectSwitches,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)

from crossrender import renderer


def wavy_grid(n: int) -> Mesh:
    """An n x n vertex height field, 2 (n-1)^2 triangles, with analytic smooth normals."""
    u = np.linspace(-2.0, 2.0, n)
    x, z = np.meshgrid(u, u)
    y = 0.15 * np.sin(3.0 * x) * np.cos(2.0 * z)
    dy_dx = 0.45 * np.cos(3.0 * x) * np.cos(2.0 * z)
    dy_dz = -0.3 * np.sin(3.0 * x) * np.sin(2.0 * z)
    vertices = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    normals = np.stack([-dy_dx, np.ones_like(x), -dy_dz], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    # counter-clockwise seen from +y
    tris = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    return Mesh(
        name="terrain", material="m", material_index=0, closed=False, vertices=vertices,
        triangles=tris.astype(np.int64), triangle_polygon=np.arange(len(tris), dtype=np.int64),
        normals=normals, source="generated",
    )


def workload(size: int, grid: int) -> Scene:
    lights = [
        Light(type="point", intensity=np.array(c), position=np.array(p), attenuation=(1.0, 0.0, 0.05))
        for c, p in [
            ((4.0, 3.0, 3.0), (2.0, 2.5, 2.0)),
            ((3.0, 4.0, 3.0), (-2.0, 2.0, 2.0)),
            ((3.0, 3.0, 4.0), (0.0, 3.0, -2.0)),
            ((2.0, 2.0, 2.0), (0.0, 1.5, 0.0)),
        ]
    ]
    material = Material(name="m", ka=np.full(3, 1.0), kd=np.array([0.7, 0.6, 0.5]), ks=np.full(3, 0.3), shininess=32.0)
    return Scene(
        name="bench-terrain", description="~100k triangles, 4 point lights",
        camera=Camera(eye=np.array([0.0, 2.2, 3.2]), target=np.array([0.0, -0.2, 0.0]), up=np.array([0.0, 1.0, 0.0]),
                      fov_y=50.0, width=size, height=size),
        render=RenderSettings(), effect_switches=EffectSwitches(shadows=False), ambient=np.full(3, 0.05),
        shadows=ShadowSettings(), materials={"m": material}, meshes=[wavy_grid(grid)], lights=lights, tolerances={},
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--grid", type=int, default=224, help="vertices per side; 224 gives 99,458 triangles")
    args = parser.parse_args()
    scene = workload(args.size, args.grid)
    start = time.perf_counter()
    first = renderer.render(scene)
    print(f"warm-up render (compilation or cache load, excluded below): {time.perf_counter() - start:.2f} s")
    print(f"{scene.triangle_count:,} triangles, {args.size}x{args.size}, {len(scene.lights)} point lights, "
          f"{first.counters['fragments']:,} fragments, {first.counters['pixels_covered']:,} pixels shaded")
    for shading in ("phong", "gouraud"):
        runs = [renderer.render(scene, shading=shading).timings for _ in range(args.repeats)]
        print(f"\nshading = {shading}: median (IQR) of {args.repeats} runs, one core")
        # a mode's first render may carry its compile time as "warmup": never a stage
        for stage in [k for k in runs[-1] if k != "warmup"]:
            values = sorted(r[stage] for r in runs if stage in r)
            q1, med, q3 = np.percentile(values, [25, 50, 75])
            print(f"  {stage:<11} {med * 1e3:8.2f} ms  ({q1 * 1e3:.2f} - {q3 * 1e3:.2f})")
        visibility = statistics.median(r["setup"] + r["geometry"] + r["visibility"] for r in runs)
        raster = statistics.median(r["visibility"] for r in runs)
        print(f"  visibility (setup + geometry + depth buffer): {visibility * 1e3:.2f} ms = "
              f"{scene.triangle_count / visibility / 1e6:.2f} M triangles/s")
        print(f"  depth buffer alone: {first.counters['fragments'] / raster / 1e6:.1f} M fragments/s")


if __name__ == "__main__":
    main()
