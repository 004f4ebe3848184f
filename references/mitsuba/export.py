"""The translated scene as a Mitsuba 3 XML file, so the reference can be reproduced with Mitsuba alone.

The file holds exactly what translate.py builds (the same built-in-or-plugin choices,
the same camera-relative coordinates): meshes as binary PLY files in a folder beside
it, the sensor with its box-filtered film and a stratified sampler, and the `direct`
integrator. Where the scene needs the Python plugins (`classic`, `classic_point`), the
file says so at the top: register them first (`references.mitsuba.plugins.register(mi)`
after `mi.set_variant(...)`), then `mi.load_file`.

What no Mitsuba plugin expresses is named in a comment and left out: ambient light
(ka * I_a), the classic transparency rule, lights that cast no shadow, the skipping of
culled back faces, a non-black background (composite it from the film's alpha), and the
sum over every light at once (Mitsuba's `direct` samples one light per sample: the same
average, with noise).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from . import plugins
from .translate import light_description, material_description

PLUGIN_TYPES = {plugins.BSDF_NAME, plugins.EMITTER_NAME}


def write_ply(path: Path, vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None) -> None:
    """A binary little-endian PLY of float32 positions (and normals) and int32 triangles."""
    count = len(vertices)
    properties = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else [])
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {count}"]
    header += [f"property float {p}" for p in properties]
    header += [f"element face {len(triangles)}", "property list uchar int vertex_indices", "end_header"]
    columns = [vertices] + ([normals] if normals is not None else [])
    vertex_data = np.ascontiguousarray(np.hstack(columns), dtype="<f4")
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = triangles
    with open(path, "wb") as out:
        out.write(("\n".join(header) + "\n").encode("ascii"))
        out.write(vertex_data.tobytes())
        out.write(faces.tobytes())


def _numbers(values) -> str:
    return ", ".join(f"{float(v):.9g}" for v in values)


def _property(name: str, value, indent: str) -> list[str]:
    """One property of a plugin dictionary as XML."""
    if isinstance(value, bool):
        return [f'{indent}<boolean name="{name}" value="{"true" if value else "false"}"/>']
    if isinstance(value, int):
        return [f'{indent}<integer name="{name}" value="{value}"/>']
    if isinstance(value, float):
        return [f'{indent}<float name="{name}" value="{value:.9g}"/>']
    if isinstance(value, str):
        return [f"{indent}<string name={quoteattr(name)} value={quoteattr(value)}/>"]
    if isinstance(value, dict) and value.get("type") == "rgb":
        return [f'{indent}<rgb name="{name}" value="{_numbers(value["value"])}"/>']
    if isinstance(value, dict):
        tag = {"material": "bsdf", "film": "film", "rfilter": "rfilter", "sampler": "sampler"}[name]
        return _plugin(tag, value, indent, name=None if tag != "bsdf" else None)
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return [f'{indent}<vector name="{name}" value="{_numbers(value)}"/>']
    if "Transform4f" in type(value).__name__:
        matrix = np.asarray(value.matrix, dtype=np.float64).reshape(4, 4)
        return [f'{indent}<transform name="{name}">', f'{indent}    <matrix value="{" ".join(f"{v:.9g}" for v in matrix.ravel())}"/>',
                f"{indent}</transform>"]
    # Mitsuba's scalar colour, point and vector types: three numbers a plugin reads by index
    return [f'{indent}<vector name="{name}" value="{_numbers([value[0], value[1], value[2]])}"/>']


def _plugin(tag: str, description: dict, indent: str, name: str | None = None, extra: list[str] = ()) -> list[str]:
    lines = [f'{indent}<{tag} type="{description["type"]}">']
    for key, value in description.items():
        if key != "type":
            lines += _property(key, value, indent + "    ")
    lines += [f"{indent}    {line}" for line in extra]
    lines.append(f"{indent}</{tag}>")
    return lines


def export_xml(scene, path: str | os.PathLike, effects=None, spp: int = 16, jitter: bool = True) -> Path:
    """Write `scene` as Mitsuba XML at `path` (and its meshes in `<stem>_meshes/`); returns the path.

    Written to temporary names first and renamed, so an interrupted export leaves no
    half-written file under the final names.
    """
    from .modes import _mitsuba
    from .translate import sensor_description
    from .variant import select_variant

    mi, dr = _mitsuba(select_variant())
    plugins.register(mi)
    effects = set(scene.effects().enabled) if effects is None else set(effects)
    effects.discard("antialiasing")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    mesh_dir = target.parent / f"{target.stem}_meshes"
    staging = Path(tempfile.mkdtemp(prefix=f".{target.stem}-", dir=target.parent))
    origin = np.asarray(scene.camera.eye, dtype=np.float64)
    body, used_plugins, boxes = [], set(), []
    for index, mesh in enumerate(scene.meshes):
        if not len(mesh.triangles):
            continue
        vertices = mesh.vertices - origin
        boxes.append((vertices.min(axis=0), vertices.max(axis=0)))
        write_ply(staging / f"mesh{index:05d}.ply", vertices, mesh.triangles, mesh.normals)
        material = scene.materials[mesh.material]
        bsdf = material_description(mi, material, mesh.normals is not None, effects, scene.render.specular)
        used_plugins |= {bsdf["type"]} & PLUGIN_TYPES
        shape = [f'<shape type="ply" id="mesh{index:05d}">',
                 f'    <string name="filename" value="{mesh_dir.name}/mesh{index:05d}.ply"/>']
        if mesh.normals is None:
            shape.append('    <boolean name="face_normals" value="true"/>')  # or Mitsuba smooths them
        shape += _plugin("bsdf", bsdf, "    ") + ["</shape>"]
        body += [f"<!-- mesh {index}: {_comment(mesh.name)}, material {_comment(mesh.material)} -->"] + shape
    for index, light in enumerate(scene.lights):
        emitter = light_description(mi, light, origin, effects, boxes)
        used_plugins |= {emitter["type"]} & PLUGIN_TYPES
        body += [f"<!-- light {index}: {light.type} -->"] + _plugin("emitter", emitter, "")
    sensor = sensor_description(mi, scene.camera, origin,
                                sampler={"type": "stratified", "sample_count": int(spp), "jitter": bool(jitter)})
    body += _plugin("sensor", sensor, "")
    body += _plugin("integrator", {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}, "")
    head = ['<?xml version="1.0" encoding="utf-8"?>',
            f"<!-- crossrender's Mitsuba translation of {_comment(scene.name)}; coordinates are relative to the "
            f"camera's eye {_numbers(origin)} (float32 keeps its precision there) -->"]
    if used_plugins:
        head.append(f"<!-- needs crossrender's Python plugins {', '.join(sorted(used_plugins))}: "
                    "mi.set_variant(...); references.mitsuba.plugins.register(mi); then mi.load_file -->")
    head += [f"<!-- not expressible in Mitsuba, left out: {_comment(item)} -->" for item in _left_out(scene, effects)]
    text = "\n".join(head + ['<scene version="3.0.0">'] + [f"    {line}" for line in body] + ["</scene>", ""])
    (staging / "scene.xml").write_text(text, encoding="utf-8")
    # the meshes go in first, the XML that names them last
    if mesh_dir.exists():
        for old in mesh_dir.glob("mesh*.ply"):
            old.unlink()
    mesh_dir.mkdir(exist_ok=True)
    for ply in staging.glob("*.ply"):
        os.replace(ply, mesh_dir / ply.name)
    os.replace(staging / "scene.xml", target)
    staging.rmdir()
    return target


def _left_out(scene, effects) -> list[str]:
    items = []
    if "ambient" in effects:
        items.append("ambient light ka * Ia")
    if "transparency" in effects:
        items.append("transparency (the classic rule I = (1 - kt) I_refl + kt I_trans)")
    if any(not light.casts_shadows for light in scene.lights) or "shadows" not in effects:
        items.append("lights without shadows (Mitsuba always tests visibility)")
    if any(m.closed for m in scene.meshes):
        items.append("back-face culling of closed meshes (Mitsuba hits their back faces)")
    if np.any(np.asarray(scene.render.background) > 0):
        items.append("the background colour: composite it from the film's alpha")
    return items


def _comment(text) -> str:
    return str(text).replace("--", "- -")
