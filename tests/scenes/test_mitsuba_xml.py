"""Importing Mitsuba XML (scenes.mitsuba_xml): the subset, its mappings, warnings and errors.

Ground truth is Mitsuba itself, loaded here in scalar_rgb: vertex arrays, normals
(through ray hits), sensor rays. Mitsuba's own test scene (floating_sphere) comes from
../shared/data and is skipped where absent; the rest are small XML files in tmp_path.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from crossrender.scenes import SceneError
from crossrender.scenes.mitsuba_xml import (
    SPHERE_SUBDIVISIONS,
    MitsubaImportWarning,
    distance_to_triangles,
    load_mitsuba_xml,
)

from crossrender import scenes

mitsuba = pytest.importorskip("mitsuba")

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
FLOATING_SPHERE = DATA / "mitsuba-data" / "tests" / "scenes" / "floating_sphere" / "test_directional_direct.xml"

SENSOR = """
<sensor type="perspective">
    <float name="fov" value="45"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="16"/></film>
</sensor>
"""

# Mitsuba's 50 mm default on 35 mm film: tan(diagonal / 2) = hypot(36, 24) / (2 * 50).
HALF_DIAGONAL_TAN = math.hypot(36.0, 24.0) / (2.0 * 50.0)


@pytest.fixture
def mi():
    """Mitsuba in scalar_rgb for ground truth, the previous variant restored afterwards."""
    previous = mitsuba.variant()
    mitsuba.set_variant("scalar_rgb")
    yield mitsuba
    if previous is not None:
        mitsuba.set_variant(previous)


def write(tmp_path: Path, body: str, sensor: str = SENSOR, name: str = "scene.xml") -> Path:
    path = tmp_path / name
    path.write_text(f'<scene version="3.0.0">\n{sensor}\n{textwrap.dedent(body)}\n</scene>\n', encoding="utf-8")
    return path


def load_quietly(path: Path) -> scenes.Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("error", MitsubaImportWarning)
        return scenes.load(path)


def mitsuba_normal_at(mi, path: Path, origin, direction) -> np.ndarray:
    """Mitsuba's shading normal where a ray first hits the scene (the side its diffuse BSDF lights)."""
    scene = mi.load_file(str(path), optimize=False)
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*origin), mi.Vector3f(*direction)))
    assert si.is_valid()
    return np.array(si.sh_frame.n, dtype=np.float64)


def face_normal(mesh: scenes.Mesh, t: int) -> np.ndarray:
    a, b, c = mesh.vertices[mesh.triangles[t]]
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n)


# -- Mitsuba's own test scene ---------------------------------------------------------------


def floating_sphere() -> Path:
    if not FLOATING_SPHERE.is_file():
        pytest.skip(f"shared test data not present: {FLOATING_SPHERE} (the mitsuba-data copy under ../shared/data)")
    return FLOATING_SPHERE


def test_floating_sphere_geometry_is_mitsubas(mi):
    path = floating_sphere()
    scene = load_quietly(path)
    reference = mi.load_file(str(path), optimize=False)
    shapes = reference.shapes()
    assert [m.name for m in scene.meshes] == ["shape0", "shape1"]
    assert len(scene.meshes) == len(shapes) == 2
    for mesh, shape in zip(scene.meshes, shapes):
        p = mi.traverse(shape)
        assert len(mesh.vertices) == shape.vertex_count()
        assert len(mesh.triangles) == shape.face_count()
        np.testing.assert_array_equal(mesh.vertices, np.array(p["vertex_positions"]).reshape(-1, 3))
        np.testing.assert_array_equal(mesh.triangles, np.array(p["faces"]).reshape(-1, 3))
        assert shape.has_vertex_normals() and mesh.normals is not None
        np.testing.assert_allclose(mesh.normals, np.array(p["vertex_normals"]).reshape(-1, 3), atol=1e-6)
        assert mesh.closed is False and mesh.material == "diffuse_bsdf"
    # to_world (scale 0.1, translate z 1) is already in Mitsuba's vertices
    sphere = scene.meshes[1].vertices
    np.testing.assert_allclose(np.linalg.norm(sphere - [0, 0, 1], axis=1), 0.1, rtol=1e-3)


