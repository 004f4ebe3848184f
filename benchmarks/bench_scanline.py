"""Scan-line method against the depth buffer: where coherence pays, and where it does not.

Run: `python benchmarks/bench_scanline.py [--repeats 9] [--size 1024]`.
Workloads: every bundled scene; a ~100k-triangle height field (many tiny triangles);
1000 large overlapping triangles at high depth complexity; and a sweep of triangle
count at a fixed covered area, which shows the crossover. Each workload is timed
interleaved (zbuffer, scanline, zbuffer, scanline, ...) so machine drift hits both
alike, after a warm-up render of each; the visibility stage alone is compared (set-up,
clipping and shading are shared). Medians; ratio > 1 means the scan-line method is
faster. Single-threaded. A measurement, never a test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_zbuffer import workload as terrain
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

from crossrender import renderer, scenes


def triangle_soup_scene(count: int, size: int, extent: float, seed: int = 7) -> Scene:
    """`count` random triangles, each about `extent` across, scattered in front of the camera."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.5, 1.5, (count, 3)) * np.array([1.0, 1.0, 1.0])
    offsets = rng.normal(size=(count, 3, 3)) * extent
    tris = centres[:, None, :] + offsets
    vertices = tris.reshape(-1, 3)
    triangles = np.arange(3 * count, dtype=np.int64).reshape(count, 3)
    mesh = Mesh(name="soup", material="m", material_index=0, closed=False, vertices=vertices, triangles=triangles,
                triangle_polygon=np.arange(count, dtype=np.int64), normals=None, source="generated")
    grey = np.full(3, 0.6)
    return Scene(
        name=f"{count} triangles of size {extent}", description="", render=RenderSettings(),
        camera=Camera(eye=np.array([0.0, 0.0, 6.0]), target=np.zeros(3), up=np.array([0.0, 1.0, 0.0]),
                      fov_y=45.0, width=size, height=size),
        effect_switches=EffectSwitches(shadows=False), ambient=np.full(3, 0.2), shadows=ShadowSettings(),
        materials={"m": Material(name="m", ka=grey, kd=grey, ks=np.zeros(3))}, meshes=[mesh],
        lights=[Light(type="directional", intensity=np.ones(3), direction=np.array([0.0, 0.0, -1.0]))],
        tolerances={},
    )


def interleaved(scene, repeats: int) -> tuple[float, float, dict]:
    renderer.render(scene, "zbuffer")
    renderer.render(scene, "scanline")
    z_times, s_times = [], []
    counters = {}
    for _ in range(repeats):
        z_times.append(renderer.render(scene, "zbuffer").timings["visibility"])
        frame = renderer.render(scene, "scanline")
        s_times.append(frame.timings["visibility"])
        counters = frame.counters
    return float(np.median(z_times)), float(np.median(s_times)), counters


def row(name, z, s, counters, covered_pixels=None):
    coherence = counters["pixels_without_depth"] / max(1, counters["pixels_covered"])
    print(f"{name:<42} {z * 1e3:9.2f} {s * 1e3:9.2f} {z / s:7.2f}   "
          f"{counters['raster_triangles']:>8,} {coherence:9.1%} {counters['depth_calculations']:>10,}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--size", type=int, default=1024)
    args = parser.parse_args()
    print("visibility stage, median ms; ratio = zbuffer / scanline (> 1: scan-line faster); one core")
    print(f"{'workload':<42} {'zbuffer':>9} {'scanline':>9} {'ratio':>7}   {'triangles':>8} {'no-depth':>9} {'depth calcs':>10}")
    for path in scenes.bundled_scenes():
        scene = scenes.load(path)
        row(scene.name, *interleaved(scene, args.repeats))
    row("height field, 99k triangles, 1024^2", *interleaved(terrain(args.size, 224), args.repeats))
    row("1000 large overlapping triangles, 1024^2", *interleaved(triangle_soup_scene(1000, args.size, 0.8), args.repeats))
    print("\ncrossover: the same overlapping area cut into more, smaller triangles")
    for count in (10, 100, 1000, 10000, 100000):
        extent = 0.8 * np.sqrt(1000 / count)
        row(f"{count} triangles of size {extent:.3f}", *interleaved(triangle_soup_scene(count, args.size, extent), args.repeats))


if __name__ == "__main__":
    main()
