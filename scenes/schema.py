"""The scene file's schema: pydantic models mirroring SCENE_FORMAT.md (version 1).

Every key, default and range of SCENE_FORMAT.md is here, and nothing else: unknown
keys (usually typos) are errors, as are wrong types (a string or a bool where a number
is expected; an integer is accepted as a number) and NaN/Inf. Field-local rules live
on the fields; rules that relate several fields (far > near, names unique, material
references, one geometry source per mesh, ...) are in `problems()`, which names the
exact field of each.

The models only check; `scenes.loader` turns them into the `scenes.model` dataclasses.
Where SCENE_FORMAT.md gives no default (the `sphere`, `box` and `quad` keys), the key
is required. `closed` defaults to false for every source, as SCENE_FORMAT.md says:
culling is something a scene asks for, never a guess.
"""

from __future__ import annotations

import difflib
import math
from datetime import date, datetime, time
from typing import Annotated, Any, Iterator, Literal, Union

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from .frame_memory import MAX_MEMORY_GIB
from .tolerances import GEOMETRY, METRIC_NAMES, TOLERANCE_REFERENCES

FORMAT_VERSION = 1
SAMPLE_COUNTS = (1, 4, 16, 32, 64)
LIGHT_TYPES = ("point", "directional", "spot")


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def toml_kind(value: Any) -> str:
    """How a TOML value reads in a message: `the string 'abc'`, `true`, `an array of 2`."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"the string {value!r}"
    if is_number(value):
        return repr(value)
    if isinstance(value, list):
        odd = [v for v in value if not is_number(v)]
        return f"an array of {len(value)}" + (f" holding {toml_kind(odd[0])}" if odd else "")
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (datetime, date, time)):
        return "a date/time"
    return type(value).__name__


def _fail(kind: str, message: str, **context: Any):
    return PydanticCustomError(kind, message, context)


# -- field types --------------------------------------------------------------------


def _nonzero(v: list[float]) -> list[float]:
    norm = float(np.linalg.norm(v))
    if not (norm > 0.0 and np.all(np.isfinite(np.asarray(v) / norm))):
        raise _fail("nonzero", "must be a non-zero vector")
    return v


def _lo_below_hi(v: list[float]) -> list[float]:
    if not v[0] < v[1]:
        raise _fail("range", "must be [lo, hi] with lo < hi, got [{lo}, {hi}]", lo=v[0], hi=v[1])
    return v


def _colour(low: float, high: float | None):
    """A colour: an RGB array of 3 numbers, or one number meaning grey."""
    span = f"in [{low:g}, {high:g}]" if high is not None else f">= {low:g}"

    def validate(value: Any) -> tuple[float, float, float]:
        if is_number(value):
            rgb, grey = (float(value),) * 3, True
        elif isinstance(value, list) and len(value) == 3 and all(is_number(c) for c in value):
            rgb, grey = tuple(float(c) for c in value), False
        else:
            raise _fail(
                "colour_type",
                "expected a colour: one number (grey) or an array of 3 numbers, got {got}",
                got=toml_kind(value),
            )
        for channel, c in zip("RGB", rgb):
            which = "" if grey else f"component {channel} "
            if not math.isfinite(c):
                raise _fail("colour_finite", "{which}must be a finite number, got {c}", which=which, c=c)
            if c < low or (high is not None and c > high):
                raise _fail("colour_range", "{which}must be {span}, got {c}", which=which, span=span, c=c)
        return rgb  # type: ignore[return-value]

    return PlainValidator(validate)


def _scale(value: Any) -> tuple[float, float, float]:
    if is_number(value):
        s = (float(value),) * 3
    elif isinstance(value, list) and len(value) == 3 and all(is_number(c) for c in value):
        s = tuple(float(c) for c in value)
    else:
        raise _fail("scale_type", "expected one number or an array of 3 numbers, got {got}", got=toml_kind(value))
    if not all(math.isfinite(c) for c in s):
        raise _fail("scale_finite", "must be finite, got {v}", v=value)
    if any(c == 0.0 for c in s):
        raise _fail("scale_zero", "scale components must be non-zero (negative mirrors), got {s}", s=list(s))
    return s  # type: ignore[return-value]


def _rotation_axis(v: list[float]) -> list[float]:
    try:
        _nonzero(v[1:])
    except PydanticCustomError:
        raise _fail("nonzero", "the rotation axis (the last 3 numbers) must be non-zero") from None
    return v


def _member_of(allowed: tuple[int, ...]):
    def validate(v: int) -> int:
        if v not in allowed:
            raise _fail("choice", "must be one of {allowed}, got {v}", allowed=", ".join(map(str, allowed)), v=v)
        return v

    return AfterValidator(validate)


def _odd(v: int) -> int:
    if v % 2 == 0:
        raise _fail("odd", "must be odd (the kernel is centred on a texel), got {v}", v=v)
    return v


def _format_version(v: int) -> int:
    if v != FORMAT_VERSION:
        raise _fail("format", "unsupported format version {v}: the only version is 1", v=v)
    return v


Number = float  # strict: int accepted, bool and str rejected; NaN/Inf rejected by config
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Direction = Annotated[list[float], Field(min_length=3, max_length=3), AfterValidator(_nonzero)]
Colour = Annotated[tuple[float, float, float], _colour(0.0, None)]
Coefficient = Annotated[tuple[float, float, float], _colour(0.0, 1.0)]  # ka, kd, ks, kt
Range = Annotated[list[float], Field(min_length=2, max_length=2), AfterValidator(_lo_below_hi)]
Name = Annotated[str, Field(min_length=1)]
Pixels = Annotated[int, Field(ge=1, le=32768)]


class Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True, frozen=True)


# -- tables -------------------------------------------------------------------------


class CameraSpec(Spec):
    eye: Vec3
    target: Vec3
    up: Direction = Field(default_factory=lambda: [0.0, 1.0, 0.0])
    projection: Literal["perspective", "orthographic"] = "perspective"
    fov_y: Annotated[float, Field(gt=0, lt=180)] = 45.0
    ortho_height: Positive | None = None
    width: Pixels = 512
    height: Pixels = 512
    near: Positive = 0.1
    far: Number = 1000.0  # > near: checked in problems()


class RenderSpec(Spec):
    method: Literal["zbuffer", "scanline", "abuffer"] = "zbuffer"
    shading: Literal["flat", "faceted", "gouraud", "phong"] = "phong"
    specular: Literal["phong", "blinn"] = "blinn"
    samples: Annotated[int, _member_of(SAMPLE_COUNTS)] | None = None  # None: 16 for abuffer, else 1
    shading_rate: Literal["fragment", "sample"] = "fragment"
    depth: Literal["float64", "float32", "fixed24", "reversed32"] = "float64"
    kernel: Literal["fast", "textbook"] = "fast"  # the method's fast kernel or its textbook one: the same images
    background: Colour = (0.0, 0.0, 0.0)
    fragment_memory: Annotated[float, Field(gt=0, le=MAX_MEMORY_GIB)] | None = None  # GiB the A-buffer's fragments may use
    frame_memory: Annotated[float, Field(gt=0, le=MAX_MEMORY_GIB)] | None = None  # GiB one frame may use


class EffectsSpec(Spec):
    shadows: bool = True
    transparency: bool = True
    specular: bool = True
    attenuation: bool = True
    antialiasing: bool = True


class AmbientSpec(Spec):
    intensity: Colour = (0.0, 0.0, 0.0)


ShadowRule = Literal["triangles", "midpoint", "depth", "receiver_plane"]


class ShadowsSpec(Spec):
    resolution: Annotated[int, Field(ge=1, le=32768)] = 1024
    bias: NonNegative | None = None  # None: chosen by the renderer
    slope_bias: NonNegative | None = None
    filter: Annotated[int, Field(ge=1), AfterValidator(_odd)] = 1
    rule: ShadowRule = "triangles"
    normal_offset: NonNegative = 0.0


class ShadowOverrideSpec(Spec):
    """A light's `shadow = {...}`: the keys it sets override [shadows]."""

    resolution: Annotated[int, Field(ge=1, le=32768)] | None = None
    bias: NonNegative | None = None
    slope_bias: NonNegative | None = None
    filter: Annotated[int, Field(ge=1), AfterValidator(_odd)] | None = None
    rule: ShadowRule | None = None
    normal_offset: NonNegative | None = None


