"""The in-memory scene: what every renderer and reference reads.

A `Scene` is built by `scenes.load` / `scenes.loads` from the TOML format of
SCENE_FORMAT.md (version 1) after validation, so everything here is already checked:
finite numbers, ranges, indices, planar convex polygons. Geometry is float64 in world
space with the mesh transform applied; polygons are fan-triangulated and every
triangle remembers the polygon it came from (`Mesh.triangle_polygon`).

Conventions (DESIGN.md): surface id = (mesh index << 32) | triangle index; winding is
counter-clockwise seen from the front, Ng = (v1 - v0) x (v2 - v0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

RGB = np.ndarray  # shape (3,), float64


def cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors, in float64: np.cross's products and differences in its
    order, so the same bits, without its general axis handling, which dominated
    Camera.basis, run every frame (docs/decisions/code-history.md)."""
    a0, a1, a2 = np.asarray(a, dtype=np.float64).tolist()
    b0, b1, b2 = np.asarray(b, dtype=np.float64).tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


@dataclass(frozen=True)
class Camera:
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    projection: Literal["perspective", "orthographic"] = "perspective"
    fov_y: float = 45.0
    ortho_height: float | None = None
    width: int = 512
    height: int = 512
    near: float = 0.1
    far: float = 1000.0

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Right-handed view basis (u, v, w); the camera looks down -w (OpenGL)."""
        w = self.eye - self.target
        w = w / np.linalg.norm(w)
        u = cross(self.up, w)
        u = u / np.linalg.norm(u)
        v = cross(w, u)
        return u, v, w


@dataclass(frozen=True)
class RenderSettings:
    method: Literal["zbuffer", "scanline", "abuffer"] = "zbuffer"
    shading: Literal["flat", "faceted", "gouraud", "phong"] = "phong"
    specular: Literal["phong", "blinn"] = "blinn"
    samples: int | None = None  # None: 16 for abuffer, else 1
    shading_rate: Literal["fragment", "sample"] = "fragment"
    depth: Literal["float64", "float32", "fixed24", "reversed32"] = "float64"
    kernel: Literal["fast", "textbook"] = "fast"  # renderer.KERNELS: the same images either way
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fragment_memory: float | None = None  # A-buffer fragment storage limit, GiB; None: 4 GiB
    frame_memory: float | None = None  # one frame's limit, GiB; None: scenes/frame_memory.py's default

    @property
    def resolved_samples(self) -> int:
        if self.samples is not None:
            return self.samples
        return 16 if self.method == "abuffer" else 1


@dataclass(frozen=True)
class EffectSwitches:
    """The `[effects]` table: False removes an effect even where the scene calls for it."""

    shadows: bool = True
    transparency: bool = True
    specular: bool = True
    attenuation: bool = True
    antialiasing: bool = True


@dataclass(frozen=True)
class ShadowSettings:
    resolution: int = 1024
    bias: float | None = None  # None: chosen by the renderer
    slope_bias: float | None = None
    filter: int = 1
    rule: str = "triangles"  # how a lookup decides "in shadow" (renderer/shadow_lookup.py)
    normal_offset: float = 0.0  # texels the lookup point moves along its normal first


@dataclass(frozen=True)
class Material:
    name: str
    ka: np.ndarray
    kd: np.ndarray
    ks: np.ndarray
    shininess: float = 32.0
    fresnel: float | None = None
    kt: np.ndarray = field(default_factory=lambda: np.zeros(3))
    two_sided: bool = True

    @property
    def opaque(self) -> bool:
        return not (self.kt > 0.0).any()


@dataclass(frozen=True)
class Mesh:
    name: str
    material: str  # a key of Scene.materials
    material_index: int
    closed: bool
    vertices: np.ndarray  # (V, 3) float64, world space, transform applied
    triangles: np.ndarray  # (T, 3) int64 into vertices
    triangle_polygon: np.ndarray  # (T,) int64: the source polygon of each triangle
    normals: np.ndarray | None  # (V, 3) float64 unit vertex normals, or None: face normals
    source: str  # "inline", "file:<path>", "sphere", "box", "quad"


@dataclass(frozen=True)
class Flaps:
    """Warn's barn doors: slabs [lo, hi] in the light's frame (SCENE_FORMAT.md); None: open."""

    x: tuple[float, float] | None = None
    y: tuple[float, float] | None = None
    z: tuple[float, float] | None = None


@dataclass(frozen=True)
class Light:
    type: Literal["point", "directional", "spot"]
    intensity: np.ndarray  # RGB I_l
    position: np.ndarray | None = None  # point, spot
    direction: np.ndarray | None = None  # directional: travel direction; spot: axis (unit)
    attenuation: tuple[float, float, float] = (0.0, 0.0, 1.0)
    exponent: float = 1.0  # spot: p of cos(gamma)^p
    cutoff: float = 90.0  # spot: cone half-angle, degrees
    flaps: Flaps | None = None
    casts_shadows: bool = True
    shadow: ShadowSettings | None = None  # per-light override of Scene.shadows

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The spot's own frame (x', y', a) exactly as SCENE_FORMAT.md defines it."""
        a = self.direction / np.linalg.norm(self.direction)
        u = np.array([0.0, 1.0, 0.0])
        if abs(float(a @ u)) > 0.999:
            u = np.array([1.0, 0.0, 0.0])
        x = cross(u, a)
        x = x / np.linalg.norm(x)
        y = cross(a, x)
        return x, y, a


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    camera: Camera
    render: RenderSettings
    effect_switches: EffectSwitches
    ambient: np.ndarray  # RGB I_a
    shadows: ShadowSettings
    materials: dict[str, Material]  # in file order
    meshes: list[Mesh]
    lights: list[Light]
    tolerances: dict  # raw [tolerances] table: metric name -> number, or reference -> table
    path: str | None = None  # the file it came from, for messages and reports
    text: str | None = None  # the TOML text it was parsed from, for hashing/resume
    files: tuple[str, ...] = ()  # every file the loader read: the scene file, mesh files, XML includes

    @property
    def material_list(self) -> list[Material]:
        return list(self.materials.values())

    @property
    def triangle_count(self) -> int:
        return sum(len(m.triangles) for m in self.meshes)

    def effects(self):
        """The effects this scene calls for, minus `[effects]` (see scenes.effects)."""
        from .effects import analyse

        return analyse(self)
