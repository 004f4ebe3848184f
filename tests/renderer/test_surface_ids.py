"""Surface ids: mesh << 32 | triangle (DESIGN.md)."""

from __future__ import annotations

import numpy as np

from crossrender import renderer

from .conftest import AMBIENT, MATERIAL, ortho_camera, quad_mesh


def test_surface_ids_encode_mesh_and_triangle(make_scene):
    mesh_a = quad_mesh("a", -4.0, 0.0, -4.0, 4.0)
    mesh_b = quad_mesh("b", 0.0, 4.0, -4.0, 4.0)
    frame = renderer.render(make_scene(ortho_camera(), MATERIAL, AMBIENT, mesh_a, mesh_b))
    assert frame.ids.dtype == np.int64
    assert set(np.unique(frame.ids >> 32)) == {0, 1}
    assert set(np.unique(frame.ids & 0xFFFFFFFF)) <= {0, 1}