class MaterialSpec(Spec):
    name: Name
    ka: Coefficient = (1.0, 1.0, 1.0)
    kd: Coefficient = (0.8, 0.8, 0.8)
    ks: Coefficient = (0.0, 0.0, 0.0)
    shininess: Positive = 32.0
    fresnel: Annotated[float, Field(ge=0, le=1)] | None = None
    kt: Coefficient = (0.0, 0.0, 0.0)
    two_sided: bool = True


class SphereSpec(Spec):
    center: Vec3
    radius: Positive
    subdivisions: Annotated[int, Field(ge=0, le=8)]


class BoxSpec(Spec):
    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _min_below_max(self) -> "BoxSpec":
        for axis, (lo, hi) in zip("xyz", zip(self.min, self.max)):
            if not lo < hi:
                raise _fail(
                    "box", "min must be < max in every component ({axis}: {lo} >= {hi})", axis=axis, lo=lo, hi=hi
                )
        return self


class QuadSpec(Spec):
    center: Vec3
    normal: Direction
    size: Annotated[list[Positive], Field(min_length=2, max_length=2)]


class TransformSpec(Spec):
    scale: Annotated[tuple[float, float, float], PlainValidator(_scale)] = (1.0, 1.0, 1.0)
    rotate: Annotated[list[float], Field(min_length=4, max_length=4), AfterValidator(_rotation_axis)] = Field(
        default_factory=lambda: [0.0, 0.0, 1.0, 0.0]
    )
    translate: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])