def test_floating_sphere_materials_lights_and_camera():
    scene = load_quietly(floating_sphere())
    assert scene.path == str(FLOATING_SPHERE) and scene.name == "test_directional_direct"
    (material,) = scene.materials.values()
    assert material.name == "diffuse_bsdf" and material.two_sided is False
    np.testing.assert_array_equal(material.kd, [1, 1, 1])  # reflectance 1.0
    np.testing.assert_array_equal(material.ka, 0)
    np.testing.assert_array_equal(material.ks, 0)
    (light,) = scene.lights
    assert light.type == "directional"
    np.testing.assert_array_equal(light.direction, [0, 0, -1])
    np.testing.assert_allclose(light.intensity, 1.0 / math.pi)  # irradiance 1
    np.testing.assert_array_equal(scene.ambient, 0)
    np.testing.assert_array_equal(scene.render.background, 0)
    c = scene.camera
    np.testing.assert_allclose(c.eye, [0, -5, 1], atol=1e-6)
    forward = (c.target - c.eye) / np.linalg.norm(c.target - c.eye)
    np.testing.assert_allclose(forward, np.array([0, 5, -0.5]) / math.hypot(5, 0.5), atol=1e-6)
    assert float(np.cross(c.up, forward) @ [1, 0, 0]) < 0  # up is +z-ish: right = forward x up = +x
    assert (c.width, c.height, c.near, c.far) == (48, 48, 0.01, 10000.0)
    # no fov in the file: the 50 mm diagonal field of view
    assert c.fov_y == pytest.approx(math.degrees(2 * math.atan(HALF_DIAGONAL_TAN / math.sqrt(2))), abs=1e-5)


# -- the sensor -----------------------------------------------------------------------------


def sensor(width: int, height: int, fov: str = "", lookat: str = 'origin="0,0,5" target="0,0,0" up="0,1,0"') -> str:
    return f"""
    <sensor type="perspective">{fov}
        <transform name="to_world"><lookat {lookat}/></transform>
        <film type="hdrfilm"><integer name="width" value="{width}"/><integer name="height" value="{height}"/></film>
    </sensor>"""


@pytest.mark.parametrize("width, height", [(48, 48), (64, 32), (30, 90)])
def test_no_fov_is_the_50mm_diagonal_field_of_view(tmp_path, width, height):
    scene = load_quietly(write(tmp_path, "", sensor(width, height)))
    # tan(fov_y / 2) = tan(diagonal / 2) * height / diagonal length = that / sqrt(1 + aspect^2)
    expected = math.degrees(2 * math.atan(HALF_DIAGONAL_TAN / math.hypot(1.0, width / height)))
    assert scene.camera.fov_y == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize(
    "fov, expected",
    [
        ('<float name="fov" value="60"/>', math.degrees(2 * math.atan(math.tan(math.radians(30)) / 2))),  # x axis
        ('<float name="fov" value="60"/><string name="fov_axis" value="y"/>', 60.0),
        ('<float name="fov" value="60"/><string name="fov_axis" value="smaller"/>', 60.0),
        ('<float name="fov" value="60"/><string name="fov_axis" value="larger"/>',
         math.degrees(2 * math.atan(math.tan(math.radians(30)) / 2))),
    ],
)
def test_fov_axis_becomes_the_vertical_field_of_view(tmp_path, fov, expected):
    scene = load_quietly(write(tmp_path, "", sensor(64, 32, fov)))
    assert scene.camera.fov_y == pytest.approx(expected, abs=1e-4)


def classic_ray(camera: scenes.Camera, x: float, y: float) -> np.ndarray:
    """SCENE_FORMAT.md / DESIGN.md: look-at, vertical fov_y, screen (x, y) with row 0 at the top."""
    u, v, w = camera.basis()
    t = math.tan(math.radians(camera.fov_y) / 2)
    sx = (2 * x / camera.width - 1) * t * camera.aspect
    sy = (1 - 2 * y / camera.height) * t
    d = -w + sx * u + sy * v
    return d / np.linalg.norm(d)


def mitsuba_ray(mi, path: Path, x: float, y: float) -> np.ndarray:
    s = mi.load_file(str(path), optimize=False).sensors()[0]
    size = mi.traverse(s)["film.size"]
    ray, _ = s.sample_ray(0.0, 0.5, mi.Point2f(x / size[0], y / size[1]), mi.Point2f(0.5, 0.5))
    return np.array(ray.d, dtype=np.float64)


