"""camera.kept_view_of: the View of a camera seen before is reused only while the camera
holds the same values, and no later edit of the camera's arrays reaches it."""

import dataclasses

import numpy as np
from crossrender.renderer.camera import kept_view_of, view_of

from crossrender import renderer, scenes


def _same_view(a, b):
    assert a.perspective == b.perspective and (a.sx, a.sy, a.near, a.far) == (b.sx, b.sy, b.near, b.far)
    assert (a.width, a.height) == (b.width, b.height)
    np.testing.assert_array_equal(a.eye, b.eye)
    np.testing.assert_array_equal(a.rotation, b.rotation)


def test_a_kept_view_is_the_cameras_view_while_the_camera_is_unchanged():
    camera = scenes.load(scenes.library_dir() / "cornell-box.toml").camera
    first = kept_view_of(camera)
    _same_view(first, view_of(camera))
    assert kept_view_of(dataclasses.replace(camera, eye=camera.eye.copy())) is first  # equal values, another object
    assert not np.shares_memory(first.eye, camera.eye)

    camera.eye[0] += 0.25  # an edit in place: a new key, and the kept View unchanged
    moved = kept_view_of(camera)
    assert moved is not first
    _same_view(moved, view_of(camera))
    assert first.eye[0] == camera.eye[0] - 0.25
    for change in ({"fov_y": camera.fov_y + 1.0}, {"width": camera.width + 1}, {"far": camera.far * 2.0},
                   {"up": camera.up + np.array([0.1, 0.0, 0.0])}):
        other = dataclasses.replace(camera, **change)
        _same_view(kept_view_of(other), view_of(other))


def test_frames_follow_a_camera_moved_in_place():
    scene = scenes.load(scenes.library_dir() / "cornell-box.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=48, height=48))
    before = renderer.render(scene)
    scene.camera.eye[0] += 0.5
    moved = renderer.render(scene)
    fresh = renderer.render(dataclasses.replace(scene, camera=dataclasses.replace(scene.camera,
                                                                                  eye=scene.camera.eye.copy())))
    assert not np.array_equal(moved.depth, before.depth)
    np.testing.assert_array_equal(moved.depth, fresh.depth)
    np.testing.assert_array_equal(moved.ids, fresh.ids)
