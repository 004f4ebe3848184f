"""Bad scene files: every one is a SceneError naming the file and the exact field path.

DESIGN.md: "Bad input gets a SceneError naming the file, the field path and what is
wrong"; str(err) is "<file>: <field.path>: <problem>", one line.
"""

from __future__ import annotations

import pytest
from crossrender.scenes import SceneError, load, loads

FILE = "bad.toml"
SPHERE = "sphere = { center = [0, 0, 0], radius = 1, subdivisions = 1 }"
POINT = 'type = "point"\nposition = [0, 5, 5]'
DIRECTIONAL = 'type = "directional"\ndirection = [0, -1, 0]'
SPOT = 'type = "spot"\nposition = [0, 5, 0]\ndirection = [0, -1, 0]'
TRIANGLE = "vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1, 2]]"
SECOND_MESH = '\n[[meshes]]\nname = "b"\nmaterial = "m"\n'


def scene_text(
    top: str = "",
    eye: str = "[0, 0, 5]",
    target: str = "[0, 0, 0]",
    camera: str = "",
    render: str = "",
    material: str = "",
    mesh: str = SPHERE,
    light: str = POINT,
    extra: str = "",
) -> str:
    """A valid scene, with one part replaced; `extra` must start with a table header."""
    return f"""{top}
name = "bad"
[camera]
eye = {eye}
target = {target}
{camera}
[render]
{render}
[[materials]]
name = "m"
{material}
[[meshes]]
name = "a"
material = "m"
{mesh}
[[lights]]
{light}
{extra}
"""


def test_the_template_itself_is_valid():
    s = loads(scene_text(), path=FILE)
    assert s.name == "bad" and len(s.meshes) == 1 and len(s.lights) == 1


