"""A-buffer time against the depth buffer at each mask size.

Run: `python benchmarks/bench_abuffer.py [--repeats 5] [--size 1024]`.
Workloads, at 1024x1024: a ~100k-triangle height field with 30% of its triangles
transparent (kt = 0.5), and 1000 large overlapping triangles (opaque, high depth
complexity). Whole renders are timed (set-up, geometry, visibility, shading: the
A-buffer shades inside its resolve), interleaved with the depth buffer of the same
scene (zbuffer, abuffer, zbuffer, abuffer, ...) after a warm-up render of each; medians.
ratio = A-buffer time / depth-buffer time. Single-threaded. A measurement, never a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_scanline import triangle_soup_scene
from bench_zbuffer import workload as terrain
from crossrender.scenes.model import Mesh

from crossrender import renderer


def partly_transparent_terrain(size: int, fraction: float = 0.3, seed: int = 3):
    """The height field with `fraction` of its triangles moved into a transparent mesh."""
    scene = terrain(size, 224)
    mesh = scene.meshes[0]
    rng = np.random.default_rng(seed)
    glass = rng.uniform(size=len(mesh.triangles)) < fraction

    def part(name, material, index, keep):
        tris = mesh.triangles[keep]
        return Mesh(name=name, material=material, material_index=index, closed=False, vertices=mesh.vertices,
                    triangles=tris, triangle_polygon=np.arange(len(tris), dtype=np.int64), normals=mesh.normals,
                    source="generated")

    base = scene.materials["m"]
    materials = {"m": base, "glass": dataclasses.replace(base, name="glass", kt=np.full(3, 0.5))}
    return dataclasses.replace(
        scene, name="height field, 30% transparent", materials=materials,
        meshes=[part("opaque", "m", 0, ~glass), part("glass", "glass", 1, glass)],
    )


def interleaved(scene, samples: int, repeats: int):
    renderer.render(scene, "zbuffer")
    renderer.render(scene, "abuffer", samples=samples)
    z, a = [], []
    frame = None
    for _ in range(repeats):
        z.append(renderer.render(scene, "zbuffer").timings["total"])
        frame = renderer.render(scene, "abuffer", samples=samples)
        a.append(frame.timings["total"])
    return float(np.median(z)), float(np.median(a)), frame.counters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--size", type=int, default=1024)
    args = parser.parse_args()
    workloads = [
        partly_transparent_terrain(args.size),
        triangle_soup_scene(1000, args.size, 0.8),
    ]
    print("whole render, median ms; ratio = abuffer / zbuffer; one core")
    print(f"{'workload':<36} {'mask':>5} {'zbuffer':>9} {'abuffer':>9} {'ratio':>6} {'fragments':>11} {'longest':>8} {'MiB':>7}")
    for scene in workloads:
        for samples in (1, 4, 16, 32, 64):
            z, a, c = interleaved(scene, samples, args.repeats)
            print(f"{scene.name:<36} {samples:>5} {z * 1e3:9.1f} {a * 1e3:9.1f} {a / z:6.2f} "
                  f"{c['fragments_stored']:>11,} {c['longest_list']:>8} {c['bytes_used'] / 2**20:7.1f}")


if __name__ == "__main__":
    main()
