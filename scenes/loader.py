"""Loading a scene file: TOML text -> validated schema -> `scenes.model.Scene`.

Source: SCENE_FORMAT.md (version 1) and DESIGN.md ("Bad input gets a SceneError naming
the file, the field path and what is wrong"). Three stages, each of which reports the
first problem it finds as one SceneError:

1. TOML syntax (tomllib);
2. the schema (`scenes.schema`): keys, types, finite numbers, per-field ranges, then
   the rules across fields (`schema.problems`);
3. geometry (`scenes.geometry`, `scenes.meshfile`): face indices, planar convex
   polygons, normals, mesh files, transforms.

Field paths are the user's: `meshes[2].transform.scale`, `lights[0].position`, never
pydantic's internal segments (discriminator tags, validator names).
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
import typing
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from . import geometry, meshfile, mitsuba_xml, schema
from .errors import SceneError
from .model import (
    Camera,
    EffectSwitches,
    Flaps,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)


def load(path: str | os.PathLike) -> Scene:
    """Load and validate a scene file; mesh files are relative to its folder.

    A `.xml` file is a Mitsuba 3 scene, imported by `scenes.mitsuba_xml`.
    """
    name = os.fspath(path)
    if Path(name).suffix.lower() == ".xml":
        return mitsuba_xml.load_mitsuba_xml(name)
    try:
        text = Path(name).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(name, None, "no such scene file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError(name, None, f"cannot read the scene file: {err}") from None
    return loads(text, base_dir=Path(name).parent, path=name)


def loads(text: str, base_dir: str | os.PathLike | None = None, path: str | os.PathLike | None = None,
          overrides: dict[str, Any] | None = None) -> Scene:
    """Load and validate a scene from TOML text.

    `base_dir` is where relative mesh files are looked up (default: the folder of
    `path`, else the current directory); `path` only names the scene in messages and
    becomes `Scene.path`. `overrides` maps dotted setting names to values, applied to
    the parsed file before validation (`set_dotted`): a sweep's settings.
    """
    file = os.fspath(path) if path is not None else None
    if base_dir is None:
        base_dir = Path(file).parent if file is not None else Path.cwd()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(file, None, f"invalid TOML: {err}") from None
    for key, value in (overrides or {}).items():
        set_dotted(data, key, value, file)
    if overrides:
        # the text a Result hashes must say what was rendered
        text = text + "".join(f"\n# override {k} = {v!r}" for k, v in overrides.items())
    try:
        spec = schema.SceneSpec.model_validate(data)
    except ValidationError as err:
        field, problem = describe_error(err.errors()[0])
        raise SceneError(file, field, problem) from None
    try:
        for field, problem in schema.problems(spec):
            raise SceneError(file, field, problem)
        return _build(spec, Path(base_dir), file, text)
    except SceneError as err:
        # geometry and meshfile know the field but not the file
        raise SceneError(file, err.field or None, err.problem) from None


def set_dotted(data: dict, key: str, value: Any, file: str | None = None) -> None:
    """Set a dotted setting name in parsed scene data: `render.samples`,
    `shadows.resolution`, `camera.near`, and inside an array of tables by the element's
    name or index: `meshes.ball.sphere.subdivisions`, `materials.red.kd`, `lights.0.intensity`.
    A name may itself hold dots (`meshes.sphere-kd-0.50.sphere.subdivisions`): the
    longest run of segments that names an element wins. Missing tables on the way are
    created; an unknown array element is a SceneError."""
    parts = key.split(".")
    if not all(parts):
        raise SceneError(file, key, "empty segment in a dotted setting name")
    node: Any = data
    k = 0
    while k < len(parts) - 1:
        part = parts[k]
        if isinstance(node, list):
            node, used = _element(node, parts[k:-1], ".".join(parts[:k]), file)
            k += used
            continue
        if not isinstance(node, dict):
            raise SceneError(file, ".".join(parts[: k + 1]), "is not a table")
        node = node.setdefault(part, {})
        k += 1
    if isinstance(node, list):
        raise SceneError(file, key, "names an array element, not a setting")
    if not isinstance(node, dict):
        raise SceneError(file, key, "its parent is not a table")
    node[parts[-1]] = value


def _element(items: list, parts: list[str], where: str, file: str | None):
    """The array element the leading segments name, and how many segments that took."""
    for count in range(len(parts), 0, -1):
        name = ".".join(parts[:count])
        for item in items:
            if isinstance(item, dict) and item.get("name") == name:
                return item, count
    if parts[0].isdigit() and int(parts[0]) < len(items):
        return items[int(parts[0])], 1
    names = ", ".join(str(i.get("name")) for i in items if isinstance(i, dict))
    raise SceneError(file, f"{where}.{parts[0]}", f"no element of that name or index (names: {names})")


# -- pydantic errors -> (path, message) ---------------------------------------------

_INTERNAL_SEGMENT = re.compile(r"^[\w-]+\[.*\]$")  # function-after[...], list[...]
_LIGHT_MODELS = typing.get_args(typing.get_args(schema.LightSpec)[0])  # point, directional, spot
_KINDS = {
    "float_type": "a number",
    "int_type": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "list_type": "an array",
    "tuple_type": "an array",
    "model_type": "a table",
    "dict_type": "a table",
}


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The schema models an annotation can hold (through list[], Optional, Annotated, Union)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        for model in _models_in(arg):
            if model not in found:
                found.append(model)
    return found


def _user_path(loc: tuple) -> tuple[list, type[BaseModel] | None]:
    """The user's path of a pydantic loc, and the model holding its last key."""
    path: list = []
    current: list[type[BaseModel]] = [schema.SceneSpec]
    holder: type[BaseModel] | None = None
    for k, segment in enumerate(loc):
        last = k == len(loc) - 1
        if isinstance(segment, int):
            path.append(segment)
            continue
        if len(current) > 1:
            # A discriminated union: this segment is the tag naming the member.
            chosen = [m for m in current if segment in typing.get_args(m.model_fields["type"].annotation)]
            current = chosen[:1] or current
            continue
        model = current[0] if current else None
        if model is not None and segment in model.model_fields:
            holder = model
            path.append(segment)
            current = _models_in(model.model_fields[segment].annotation)
        elif model is not None and last:
            holder = model  # an unknown key of this model
            path.append(segment)
        elif _INTERNAL_SEGMENT.match(segment) and not last:
            continue
        else:
            path.append(segment)
            current = []
    return path, holder