CASES = [
    # -- unknown keys (typos) --
    ("unknown-top-level", "nmae", dict(top='nmae = "x"')),
    ("unknown-table", "extras", dict(extra="[extras]\na = 1")),
    ("unknown-camera-key", "camera.fovy", dict(camera="fovy = 40")),
    ("unknown-render-key", "render.methd", dict(render='methd = "zbuffer"')),
    ("unknown-material-key", "materials[0].colour", dict(material="colour = 1")),
    ("unknown-mesh-key", "meshes[0].closd", dict(mesh=SPHERE + "\nclosd = true")),
    ("unknown-sphere-key", "meshes[0].sphere.segments", dict(mesh="sphere = { center = [0, 0, 0], radius = 1, subdivisions = 1, segments = 8 }")),
    ("unknown-transform-key", "meshes[0].transform.rotation", dict(mesh=SPHERE + "\n[meshes.transform]\nrotation = [0, 0, 1, 0]")),
    ("unknown-light-key", "lights[0].colour", dict(light=POINT + "\ncolour = 1")),
    ("unknown-effects-key", "effects.shadow", dict(extra="[effects]\nshadow = false")),
    ("unknown-shadows-key", "shadows.size", dict(extra="[shadows]\nsize = 5")),
    ("unknown-ambient-key", "ambient.colour", dict(extra="[ambient]\ncolour = 0.1")),
    ("unknown-flaps-key", "lights[0].flaps.w", dict(light=SPOT + "\nflaps = { w = [0, 1] }")),
    ("unknown-shadow-override-key", "lights[0].shadow.size", dict(light=POINT + "\nshadow = { size = 5 }")),
    # -- keys that belong to another light type --
    ("position-on-directional", "lights[0].position", dict(light=DIRECTIONAL + "\nposition = [1, 2, 3]")),
    ("attenuation-on-directional", "lights[0].attenuation", dict(light=DIRECTIONAL + "\nattenuation = [1, 0, 0]")),
    ("cutoff-on-directional", "lights[0].cutoff", dict(light=DIRECTIONAL + "\ncutoff = 30")),
    ("direction-on-point", "lights[0].direction", dict(light=POINT + "\ndirection = [0, -1, 0]")),
    ("exponent-on-point", "lights[0].exponent", dict(light=POINT + "\nexponent = 2")),
    ("flaps-on-point", "lights[0].flaps", dict(light=POINT + "\nflaps = { x = [0, 1] }")),
    ("light-type-missing", "lights[0].type", dict(light="position = [0, 5, 5]")),
    ("light-type-unknown", "lights[0].type", dict(light='type = "area"\nposition = [0, 5, 5]')),
    ("point-without-position", "lights[0].position", dict(light='type = "point"')),
    ("spot-without-direction", "lights[0].direction", dict(light='type = "spot"\nposition = [0, 5, 0]')),
    ("directional-without-direction", "lights[0].direction", dict(light='type = "directional"')),
    # -- wrong types --
    ("string-for-number", "camera.fov_y", dict(camera='fov_y = "45"')),
    ("bool-for-number", "camera.fov_y", dict(camera="fov_y = true")),
    ("bool-for-shininess", "materials[0].shininess", dict(material="shininess = true")),
    ("float-for-int", "camera.width", dict(camera="width = 512.0")),
    ("bool-for-int", "camera.height", dict(camera="height = true")),
    ("date-for-number", "camera.near", dict(camera="near = 1979-05-27")),
    ("number-for-string", "render.method", dict(render="method = 1")),
    ("string-for-bool", "materials[0].two_sided", dict(material='two_sided = "yes"')),
    ("int-for-bool", "lights[0].casts_shadows", dict(light=POINT + "\ncasts_shadows = 1")),
    ("table-for-vector", "camera.eye", dict(eye="{ x = 0 }")),
    ("string-in-vector", "camera.eye[1]", dict(eye='[0, "0", 5]')),
    ("short-vector", "camera.eye", dict(eye="[0, 5]")),
    ("long-vector", "camera.target", dict(target="[0, 0, 0, 1]")),
    ("string-colour", "materials[0].kd", dict(material='kd = "red"')),
    ("short-colour", "materials[0].kd", dict(material="kd = [0.5, 0.5]")),
    ("bool-in-colour", "materials[0].ka", dict(material="ka = [0.5, true, 0.5]")),
    ("string-in-vertices", "meshes[0].vertices[1][0]", dict(mesh='vertices = [[0, 0, 0], ["1", 0, 0], [0, 1, 0]]\nfaces = [[0, 1, 2]]')),
    ("float-face-index", "meshes[0].faces[0][1]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1.0, 2]]")),
    ("number-for-file", "meshes[0].file", dict(mesh="file = 5")),
    ("float-samples", "render.samples", dict(render="samples = 4.0")),
    ("string-scale", "meshes[0].transform.scale", dict(mesh=SPHERE + '\ntransform = { scale = "2" }')),
    ("string-tolerance", "tolerances.visibility_agreement", dict(extra='[tolerances]\nvisibility_agreement = "high"')),
    ("bool-tolerance", "tolerances.mitsuba.radiance_rel_p999", dict(extra="[tolerances.mitsuba]\nradiance_rel_p999 = true")),
    ("table-too-deep-in-tolerances", "tolerances.mitsuba.x", dict(extra="[tolerances.mitsuba.x]\na = 1")),
    # -- NaN and Inf --
    ("nan-fov", "camera.fov_y", dict(camera="fov_y = nan")),
    ("inf-eye", "camera.eye[0]", dict(eye="[inf, 0, 5]")),
    ("inf-far", "camera.far", dict(camera="far = inf")),
    ("nan-grey", "materials[0].kd", dict(material="kd = nan")),
    ("minus-inf-component", "materials[0].ks", dict(material="ks = [0, -inf, 0]")),
    ("nan-position", "lights[0].position[1]", dict(light='type = "point"\nposition = [0, nan, 5]')),
    ("inf-intensity", "lights[0].intensity", dict(light=POINT + "\nintensity = inf")),
    ("nan-attenuation", "lights[0].attenuation[2]", dict(light=POINT + "\nattenuation = [0, 0, nan]")),
    ("nan-vertex", "meshes[0].vertices[1][2]", dict(mesh="vertices = [[0, 0, 0], [1, 0, nan], [0, 1, 0]]\nfaces = [[0, 1, 2]]")),
    ("inf-scale", "meshes[0].transform.scale", dict(mesh=SPHERE + "\ntransform = { scale = inf }")),
    ("nan-translate", "meshes[0].transform.translate[0]", dict(mesh=SPHERE + "\ntransform = { translate = [nan, 0, 0] }")),
    ("nan-radius", "meshes[0].sphere.radius", dict(mesh="sphere = { center = [0, 0, 0], radius = nan, subdivisions = 1 }")),
    ("inf-ambient", "ambient.intensity", dict(extra="[ambient]\nintensity = inf")),
    ("nan-bias", "shadows.bias", dict(extra="[shadows]\nbias = nan")),
    ("nan-background", "render.background", dict(render="background = [0, nan, 0]")),
    ("nan-tolerance", "tolerances.radiance_rel_p999", dict(extra="[tolerances]\nradiance_rel_p999 = nan")),
    ("inf-scoped-tolerance", "tolerances.mitsuba.radiance_rel_p999", dict(extra="[tolerances.mitsuba]\nradiance_rel_p999 = inf")),
    # -- camera ranges --
    ("fov-zero", "camera.fov_y", dict(camera="fov_y = 0")),
    ("fov-180", "camera.fov_y", dict(camera="fov_y = 180")),
    ("fov-negative", "camera.fov_y", dict(camera="fov_y = -10")),
    ("width-zero", "camera.width", dict(camera="width = 0")),
    ("width-too-large", "camera.width", dict(camera="width = 32769")),
    ("height-zero", "camera.height", dict(camera="height = 0")),
    ("near-zero", "camera.near", dict(camera="near = 0")),
    ("near-negative", "camera.near", dict(camera="near = -1")),
    ("near-equals-far", "camera.far", dict(camera="near = 10\nfar = 10")),
    ("near-beyond-far", "camera.far", dict(camera="near = 10\nfar = 5")),
    ("ortho-height-missing", "camera.ortho_height", dict(camera='projection = "orthographic"')),
    ("ortho-height-on-perspective", "camera.ortho_height", dict(camera="ortho_height = 4")),
    ("ortho-height-zero", "camera.ortho_height", dict(camera='projection = "orthographic"\northo_height = 0')),
    ("projection-unknown", "camera.projection", dict(camera='projection = "fisheye"')),
    ("up-parallel", "camera.up", dict(camera="up = [0, 0, 1]")),
    ("up-antiparallel", "camera.up", dict(camera="up = [0, 0, -3]")),
    ("up-nearly-parallel", "camera.up", dict(camera="up = [0, 1e-9, -1]")),
    ("up-zero", "camera.up", dict(camera="up = [0, 0, 0]")),
    ("eye-equals-target", "camera.target", dict(eye="[1, 2, 3]", target="[1, 2, 3]")),
    # -- render and shadows --
    ("method-unknown", "render.method", dict(render='method = "raytrace"')),
    ("shading-unknown", "render.shading", dict(render='shading = "smooth"')),
    ("specular-unknown", "render.specular", dict(render='specular = "cook-torrance"')),
    ("depth-unknown", "render.depth", dict(render='depth = "float16"')),
    ("shading-rate-unknown", "render.shading_rate", dict(render='shading_rate = "pixel"')),
    ("samples-8", "render.samples", dict(render="samples = 8")),
    ("samples-0", "render.samples", dict(render="samples = 0")),
    ("background-negative", "render.background", dict(render="background = -1")),
    ("ambient-negative", "ambient.intensity", dict(extra="[ambient]\nintensity = [0.1, -0.1, 0.1]")),
    ("resolution-zero", "shadows.resolution", dict(extra="[shadows]\nresolution = 0")),
    ("filter-even", "shadows.filter", dict(extra="[shadows]\nfilter = 2")),
    ("filter-zero", "shadows.filter", dict(extra="[shadows]\nfilter = 0")),
    ("bias-negative", "shadows.bias", dict(extra="[shadows]\nbias = -1e-3")),
    ("slope-bias-negative", "shadows.slope_bias", dict(extra="[shadows]\nslope_bias = -0.5")),
    ("override-filter-even", "lights[0].shadow.filter", dict(light=POINT + "\nshadow = { filter = 4 }")),
    ("override-resolution-zero", "lights[0].shadow.resolution", dict(light=POINT + "\nshadow = { resolution = 0 }")),
    ("effects-not-bool", "effects.antialiasing", dict(extra='[effects]\nantialiasing = "no"')),
    # -- materials --
    ("shininess-zero", "materials[0].shininess", dict(material="shininess = 0")),
    ("shininess-negative", "materials[0].shininess", dict(material="shininess = -1")),
    ("fresnel-above-1", "materials[0].fresnel", dict(material="fresnel = 1.5")),
    ("fresnel-negative", "materials[0].fresnel", dict(material="fresnel = -0.1")),
    ("ka-above-1", "materials[0].ka", dict(material="ka = 1.5")),
    ("kd-component-negative", "materials[0].kd", dict(material="kd = [0.5, -0.1, 0.5]")),
    ("ks-above-1", "materials[0].ks", dict(material="ks = 2")),
    ("kt-above-1", "materials[0].kt", dict(material="kt = [0, 0, 1.01]")),
    ("material-name-missing", "materials[1].name", dict(material='[[materials]]\nkd = 0.5')),
    ("duplicate-material", "materials[1].name", dict(material='[[materials]]\nname = "m"')),
    # -- lights --
    ("intensity-negative", "lights[0].intensity", dict(light=POINT + "\nintensity = -1")),
    ("intensity-component-negative", "lights[0].intensity", dict(light=POINT + "\nintensity = [1, -0.1, 1]")),
    ("attenuation-negative", "lights[0].attenuation[1]", dict(light=POINT + "\nattenuation = [0, -1, 1]")),
    ("attenuation-short", "lights[0].attenuation", dict(light=POINT + "\nattenuation = [0, 1]")),
    ("exponent-negative", "lights[0].exponent", dict(light=SPOT + "\nexponent = -1")),
    ("cutoff-zero", "lights[0].cutoff", dict(light=SPOT + "\ncutoff = 0")),
    ("cutoff-above-90", "lights[0].cutoff", dict(light=SPOT + "\ncutoff = 90.5")),
    ("flap-empty", "lights[0].flaps.x", dict(light=SPOT + "\nflaps = { x = [1, 1] }")),
    ("flap-reversed", "lights[0].flaps.y", dict(light=SPOT + "\nflaps = { x = [-1, 1], y = [2, 1] }")),
    ("flap-short", "lights[0].flaps.z", dict(light=SPOT + "\nflaps = { z = [0] }")),
    ("directional-zero", "lights[0].direction", dict(light='type = "directional"\ndirection = [0, 0, 0]')),
    ("spot-zero", "lights[0].direction", dict(light='type = "spot"\nposition = [0, 5, 0]\ndirection = [0, 0, 0]')),
    ("second-light", "lights[1].position", dict(light=POINT + '\n[[lights]]\ntype = "point"\nposition = [0, 1]')),
    # -- meshes: references, names, sources --
    ("unknown-material", "meshes[1].material", dict(mesh=SPHERE + SECOND_MESH.replace('"m"', '"nope"') + SPHERE)),
    ("material-missing", "meshes[1].material", dict(mesh=SPHERE + '\n[[meshes]]\nname = "b"\n' + SPHERE)),
    ("mesh-name-missing", "meshes[1].name", dict(mesh=SPHERE + '\n[[meshes]]\nmaterial = "m"\n' + SPHERE)),
    ("duplicate-mesh", "meshes[1].name", dict(mesh=SPHERE + SECOND_MESH.replace('"b"', '"a"') + SPHERE)),
    ("two-sources", "meshes[0]", dict(mesh=TRIANGLE + "\n" + SPHERE)),
    ("sphere-and-box", "meshes[1]", dict(mesh=SPHERE + SECOND_MESH + SPHERE + "\nbox = { min = [0, 0, 0], max = [1, 1, 1] }")),
    ("file-and-quad", "meshes[0]", dict(mesh='file = "x.ply"\nquad = { center = [0, 0, 0], normal = [0, 1, 0], size = [1, 1] }')),
    ("no-source", "meshes[0]", dict(mesh="closed = true")),
    ("vertices-without-faces", "meshes[0].faces", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]")),
    ("faces-without-vertices", "meshes[0].vertices", dict(mesh="faces = [[0, 1, 2]]")),
    ("normals-with-sphere", "meshes[0].normals", dict(mesh=SPHERE + "\nnormals = [[0, 0, 1]]")),
    # -- meshes: geometry --
    ("face-past-vertices", "meshes[0].faces[1]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1, 2], [0, 2, 3]]")),
    ("face-negative-index", "meshes[0].faces[0][2]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1, -1]]")),
    ("face-of-two", "meshes[0].faces[0]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = [[0, 1]]")),
    ("no-faces", "meshes[0].faces", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nfaces = []")),
    ("non-planar", "meshes[0].faces[0]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]\nfaces = [[0, 1, 2, 3]]")),
    ("non-convex", "meshes[0].faces[0]", dict(mesh="vertices = [[0, 0, 0], [2, 0, 0], [0.5, 0.5, 0], [0, 2, 0]]\nfaces = [[0, 1, 2, 3]]")),
    ("bow-tie", "meshes[0].faces[0]", dict(mesh="vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]\nfaces = [[0, 1, 2, 3]]")),
    ("second-mesh-face", "meshes[1].faces[0]", dict(mesh=SPHERE + SECOND_MESH + "vertices = [[0, 0, 0]]\nfaces = [[0, 0, 1]]")),
    ("normals-count", "meshes[0].normals", dict(mesh=TRIANGLE + "\nnormals = [[0, 0, 1], [0, 0, 1]]")),
    ("normal-zero", "meshes[0].normals[1]", dict(mesh=TRIANGLE + "\nnormals = [[0, 0, 1], [0, 0, 0], [0, 0, 1]]")),
    ("radius-zero", "meshes[0].sphere.radius", dict(mesh="sphere = { center = [0, 0, 0], radius = 0, subdivisions = 1 }")),
    ("subdivisions-9", "meshes[0].sphere.subdivisions", dict(mesh="sphere = { center = [0, 0, 0], radius = 1, subdivisions = 9 }")),
    ("subdivisions-negative", "meshes[0].sphere.subdivisions", dict(mesh="sphere = { center = [0, 0, 0], radius = 1, subdivisions = -1 }")),
    ("subdivisions-missing", "meshes[0].sphere.subdivisions", dict(mesh="sphere = { center = [0, 0, 0], radius = 1 }")),
    ("box-min-not-below-max", "meshes[0].box", dict(mesh="box = { min = [0, 0, 0], max = [1, 0, 1] }")),
    ("quad-size-zero", "meshes[0].quad.size[1]", dict(mesh="quad = { center = [0, 0, 0], normal = [0, 1, 0], size = [1, 0] }")),
    ("quad-size-short", "meshes[0].quad.size", dict(mesh="quad = { center = [0, 0, 0], normal = [0, 1, 0], size = [1] }")),
    ("quad-normal-zero", "meshes[0].quad.normal", dict(mesh="quad = { center = [0, 0, 0], normal = [0, 0, 0], size = [1, 1] }")),
    ("scale-zero", "meshes[0].transform.scale", dict(mesh=SPHERE + "\ntransform = { scale = 0 }")),
    ("scale-component-zero", "meshes[0].transform.scale", dict(mesh=SPHERE + "\ntransform = { scale = [1, 0, 1] }")),
    ("rotate-axis-zero", "meshes[0].transform.rotate", dict(mesh=SPHERE + "\ntransform = { rotate = [30, 0, 0, 0] }")),
    ("rotate-short", "meshes[0].transform.rotate", dict(mesh=SPHERE + "\ntransform = { rotate = [30, 1] }")),
    ("transform-overflow", "meshes[0].transform", dict(mesh="box = { min = [0, 0, 0], max = [1e308, 1, 1] }\ntransform = { scale = 10 }")),
    # -- the top level --
    ("format-2", "format", dict(top="format = 2")),
    ("format-string", "format", dict(top='format = "1"')),
    ("format-float", "format", dict(top="format = 1.0")),
    ("format-bool", "format", dict(top="format = true")),
    ("description-not-string", "description", dict(top="description = 1")),
]


