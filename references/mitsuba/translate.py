"""The identical scene in Mitsuba 3: meshes, camera, materials and emitters.

Conventions (DESIGN.md, "The Mitsuba mapping"): everything float32 is camera-relative
(the eye subtracted in float64 first); one `mi.Mesh` per scene mesh in scene order,
vertex normals passed only where the scene has them; the camera a `perspective` sensor
with `fov_axis = "y"`, the scene's near and far clips and a look-at `to_world` without
scale (an `orthographic` one scaled by half the view's width in x and y: Mitsuba's spans
[-1, 1] in x and [-1/aspect, 1/aspect] in y, measured); the film `hdrfilm` with a
`box` filter (Mitsuba's default is Gaussian).

Emitters carry pi * I_l and BSDFs return (kd (N.L) + ...)/pi. Built-ins are used where
they are exact for the effects simulated, Python plugins (plugins.py) elsewhere:

- material: built-in `diffuse` (in `twosided` where the surface is two-sided) when it is
  pure Lambert for these effects on a mesh without vertex normals (the built-in tests
  V.N, the classic model does not); the `classic` plugin otherwise;
- light: built-in `directional` always; built-in `point` for the default attenuation
  (0, 0, 1) when no mesh comes nearer than 1 to it (Mitsuba's 1/d^2 has no clamp);
  the `classic_point` plugin otherwise, with Warn's spot factor for spot lights.

independence.py says which, term by term, from the objects Mitsuba loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from crossrender.scenes.errors import BadInput

from . import plugins


class MitsubaUnsupported(BadInput, NotImplementedError):
    """A scene feature the Mitsuba reference cannot render (yet), named in the message."""


@dataclass
class Translation:
    mi_scene: object
    meshes: list  # the mi.Mesh of each scene mesh, in scene order
    origin: np.ndarray  # the eye: every Mitsuba coordinate is relative to it
    material_plugins: list[str]  # per mesh: "diffuse" (built-in) or "classic" (plugin)
    light_plugins: list[str]  # per light: "point", "directional" or "classic_point"
    emitters: list  # per scene light: its Mitsuba emitter
    description: dict = field(default_factory=dict)  # what mi.load_dict was given
    # with prefer_builtins, where a built-in departs from the classic model: per mesh (and a
    # last False for a miss) whether its diffuse built-in departs at the shading horizon,
    # and the camera-relative positions of built-in point lights within 1 of a surface
    departures: dict | None = None

    @property
    def uses_plugins(self) -> bool:
        return any(p == plugins.BSDF_NAME for p in self.material_plugins) or any(
            p == plugins.EMITTER_NAME for p in self.light_plugins)



def _mesh(mi, dr, name, vertices, triangles, normals):
    mesh = mi.Mesh(name, vertex_count=len(vertices), face_count=len(triangles),
                   has_vertex_normals=normals is not None, has_vertex_texcoords=False)
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(vertices, dtype=np.float32)))
    params["faces"] = dr.ravel(mi.TensorXu(np.ascontiguousarray(triangles, dtype=np.uint32)))
    if normals is not None:
        params["vertex_normals"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(normals, dtype=np.float32)))
    params.update()
    return mesh


def _vector(v) -> list[float]:
    return [float(c) for c in np.broadcast_to(np.asarray(v, dtype=np.float64), 3)]


def builtin_diffuse(material, has_normals: bool, effects, prefer_builtins: bool = False) -> bool:
    """Whether the built-in `diffuse` renders this material: where it is pure Lambert for
    these effects, on a mesh without vertex normals (elsewhere the built-in's V.N test
    departs from the classic model), or anywhere pure Lambert with `prefer_builtins`."""
    ks = material.ks if "specular" in effects else np.zeros(3)
    return not np.any(np.asarray(ks) > 0.0) and (not has_normals or prefer_builtins)


def builtin_point(light, effects, nearest: float, prefer_builtins: bool = False) -> bool:
    """Whether the built-in `point` renders this light: a point light (not a spot) of the
    default attenuation whose 1/d^2 needs no clamp (no surface nearer than 1), or with
    `prefer_builtins` whatever the distance."""
    attenuation = tuple(light.attenuation) if "attenuation" in effects else (1.0, 0.0, 0.0)
    spot = light.type == "spot" and "spotlights" in effects
    return (light.type in ("point", "spot") and not spot and attenuation == (0.0, 0.0, 1.0)
            and (nearest >= 1.0 or prefer_builtins))


def material_description(mi, material, has_normals: bool, effects, specular_model: str,
                         prefer_builtins: bool = False) -> dict:
    """The BSDF of one material for these effects: built-in where exact, else the plugin."""
    kd = material.kd if "diffuse" in effects else np.zeros(3)
    ks = material.ks if "specular" in effects else np.zeros(3)
    if builtin_diffuse(material, has_normals, effects, prefer_builtins):
        lambert = {"type": "diffuse", "reflectance": {"type": "rgb", "value": _vector(kd)}}
        return {"type": "twosided", "material": lambert} if material.two_sided else lambert
    return {
        "type": plugins.BSDF_NAME, "kd": mi.ScalarColor3f(*_vector(kd)), "ks": mi.ScalarColor3f(*_vector(ks)),
        "shininess": float(material.shininess),
        "fresnel": -1.0 if material.fresnel is None else float(material.fresnel),
        "specular": specular_model, "two_sided": bool(material.two_sided),
    }


def _distance_to_box(point, lo, hi) -> float:
    return float(np.linalg.norm(np.maximum(np.maximum(lo - point, 0.0), point - hi)))


def nearest_surface(light, origin, boxes) -> float:
    """A lower bound of the distance from a point light to the nearest surface (to the
    meshes' camera-relative bounding boxes)."""
    position = np.asarray(light.position, dtype=np.float64) - origin
    return min((_distance_to_box(position, lo, hi) for lo, hi in boxes), default=np.inf)


def light_description(mi, light, origin, effects, boxes, prefer_builtins: bool = False) -> dict:
    value = mi.ScalarColor3f(*_vector(np.pi * np.asarray(light.intensity)))
    if light.type == "directional":
        return {"type": "directional", "direction": _vector(light.direction),
                "irradiance": {"type": "rgb", "value": _vector(np.pi * np.asarray(light.intensity))}}
    position = np.asarray(light.position, dtype=np.float64) - origin
    attenuates = "attenuation" in effects
    attenuation = tuple(light.attenuation) if attenuates else (1.0, 0.0, 0.0)  # f = 1
    spot = light.type == "spot" and "spotlights" in effects
    if builtin_point(light, effects, nearest_surface(light, origin, boxes), prefer_builtins):
        return {"type": "point", "position": _vector(position),
                "intensity": {"type": "rgb", "value": _vector(np.pi * np.asarray(light.intensity))}}
    description = {"type": plugins.EMITTER_NAME, "position": mi.ScalarPoint3f(*_vector(position)),
                   "intensity": value, "attenuation": mi.ScalarColor3f(*attenuation), "spot": spot}
    if spot:
        description.update(direction=mi.ScalarVector3f(*_vector(light.direction)),
                           exponent=float(light.exponent), cutoff=float(light.cutoff))
        for axis in "xyz":
            slab = getattr(light.flaps, axis) if light.flaps is not None else None
            if slab is not None:
                description[f"flap_{axis}"] = mi.ScalarColor3f(float(slab[0]), float(slab[1]), 0.0)
    return description


def sensor_description(mi, camera, origin, sampler=None) -> dict:
    target = np.asarray(camera.target, dtype=np.float64) - origin
    look_at = mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 0.0], target=_vector(target), up=_vector(camera.up))
    film = {"type": "hdrfilm", "width": int(camera.width), "height": int(camera.height),
            "rfilter": {"type": "box"}, "pixel_format": "rgba"}
    if camera.projection == "perspective":
        sensor = {"type": "perspective", "fov": float(camera.fov_y), "fov_axis": "y", "to_world": look_at}
    else:
        half_width = float(camera.ortho_height) * camera.aspect / 2.0
        sensor = {"type": "orthographic", "to_world": look_at @ mi.ScalarTransform4f().scale([half_width, half_width, 1.0])}
    sensor.update(near_clip=float(camera.near), far_clip=float(camera.far), film=film)
    if sampler is not None:
        sensor["sampler"] = sampler
    return sensor