@pytest.mark.parametrize("fov", ['<float name="fov" value="70"/>', ""])
def test_image_orientation_matches_mitsubas_sensor(tmp_path, mi, fov):
    lookat = 'origin="1,2,3" target="-1,0.5,-2" up="0.2,1,0.1"'
    path = write(tmp_path, "", sensor(40, 24, fov, lookat))
    camera = load_quietly(path).camera
    s = mi.load_file(str(path), optimize=False).sensors()[0]
    for i, j in [(0, 0), (39, 0), (0, 23), (39, 23), (7, 15), (20, 12)]:
        x, y = i + 0.5, j + 0.5  # pixel centres
        ray, _ = s.sample_ray(0.0, 0.5, mi.Point2f(x / 40, y / 24), mi.Point2f(0.5, 0.5))
        np.testing.assert_allclose(classic_ray(camera, x, y), np.array(ray.d), atol=2e-6)

    # A known point up and to the right of the target lands in the top-right quadrant
    # of both images: project it by the classic conventions, then Mitsuba's ray through
    # that film position passes through it.
    u, v, w = camera.basis()
    point = camera.eye - 4 * w + 0.8 * u + 0.5 * v
    view = point - camera.eye
    t = math.tan(math.radians(camera.fov_y) / 2)
    depth = -(view @ w)
    x = ((view @ u) / depth / (t * camera.aspect) + 1) / 2 * camera.width
    y = (1 - (view @ v) / depth / t) / 2 * camera.height
    assert x > camera.width / 2 and y < camera.height / 2
    np.testing.assert_allclose(mitsuba_ray(mi, path, x, y), view / np.linalg.norm(view), atol=2e-6)


def test_near_far_and_size_come_from_the_sensor(tmp_path):
    s = """
    <sensor type="perspective">
        <float name="near_clip" value="0.3"/><float name="far_clip" value="70"/>
        <film type="hdrfilm"><integer name="width" value="20"/><integer name="height" value="10"/></film>
    </sensor>"""
    c = load_quietly(write(tmp_path, "", s)).camera
    assert (c.near, c.far, c.width, c.height) == (0.3, 70.0, 20, 10)
    # no to_world: Mitsuba's camera at the origin looking down +z with +y up
    np.testing.assert_array_equal(c.eye, 0)
    np.testing.assert_array_equal(c.target, [0, 0, 1])
    np.testing.assert_array_equal(c.up, [0, 1, 0])


# -- shapes ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "inner, ray",
    [
        ("", ((0.3, 0.2, 5), (0, 0, -1))),
        ('<transform name="to_world"><scale x="3" y="2"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>',
         ((0.3, 5, 0.2), (0, -1, 0))),
        ('<boolean name="flip_normals" value="true"/>', ((0.3, 0.2, 5), (0, 0, -1))),
        ('<transform name="to_world"><scale x="-1"/></transform>', ((0.3, 0.2, 5), (0, 0, -1))),
        ('<transform name="to_world"><scale z="-1"/></transform>', ((0.3, 0.2, 5), (0, 0, -1))),
    ],
)
def test_rectangle_is_two_triangles_facing_mitsubas_normal(tmp_path, mi, inner, ray):
    path = write(tmp_path, f'<shape type="rectangle">{inner}</shape>')
    (mesh,) = load_quietly(path).meshes
    assert mesh.triangles.shape == (2, 3) and mesh.normals is None
    np.testing.assert_array_equal(mesh.triangle_polygon, [0, 0])
    m = np.array(mi.traverse(mi.load_file(str(path), optimize=False).shapes()[0])["to_world"].matrix)
    corners = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]]) @ m.T
    np.testing.assert_allclose(mesh.vertices, corners[:, :3], atol=1e-6)
    n = mitsuba_normal_at(mi, path, *ray)
    for t in range(2):
        np.testing.assert_allclose(face_normal(mesh, t), n, atol=1e-6)