@pytest.mark.parametrize("field, parts", [pytest.param(f, p, id=i) for i, f, p in CASES])
def test_bad_input_names_file_and_field(field, parts, tmp_path):
    with pytest.raises(SceneError) as info:
        loads(scene_text(**parts), base_dir=tmp_path, path=FILE)
    err = info.value
    assert err.file == FILE
    assert err.field == field, str(err)
    assert str(err).startswith(f"{FILE}: {field}: ")
    assert err.problem and "\n" not in str(err)
    # pydantic's internals (discriminator tags, validator names) never reach the user
    assert not any(s in err.field for s in ("function-", "[point]", ".point", ".spot", ".directional", "union"))


@pytest.mark.parametrize(
    "text, field",
    [
        pytest.param('[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n', "name", id="name-missing"),
        pytest.param('name = ""\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n', "name", id="name-empty"),
        pytest.param('name = 5\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n', "name", id="name-number"),
        pytest.param('name = "x"\n', "camera", id="camera-missing"),
        pytest.param('name = "x"\ncamera = 1\n', "camera", id="camera-not-a-table"),
        pytest.param('name = "x"\n[camera]\ntarget = [0, 0, 0]\n', "camera.eye", id="eye-missing"),
        pytest.param('name = "x"\n[camera]\neye = [0, 0, 5]\n', "camera.target", id="target-missing"),
        pytest.param('name = "x"\nmaterials = 1\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n', "materials", id="materials-not-array"),
    ],
)
def test_bad_top_level(text, field):
    with pytest.raises(SceneError) as info:
        loads(text, path=FILE)
    assert info.value.field == field
    assert str(info.value).startswith(f"{FILE}: {field}: ")