def format_path(path: list) -> str:
    out = ""
    for segment in path:
        out += f"[{segment}]" if isinstance(segment, int) else (f".{segment}" if out else str(segment))
    return out


_TABLES = {"camera": schema.CameraSpec, "render": schema.RenderSpec, "effects": schema.EffectsSpec,
           "ambient": schema.AmbientSpec, "shadows": schema.ShadowsSpec}
_ARRAYS = {"materials": schema.MaterialSpec, "meshes": schema.MeshSpec}


def _where_valid(key: str, holder) -> str | None:
    """Where a key unknown in its table would be valid: a TOML key after a [table]
    header belongs to that table, so a top-level key written below one lands there."""
    if holder is schema.SceneSpec:
        return None
    if key in schema.SceneSpec.model_fields:
        return ("at the top level: in TOML every key after a [table] header belongs to that table, so write "
                "it before the first header") if key not in _ARRAYS and key != "lights" else \
            f"at the top level, as [[{key}]] tables"
    tables = [name for name, model in _TABLES.items() if model is not holder and key in model.model_fields]
    return f"in [{tables[0]}]" if tables else None


def describe_error(error: dict) -> tuple[str, str]:
    """One pydantic error as (user's field path, short message)."""
    path, holder = _user_path(tuple(error["loc"]))
    kind, ctx, value = error["type"], error.get("ctx") or {}, error.get("input")
    field = format_path(path)
    if kind == "missing":
        return field, "required"
    if kind == "extra_forbidden":
        key = str(path[-1]) if path else "?"
        allowed = list(holder.model_fields) if holder is not None else []
        if holder in _LIGHT_MODELS:
            light = typing.get_args(holder.model_fields["type"].annotation)[0]
            return field, f"unknown key for a {light} light (its keys: {', '.join(allowed)})"
        elsewhere = _where_valid(key, holder)
        if elsewhere:
            return field, f"unknown key here; {key!r} belongs {elsewhere}"
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return field, f"unknown key{hint}"
    if kind in _KINDS:
        return field, f"expected {_KINDS[kind]}, got {schema.toml_kind(value)}"
    if kind == "finite_number":
        return field, f"must be a finite number, got {value}"
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
    if kind in bounds:
        limit = next(iter(ctx.values()))
        if isinstance(limit, float) and limit.is_integer():
            limit = int(limit)  # "must be > 0", not "> 0.0"
        return field, f"must be {bounds[kind]} {limit}, got {value!r}"
    if kind in ("too_short", "too_long"):
        count = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        return field, f"expected {count} items, got {ctx.get('actual_length', len(value))}"
    if kind == "literal_error":
        return field, f"must be one of {ctx.get('expected')}, got {schema.toml_kind(value)}"
    if kind == "union_tag_invalid":
        return format_path(path + ["type"]), f"must be one of {ctx.get('expected_tags')}, got {ctx.get('tag')!r}"
    if kind == "union_tag_not_found":
        return format_path(path + ["type"]), "required: " + ", ".join(repr(t) for t in schema.LIGHT_TYPES)
    return field, error["msg"]


# -- schema -> model ----------------------------------------------------------------


def _array(values) -> np.ndarray:
    return np.array(values, dtype=np.float64)


def _shadow_settings(spec, base: ShadowSettings | None = None) -> ShadowSettings:
    base = base or ShadowSettings()
    given = {k: getattr(spec, k) for k in ("resolution", "bias", "slope_bias", "filter", "rule", "normal_offset") if getattr(spec, k) is not None}
    return ShadowSettings(**{**base.__dict__, **given})


