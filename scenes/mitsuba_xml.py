"""Importing a Mitsuba 3 XML scene: the subset that maps onto a classic scene.

Sources: Mitsuba 3's own XML parser (`mi.load_file`) and plugin sources
(src/sensors/perspective.cpp, src/render/sensor.cpp `parse_fov`,
src/shapes/{rectangle,sphere}.cpp), DESIGN.md "The Mitsuba mapping" (emitters carry
pi*I_l, a `diffuse` BSDF of reflectance rho is kd = rho) and SCENE_FORMAT.md (the
camera: look-at, vertical `fov_y`, row 0 at the top).

Mitsuba parses the file in its `scalar_rgb` variant, so defaults (`<default>`),
includes, `<path>`, references and Mitsuba's OBJ/PLY readers (its normal handling and
`to_world` included) are exactly Mitsuba's; this module then reads the loaded objects
through `mi.traverse` and keeps only numpy arrays and Python numbers.

The subset: one `perspective` sensor; shapes `obj`, `ply`, `rectangle`, `sphere`;
BSDFs `diffuse` and `twosided(diffuse)` with a constant reflectance; emitters `point`
and `directional`. Anything else raises `SceneError` naming the plugin. Integrator,
sampler, film type and reconstruction filter are ignored: the harness picks its own.

Conventions relied on:

- Mitsuba's camera space looks down +z with +x = up x forward (the image's left) and
  its film's row 0 at the top, so a `to_world` built by `lookat` renders the image that
  the look-at camera (eye = origin, target = origin + forward, up) of SCENE_FORMAT.md
  renders; a mirrored `to_world` (left-handed frame) has no classic counterpart.
- `x_fov` is Mitsuba's horizontal field of view over the full film; the film's
  vertical one is fov_y = 2 atan(tan(x_fov / 2) / aspect), aspect = width / height.
  Without `fov`, Mitsuba derives x_fov from `focal_length` (default 50 mm, 35 mm film
  equivalent: a diagonal of sqrt(36^2 + 24^2) mm) as a diagonal field of view.
- The front of a surface is the side Mitsuba's diffuse BSDF lights: its shading
  normal. Triangles are wound so that Ng = (v1 - v0) x (v2 - v0) points there
  (`flip_normals` included).
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import geometry
from .errors import SceneError
from .model import (
    Camera,
    EffectSwitches,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)

VARIANT = "scalar_rgb"
# The analytic `sphere` becomes an icosphere of 20 * 4^4 = 5120 triangles: its facets
# lie within 1.14e-3 radius inside the true sphere (measured), so silhouettes and depths
# differ from Mitsuba's analytic sphere by up to that much.
SPHERE_SUBDIVISIONS = 4

SHAPES = ("obj", "ply", "rectangle", "sphere")
BSDFS = ("diffuse", "twosided(diffuse)")
EMITTERS = ("point", "directional")

# Mitsuba reports C++ class names; users know plugin names.
_PLUGIN_OF_CLASS = {
    # shapes
    "OBJMesh": "obj", "PLYMesh": "ply", "Rectangle": "rectangle", "Sphere": "sphere",
    "Disk": "disk", "Cylinder": "cylinder", "Cube": "cube", "SerializedMesh": "serialized",
    "Instance": "instance", "ShapeGroupPlugin": "shapegroup", "BSplineCurve": "bsplinecurve",
    "LinearCurve": "linearcurve", "SDFGrid": "sdfgrid", "Ellipsoids": "ellipsoids",
    "EllipsoidsMesh": "ellipsoidsmesh",
    # BSDFs
    "SmoothDiffuse": "diffuse", "TwoSidedBRDF": "twosided", "SmoothDielectric": "dielectric",
    "ThinDielectric": "thindielectric", "RoughDielectric": "roughdielectric",
    "SmoothConductor": "conductor", "RoughConductor": "roughconductor", "SmoothPlastic": "plastic",
    "RoughPlastic": "roughplastic", "Principled": "principled", "PrincipledThin": "principledthin",
    "Null": "null", "MaskBSDF": "mask", "BlendBSDF": "blendbsdf", "BumpMap": "bumpmap",
    "NormalMap": "normalmap", "Hair": "hair", "PolarizedPlastic": "pplastic",
    # emitters
    "PointLight": "point", "DirectionalEmitter": "directional", "SpotLight": "spot",
    "AreaLight": "area", "ConstantBackgroundEmitter": "constant", "EnvironmentMapEmitter": "envmap",
    "Projector": "projector", "DirectionalArea": "directionalarea",
    # sensors
    "PerspectiveCamera": "perspective", "ThinLensCamera": "thinlens",
    "OrthographicCamera": "orthographic", "RadianceMeter": "radiancemeter",
    "IrradianceMeter": "irradiancemeter", "DistantSensor": "distant", "BatchSensor": "batch",
    # textures
    "BitmapTexture": "bitmap", "Checkerboard": "checkerboard", "MeshAttribute": "mesh_attribute",
}
# A constant colour: <rgb>, <float> or a <spectrum> that scalar_rgb turned into RGB.
_CONSTANT_SPECTRA = ("SRGBReflectanceSpectrum", "UniformSpectrum", "SRGBEmitterSpectrum")


class MitsubaImportWarning(UserWarning):
    """The imported scene loads, but a classic render of it will differ from Mitsuba's."""


