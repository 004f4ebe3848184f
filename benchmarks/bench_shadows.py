"""Shadow-map accuracy against cost: misclassified shadow pixels vs map resolution, for
each lookup rule (renderer/shadow_lookup.py).

Run: `python benchmarks/bench_shadows.py [--repeats 3] [--rules triangles,midpoint]`.
A sphere of radius 1 at height 2 over a plane under a directional light, seen from
above (orthographic, 256x256); the analytic shadow is the set of floor points whose ray
to the light meets the sphere. For each map resolution: the fraction of floor pixels
whose lit/shadowed classification disagrees with the analytic answer (all of them, no
boundary band excluded), and the median render time, after a warm-up, the rules of one
resolution timed in turn. One core.
"""

from __future__ import annotations

import argparse

import numpy as np
from crossrender.renderer.camera import pixel_rays, view_of

from crossrender import renderer, scenes

SCENE = """
name = "shadow-resolution"
[camera]
eye = [0.0, 10.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
projection = "orthographic"
ortho_height = 6.0
width = 256
height = 256
[ambient]
intensity = 0.1
[[materials]]
name = "m"
ka = 1.0
kd = 0.8
[[meshes]]
name = "ball"
material = "m"
closed = true
sphere = {{ center = [0.0, 2.0, 0.0], radius = 1.0, subdivisions = 6 }}
[[meshes]]
name = "floor"
material = "m"
quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [8.0, 8.0] }}
[[lights]]
type = "directional"
direction = [0.3, -1.0, 0.2]
intensity = 1.0
shadow = {{ resolution = {resolution}, rule = "{rule}" }}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rules", default="triangles,midpoint,depth,receiver_plane")
    args = parser.parse_args()
    direction = np.array([0.3, -1.0, 0.2])
    to_light = -direction / np.linalg.norm(direction)
    print(f"{'rule':>15} {'resolution':>10} {'misclassified':>14} {'render ms':>10} {'shadows ms':>11}")
    for resolution, rule in ((r, rule) for r in (64, 128, 256, 512, 1024, 2048, 4096)
                             for rule in args.rules.split(",")):
        scene = scenes.loads(SCENE.format(resolution=resolution, rule=rule))
        renderer.render(scene)
        frames = [renderer.render(scene) for _ in range(args.repeats)]
        frame = frames[-1]
        view = view_of(scene.camera)
        origins, directions = pixel_rays(view)
        o = origins + view.eye
        p = o + (-o[..., 1] / directions[..., 1])[..., None] * directions
        c = np.array([0.0, 2.0, 0.0])
        along = (c - p) @ to_light
        closest = np.linalg.norm((c - p) - along[..., None] * to_light, axis=-1)
        analytic = (closest < 1.0) & (along > 0)
        lit = 0.1 + 0.8 * to_light[1]
        shadowed = frame.radiance[..., 0] < 0.5 * (0.1 + lit)
        floor = (frame.ids >> 32) == 1
        wrong = (shadowed != analytic) & floor
        total = np.median([f.timings["total"] for f in frames])
        maps = np.median([f.timings.get("shadows", 0.0) for f in frames])
        print(f"{rule:>15} {resolution:>10} {wrong.sum() / floor.sum():>14.4%} {total * 1e3:>10.1f} {maps * 1e3:>11.1f}")


if __name__ == "__main__":
    main()