def mesh_boxes(scene, origin) -> list:
    """Every non-empty mesh's camera-relative bounding box."""
    return [(m.vertices.min(axis=0) - origin, m.vertices.max(axis=0) - origin) for m in scene.meshes
            if len(m.triangles)]


def builtins_differ(scene, effects) -> bool:
    """Whether `prefer_builtins` would render any material or light by a built-in that
    the exact translation leaves to a plugin."""
    effects = set(effects)
    origin = np.asarray(scene.camera.eye, dtype=np.float64)
    boxes = mesh_boxes(scene, origin)
    for mesh in scene.meshes:
        material = scene.materials[mesh.material]
        if builtin_diffuse(material, mesh.normals is not None, effects, True) != builtin_diffuse(
                material, mesh.normals is not None, effects, False):
            return True
    return any(builtin_point(light, effects, nearest_surface(light, origin, boxes), True)
               != builtin_point(light, effects, nearest_surface(light, origin, boxes), False)
               for light in scene.lights)


def translate(scene, mi, dr, effects=None, sampler=None, analytic_spheres: dict | None = None,
              prefer_builtins: bool = False) -> Translation:
    """`scene` as a Mitsuba scene in the active variant, exact for `effects` (default: all it calls for).

    `analytic_spheres` ({mesh index: (centre, radius)}) replaces those meshes by
    Mitsuba's analytic `sphere` shape: the one deliberate departure from the identical
    scene, for measuring what tessellation costs in accuracy (a sweep says so).
    `prefer_builtins` renders with Mitsuba's built-ins wherever they are exact but for
    pixels that can be named (`Translation.departures`): the built-in `diffuse` on
    meshes with vertex normals (it departs where V is below the shading normal's horizon
    but above the geometric one, or the other way), the built-in `point` near surfaces
    (it departs within distance 1, where the classic attenuation clamps).
    """
    plugins.register(mi)
    effects = set(scene.effects().enabled) if effects is None else set(effects)
    camera = scene.camera
    origin = np.asarray(camera.eye, dtype=np.float64)
    meshes, material_plugins, boxes, horizon = [], [], [], []
    description = {"type": "scene"}
    for index, mesh in enumerate(scene.meshes):
        material = scene.materials[mesh.material]
        empty = not len(mesh.triangles)
        triangles = np.zeros((1, 3), dtype=np.int64) if empty else mesh.triangles
        vertices = np.zeros((3, 3)) if empty else mesh.vertices - origin
        analytic = (analytic_spheres or {}).get(index)
        has_normals = mesh.normals is not None or analytic is not None
        bsdf = material_description(mi, material, has_normals, effects, scene.render.specular, prefer_builtins)
        horizon.append(has_normals and not builtin_diffuse(material, has_normals, effects)
                       and builtin_diffuse(material, has_normals, effects, prefer_builtins))
        if analytic is not None:
            centre, radius = analytic
            m = mi.load_dict({"type": "sphere", "center": _vector(np.asarray(centre, dtype=np.float64) - origin),
                              "radius": float(radius), "bsdf": mi.load_dict(bsdf)})
        else:
            m = _mesh(mi, dr, f"mesh{index}", vertices, triangles, None if empty else mesh.normals)
            m.set_bsdf(mi.load_dict(bsdf))
        meshes.append(m)
        material_plugins.append(bsdf["material"]["type"] if bsdf["type"] == "twosided" else bsdf["type"])
        if not empty:
            boxes.append((vertices.min(axis=0), vertices.max(axis=0)))
        description[f"mesh{index:05d}"] = m
    light_plugins, near_lights = [], []
    for index, light in enumerate(scene.lights):
        emitter = light_description(mi, light, origin, effects, boxes, prefer_builtins)
        light_plugins.append(emitter["type"])
        description[f"light{index:05d}"] = emitter
        nearest = nearest_surface(light, origin, boxes) if light.type != "directional" else np.inf
        if emitter["type"] == "point" and nearest < 1.0:
            near_lights.append(np.asarray(light.position, dtype=np.float64) - origin)
    description["sensor"] = sensor_description(mi, camera, origin, sampler)
    mi_scene = mi.load_dict(description)
    # Mitsuba keeps emitters in the order of the dictionary keys, which are zero-padded
    emitters = list(mi_scene.emitters())
    departures = {"shading_horizon": np.array(horizon + [False], dtype=bool), "inside_unit_distance": near_lights}
    return Translation(mi_scene, meshes, origin, material_plugins, light_plugins, emitters, description,
                       departures if (any(horizon) or near_lights) else None)
