"""Fuzzing the scene loader: malformed TOML, wrong types, NaN/Inf, out-of-range indices,
huge counts and truncated mesh files. Every case is a Scene or a SceneError (never
another exception, never a hang), and a CLI given one writes nothing."""

from __future__ import annotations

import json
import math
import time

import numpy as np
from crossrender.scenes import SceneError
from hypothesis import given, settings
from hypothesis import strategies as st

from crossrender import scenes

TEMPLATE = {
    "name": "fuzz",
    "description": "a valid scene the fuzzer breaks",
    "camera": {"eye": [0.0, 1.0, 5.0], "target": [0.0, 0.0, 0.0], "fov_y": 45.0, "width": 16, "height": 12,
               "near": 0.1, "far": 100.0},
    "render": {"method": "zbuffer", "shading": "phong", "samples": 1, "background": [0.0, 0.0, 0.0]},
    "ambient": {"intensity": 0.1},
    "shadows": {"resolution": 64, "filter": 1},
    "materials": [{"name": "m", "ka": [0.1, 0.1, 0.1], "kd": [0.5, 0.5, 0.5], "ks": [0.2, 0.2, 0.2],
                   "shininess": 20.0, "kt": [0.0, 0.0, 0.0]}],
    "meshes": [{"name": "tri", "material": "m", "vertices": [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                "faces": [[0, 1, 2]]},
               {"name": "ball", "material": "m", "sphere": {"center": [0.0, 0.0, -1.0], "radius": 0.5,
                                                            "subdivisions": 1}}],
    "lights": [{"type": "point", "position": [0.0, 4.0, 4.0], "intensity": [1.0, 1.0, 1.0],
                "attenuation": [1.0, 0.0, 0.0]}],
}


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def dumps(data: dict) -> str:
    """A small TOML writer for the fuzzer's data (tables, arrays of tables, inline rest)."""
    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"[{json.dumps(key)}]")
            lines += [f"{json.dumps(k)} = {_value(v)}" for k, v in value.items()]
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for item in value:
                lines.append(f"[[{json.dumps(key)}]]")
                lines += [f"{json.dumps(k)} = {_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for key, value in node.items():
            yield prefix + (key,)
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield prefix + (index,)
            yield from _paths(value, prefix + (index,))


PATHS = list(_paths(TEMPLATE))
# loading is cheap: twenty times the profile's examples (CI's fixed set, or --slow's)
MANY = settings(max_examples=20 * settings.default.max_examples)
BAD_VALUES = st.one_of(
    st.just(float("nan")), st.just(float("inf")), st.just(-float("inf")), st.just(-1), st.just(0), st.just(10**12),
    st.just(2**63 - 1), st.just(-1e308), st.just(""), st.just("x" * 2000), st.just(True), st.just([]), st.just({}),
    st.just([float("nan")] * 3), st.just([1.0, 2.0]), st.just([[0, 1, 99]]), st.just([[0, 0, 0]]),
    st.just({"a": 1}), st.text(max_size=8), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
)


def _copy(data):
    return json.loads(json.dumps(data))


def _set(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def _delete(data, path):
    node = data
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]


def _loads_within(text: str, seconds: float = 5.0):
    start = time.perf_counter()
    try:
        scene = scenes.loads(text, path="fuzz.toml")
    except SceneError as err:
        message = str(err)
        assert message.startswith("fuzz.toml") and "\n" not in message, message
        scene = None
    assert time.perf_counter() - start < seconds, "the loader took too long"
    return scene


def test_the_template_is_valid():
    assert _loads_within(dumps(TEMPLATE)) is not None


@MANY
@given(st.lists(st.tuples(st.sampled_from(PATHS), BAD_VALUES), min_size=1, max_size=3))
def test_wrong_values_anywhere_are_a_scene_or_a_scene_error(changes):
    data = _copy(TEMPLATE)
    for path, value in changes:
        try:
            _set(data, path, value)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier change removed the parent
    scene = _loads_within(dumps(data))
    if scene is not None:  # whatever loads is finite where the format says so
        assert all(math.isfinite(v) for v in scene.camera.eye)
        for mesh in scene.meshes:
            assert mesh.vertices.size == 0 or mesh.vertices.max() < 1e300


@MANY
@given(st.lists(st.sampled_from(PATHS), min_size=1, max_size=3))
def test_missing_keys_are_a_scene_or_a_scene_error(removed):
    data = _copy(TEMPLATE)
    for path in removed:
        try:
            _delete(data, path)
        except (KeyError, IndexError, TypeError):
            continue
    _loads_within(dumps(data))


@MANY
@given(st.integers(0, len(dumps(TEMPLATE))), st.binary(max_size=8))
def test_truncated_or_corrupted_text_is_a_scene_or_a_scene_error(cut, junk):
    text = dumps(TEMPLATE)[:cut] + junk.decode("latin-1")
    _loads_within(text)


@given(cut=st.integers(0, 400), kind=st.sampled_from(["ply", "obj"]))
def test_truncated_mesh_files_are_a_scene_error(tmp_path_factory, cut, kind):
    import trimesh

    folder = tmp_path_factory.mktemp("mesh")
    mesh = trimesh.creation.icosphere(subdivisions=1)
    whole = folder / f"whole.{kind}"
    mesh.export(whole)
    data = whole.read_bytes()
    broken = folder / f"broken.{kind}"
    broken.write_bytes(data[: min(cut, len(data) - 1)])
    def load(name):
        text = dumps({**TEMPLATE, "meshes": [{"name": "file", "material": "m", "file": name}]})
        return scenes.loads(text, base_dir=folder, path=str(folder / "scene.toml")).meshes[0]

    complete = load(whole.name)
    try:
        loaded = load(broken.name)
    except SceneError as err:
        assert "\n" not in str(err) and "broken" in str(err)
        return
    # what loads is a correct reading of the bytes that are there: a PLY's header counts
    # its elements, so a cut one never loads; a cut OBJ is a smaller OBJ, whose lines
    # before the cut are the whole file's (the line cut may read as another number)
    assert kind == "obj", "a truncated PLY loaded"
    vertices, triangles = len(loaded.vertices), len(loaded.triangles)
    assert vertices <= len(complete.vertices) and triangles <= len(complete.triangles)
    assert np.array_equal(loaded.vertices[:-1], complete.vertices[:vertices - 1])
    assert np.array_equal(loaded.triangles[:-1], complete.triangles[:triangles - 1])


def test_a_bad_scene_given_to_the_cli_writes_nothing(tmp_path):
    from crossrender.cli.commands import main

    data = _copy(TEMPLATE)
    data["camera"]["width"] = float("nan")
    path = tmp_path / "bad.toml"
    path.write_text(dumps(data))
    out = tmp_path / "out"
    assert main(["render", str(path), "-o", str(out)]) == 2
    assert main(["compare", str(path), "--out", str(out)]) == 2
    assert not out.exists()
