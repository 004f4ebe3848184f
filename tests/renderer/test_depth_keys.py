"""Depth keys (renderer/depth_keys.py): every precision mode reports exact eye depth; coarse keys lose nearly coplanar surfaces."""

from __future__ import annotations

import numpy as np
import pytest

from crossrender import renderer

from .conftest import AMBIENT, MATERIAL, quad_mesh


@pytest.mark.parametrize("mode", ["float64", "float32", "fixed24", "reversed32"])
def test_depth_precision_modes_agree_on_a_simple_scene_and_report_exact_depth(make_scene, mode):
    camera = """
    [camera]
    eye = [0.0, 0.0, 5.0]
    target = [0.0, 0.0, 0.0]
    width = 32
    height = 32
    near = 0.1
    far = 100.0
    """
    front = quad_mesh("front", -1.0, 1.0, -1.0, 1.0, z=0.5)
    back = quad_mesh("back", -3.0, 3.0, -3.0, 3.0, z=-1.0)
    scene = make_scene(camera, MATERIAL, AMBIENT, back, front)
    reference = renderer.render(scene, depth="float64")
    frame = renderer.render(scene, depth=mode)
    assert np.array_equal(frame.ids, reference.ids)
    assert np.array_equal(frame.depth, reference.depth)
    assert (frame.ids[16, 16] >> 32) == 1
    np.testing.assert_allclose(frame.depth[16, 16], 4.5, rtol=1e-12)


def test_coarse_depth_precision_loses_nearly_coplanar_surfaces(make_scene):
    """fixed24 cannot separate surfaces 1e-6 apart at depth ~900; float64 can."""
    camera = """
    [camera]
    eye = [0.0, 0.0, 0.0]
    target = [0.0, 0.0, -1.0]
    width = 16
    height = 16
    near = 0.01
    far = 1000.0
    """
    far_quad = quad_mesh("behind", -500.0, 500.0, -500.0, 500.0, z=-900.0)
    near_quad = quad_mesh("front", -500.0, 500.0, -500.0, 500.0, z=-899.999)
    scene = make_scene(camera, MATERIAL, AMBIENT, far_quad, near_quad)
    exact = renderer.render(scene, depth="float64")
    assert ((exact.ids >> 32) == 1).all()
    coarse = renderer.render(scene, depth="fixed24")
    assert ((coarse.ids >> 32) == 0).any()  # ties go to the surface drawn first