def test_messages_say_what_is_wrong():
    def problem(**parts) -> str:
        with pytest.raises(SceneError) as info:
            loads(scene_text(**parts), path=FILE)
        return info.value.problem

    assert "did you mean 'fov_y'" in problem(camera="fovy = 40")
    # a top-level key written below [camera] lands in it: say where it belongs
    assert "'description' belongs at the top level" in problem(camera='description = "x"')
    assert "'method' belongs in [render]" in problem(camera='method = "zbuffer"')
    assert "directional light" in problem(light=DIRECTIONAL + "\nposition = [1, 2, 3]")
    assert problem(camera='fov_y = "45"') == "expected a number, got the string '45'"
    assert problem(camera="fov_y = nan") == "must be a finite number, got nan"
    assert problem(camera="near = 0") == "must be > 0, got 0"
    assert "not planar" in problem(mesh="vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]\nfaces = [[0, 1, 2, 3]]")
    skew = problem(mesh="vertices = [[5, 5, 5], [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.01]]\nfaces = [[1, 2, 3, 4]]")
    assert skew.startswith("polygon is not planar: vertex ") and " off the polygon's plane" in skew
    assert skew.split()[5] in ("1", "2", "3", "4") and "0.0025" in skew  # the mesh's numbering, and how far
    assert "not convex" in problem(mesh="vertices = [[0, 0, 0], [2, 0, 0], [0.5, 0.5, 0], [0, 2, 0]]\nfaces = [[0, 1, 2, 3]]")
    unknown = problem(mesh=SPHERE + SECOND_MESH.replace('"m"', '"nope"') + SPHERE)
    assert "'nope'" in unknown and "'m'" in unknown  # names the known materials
    assert "exactly one" in problem(mesh=TRIANGLE + "\n" + SPHERE)


