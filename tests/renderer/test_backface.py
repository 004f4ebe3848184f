"""Back-face detection (renderer/backface.py) and two-sided materials."""

from __future__ import annotations

import numpy as np
import pytest

from crossrender import renderer

from .conftest import ortho_camera

BOX_CAMERA = """
[camera]
eye = [3.0, 2.5, 4.0]
target = [0.0, 0.0, 0.0]
fov_y = 40.0
width = 48
height = 48
"""


def box(closed="true", kt=0.0):
    return f"""
    [[materials]]
    name = "m"
    kd = 0.8
    kt = {kt}

    [[meshes]]
    name = "cube"
    material = "m"
    closed = {closed}
    box = {{ min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
    """


LIGHT = """
[[lights]]
type = "point"
position = [4.0, 5.0, 6.0]
intensity = 40.0
casts_shadows = false
"""


def test_back_face_detection_removes_the_hidden_half_of_a_closed_cube(make_scene):
    frame = renderer.render(make_scene(BOX_CAMERA, box(), LIGHT))
    assert frame.counters["triangles"] == 12
    assert frame.counters["culled"] == 6
    assert frame.counters["raster_triangles"] == 6
    visible = set(np.unique(frame.ids[frame.ids >= 0] & 0xFFFFFFFF))
    assert len(visible) == 6


def test_open_or_transparent_meshes_are_not_culled_but_look_the_same(make_scene):
    culled = renderer.render(make_scene(BOX_CAMERA, box(), LIGHT))
    open_box = renderer.render(make_scene(BOX_CAMERA, box(closed="false"), LIGHT))
    glass = renderer.render(make_scene(BOX_CAMERA, box(kt=0.5), LIGHT))
    assert open_box.counters["culled"] == 0
    assert glass.counters["culled"] == 0
    assert open_box.counters["raster_triangles"] == 12
    # the depth buffer hides the back faces anyway: same picture, more work
    np.testing.assert_array_equal(open_box.ids, culled.ids)
    np.testing.assert_array_equal(open_box.radiance, culled.radiance)


def test_from_inside_a_closed_cube_every_face_is_a_back_face(make_scene):
    camera = """
    [camera]
    eye = [0.2, 0.1, 0.3]
    target = [0.0, 0.0, -1.0]
    width = 16
    height = 16
    near = 0.01
    """
    frame = renderer.render(make_scene(camera, box(), LIGHT))
    assert frame.counters["culled"] == 12
    assert (frame.ids == -1).all()


@pytest.mark.parametrize("two_sided", [True, False])
def test_back_of_an_open_surface_is_lit_when_two_sided_and_black_when_not(make_scene, two_sided):
    # a quad facing away from the camera (-z), the light on the camera's side (+z)
    mesh = f"""
    [[materials]]
    name = "m"
    ka = 0.0
    kd = 1.0
    two_sided = {str(two_sided).lower()}

    [[meshes]]
    name = "away"
    material = "m"
    vertices = [[-9.0, -9.0, 0.0], [-9.0, 9.0, 0.0], [9.0, 9.0, 0.0], [9.0, -9.0, 0.0]]
    faces = [[0, 1, 2, 3]]
    """
    light = """
    [[lights]]
    type = "directional"
    direction = [0.0, 0.0, -1.0]
    intensity = 1.0
    casts_shadows = false
    """
    frame = renderer.render(make_scene(ortho_camera(), mesh, light))
    assert (frame.ids >= 0).all(), "a back face of an open mesh still occludes"
    assert frame.counters["culled"] == 0
    if two_sided:
        np.testing.assert_allclose(frame.radiance, 1.0)
        np.testing.assert_allclose(frame.normal[..., 2], 1.0)  # flipped toward the viewer
    else:
        assert (frame.radiance == 0.0).all()
