"""Small scene builders shared by the renderer tests (TOML text, so the loader is exercised too)."""

from __future__ import annotations

import textwrap

import pytest

from crossrender import scenes


def ortho_camera(width=8, height=8, ortho_height=8.0, eye=(0.0, 0.0, 5.0), near=0.1, far=100.0) -> str:
    """Orthographic camera looking down -z with one scene unit per pixel by default.

    Screen x = world x + width/2, screen y = height/2 - world y (for ortho_height == height).
    """
    return textwrap.dedent(
        f"""
        [camera]
        eye = [{eye[0]}, {eye[1]}, {eye[2]}]
        target = [{eye[0]}, {eye[1]}, {eye[2] - 1.0}]
        projection = "orthographic"
        ortho_height = {ortho_height}
        width = {width}
        height = {height}
        near = {near}
        far = {far}
        """
    )


def scene_text(*parts: str, name: str = "test") -> str:
    return f'name = "{name}"\n' + "\n".join(textwrap.dedent(p) for p in parts)


@pytest.fixture
def make_scene():
    def make(*parts: str, name: str = "test") -> scenes.Scene:
        return scenes.loads(scene_text(*parts, name=name))

    return make


def toml_array(values) -> str:
    """A nested list of numbers as TOML (numpy scalars repr as np.float64(...) otherwise)."""
    import numpy as np

    array = np.asarray(values)
    if array.ndim == 0:
        return repr(array.item())
    return "[" + ", ".join(toml_array(v) for v in array) + "]"


# An unlit white material (ambient 1: radiance is the surface's coverage) and a quad on
# z = const, shared by the raster, clipping, depth-key and surface-id tests.
MATERIAL = """
[[materials]]
name = "white"
ka = 1.0
kd = 0.0
"""


AMBIENT = """
[ambient]
intensity = 1.0
"""


def quad_mesh(name, x0, x1, y0, y1, z=0.0):
    return f"""
    [[meshes]]
    name = "{name}"
    material = "white"
    vertices = [[{x0}, {y0}, {z}], [{x1}, {y0}, {z}], [{x1}, {y1}, {z}], [{x0}, {y1}, {z}]]
    faces = [[0, 1, 2, 3]]
    """