GEOMETRY_SOURCES = ("vertices", "file", "sphere", "box", "quad")  # vertices means vertices + faces


class MeshSpec(Spec):
    name: Name
    material: str
    closed: bool = False
    vertices: list[Vec3] | None = None
    faces: list[list[Annotated[int, Field(ge=0)]]] | None = None
    normals: list[Vec3] | None = None  # [] = none
    file: Annotated[str, Field(min_length=1)] | None = None
    sphere: SphereSpec | None = None
    box: BoxSpec | None = None
    quad: QuadSpec | None = None
    transform: TransformSpec | None = None

    def sources(self) -> list[str]:
        """The geometry sources this mesh names (faces count as the vertices source)."""
        named = [s for s in GEOMETRY_SOURCES if getattr(self, s) is not None]
        if self.faces is not None and "vertices" not in named:
            named.insert(0, "vertices")
        return named


Attenuation = Annotated[list[NonNegative], Field(min_length=3, max_length=3)]


class FlapsSpec(Spec):
    x: Range | None = None
    y: Range | None = None
    z: Range | None = None


class PointLightSpec(Spec):
    type: Literal["point"]
    position: Vec3
    intensity: Colour = (1.0, 1.0, 1.0)
    attenuation: Attenuation = Field(default_factory=lambda: [0.0, 0.0, 1.0])
    casts_shadows: bool = True
    shadow: ShadowOverrideSpec | None = None


class DirectionalLightSpec(Spec):
    type: Literal["directional"]
    direction: Direction
    intensity: Colour = (1.0, 1.0, 1.0)
    casts_shadows: bool = True
    shadow: ShadowOverrideSpec | None = None


class SpotLightSpec(Spec):
    type: Literal["spot"]
    position: Vec3
    direction: Direction
    intensity: Colour = (1.0, 1.0, 1.0)
    attenuation: Attenuation = Field(default_factory=lambda: [0.0, 0.0, 1.0])
    exponent: NonNegative = 1.0
    cutoff: Annotated[float, Field(gt=0, le=90)] = 90.0
    flaps: FlapsSpec | None = None
    casts_shadows: bool = True
    shadow: ShadowOverrideSpec | None = None


LightSpec = Annotated[Union[PointLightSpec, DirectionalLightSpec, SpotLightSpec], Field(discriminator="type")]


class SceneSpec(Spec):
    format: Annotated[int, AfterValidator(_format_version)] = FORMAT_VERSION
    name: Name
    description: str = ""
    camera: CameraSpec
    render: RenderSpec = Field(default_factory=RenderSpec)
    effects: EffectsSpec = Field(default_factory=EffectsSpec)
    ambient: AmbientSpec = Field(default_factory=AmbientSpec)
    shadows: ShadowsSpec = Field(default_factory=ShadowsSpec)
    materials: list[MaterialSpec] = Field(default_factory=list)
    meshes: list[MeshSpec] = Field(default_factory=list)
    lights: list[LightSpec] = Field(default_factory=list)
    tolerances: dict[str, Any] = Field(default_factory=dict)  # checked in problems()


