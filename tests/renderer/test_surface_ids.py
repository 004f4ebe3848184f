"""Surface ids: mesh << 32 | triangle (DESIGN.md)."""

from __future__ import annotations

import numpy as np

from crossrender import renderer

from .conftest import ortho_camera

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


def test_surface_ids_encode_mesh_and_triangle(make_scene):
    mesh_a = quad_mesh("a", -4.0, 0.0, -4.0, 4.0)
    mesh_b = quad_mesh("b", 0.0, 4.0, -4.0, 4.0)
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, mesh_a, mesh_b))
    assert frame.ids.dtype == np.int64
    assert set(np.unique(frame.ids >> 32)) == {0, 1}
    assert set(np.unique(frame.ids & 0xFFFFFFFF)) <= {0, 1}