@pytest.mark.parametrize(
    "inner, inward",
    [
        ('<point name="center" value="1,2,3"/><float name="radius" value="0.5"/>', False),
        ('<transform name="to_world"><scale value="0.5"/><translate value="1,2,3"/></transform>', False),
        ('<point name="center" value="1,2,3"/><float name="radius" value="0.5"/>'
         '<boolean name="flip_normals" value="true"/>', True),
    ],
)
def test_sphere_becomes_an_icosphere_with_exact_normals(tmp_path, mi, inner, inward):
    path = write(tmp_path, f'<shape type="sphere">{inner}</shape>')
    (mesh,) = load_quietly(path).meshes
    assert len(mesh.triangles) == 20 * 4**SPHERE_SUBDIVISIONS
    radial = mesh.vertices - [1, 2, 3]
    np.testing.assert_allclose(np.linalg.norm(radial, axis=1), 0.5, rtol=1e-12)
    sign = -1 if inward else 1
    np.testing.assert_allclose(mesh.normals, sign * radial / 0.5, atol=1e-12)
    # every facet faces the way Mitsuba's sphere does
    centroids = mesh.vertices[mesh.triangles].mean(axis=1) - [1, 2, 3]
    ng = np.cross(*(mesh.vertices[mesh.triangles[:, k]] - mesh.vertices[mesh.triangles[:, 0]] for k in (1, 2)))
    assert np.all(sign * np.einsum("ij,ij->i", ng, centroids) > 0)
    n = mitsuba_normal_at(mi, path, (1, 2, 10), (0, 0, -1))
    np.testing.assert_allclose(n, [0, 0, sign], atol=1e-6)


def test_sphere_subdivisions_is_a_parameter(tmp_path):
    path = write(tmp_path, '<shape type="sphere"/>')
    (mesh,) = load_mitsuba_xml(path, sphere_subdivisions=1).meshes
    assert len(mesh.triangles) == 80


OBJ_WITHOUT_NORMALS = """\
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0.2
f 1 2 3
f 1 3 4
"""


@pytest.mark.parametrize("flip", [False, True])
def test_obj_mesh_keeps_mitsubas_normals_and_winding(tmp_path, mi, flip):
    (tmp_path / "quad.obj").write_text(OBJ_WITHOUT_NORMALS)
    flag = '<boolean name="flip_normals" value="true"/>' if flip else ""
    path = write(tmp_path, f"""
        <shape type="obj"><string name="filename" value="quad.obj"/>{flag}
            <transform name="to_world"><translate x="2"/></transform></shape>""")
    (mesh,) = load_quietly(path).meshes
    shape = mi.load_file(str(path), optimize=False).shapes()[0]
    p = mi.traverse(shape)
    np.testing.assert_array_equal(mesh.vertices, np.array(p["vertex_positions"]).reshape(-1, 3))
    assert shape.has_vertex_normals()  # Mitsuba computes them for an OBJ without vn lines
    sign = -1 if flip else 1
    np.testing.assert_allclose(mesh.normals, sign * np.array(p["vertex_normals"]).reshape(-1, 3), atol=1e-6)
    n = mitsuba_normal_at(mi, path, (2.7, 0.2, 5), (0, 0, -1))  # a point of the first triangle
    assert float(face_normal(mesh, 0) @ n) > 0.99


def test_mesh_without_mitsuba_vertex_normals_gets_none(tmp_path):
    (tmp_path / "quad.obj").write_text(OBJ_WITHOUT_NORMALS)
    path = write(tmp_path, """
        <shape type="obj"><string name="filename" value="quad.obj"/><boolean name="face_normals" value="true"/></shape>""")
    (mesh,) = load_quietly(path).meshes
    assert mesh.normals is None and mesh.source == "mitsuba:obj"


# -- BSDFs and emitters ---------------------------------------------------------------------


def test_diffuse_and_twosided_become_classic_materials(tmp_path):
    path = write(tmp_path, """
        <bsdf type="twosided" id="paint">
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.4, 0.6"/></bsdf>
        </bsdf>
        <shape type="rectangle"><ref id="paint"/></shape>
        <shape type="sphere"><bsdf type="diffuse"><float name="reflectance" value="0.3"/></bsdf></shape>
        <shape type="sphere" id="ball"><ref id="paint"/></shape>
        <shape type="sphere"/>""")
    scene = load_quietly(path)
    assert list(scene.materials) == ["paint", "bsdf1", "bsdf2"]
    paint, grey, default = scene.materials.values()
    np.testing.assert_array_equal(paint.kd, [0.2, 0.4, 0.6])
    assert paint.two_sided is True
    np.testing.assert_array_equal(grey.kd, [0.3, 0.3, 0.3])
    assert grey.two_sided is False
    np.testing.assert_array_equal(default.kd, [0.5, 0.5, 0.5])  # Mitsuba's default BSDF
    for m in (paint, grey, default):
        np.testing.assert_array_equal(m.ka, 0)
        np.testing.assert_array_equal(m.ks, 0)
        np.testing.assert_array_equal(m.kt, 0)
    assert [(m.name, m.material, m.material_index) for m in scene.meshes] == [
        ("shape0", "paint", 0), ("shape1", "bsdf1", 1), ("ball", "paint", 0), ("shape3", "bsdf2", 2)
    ]