def test_invalid_toml_names_the_file():
    with pytest.raises(SceneError) as info:
        loads('name = "x"\n[camera\n', path=FILE)
    assert info.value.field == ""
    assert str(info.value).startswith(f"{FILE}: invalid TOML: ")


def test_string_input_without_path_is_named():
    with pytest.raises(SceneError) as info:
        loads(scene_text(camera="near = 0"))
    assert str(info.value).startswith("<string>: camera.near: ")


def test_missing_scene_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(SceneError) as info:
        load(path)
    assert info.value.file == str(path) and "no such scene file" in str(info.value)


def test_load_names_the_scene_file(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(scene_text(camera="far = 0.01"))
    with pytest.raises(SceneError) as info:
        load(path)
    assert str(info.value).startswith(f"{path}: camera.far: ")


# -- mesh files ---------------------------------------------------------------------

GOOD_PLY = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
ZERO_NORMAL_PLY = GOOD_PLY.replace("property float z\n", "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n").replace(
    "0 0 0\n1 0 0\n0 1 0\n", "0 0 0 0 0 1\n1 0 0 0 0 0\n0 1 0 0 0 1\n"
)


@pytest.mark.parametrize(
    "name, content, fragment",
    [
        pytest.param("missing.ply", None, "no such mesh file", id="missing"),
        pytest.param("garbage.ply", bytes(range(256)) * 8, "cannot read", id="garbage-ply"),
        pytest.param("truncated.ply", GOOD_PLY.encode()[:120], "cannot read", id="truncated-ply"),
        pytest.param("mesh.stl", GOOD_PLY.encode(), "unsupported", id="unsupported-extension"),
        pytest.param("empty.obj", b"", "no triangles", id="empty-obj"),
        pytest.param("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles", id="obj-without-faces"),
        pytest.param("text.obj", b"this is not an obj file\n", "no triangles", id="not-an-obj"),
        pytest.param("folder.ply", "dir", "no such mesh file", id="directory"),
        pytest.param("zero-normal.ply", ZERO_NORMAL_PLY.encode(), "non-zero", id="zero-normal"),
    ],
)
def test_bad_mesh_files(tmp_path, name, content, fragment):
    if content == "dir":
        (tmp_path / name).mkdir()
    elif content is not None:
        (tmp_path / name).write_bytes(content)
    scene = tmp_path / FILE
    scene.write_text(scene_text(mesh=f'file = "{name}"'))
    with pytest.raises(SceneError) as info:
        load(scene)
    err = info.value
    assert err.file == str(scene) and err.field == "meshes[0].file"
    assert str(err).startswith(f"{scene}: meshes[0].file: ")
    assert fragment in err.problem and "\n" not in str(err)


def test_good_ply_of_the_bad_file_tests_loads(tmp_path):
    (tmp_path / "good.ply").write_text(GOOD_PLY)
    s = loads(scene_text(mesh='file = "good.ply"'), base_dir=tmp_path, path=FILE)
    assert len(s.meshes[0].triangles) == 1
