"""The identical scene in Mitsuba 3: meshes, camera, materials and emitters.

Conventions (DESIGN.md, "The Mitsuba mapping"): everything float32 is camera-relative
(the eye subtracted in float64 first); one `mi.Mesh` per scene mesh in scene order,
vertex normals passed only where the scene has them; the camera a `perspective` sensor
with `fov_axis = "y"`, the scene's near and far clips and a look-at `to_world` without
scale; the film `hdrfilm` with a `box` filter (Mitsuba's default is Gaussian); emitters
carry pi * I_l, BSDFs return (kd (N.L) + ...)/pi, so a built-in `diffuse` of reflectance
kd lit by a built-in `point` of intensity pi * I_l gives kd I_l (N.L) / d^2. Spot lights
become `point` emitters at the spot's position: the Warn factor is applied by the
estimator (estimator.py), as is the classic attenuation and its clamp.

Only the subset the estimator can render exactly is translated; the rest raises
`MitsubaUnsupported` naming what is missing (orthographic cameras, for now).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class MitsubaUnsupported(NotImplementedError):
    """A scene feature the Mitsuba reference cannot render (yet), named in the message."""


@dataclass
class Translation:
    mi_scene: object
    meshes: list  # the mi.Mesh of each scene mesh, in scene order
    origin: np.ndarray  # the eye: every Mitsuba coordinate is relative to it
    builtin_diffuse: list[bool]  # per mesh: diffuse term from Mitsuba's built-in `diffuse`
    emitters: list  # per scene light: its Mitsuba emitter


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


def translate(scene, mi, dr) -> Translation:
    camera = scene.camera
    if camera.projection != "perspective":
        raise MitsubaUnsupported("orthographic cameras are not translated to Mitsuba yet")
    origin = np.asarray(camera.eye, dtype=np.float64)
    meshes, builtin = [], []
    description = {"type": "scene"}
    for index, mesh in enumerate(scene.meshes):
        material = scene.materials[mesh.material]
        triangles = mesh.triangles if len(mesh.triangles) else np.zeros((1, 3), dtype=np.int64)
        vertices = mesh.vertices - origin if len(mesh.triangles) else np.zeros((3, 3))
        m = _mesh(mi, dr, f"mesh{index}", vertices, triangles, mesh.normals if len(mesh.triangles) else None)
        # the built-in diffuse tests V.N (the classic model does not): exact only on
        # meshes without vertex normals, where the shading normal is the face's own
        lambert = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [float(v) for v in material.kd]}}
        bsdf = {"type": "twosided", "material": lambert} if material.two_sided else lambert
        m.set_bsdf(mi.load_dict(bsdf))
        meshes.append(m)
        builtin.append(mesh.normals is None)
        description[f"mesh{index:05d}"] = m
    emitters = []
    for index, light in enumerate(scene.lights):
        value = [float(np.pi * v) for v in light.intensity]
        if light.type == "directional":
            emitter = {"type": "directional", "direction": [float(v) for v in light.direction],
                       "irradiance": {"type": "rgb", "value": value}}
        else:
            emitter = {"type": "point", "position": [float(v) for v in np.asarray(light.position) - origin],
                       "intensity": {"type": "rgb", "value": value}}
        description[f"light{index:05d}"] = emitter
    target = np.asarray(camera.target, dtype=np.float64) - origin
    description["sensor"] = {
        "type": "perspective", "fov": float(camera.fov_y), "fov_axis": "y",
        "near_clip": float(camera.near), "far_clip": float(camera.far),
        "to_world": mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, 0.0], target=[float(v) for v in target],
                                                   up=[float(v) for v in camera.up]),
        "film": {"type": "hdrfilm", "width": int(camera.width), "height": int(camera.height),
                 "rfilter": {"type": "box"}, "pixel_format": "rgba"},
    }
    mi_scene = mi.load_dict(description)
    # Mitsuba keeps emitters in the order of the dictionary keys, which are zero-padded
    emitters = list(mi_scene.emitters())
    return Translation(mi_scene, meshes, origin, builtin, emitters)