def test_point_and_directional_lights_carry_pi_times_intensity(tmp_path):
    path = write(tmp_path, """
        <emitter type="point">
            <point name="position" value="0,30,0"/><rgb name="intensity" value="10, 20, 30"/>
        </emitter>
        <emitter type="point"><transform name="to_world"><translate value="4,50,6"/></transform>
            <float name="intensity" value="5"/></emitter>
        <emitter type="directional"><vector name="direction" value="1,-1,0"/><rgb name="irradiance" value="2"/></emitter>
        <shape type="rectangle"/>""")
    point, moved, directional = load_quietly(path).lights
    assert point.type == "point" and point.attenuation == (0.0, 0.0, 1.0)
    np.testing.assert_allclose(point.intensity, np.array([10, 20, 30]) / math.pi)
    np.testing.assert_array_equal(point.position, [0, 30, 0])
    np.testing.assert_array_equal(moved.position, [4, 50, 6])
    np.testing.assert_allclose(moved.intensity, 5 / math.pi)
    assert directional.type == "directional"
    np.testing.assert_allclose(directional.intensity, 2 / math.pi)
    np.testing.assert_allclose(directional.direction, np.array([1, -1, 0]) / math.sqrt(2), atol=1e-7)


def test_point_light_near_a_surface_warns_naming_the_file(tmp_path):
    # 0.5 above the centre of a 20 x 20 floor: every vertex is 14 away, the surface 0.5.
    path = write(tmp_path, """
        <shape type="rectangle"><transform name="to_world"><scale value="10"/></transform></shape>
        <emitter type="point"><point name="position" value="0,0,0.5"/></emitter>""")
    with pytest.warns(MitsubaImportWarning, match=r"emitter\[0\].*0\.5 from mesh 'shape0'") as record:
        scenes.load(path)
    assert str(path) in str(record[0].message) and "min(1, 1/d^2)" in str(record[0].message)


def test_point_light_far_from_every_surface_does_not_warn(tmp_path):
    path = write(tmp_path, """
        <shape type="rectangle"><transform name="to_world"><scale value="10"/></transform></shape>
        <emitter type="point"><point name="position" value="3,4,1.01"/></emitter>""")
    assert len(load_quietly(path).lights) == 1


def test_distance_to_triangles():
    v = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0]])
    t = np.array([[0, 1, 2]])
    assert distance_to_triangles(np.array([0.5, 0.5, -3.0]), v, t) == pytest.approx(3.0)  # over the face
    assert distance_to_triangles(np.array([1.0, -1.0, 0.0]), v, t) == pytest.approx(1.0)  # past an edge
    assert distance_to_triangles(np.array([-3.0, -4.0, 0.0]), v, t) == pytest.approx(5.0)  # past a corner
    assert distance_to_triangles(np.zeros(3), v, t[:0]) == math.inf


# -- the process and the result -------------------------------------------------------------


def test_defaults_pass_through_and_the_variant_is_restored(tmp_path):
    path = write(tmp_path, """
        <default name="r" value="0.25"/>
        <shape type="sphere"><float name="radius" value="$r"/></shape>""")
    previous = mitsuba.variant()
    mitsuba.set_variant("scalar_spectral")
    try:
        (mesh,) = load_quietly(path).meshes
        assert mitsuba.variant() == "scalar_spectral"
    finally:
        if previous is not None:
            mitsuba.set_variant(previous)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), 0.25)