def _build(spec: schema.SceneSpec, base_dir: Path, file: str | None, text: str) -> Scene:
    c = spec.camera
    camera = Camera(
        eye=_array(c.eye),
        target=_array(c.target),
        up=_array(c.up),
        projection=c.projection,
        fov_y=float(c.fov_y),
        ortho_height=None if c.ortho_height is None else float(c.ortho_height),
        width=c.width,
        height=c.height,
        near=float(c.near),
        far=float(c.far),
    )
    r = spec.render
    render = RenderSettings(
        method=r.method,
        shading=r.shading,
        specular=r.specular,
        samples=r.samples,
        shading_rate=r.shading_rate,
        depth=r.depth,
        kernel=r.kernel,
        background=_array(r.background),
        fragment_memory=None if r.fragment_memory is None else float(r.fragment_memory),
        frame_memory=None if r.frame_memory is None else float(r.frame_memory),
    )
    shadows = _shadow_settings(spec.shadows)
    materials = {
        m.name: Material(
            name=m.name,
            ka=_array(m.ka),
            kd=_array(m.kd),
            ks=_array(m.ks),
            shininess=float(m.shininess),
            fresnel=None if m.fresnel is None else float(m.fresnel),
            kt=_array(m.kt),
            two_sided=m.two_sided,
        )
        for m in spec.materials
    }
    material_index = {name: k for k, name in enumerate(materials)}
    meshes = [_build_mesh(m, f"meshes[{i}]", base_dir, material_index) for i, m in enumerate(spec.meshes)]
    lights = [_build_light(light, shadows) for light in spec.lights]
    return Scene(
        name=spec.name,
        description=spec.description,
        camera=camera,
        render=render,
        effect_switches=EffectSwitches(**spec.effects.model_dump()),
        ambient=_array(spec.ambient.intensity),
        shadows=shadows,
        materials=materials,
        meshes=meshes,
        lights=lights,
        tolerances=dict(spec.tolerances),
        path=file,
        text=text,
        files=tuple(([os.fspath(file)] if file is not None else [])
                    + [os.fspath(meshfile.resolve(m.file, base_dir)) for m in spec.meshes if m.file is not None]),
    )


def _build_mesh(m: schema.MeshSpec, where: str, base_dir: Path, material_index: dict) -> Mesh:
    (source,) = m.sources()  # schema.problems() has made sure there is exactly one
    if source == "vertices":
        data = geometry.polygon_mesh(m.vertices, m.faces, m.normals, where=where)
        label = "inline"
    elif source == "file":
        data = meshfile.load_mesh_file(m.file, base_dir, where=f"{where}.file")
        label = f"file:{m.file}"
    elif source == "sphere":
        s = m.sphere
        data = geometry.icosphere(s.center, s.radius, s.subdivisions, where=f"{where}.sphere")
        label = "sphere"
    elif source == "box":
        data = geometry.box(m.box.min, m.box.max, where=f"{where}.box")
        label = "box"
    else:
        q = m.quad
        data = geometry.quad(q.center, q.normal, q.size, where=f"{where}.quad")
        label = "quad"
    if m.transform is not None:
        t = m.transform
        matrix = geometry.transform_matrix(t.scale, t.rotate, t.translate, where=f"{where}.transform")
        data = geometry.apply_transform(data, matrix, where=f"{where}.transform")
    closed = bool(m.closed)  # SCENE_FORMAT.md: default false for every source
    return Mesh(
        name=m.name,
        material=m.material,
        material_index=material_index[m.material],
        closed=closed,
        vertices=np.ascontiguousarray(data.vertices, dtype=np.float64),
        triangles=np.ascontiguousarray(data.triangles, dtype=np.int64),
        triangle_polygon=np.ascontiguousarray(data.triangle_polygon, dtype=np.int64),
        normals=None if data.normals is None else np.ascontiguousarray(data.normals, dtype=np.float64),
        source=label,
    )


def _build_light(spec, scene_shadows: ShadowSettings) -> Light:
    common: dict[str, Any] = dict(
        type=spec.type,
        intensity=_array(spec.intensity),
        casts_shadows=spec.casts_shadows,
        shadow=None if spec.shadow is None else _shadow_settings(spec.shadow, scene_shadows),
    )
    if spec.type in ("point", "spot"):
        common["position"] = _array(spec.position)
        common["attenuation"] = tuple(float(a) for a in spec.attenuation)
    if spec.type in ("directional", "spot"):
        d = _array(spec.direction)
        common["direction"] = d / np.linalg.norm(d)
    if spec.type == "spot":
        common["exponent"] = float(spec.exponent)
        common["cutoff"] = float(spec.cutoff)
        if spec.flaps is not None:
            common["flaps"] = Flaps(
                **{k: None if v is None else (float(v[0]), float(v[1])) for k, v in spec.flaps.model_dump().items()}
            )
    return Light(**common)