# -- rules across fields ------------------------------------------------------------


def problems(spec: SceneSpec) -> Iterator[tuple[str, str]]:
    """(field path, problem) for every rule that relates several fields, in file order."""
    yield from _camera_problems(spec.camera)
    yield from _unique_names(spec.materials, "materials")
    yield from _unique_names(spec.meshes, "meshes")
    material_names = [m.name for m in spec.materials]
    for i, mesh in enumerate(spec.meshes):
        where = f"meshes[{i}]"
        if mesh.material not in material_names:
            known = ", ".join(repr(n) for n in material_names) or "none defined"
            yield f"{where}.material", f"unknown material {mesh.material!r} (materials: {known})"
        yield from _source_problems(mesh, where)
    yield from _tolerance_problems(spec.tolerances)


def _camera_problems(camera: CameraSpec) -> Iterator[tuple[str, str]]:
    if not camera.far > camera.near:
        yield "camera.far", f"must be greater than near ({camera.near!r}), got {camera.far!r}"
    if camera.projection == "orthographic" and camera.ortho_height is None:
        yield "camera.ortho_height", 'required for projection = "orthographic" (the height of the view)'
    if camera.projection == "perspective" and camera.ortho_height is not None:
        yield "camera.ortho_height", 'only for projection = "orthographic" (a perspective camera uses fov_y)'
    view = np.asarray(camera.target) - np.asarray(camera.eye)
    norm = float(np.linalg.norm(view))
    if not (norm > 0.0 and np.all(np.isfinite(view / norm))):
        yield "camera.target", "must differ from camera.eye (no view direction)"
        return
    up = np.asarray(camera.up) / np.linalg.norm(camera.up)
    if float(np.linalg.norm(np.cross(up, view / norm))) < GEOMETRY.parallel_sin:
        yield "camera.up", "must not be parallel to the view direction target - eye"


def _unique_names(items: list, table: str) -> Iterator[tuple[str, str]]:
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        if item.name in first:
            yield f"{table}[{i}].name", f"duplicate name {item.name!r} (also {table}[{first[item.name]}])"
        first.setdefault(item.name, i)


def _source_problems(mesh: MeshSpec, where: str) -> Iterator[tuple[str, str]]:
    sources = mesh.sources()
    if not sources:
        yield where, "no geometry: give exactly one of vertices + faces, file, sphere, box, quad"
        return
    if len(sources) > 1:
        yield where, f"several geometry sources ({', '.join(sources)}): give exactly one"
        return
    if sources == ["vertices"]:
        if mesh.vertices is None:
            yield f"{where}.vertices", "required with faces"
        elif mesh.faces is None:
            yield f"{where}.faces", "required with vertices"
    elif mesh.normals:
        yield f"{where}.normals", f"only with vertices + faces (this mesh's geometry is {sources[0]})"


def _tolerance_problems(table: dict) -> Iterator[tuple[str, str]]:
    def number_problem(value: Any) -> str | None:
        if not is_number(value):
            return f"expected a number, got {toml_kind(value)}"
        if not math.isfinite(value):
            return f"must be a finite number, got {value}"
        return None

    def suggestion(name: str, allowed: tuple[str, ...]) -> str:
        close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
        return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(METRIC_NAMES)})"

    for key, value in table.items():
        if key in TOLERANCE_REFERENCES:
            if not isinstance(value, dict):
                yield f"tolerances.{key}", (f"expected a table of metric = number for the {key} reference, got "
                                            f"{toml_kind(value)}")
                continue
            for metric, limit in value.items():
                problem = number_problem(limit) if metric in METRIC_NAMES else \
                    "not a metric crossrender judges" + suggestion(metric, METRIC_NAMES)
                if problem:
                    yield f"tolerances.{key}.{metric}", problem
        elif key not in METRIC_NAMES:
            yield f"tolerances.{key}", (f"not a metric crossrender judges, nor a reference "
                                        f"({', '.join(TOLERANCE_REFERENCES)})"
                                        + suggestion(key, METRIC_NAMES + TOLERANCE_REFERENCES))
        else:
            problem = number_problem(value)
            if problem:
                if not is_number(value):
                    problem += " (or a table of metric = number for one reference)"
                yield f"tolerances.{key}", problem
