"""Loading good scene files: defaults, conversions, mesh files, effects, the bundled library."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from crossrender.scenes import SceneError, load, loads

from crossrender import scenes

PROJECT = Path(__file__).resolve().parents[2]
MITSUBA_MESHES = PROJECT.parent / "shared" / "data" / "mitsuba-data" / "common" / "meshes"

MINIMAL = """
name = "minimal"
[camera]
eye = [0, 0, 5]
target = [0, 0, 0]
"""


def scene(body: str = "", head: str = MINIMAL, **kwargs) -> scenes.Scene:
    return loads(head + textwrap.dedent(body), **kwargs)


def shared_mesh(name: str) -> Path:
    path = MITSUBA_MESHES / name
    if not path.is_file():
        pytest.skip(f"shared test data not present: {path} (the mitsuba-data checkout under ../shared/data)")
    return path


# -- defaults (SCENE_FORMAT.md) -----------------------------------------------------


def test_minimal_scene_has_the_format_defaults():
    s = scene()
    assert s.name == "minimal" and s.description == ""
    c = s.camera
    assert np.array_equal(c.up, [0, 1, 0])
    assert (c.projection, c.fov_y, c.ortho_height) == ("perspective", 45.0, None)
    assert (c.width, c.height, c.near, c.far) == (512, 512, 0.1, 1000.0)
    r = s.render
    assert (r.method, r.shading, r.specular) == ("zbuffer", "phong", "blinn")
    assert r.samples is None and r.resolved_samples == 1
    assert (r.shading_rate, r.depth) == ("fragment", "float64")
    assert np.array_equal(r.background, np.zeros(3))
    assert s.effect_switches == scenes.EffectSwitches(True, True, True, True, True)
    assert np.array_equal(s.ambient, np.zeros(3))
    assert s.shadows == scenes.ShadowSettings(resolution=1024, bias=None, slope_bias=None, filter=1)
    assert s.materials == {} and s.meshes == [] and s.lights == [] and s.tolerances == {}


def test_abuffer_defaults_to_16_samples():
    assert scene("[render]\nmethod = 'abuffer'\n").render.resolved_samples == 16
    assert scene("[render]\nmethod = 'abuffer'\nsamples = 4\n").render.resolved_samples == 4


def test_material_defaults_and_grey_colours():
    s = scene(
        """
        [[materials]]
        name = "plain"
        [[materials]]
        name = "grey"
        ka = 0.25
        kd = 0.5
        ks = 1
        kt = [0.1, 0.2, 0.3]
        fresnel = 0.04
        two_sided = false
        shininess = 8
        """
    )
    plain, grey = s.materials["plain"], s.materials["grey"]
    assert np.array_equal(plain.ka, [1, 1, 1]) and np.array_equal(plain.kd, [0.8, 0.8, 0.8])
    assert np.array_equal(plain.ks, [0, 0, 0]) and np.array_equal(plain.kt, [0, 0, 0])
    assert (plain.shininess, plain.fresnel, plain.two_sided, plain.opaque) == (32.0, None, True, True)
    for colour, value in ((grey.ka, 0.25), (grey.kd, 0.5), (grey.ks, 1.0)):
        assert colour.shape == (3,) and colour.dtype == np.float64
        assert np.array_equal(colour, [value] * 3)
    assert np.array_equal(grey.kt, [0.1, 0.2, 0.3]) and not grey.opaque
    assert (grey.fresnel, grey.two_sided) == (0.04, False)
    assert isinstance(grey.shininess, float) and grey.shininess == 8.0
    assert list(s.materials) == ["plain", "grey"]  # file order


def test_integer_numbers_become_floats():
    s = loads('name = "ints"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nfov_y = 50\nnear = 1\nfar = 10\n')
    assert isinstance(s.camera.fov_y, float) and s.camera.fov_y == 50.0
    assert s.camera.eye.dtype == np.float64 and s.camera.near == 1.0


def test_orthographic_camera():
    s = loads('name = "o"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nprojection = "orthographic"\northo_height = 4\n')
    assert s.camera.projection == "orthographic" and s.camera.ortho_height == 4.0


def test_background_and_ambient_colours():
    s = scene("[render]\nbackground = 0.5\n[ambient]\nintensity = [0.1, 0.2, 0.3]\n")
    assert np.array_equal(s.render.background, [0.5, 0.5, 0.5])
    assert np.array_equal(s.ambient, [0.1, 0.2, 0.3]) and s.ambient.dtype == np.float64


def test_path_and_text_are_kept(tmp_path):
    text = MINIMAL
    assert loads(text).path is None
    assert loads(text).text == text
    file = tmp_path / "scene.toml"
    file.write_text(text)
    s = load(file)
    assert s.path == str(file) and s.text == text
    assert load(str(file)).path == str(file)


def test_tolerances_are_a_plain_dict():
    s = scene("[tolerances]\nvisibility_agreement = 1\nradiance_rel_p999 = 1e-4\n[tolerances.mitsuba]\nradiance_rel_p999 = 1e-3\n")
    assert s.tolerances == {
        "visibility_agreement": 1,
        "radiance_rel_p999": 1e-4,
        "mitsuba": {"radiance_rel_p999": 1e-3},
    }


# -- meshes -------------------------------------------------------------------------

MATERIAL = '[[materials]]\nname = "m"\n'


def test_inline_mesh_is_fan_triangulated_with_polygon_map():
    s = scene(
        MATERIAL
        + """
        [[meshes]]
        name = "floor"
        material = "m"
        vertices = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1], [0, 1, 0]]
        faces = [[0, 3, 2, 1], [0, 1, 4]]
        """
    )
    (mesh,) = s.meshes
    assert mesh.triangles.dtype == np.int64 and mesh.vertices.dtype == np.float64
    assert mesh.triangles.tolist() == [[0, 3, 2], [0, 2, 1], [0, 1, 4]]
    assert mesh.triangle_polygon.tolist() == [0, 0, 1]
    assert (mesh.normals, mesh.closed, mesh.source, mesh.material, mesh.material_index) == (
        None,
        False,
        "inline",
        "m",
        0,
    )
    # The floor polygon [0, 3, 2, 1] runs counter-clockwise seen from +y.
    v = mesh.vertices
    t = mesh.triangles[0]
    assert np.cross(v[t[1]] - v[t[0]], v[t[2]] - v[t[0]])[1] > 0


def test_inline_normals_are_normalised_and_empty_means_none():
    body = MATERIAL + """
        [[meshes]]
        name = "tri"
        material = "m"
        vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
        faces = [[0, 1, 2]]
        normals = {normals}
        """
    s = scene(body.format(normals="[[0, 0, 2], [0, 0, 1], [0, 3, 4]]"))
    assert np.allclose(s.meshes[0].normals, [[0, 0, 1], [0, 0, 1], [0, 0.6, 0.8]])
    assert scene(body.format(normals="[]")).meshes[0].normals is None


@pytest.mark.parametrize(
    "source, closed",
    [
        ("sphere = { center = [0, 0, 0], radius = 1, subdivisions = 1 }", False),
        ("box = { min = [0, 0, 0], max = [1, 1, 1] }", False),
        ("box = { min = [0, 0, 0], max = [1, 1, 1] }\nclosed = true", True),
        ("quad = { center = [0, 0, 0], normal = [0, 1, 0], size = [1, 1] }", False),
        ("vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1, 2]]", False),
        ("sphere = { center = [0, 0, 0], radius = 1, subdivisions = 1 }\nclosed = false", False),
        ("quad = { center = [0, 0, 0], normal = [0, 1, 0], size = [1, 1] }\nclosed = true", True),
    ],
)
def test_closed_defaults_to_false_for_every_source(source, closed):
    s = scene(MATERIAL + f'[[meshes]]\nname = "x"\nmaterial = "m"\n{source}\n')
    assert s.meshes[0].closed is closed


def test_procedural_sources_and_material_index():
    s = scene(
        MATERIAL
        + """
        [[materials]]
        name = "n"
        [[meshes]]
        name = "ball"
        material = "n"
        sphere = { center = [0, 1, 0], radius = 2, subdivisions = 2 }
        [[meshes]]
        name = "crate"
        material = "m"
        box = { min = [0, 0, 0], max = [1, 2, 3] }
        [[meshes]]
        name = "wall"
        material = "n"
        quad = { center = [0, 0, -3], normal = [0, 0, 1], size = [4, 2] }
        """
    )
    ball, crate, wall = s.meshes
    assert (ball.source, crate.source, wall.source) == ("sphere", "box", "quad")
    assert (ball.material_index, crate.material_index, wall.material_index) == (1, 0, 1)
    assert len(ball.triangles) == 320 and ball.normals is not None
    assert np.allclose(np.linalg.norm(ball.vertices - [0, 1, 0], axis=1), 2.0)
    assert len(crate.triangles) == 12 and crate.normals is None
    assert np.allclose(wall.vertices[:, 2], -3) and np.ptp(wall.vertices[:, 0]) == pytest.approx(4)
    assert s.triangle_count == 320 + 12 + 2


def test_mesh_transform_scale_rotate_translate():
    s = scene(
        MATERIAL
        + """
        [[meshes]]
        name = "tri"
        material = "m"
        vertices = [[1, 1, 0], [2, 1, 0], [1, 2, 0]]
        faces = [[0, 1, 2]]
        [meshes.transform]
        scale = [2, 3, 1]
        rotate = [90, 0, 0, 1]
        translate = [1, 1, 1]
        """
    )
    # (1, 1, 0) -> scale (2, 3, 0) -> rotate 90 about z (-3, 2, 0) -> translate (-2, 3, 1)
    assert np.allclose(s.meshes[0].vertices[0], [-2, 3, 1])
    assert np.allclose(s.meshes[0].vertices[1], [-2, 5, 1])  # (2,1,0) -> (4,3,0) -> (-3,4,0) -> (-2,5,1)


def test_mirroring_transform_keeps_the_box_front_outward():
    s = scene(
        MATERIAL
        + """
        [[meshes]]
        name = "crate"
        material = "m"
        box = { min = [-1, -1, -1], max = [1, 1, 1] }
        transform = { scale = [-1, 2, 1], translate = [0, 0, -4] }
        """
    )
    m = s.meshes[0]
    v0, v1, v2 = (m.vertices[m.triangles[:, k]] for k in range(3))
    ng = np.cross(v1 - v0, v2 - v0)
    centroids = (v0 + v1 + v2) / 3
    assert np.all(np.sum(ng * (centroids - [0, 0, -4]), axis=1) > 0)


# -- mesh files ---------------------------------------------------------------------

PLY_WITH_NORMALS = """ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
property float nx
property float ny
property float nz
element face 1
property list uchar int vertex_indices
end_header
0 0 0 0 0 2
1 0 0 0 0 1
1 1 0 0 0 1
0 1 0 0 0 1
4 0 1 2 3
"""

PLY_WITHOUT_NORMALS = """ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
1 1 0
0 1 0
4 0 1 2 3
"""


def mesh_scene(file: str, extra: str = "") -> str:
    return MINIMAL + MATERIAL + f'[[meshes]]\nname = "file"\nmaterial = "m"\nfile = "{file}"\n{extra}'


def test_mesh_file_is_relative_to_the_scene_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "quad.ply").write_text(PLY_WITH_NORMALS)
    (tmp_path / "scene.toml").write_text(mesh_scene("meshes/quad.ply"))
    m = load(tmp_path / "scene.toml").meshes[0]
    assert m.source == "file:meshes/quad.ply" and m.closed is False
    assert m.vertices.shape == (4, 3) and len(m.triangles) == 2
    assert m.triangle_polygon.tolist() == [0, 1]
    # The file's normals, normalised (the first is (0, 0, 2) in the file).
    assert np.allclose(m.normals, [[0, 0, 1]] * 4)


def test_loads_uses_base_dir_for_mesh_files(tmp_path):
    (tmp_path / "flat.ply").write_text(PLY_WITHOUT_NORMALS)
    m = loads(mesh_scene("flat.ply"), base_dir=tmp_path).meshes[0]
    assert m.normals is None  # trimesh would compute some; the file has none
    assert len(m.triangles) == 2
    with pytest.raises(SceneError):
        loads(mesh_scene("flat.ply"), base_dir=tmp_path / "elsewhere")


def test_obj_face_order_survives_usemtl(tmp_path):
    (tmp_path / "m.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
        "usemtl a\nf 1 2 3\nusemtl b\nf 1 3 4\nusemtl a\nf 1 4 5\n"
    )
    m = loads(mesh_scene("m.obj"), base_dir=tmp_path).meshes[0]
    tris = m.vertices[m.triangles]
    expected = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]], float)[[[0, 1, 2], [0, 2, 3], [0, 3, 4]]]
    assert np.array_equal(tris, expected)


def test_mesh_file_with_transform(tmp_path):
    (tmp_path / "flat.ply").write_text(PLY_WITH_NORMALS)
    text = mesh_scene("flat.ply", "transform = { rotate = [90, 1, 0, 0] }\n")
    m = loads(text, base_dir=tmp_path).meshes[0]
    assert np.allclose(m.normals, [[0, -1, 0]] * 4)  # +z rotated 90 degrees about x


def test_shared_bunny_ply():
    m = loads(mesh_scene(str(shared_mesh("bunny_lowres.ply")))).meshes[0]
    assert m.vertices.shape == (453, 3) and m.triangles.shape == (948, 3)
    assert m.normals is None
    assert m.triangle_polygon.tolist() == list(range(948))
    assert m.triangles.dtype == np.int64 and m.vertices.dtype == np.float64


def test_shared_teapot_ply():
    m = loads(mesh_scene(str(shared_mesh("teapot.ply")))).meshes[0]
    assert m.vertices.shape == (1177, 3) and m.triangles.shape == (2256, 3)
    assert m.normals is None


def test_shared_sphere_obj_keeps_its_vertex_normals():
    m = loads(mesh_scene(str(shared_mesh("sphere.obj")))).meshes[0]
    assert len(m.triangles) == 32512  # the file's 32512 `f` lines, in order
    assert m.normals is not None and m.normals.shape == m.vertices.shape
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
    radial = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    assert np.min(np.sum(m.normals * radial, axis=1)) > 0.999  # a unit sphere's smooth normals


def test_shared_rectangle_obj_keeps_vertex_and_face_order():
    m = loads(mesh_scene(str(shared_mesh("rectangle.obj")))).meshes[0]
    # The file: v (-1,-1,0) (1,-1,0) (-1,1,0) (1,1,0); f 2 3 1, f 2 4 3 (1-based).
    assert np.array_equal(m.vertices, [[-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]])
    assert m.triangles.tolist() == [[1, 2, 0], [1, 3, 2]]
    assert m.normals is None


# -- lights -------------------------------------------------------------------------


def test_light_defaults_and_conversions():
    s = scene(
        """
        [shadows]
        resolution = 512
        bias = 0.01
        [[lights]]
        type = "point"
        position = [1, 2, 3]
        [[lights]]
        type = "directional"
        direction = [0, -2, 0]
        intensity = [0.5, 0.25, 1]
        casts_shadows = false
        [[lights]]
        type = "spot"
        position = [0, 5, 0]
        direction = [0, 0, -3]
        attenuation = [1, 0, 0]
        shadow = { bias = 1e-4, filter = 3 }
        [[lights]]
        type = "spot"
        position = [0, 5, 0]
        direction = [0, -1, 0]
        exponent = 10
        cutoff = 30
        flaps = { x = [-1, 1], z = [0.5, 4] }
        """
    )
    point, directional, spot, barn = s.lights
    assert point.type == "point" and np.array_equal(point.position, [1, 2, 3])
    assert np.array_equal(point.intensity, [1, 1, 1]) and point.direction is None
    assert point.attenuation == (0.0, 0.0, 1.0) and all(isinstance(a, float) for a in point.attenuation)
    assert point.casts_shadows is True and point.shadow is None
    assert np.array_equal(directional.direction, [0, -1, 0])  # normalised
    assert np.array_equal(directional.intensity, [0.5, 0.25, 1]) and directional.position is None
    assert directional.casts_shadows is False
    assert np.array_equal(spot.direction, [0, 0, -1]) and spot.attenuation == (1.0, 0.0, 0.0)
    assert (spot.exponent, spot.cutoff, spot.flaps) == (1.0, 90.0, None)
    # The override is merged over [shadows].
    assert spot.shadow == scenes.ShadowSettings(resolution=512, bias=1e-4, slope_bias=None, filter=3)
    assert (barn.exponent, barn.cutoff) == (10.0, 30.0)
    assert barn.flaps == scenes.Flaps(x=(-1.0, 1.0), y=None, z=(0.5, 4.0))


def test_spot_frame_matches_scene_format():
    def frame_from_format(direction):
        a = np.asarray(direction, float) / np.linalg.norm(direction)
        u = np.array([0.0, 1.0, 0.0]) if abs(a[1]) <= 0.999 else np.array([1.0, 0.0, 0.0])
        x = np.cross(u, a)
        x /= np.linalg.norm(x)
        return x, np.cross(a, x), a

    for direction in ([0, -1, 0], [0, 1, 0], [1, 2, 3], [0, 0, -1], [0.01, -1, 0], [0.1, -1, 0]):
        s = scene(f"[[lights]]\ntype = 'spot'\nposition = [0, 5, 0]\ndirection = {direction}\n")
        frame = s.lights[0].frame()
        for got, want in zip(frame, frame_from_format(direction)):
            assert np.allclose(got, want, atol=1e-15)
        x, y, a = frame
        assert np.allclose(np.cross(x, y), a)  # right-handed, orthonormal

    # A spot pointing straight down falls back to +x: x' = x cross -y = -z, y' = -y cross -z = +x.
    light = scene("[[lights]]\ntype = 'spot'\nposition = [0, 5, 0]\ndirection = [0, -1, 0]\n").lights[0]
    x, y, a = light.frame()
    assert np.allclose(x, [0, 0, -1]) and np.allclose(y, [1, 0, 0])
    d = np.array([1.0, 0.0, 2.0]) - light.position  # light-frame coordinates of the point (1, 0, 2)
    assert np.allclose([d @ x, d @ y, d @ a], [-2, 1, 5])


# -- effects ------------------------------------------------------------------------

LIT_SPHERE = """
[[materials]]
name = "m"
ka = {ka}
ks = {ks}
[[meshes]]
name = "ball"
material = "m"
sphere = {{ center = [0, 0, 0], radius = 1, subdivisions = 1 }}
[[lights]]
type = "point"
position = [0, 5, 5]
[ambient]
intensity = 0.2
"""


def test_effects_follow_the_scene():
    assert "ambient" in scene(LIT_SPHERE.format(ka=1, ks=0.5)).effects()
    no_ambient = scene(LIT_SPHERE.format(ka=0, ks=0.5)).effects()
    assert "ambient" not in no_ambient and "ambient" in no_ambient.absent
    assert "specular" in scene(LIT_SPHERE.format(ka=1, ks=0.5)).effects()
    assert "specular" not in scene(LIT_SPHERE.format(ka=1, ks=0)).effects()
    assert "diffuse" in no_ambient and "attenuation" in no_ambient


def test_effects_table_switches_off_specular():
    s = scene(LIT_SPHERE.format(ka=1, ks=0.5) + "[effects]\nspecular = false\n")
    assert s.effect_switches.specular is False
    effects = s.effects()
    assert "specular" not in effects
    assert effects.absent["specular"] == "switched off in [effects]"


# -- the bundled library ------------------------------------------------------------

BUNDLED = scenes.bundled_scenes()


def test_bundled_scene_list():
    names = [p.name for p in BUNDLED]
    assert names == sorted(names)
    assert set(names) >= {
        "backface-polyhedron.toml",
        "spheres-kd.toml",
        "spheres-ka-kd.toml",
        "phong-exponents-phong.toml",
        "phong-exponents-blinn.toml",
        "coloured-lights.toml",
        "blue-surface.toml",
        "scanline-fig-13-10.toml",
        "scanline-interpenetrating.toml",
        "scanline-cyclic-overlap.toml",
    }
    assert all(p.parent == scenes.library_dir() for p in BUNDLED)


def test_bundled_scenes_exclude_hard(tmp_path, monkeypatch):
    (tmp_path / "hard").mkdir()
    (tmp_path / "hard" / "edge.toml").write_text(MINIMAL)
    (tmp_path / "b.toml").write_text(MINIMAL)
    (tmp_path / "a.toml").write_text(MINIMAL)
    monkeypatch.setattr(scenes, "library_dir", lambda: tmp_path)
    assert scenes.bundled_scenes() == [tmp_path / "a.toml", tmp_path / "b.toml"]


def point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance from p to each triangle of (T, 3, 3): the plane inside, else the nearest edge."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = np.sum((p - a) * n, axis=1)
    q = p - h[:, None] * n
    inside = np.ones(len(tri), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.sum(np.cross(v - u, q - u) * n, axis=1) >= 0
    best = np.where(inside, np.abs(h), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        t = np.clip(np.sum((p - u) * (v - u), axis=1) / np.sum((v - u) ** 2, axis=1), 0, 1)
        best = np.minimum(best, np.linalg.norm(p - (u + t[:, None] * (v - u)), axis=1))
    return best


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_scene_loads_and_is_well_posed(path):
    s = load(path)
    assert s.name == path.stem
    assert s.description and "\n" not in s.description
    c = s.camera
    assert c.projection == "perspective" and 5 <= c.fov_y <= 60
    assert c.width * c.height <= 320 * 256
    assert s.lights and s.meshes
    # Point lights at least 1 from every surface (where the Mitsuba mapping is exact).
    for light in s.lights:
        if light.type == "point":
            for mesh in s.meshes:
                d = point_triangle_distance(light.position, mesh.vertices[mesh.triangles])
                assert d.min() >= 1.0, f"{light.position} is {d.min():.2f} from {mesh.name}"
    # Every object (the floor quad aside) is in front of the camera and inside the frame.
    u, v, w = c.basis()
    tan = np.tan(np.radians(c.fov_y) / 2)
    for mesh in s.meshes:
        if mesh.source == "quad":
            continue
        rel = mesh.vertices - c.eye
        depth = -(rel @ w)
        assert np.all(depth > c.near)
        x = (rel @ u) / (depth * tan * c.aspect)
        y = (rel @ v) / (depth * tan)
        assert np.all(np.abs(x) < 1) and np.all(np.abs(y) < 1), mesh.name


def test_library_contents():
    lib = {p.stem: load(p) for p in BUNDLED}
    kd = lib["spheres-kd"]
    assert [float(kd.materials[m.material].kd[0]) for m in kd.meshes] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert all(not np.any(m.ka) for m in kd.materials.values()) and not np.any(kd.ambient)
    assert all(len(m.triangles) == 20 * 4**3 for m in kd.meshes)
    assert "ambient" not in kd.effects()

    grid = lib["spheres-ka-kd"]
    assert len(grid.meshes) == 9 and np.allclose(grid.ambient, 0.3)
    pairs = {(float(m.ka[0]), float(m.kd[0])) for m in grid.materials.values()}
    assert len(pairs) == 9 and len({ka for ka, _ in pairs}) == 3 and len({kd for _, kd in pairs}) == 3

    for form in ("phong", "blinn"):
        ph = lib[f"phong-exponents-{form}"]
        assert ph.render.specular == form
        assert [ph.materials[m.material].shininess for m in ph.meshes] == [1, 8, 32, 128, 512]
        assert all(np.allclose(m.ks, 0.6) for m in ph.materials.values())

    cl = lib["coloured-lights"]
    points = [light for light in cl.lights if light.type == "point"]
    assert [tuple(np.sign(light.intensity)) for light in points] == [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    assert [light.attenuation for light in points] == [(1, 0, 0.05), (0, 0.5, 0), (0, 0, 1)]
    assert any(light.type == "directional" for light in cl.lights)
    assert any(m.source == "quad" for m in cl.meshes)

    blue = lib["blue-surface"].material_list[0]
    assert np.array_equal(blue.kd, [0, 0, 0.8]) and np.array_equal(blue.ka, [0, 0, 0.2])
    assert np.all(lib["blue-surface"].ambient > 0)

    bf = lib["backface-polyhedron"]
    assert all(m.closed for m in bf.meshes) and len(bf.lights) == 1
    box = next(m for m in bf.meshes if m.source == "box")
    v0, v1, v2 = (box.vertices[box.triangles[:, k]] for k in range(3))
    front = np.sum((v0 - bf.camera.eye) * np.cross(v1 - v0, v2 - v0), axis=1) < 0  # the seed's V . N test
    assert len(set(box.triangle_polygon[front].tolist())) == 3  # three faces of the box face the camera


def test_loading_is_deterministic():
    path = BUNDLED[0]
    a, b = load(path), load(path)
    for ma, mb in zip(a.meshes, b.meshes):
        assert np.array_equal(ma.vertices, mb.vertices) and np.array_equal(ma.triangles, mb.triangles)


def test_a_trimesh_scene_of_several_parts_is_concatenated_in_order(tmp_path, monkeypatch):
    import trimesh

    first = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False)
    second = trimesh.Trimesh([[0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]], [[0, 1, 2], [1, 3, 2]], process=False)
    monkeypatch.setattr(trimesh, "load", lambda *args, **kwargs: trimesh.Scene([first, second]))
    (tmp_path / "two.ply").write_text(PLY_WITHOUT_NORMALS)
    m = loads(mesh_scene("two.ply"), base_dir=tmp_path).meshes[0]
    assert m.vertices.shape == (7, 3)
    assert m.triangles.tolist() == [[0, 1, 2], [3, 4, 5], [4, 6, 5]]
    assert m.normals is None
