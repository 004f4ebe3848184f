"""The generated workloads the benchmark suite times (and the bundled ones it borrows)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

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

from crossrender import scenes

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mitsuba-data" / "common" / "meshes"
FOUR_LIGHTS = [((4.0, 3.0, 3.0), (2.0, 2.5, 2.0)), ((3.0, 4.0, 3.0), (-2.0, 2.0, 2.0)),
               ((3.0, 3.0, 4.0), (0.0, 3.0, -2.0)), ((2.0, 2.0, 2.0), (0.0, 1.5, 0.0))]


def _scene(name, description, camera, meshes, lights, materials=None, render=None, shadows=False):
    material = Material(name="m", ka=np.full(3, 1.0), kd=np.array([0.7, 0.6, 0.5]), ks=np.full(3, 0.3),
                        shininess=32.0)
    return Scene(name=name, description=description, camera=camera, render=render or RenderSettings(),
                 effect_switches=EffectSwitches(shadows=shadows), ambient=np.full(3, 0.05), shadows=ShadowSettings(),
                 materials=materials or {"m": material}, meshes=meshes, lights=lights, tolerances={})


def _lights(n: int) -> list[Light]:
    out = []
    for k in range(n):
        colour, position = FOUR_LIGHTS[k % 4]
        angle = 2 * np.pi * k / max(n, 1)
        position = np.array(position) + np.array([0.3 * np.cos(angle), 0.2 * (k // 4), 0.3 * np.sin(angle)])
        out.append(Light(type="point", intensity=np.array(colour) / max(1, n / 4), position=position,
                         attenuation=(1.0, 0.0, 0.05)))
    return out


def terrain(size: int, grid: int) -> Scene:
    """An n x n height field, 2 (n-1)^2 triangles, filling a size x size frame, 4 point lights."""
    from .bench_zbuffer import wavy_grid

    camera = Camera(eye=np.array([0.0, 2.2, 3.2]), target=np.array([0.0, -0.2, 0.0]), up=np.array([0.0, 1.0, 0.0]),
                    fov_y=50.0, width=size, height=size)
    mesh = wavy_grid(grid)
    return _scene(f"terrain-{mesh.triangles.shape[0]}", "height field, 4 point lights", camera, [mesh], _lights(4))


def lit(scene: Scene, lights: int) -> Scene:
    return dataclasses.replace(scene, lights=_lights(lights), name=f"{scene.name}-{lights}-lights")


def overlapping_triangles(count: int, size: int, seed: int = 3) -> Scene:
    """`count` large triangles stacked in depth over the frame: depth complexity ~ 0.08 count."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, (count, 2))
    z = -np.linspace(2.0, 6.0, count)
    rng.shuffle(z)
    corners = []
    for (x, y), depth in zip(centres, z):
        angle = rng.uniform(0, 2 * np.pi)
        for k in range(3):
            a = angle + 2 * np.pi * k / 3
            corners.append([x + 1.2 * np.cos(a), y + 1.2 * np.sin(a), depth])
    vertices = np.array(corners)
    triangles = np.arange(3 * count, dtype=np.int64).reshape(count, 3)
    # counter-clockwise toward +z (the camera)
    mesh = Mesh(name="overlapping", material="m", material_index=0, closed=False, vertices=vertices,
                triangles=triangles, triangle_polygon=np.arange(count, dtype=np.int64), normals=None,
                source="generated")
    camera = Camera(eye=np.array([0.0, 0.0, 1.0]), target=np.array([0.0, 0.0, -1.0]), up=np.array([0.0, 1.0, 0.0]),
                    fov_y=60.0, width=size, height=size)
    return _scene(f"overlapping-{count}", f"{count} large overlapping triangles", camera, [mesh], _lights(4))


def layered_panes(layers: int, size: int) -> Scene:
    """`layers` transparent panes (kt = 0.5) in front of an opaque one."""
    meshes, materials = [], {}
    materials["pane"] = Material(name="pane", ka=np.full(3, 0.5), kd=np.array([0.3, 0.5, 0.7]), ks=np.zeros(3),
                                 shininess=1.0, kt=np.full(3, 0.5), two_sided=True)
    materials["back"] = Material(name="back", ka=np.full(3, 0.5), kd=np.array([0.7, 0.5, 0.3]), ks=np.zeros(3),
                                 shininess=1.0)
    for k in range(layers + 1):
        z = -2.0 - 0.05 * k
        vertices = np.array([[-2.0, -2.0, z], [2.0, -2.0, z], [2.0, 2.0, z], [-2.0, 2.0, z]])
        name = "back" if k == layers else "pane"
        meshes.append(Mesh(name=f"pane-{k}", material=name, material_index=0 if name == "pane" else 1, closed=False,
                           vertices=vertices, triangles=np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64),
                           triangle_polygon=np.array([0, 0], dtype=np.int64), normals=None, source="generated"))
    camera = Camera(eye=np.array([0.0, 0.0, 1.0]), target=np.array([0.0, 0.0, -1.0]), up=np.array([0.0, 1.0, 0.0]),
                    fov_y=60.0, width=size, height=size)
    return _scene(f"panes-{layers}", f"{layers} transparent layers", camera, meshes, _lights(2), materials=materials)


def bundled(name: str, size: int | None = None) -> Scene:
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    if size:
        scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=size, height=size))
    return scene


def bunny(size: int) -> Scene | None:
    path = DATA / "bunny.ply"
    if not path.exists():
        return None
    text = (f'name = "bunny"\ndescription = "the Stanford bunny from ../shared/data"\n[camera]\n'
            f"eye = [0.0, 0.12, 0.3]\ntarget = [-0.02, 0.1, 0.0]\nfov_y = 40.0\nwidth = {size}\nheight = {size}\n"
            f'near = 0.01\n[[materials]]\nname = "m"\nkd = [0.7, 0.6, 0.5]\nks = [0.3, 0.3, 0.3]\n'
            f'[[meshes]]\nname = "bunny"\nmaterial = "m"\nfile = "{path}"\n'
            + "".join(f'[[lights]]\ntype = "point"\nposition = [{0.3 * (k - 1.5)}, 0.4, 0.4]\nintensity = 0.1\n'
                      f"casts_shadows = false\n" for k in range(4)))
    return scenes.loads(text, base_dir=path.parent)


def WORKLOADS(quick: bool) -> dict:
    size = 256 if quick else 1024
    visibility = [("terrain ~100k", terrain(size, 224 if not quick else 112)),
                  ("overlapping 1000", overlapping_triangles(1000 if not quick else 200, size)),
                  ("cornell-box", bundled("cornell-box", size))]
    if not quick:
        visibility.insert(1, ("terrain ~1M", terrain(size, 708)))
    b = bunny(size)
    if b is not None:
        visibility.append(("bunny", b))
    shadowed = dataclasses.replace(terrain(size // 2, 112), effect_switches=EffectSwitches(shadows=True))
    return {
        "visibility": visibility,
        "illumination": [("terrain 4 lights", terrain(size // 2 if quick else size, 112 if quick else 224))],
        "shadows": [("terrain 4 lights, shadows", shadowed)],
        "antialiasing": [("abuffer-panes", bundled("abuffer-panes", 96 if quick else 320))],
    }