def load_mitsuba_xml(path: str | os.PathLike, *, sphere_subdivisions: int = SPHERE_SUBDIVISIONS) -> Scene:
    """Import a Mitsuba 3 XML scene file as a classic `Scene` (see the module docstring).

    `sphere_subdivisions` is the icosphere level of each analytic `sphere` shape.
    Warns `MitsubaImportWarning` where a point light is nearer than 1 to a surface
    (the classic attenuation clamp differs from Mitsuba there); raises `SceneError`
    for a missing file, a parser error (Mitsuba's first message line) or anything
    outside the subset.
    """
    file = os.fspath(path)
    try:
        text = Path(file).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(file, None, "no such scene file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError(file, None, f"cannot read the scene file: {err}") from None
    try:
        with _scalar_variant(file) as mi:
            parts = _Importer(mi, file, sphere_subdivisions).run(_parse(mi, file))
    except SceneError as err:
        # geometry's checks know the field but not the file
        raise SceneError(file, err.field or None, err.problem) from None
    scene = Scene(
        name=Path(file).stem,
        description=f"imported from the Mitsuba XML scene {Path(file).name}",
        camera=parts["camera"],
        render=RenderSettings(),
        effect_switches=EffectSwitches(),
        ambient=np.zeros(3),
        shadows=ShadowSettings(),
        materials=parts["materials"],
        meshes=parts["meshes"],
        lights=parts["lights"],
        tolerances={},
        path=file,
        text=text,
        files=files_read(file),
    )
    _warn_near_point_lights(scene, file)
    return scene


def files_read(file: str) -> tuple[str, ...]:
    """The scene file and every file it names that exists: its `<include>`s (followed
    recursively) and the `filename` of its shapes, each looked up beside the file that
    names it and then beside the scene file, as Mitsuba's file resolver does. For
    digests of what a scene reads (comparisons/digests.py); `$variables` are left out."""
    import xml.etree.ElementTree as ET

    top = Path(file).resolve().parent
    found: list[str] = []
    pending = [Path(file).resolve()]
    while pending:
        current = pending.pop(0)
        if str(current) in found:
            continue
        found.append(str(current))
        try:
            root = ET.parse(current).getroot()
        except (OSError, ET.ParseError):
            continue
        for element in root.iter():
            name = element.get("filename") if element.tag == "include" else (
                element.get("value") if element.tag == "string" and element.get("name") == "filename" else None)
            if not name or "$" in name:
                continue
            for folder in (current.parent, top):
                candidate = (folder / name).resolve()
                if candidate.is_file():
                    if element.tag == "include":
                        pending.append(candidate)
                    elif str(candidate) not in found:
                        found.append(str(candidate))
                    break
    return tuple(found)


# -- Mitsuba: variant and parser ------------------------------------------------------


@contextmanager
def _scalar_variant(file: str) -> Iterator[Any]:
    """Mitsuba in `scalar_rgb`, then the variant that was active before (if any).

    The variant is process-wide and the Mitsuba reference may have chosen an llvm one;
    scalar_rgb needs no LLVM and parses without JIT compilation.
    """
    try:
        import mitsuba as mi
    except ImportError as err:
        raise SceneError(file, None, f"importing Mitsuba XML needs the mitsuba package: {err}") from None
    previous = mi.variant()
    try:
        mi.set_variant(VARIANT)
    except Exception as err:  # an unbuilt variant raises ImportError or AttributeError by version
        raise SceneError(file, None, f"Mitsuba has no {VARIANT} variant: {_first_line(err)}") from None
    try:
        yield mi
    finally:
        if previous is not None and previous != VARIANT:
            mi.set_variant(previous)


def _first_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


def _parse(mi, file: str):
    # optimize=False: Mitsuba would otherwise merge meshes that share a BSDF into one,
    # and the classic scene needs the file's shapes, one mesh each, in file order
    # (surface ids). Mitsuba before the flag had no such merging.
    takes_optimize = "optimize" in (mi.load_file.__doc__ or "")
    try:
        loaded = mi.load_file(file, optimize=False) if takes_optimize else mi.load_file(file)
    except Exception as err:  # Mitsuba raises RuntimeError; the message is what matters
        raise SceneError(file, None, f"Mitsuba could not load it: {_first_line(err)}") from None
    if not isinstance(loaded, mi.Scene):
        raise SceneError(file, None, f"the root element is a {loaded.class_name()}, not a <scene>")
    return loaded


def _plugin(obj) -> str:
    cls = obj.class_name()
    return _PLUGIN_OF_CLASS.get(cls, f"<Mitsuba class {cls}>")


def _not_in_subset(obj, allowed: tuple[str, ...]) -> str:
    return f"plugin type '{_plugin(obj)}' is not in the importable subset ({', '.join(allowed)})"


def _matrix(transform) -> np.ndarray:
    return np.array(transform.matrix, dtype=np.float64).reshape(4, 4)


def _f32_decimal(value) -> np.ndarray:
    """Mitsuba's float32 values as the shortest decimals that round to them: 0.3, not 0.30000001192092896.

    Used for colours and clip distances, which the user wrote as decimals; geometry
    keeps Mitsuba's float32 values exactly.
    """
    v = np.atleast_1d(np.asarray(value, dtype=np.float32))
    return np.array([float(np.format_float_scientific(x, unique=True)) for x in v], dtype=np.float64)


def _finite(array: np.ndarray, file: str, field: str, what: str) -> np.ndarray:
    if not np.all(np.isfinite(array)):
        raise SceneError(file, field, f"{what} must be finite (Mitsuba gave {array.ravel()[:6].tolist()})")
    return array


# -- the import -------------------------------------------------------------------------


class _Importer:
    def __init__(self, mi, file: str, sphere_subdivisions: int):
        self.mi = mi
        self.file = file
        self.sphere_subdivisions = sphere_subdivisions
        self.materials: dict[str, Material] = {}
        self.material_of_bsdf: dict[int, str] = {}  # BSDF pointer -> material name

    def error(self, field: str | None, problem: str) -> SceneError:
        return SceneError(self.file, field, problem)

    def run(self, loaded) -> dict:
        camera = self.camera(loaded.sensors())
        meshes: list[Mesh] = []
        taken: set[str] = set()
        for i, shape in enumerate(loaded.shapes()):
            meshes.append(self.mesh(shape, i, taken))
        # Every emitter outside the subset is an error, so lights[k] is emitter[k].
        lights = [self.light(emitter, k) for k, emitter in enumerate(loaded.emitters())]
        return dict(camera=camera, materials=self.materials, meshes=meshes, lights=lights)

    # -- sensor -----------------------------------------------------------------------

    def camera(self, sensors) -> Camera:
        if len(sensors) != 1:
            raise self.error(
                "sensor", f"the scene has {len(sensors)} sensors; the importable subset needs exactly one (perspective)"
            )
        sensor = sensors[0]
        if _plugin(sensor) != "perspective":
            raise self.error("sensor", _not_in_subset(sensor, ("perspective",)))
        p = self.mi.traverse(sensor)
        width, height = (int(x) for x in p["film.size"])
        crop_size = tuple(int(x) for x in p["film.crop_size"])
        crop_offset = tuple(int(x) for x in p["film.crop_offset"])
        if crop_size != (width, height) or crop_offset != (0, 0):
            raise self.error(
                "sensor.film", f"a crop window ({crop_size[0]}x{crop_size[1]} at {crop_offset}) is not importable; "
                "the classic camera renders the whole film"
            )
        for axis in ("x", "y"):
            key = f"principal_point_offset_{axis}"
            if key in p.keys() and float(p[key]) != 0.0:
                raise self.error(f"sensor.{key}", "an off-centre principal point is not importable")
        if not (1 <= width <= 32768 and 1 <= height <= 32768):
            raise self.error("sensor.film", f"film size {width}x{height} is outside 1 to 32768 pixels")

        m = _finite(_matrix(p["to_world"]), self.file, "sensor.to_world", "the transform")
        eye, left, up, forward = m[:3, 3], m[:3, 0], m[:3, 1], m[:3, 2]
        # Mitsuba's camera +x is the image's left (perspective.cpp scales x by -0.5 into
        # film coordinates); a look-at frame has left = up x forward. A mirrored frame
        # would flip the image left-right, which no look-at camera does.
        if float(left @ np.cross(up, forward)) <= 0.0:
            raise self.error(
                "sensor.to_world", "the camera frame is mirrored (left-handed); no look-at camera renders that image"
            )
        x_fov = float(p["x_fov"])
        fov_y = math.degrees(2.0 * math.atan(math.tan(math.radians(x_fov) / 2.0) * height / width))
        if not 0.0 < fov_y < 180.0:
            raise self.error("sensor.fov", f"vertical field of view {fov_y} is outside (0, 180)")
        near = float(_f32_decimal(p["near_clip"])[0])
        far = float(_f32_decimal(p["far_clip"])[0])
        return Camera(
            eye=eye.copy(),
            target=eye + forward,
            up=up.copy(),
            projection="perspective",
            fov_y=fov_y,
            width=width,
            height=height,
            near=near,
            far=far,
        )

    # -- shapes ---------------------------------------------------------------------------

    def mesh(self, shape, i: int, taken: set[str]) -> Mesh:
        where = f"shape[{i}]"
        plugin = _plugin(shape)
        if plugin not in SHAPES:
            raise self.error(where, _not_in_subset(shape, SHAPES))
        if shape.emitter() is not None:
            raise self.error(
                f"{where}.emitter", f"an area emitter ('{_plugin(shape.emitter())}') is not in the importable subset "
                f"(emitters: {', '.join(EMITTERS)})"
            )
        if shape.interior_medium() is not None or shape.exterior_medium() is not None:
            raise self.error(where, "participating media are not in the importable subset")
        material = self.material(shape.bsdf(), f"{where}.bsdf")
        if plugin in ("obj", "ply"):
            data = self.mesh_data(shape, where)
        elif plugin == "rectangle":
            data = self.rectangle(shape, where)
        else:
            data = self.sphere(shape, where)
        name = _unique(shape.id() or f"shape{i}", taken)
        return Mesh(
            name=name,
            material=material,
            material_index=list(self.materials).index(material),
            closed=False,
            vertices=np.ascontiguousarray(data.vertices, dtype=np.float64),
            triangles=np.ascontiguousarray(data.triangles, dtype=np.int64),
            triangle_polygon=np.ascontiguousarray(data.triangle_polygon, dtype=np.int64),
            normals=None if data.normals is None else np.ascontiguousarray(data.normals, dtype=np.float64),
            source=f"mitsuba:{plugin}",
        )

    def mesh_data(self, shape, where: str) -> geometry.MeshData:
        """The mesh as Mitsuba loaded it: world space, Mitsuba's own vertex normals or none."""
        p = self.mi.traverse(shape)
        vertices = np.array(p["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        faces = np.array(p["faces"], dtype=np.int64).reshape(-1, 3)
        _finite(vertices, self.file, f"{where}.vertex_positions", "vertex positions")
        if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise self.error(f"{where}.faces", "face indices out of range")
        normals = None
        if shape.has_vertex_normals():
            raw = np.array(p["vertex_normals"], dtype=np.float64).reshape(-1, 3)
            normals = geometry.vertex_normals(raw, len(vertices), where=f"{where}.vertex_normals")
        if shape.has_flipped_normals():
            # Mitsuba negates both normals of a flipped mesh at every hit.
            faces = faces[:, [0, 2, 1]]
            normals = None if normals is None else -normals
        return geometry.MeshData(vertices, faces, np.arange(len(faces), dtype=np.int64), normals)

    def rectangle(self, shape, where: str) -> geometry.MeshData:
        """[-1, 1]^2 at z = 0 through to_world: two triangles facing Mitsuba's shading normal."""
        m = _finite(_matrix(self.mi.traverse(shape)["to_world"]), self.file, f"{where}.to_world", "the transform")
        a = m[:3, :3]
        corners = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
        vertices = corners @ a.T + m[:3, 3]
        try:
            # Mitsuba's shading normal is (0, 0, 1) transformed as a normal, which a
            # mirroring to_world turns against the cross product of the edges.
            n = np.linalg.solve(a.T, np.array([0.0, 0.0, 1.0]))
        except np.linalg.LinAlgError:
            raise self.error(f"{where}.to_world", "the transform is singular") from None
        if shape.has_flipped_normals():
            n = -n
        triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
        if float(np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0]) @ n) < 0.0:
            triangles = triangles[:, [0, 2, 1]]
        return geometry.MeshData(vertices, triangles, np.zeros(2, dtype=np.int64), None)

    def sphere(self, shape, where: str) -> geometry.MeshData:
        """An icosphere of the sphere's centre and radius, exact radial normals."""
        m = _finite(_matrix(self.mi.traverse(shape)["to_world"]), self.file, f"{where}.to_world", "the transform")
        a = m[:3, :3]
        # sphere.cpp: radius = |to_world (1, 0, 0)|, centre = to_world (0, 0, 0); it only
        # warns about a non-uniform scale, and renders a sphere of that radius anyway.
        radius = float(np.linalg.norm(a[:, 0]))
        gram = a.T @ a
        if radius == 0.0 or not np.allclose(gram, radius * radius * np.eye(3), rtol=0.0, atol=1e-5 * radius * radius):
            raise self.error(
                f"{where}.to_world", "a sphere's to_world must scale uniformly (no non-uniform scale or shear)"
            )
        data = geometry.icosphere(m[:3, 3], radius, self.sphere_subdivisions, where=where)
        if shape.has_flipped_normals():
            # flip_normals, or a mirroring to_world (sphere.cpp flips for a negative scale)
            data = geometry.MeshData(data.vertices, data.triangles[:, [0, 2, 1]], data.triangle_polygon, -data.normals)
        return data

    # -- BSDFs ------------------------------------------------------------------------------

    def material(self, bsdf, where: str) -> str:
        key = int(bsdf.ptr)
        if key in self.material_of_bsdf:
            return self.material_of_bsdf[key]
        plugin = _plugin(bsdf)
        if plugin == "diffuse":
            inner, two_sided = bsdf, False
        elif plugin == "twosided":
            params = self.mi.traverse(bsdf)
            # One nested BSDF serves both sides; two distinct ones are two materials.
            nested = [child for child, (_parent, depth) in params.hierarchy.items() if depth == 1]
            if len(nested) != 1:
                raise self.error(where, "a twosided BSDF with different front and back BSDFs is not importable")
            inner, two_sided = nested[0], True
            if _plugin(inner) != "diffuse":
                raise self.error(f"{where}.bsdf", _not_in_subset(inner, ("diffuse",)))
        else:
            raise self.error(where, _not_in_subset(bsdf, BSDFS))
        kd = self.constant_colour(inner, "reflectance", where)
        if np.any(kd < 0.0) or np.any(kd > 1.0):
            raise self.error(f"{where}.reflectance", f"must be in [0, 1], got {kd.tolist()}")
        name = _unique(bsdf.id() or f"bsdf{len(self.materials)}", set(self.materials))
        self.materials[name] = Material(
            name=name, ka=np.zeros(3), kd=kd, ks=np.zeros(3), kt=np.zeros(3), two_sided=two_sided
        )
        self.material_of_bsdf[key] = name
        return name

    def constant_colour(self, obj, key: str, where: str) -> np.ndarray:
        """An RGB parameter that is one constant colour; textures are outside the subset."""
        params = self.mi.traverse(obj)
        value_key = f"{key}.value"
        own = [k for k in params.keys() if k == key or k.startswith(f"{key}.")]
        if own != [value_key] or params.properties[value_key][2].class_name() not in _CONSTANT_SPECTRA:
            # the texture (or spectrum) object that holds the parameter
            children = [child for child, (_parent, depth) in params.hierarchy.items() if depth == 1]
            source = params.properties[own[0]][2] if own else (children[0] if children else None)
            kind = _plugin(source) if source is not None else "?"
            raise self.error(
                f"{where}.{key}", f"'{kind}' is not a constant colour; the importable subset needs <rgb> or <float>"
            )
        rgb = np.broadcast_to(_f32_decimal(params[value_key]), (3,)).copy()
        return _finite(rgb, self.file, f"{where}.{key}", key)

    # -- emitters ---------------------------------------------------------------------------

    def light(self, emitter, k: int) -> Light:
        where = f"emitter[{k}]"
        plugin = _plugin(emitter)
        if plugin not in EMITTERS:
            raise self.error(where, _not_in_subset(emitter, EMITTERS))
        p = self.mi.traverse(emitter)
        if plugin == "point":
            # Mitsuba's intensity I is pi*I_l (DESIGN.md); its 1/d^2 is attenuation (0, 0, 1).
            intensity = self.constant_colour(emitter, "intensity", where) / math.pi
            position = np.array(p["position"], dtype=np.float64).reshape(3)
            _finite(position, self.file, f"{where}.position", "position")
            return Light(type="point", intensity=intensity, position=position, attenuation=(0.0, 0.0, 1.0))
        # Irradiance E on a surface facing the light gives rho*E/pi = kd*I_l: I_l = E/pi.
        intensity = self.constant_colour(emitter, "irradiance", where) / math.pi
        m = _finite(_matrix(p["to_world"]), self.file, f"{where}.to_world", "the transform")
        direction = m[:3, :3] @ np.array([0.0, 0.0, 1.0])  # directional.cpp: to_world (0, 0, 1)
        norm = float(np.linalg.norm(direction))
        if norm == 0.0:
            raise self.error(f"{where}.direction", "must be non-zero")
        return Light(type="directional", intensity=intensity, direction=direction / norm)


def _unique(name: str, taken: set[str]) -> str:
    candidate, n = name, 2
    while candidate in taken:
        candidate, n = f"{name}-{n}", n + 1
    taken.add(candidate)
    return candidate


# -- where classic attenuation and Mitsuba part -------------------------------------------


def distance_to_triangles(point: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> float:
    """The distance from `point` to the nearest point of any triangle (inf if none).

    Per triangle: the foot of the perpendicular on its plane where that lies inside,
    else the nearest point of its three edges (segments).
    """
    if len(triangles) == 0:
        return math.inf
    a, b, c = (vertices[triangles[:, j]] for j in range(3))
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", point - a, n) / nn
        foot = point - t[:, None] * n
        inside = nn > 0.0
        for p, q in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("ij,ij->i", np.cross(q - p, foot - p), n) >= 0.0
        plane = np.abs(t) * np.sqrt(nn)
    best = np.full(len(triangles), np.inf)
    for p, q in ((a, b), (b, c), (c, a)):
        e = q - p
        ee = np.einsum("ij,ij->i", e, e)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip(np.where(ee > 0.0, np.einsum("ij,ij->i", point - p, e) / ee, 0.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(point - (p + s[:, None] * e), axis=1))
    return float(np.min(np.where(inside, plane, best)))


def _warn_near_point_lights(scene: Scene, file: str) -> None:
    """Warn where min(1, 1/d^2) clamps: a surface nearer than 1 to a point light.

    Mitsuba's point light falls off as 1/d^2 without the classic clamp, so there the
    two renders differ by design, not by a bug.
    """
    for k, light in enumerate(scene.lights):
        if light.type != "point":
            continue
        nearest, which = math.inf, None
        for mesh in scene.meshes:
            d = distance_to_triangles(light.position, mesh.vertices, mesh.triangles)
            if d < nearest:
                nearest, which = d, mesh.name
        if nearest < 1.0:
            warnings.warn(
                f"{file}: emitter[{k}]: the point light at {light.position.tolist()} is {nearest:.3g} from mesh "
                f"{which!r}, nearer than 1 unit: the classic attenuation min(1, 1/d^2) clamps there and Mitsuba's "
                "1/d^2 does not, so classic and Mitsuba renders of this scene differ near the light",
                MitsubaImportWarning,
                stacklevel=_stacklevel_outside_scenes(),
            )


def _stacklevel_outside_scenes() -> int:
    """The `stacklevel` of the first caller outside this package (scenes.load or the user)."""
    here = os.path.dirname(os.path.abspath(__file__))
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.dirname(os.path.abspath(frame.f_code.co_filename)) == here:
        frame, level = frame.f_back, level + 1
    return level