def plain_values(value) -> bool:
    """Only numpy arrays and Python values, nothing of Mitsuba's."""
    if dataclasses.is_dataclass(value):
        return all(plain_values(getattr(value, f.name)) for f in dataclasses.fields(value))
    if isinstance(value, dict):
        return all(plain_values(k) and plain_values(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(plain_values(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "fi" and bool(np.all(np.isfinite(value)))
    return value is None or type(value) in (bool, int, float, str)


def test_result_holds_only_numpy_and_python_values(tmp_path):
    path = write(tmp_path, """
        <shape type="sphere"/><shape type="rectangle"><bsdf type="twosided"><bsdf type="diffuse"/></bsdf></shape>
        <emitter type="point"><point name="position" value="0,0,9"/></emitter>
        <emitter type="directional"/>""")
    scene = load_quietly(path)
    assert plain_values(scene)
    assert scene.path == str(path) and scene.text == path.read_text()
    assert scene.effects() is not None  # the model's own analysis runs on it


# -- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "body, field, problem",
    [
        ('<shape type="sphere"/><shape type="cube"/>', "shape[1]",
         "plugin type 'cube' is not in the importable subset (obj, ply, rectangle, sphere)"),
        ('<shape type="sphere"><bsdf type="plastic"/></shape>', "shape[0].bsdf", "plugin type 'plastic'"),
        ('<shape type="sphere"><bsdf type="twosided"><bsdf type="conductor"/></bsdf></shape>', "shape[0].bsdf.bsdf",
         "plugin type 'conductor'"),
        ('<shape type="sphere"><bsdf type="twosided"><bsdf type="diffuse"/>'
         '<bsdf type="diffuse"><rgb name="reflectance" value="0.1"/></bsdf></bsdf></shape>', "shape[0].bsdf",
         "different front and back"),
        ('<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="checkerboard"/></bsdf></shape>',
         "shape[0].bsdf.reflectance", "'checkerboard' is not a constant colour"),
        ('<shape type="sphere"><emitter type="area"/></shape>', "shape[0].emitter", "area emitter ('area')"),
        ('<emitter type="point"/><emitter type="spot"/>', "emitter[1]",
         "plugin type 'spot' is not in the importable subset (point, directional)"),
        ('<emitter type="constant"/>', "emitter[0]", "plugin type 'constant'"),
        ('<shape type="sphere"><transform name="to_world"><scale x="1" y="2" z="1"/></transform></shape>',
         "shape[0].to_world", "uniformly"),
    ],
)
def test_outside_the_subset_names_the_plugin(tmp_path, body, field, problem):
    path = write(tmp_path, body)
    with pytest.raises(SceneError) as info:
        scenes.load(path)
    assert info.value.file == str(path) and info.value.field == field
    assert problem in info.value.problem


@pytest.mark.parametrize(
    "sensor_xml, field, problem",
    [
        ('<sensor type="orthographic"/>', "sensor", "plugin type 'orthographic' is not in the importable subset"),
        ("", "sensor", "0 sensors"),
        (SENSOR + SENSOR, "sensor", "2 sensors"),
        ("""<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="32"/>
            <integer name="height" value="32"/><integer name="crop_width" value="8"/>
            <integer name="crop_height" value="8"/></film></sensor>""", "sensor.film", "crop window"),
        ("""<sensor type="perspective"><transform name="to_world"><scale x="-1"/></transform></sensor>""",
         "sensor.to_world", "mirrored"),
    ],
)
def test_unimportable_sensors(tmp_path, sensor_xml, field, problem):
    with pytest.raises(SceneError) as info:
        scenes.load(write(tmp_path, '<shape type="sphere"/>', sensor=sensor_xml))
    assert info.value.field == field and problem in info.value.problem


def test_mitsuba_parser_errors_become_scene_errors(tmp_path):
    bad_xml = tmp_path / "broken.xml"
    bad_xml.write_text('<scene version="3.0.0"><shape type="sphere"></scene>')
    with pytest.raises(SceneError) as info:
        scenes.load(bad_xml)
    assert info.value.file == str(bad_xml) and info.value.field == ""
    assert info.value.problem.startswith("Mitsuba could not load it: ") and "tags mismatch" in info.value.problem
    assert "\n" not in str(info.value)

    unknown = write(tmp_path, '<shape type="cube2"/>', name="unknown.xml")
    with pytest.raises(SceneError, match='Plugin "cube2" not found'):
        scenes.load(unknown)


def test_missing_file_is_reported_like_a_toml_file(tmp_path):
    with pytest.raises(SceneError) as xml:
        scenes.load(tmp_path / "nope.xml")
    with pytest.raises(SceneError) as toml:
        scenes.load(tmp_path / "nope.toml")
    assert (xml.value.field, xml.value.problem) == (toml.value.field, toml.value.problem) == ("", "no such scene file")
    assert xml.value.file == str(tmp_path / "nope.xml")
