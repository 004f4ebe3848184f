"""A Frame's images are drawn into the memory of one dropped before it (scratch.recycled),
never into one that anything still holds, and are the same to the bit either way."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from crossrender.renderer.runtime import scratch

from crossrender import renderer, scenes

IMAGES = ("ids", "depth", "radiance", "normal", "alpha")


@pytest.fixture(autouse=True)
def empty_pool():
    scratch.release()
    yield
    scratch.release()


def _scene(name: str, size: int = 40):
    scene = scenes.load(scenes.library_dir() / name)
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=size, height=size))


def _copies(frame) -> dict:
    out = {name: getattr(frame, name).copy() for name in IMAGES}
    out["terms"] = {name: image.copy() for name, image in (frame.terms or {}).items()}
    return out


def _assert_same(frame, expected: dict) -> None:
    for name in IMAGES:
        assert np.array_equal(getattr(frame, name), expected[name]), name
    assert (frame.terms or {}).keys() == expected["terms"].keys()
    for name, image in (frame.terms or {}).items():
        assert np.array_equal(image, expected["terms"][name]), name


def test_an_array_comes_back_only_once_nothing_else_holds_it():
    first = scratch.recycled("f", (4, 3), np.float32)
    second = scratch.recycled("f", (4, 3), np.float32)
    assert not np.shares_memory(first, second)  # `first` is still held
    address = second.ctypes.data
    del second
    third = scratch.recycled("f", (4, 3), np.float32)
    assert third.ctypes.data == address
    view = third[1:]
    del third
    assert not np.shares_memory(scratch.recycled("f", (4, 3), np.float32), view)
    del view
    assert scratch.recycled("f", (4, 3), np.float64).dtype == np.float64
    assert scratch.recycled("f", (5, 3), np.float64).shape == (5, 3)


def test_what_is_too_large_is_never_kept(monkeypatch):
    monkeypatch.setattr(scratch, "KEEP_BYTES", 800)
    small = scratch.recycled("small", 100)
    big = scratch.recycled("big", 101)  # held, and still not kept
    assert big.shape == (101,)
    assert scratch.kept_bytes() == small.nbytes


@pytest.mark.parametrize("method", ["zbuffer", "scanline"])
def test_every_pixel_of_a_recycled_frame_is_drawn_again(method):
    """The dropped frame's images are spoilt (NaN, nonsense ids) before the next render
    draws into them: background pixels included, it must match a render into fresh memory."""
    scene = _scene("spheres-kd.toml")  # spheres on a background: pixels the shading pass does not shade
    fresh = renderer.render(scene, method, terms=True)
    expected = _copies(fresh)
    assert (fresh.ids == -1).any() and (fresh.ids >= 0).any()
    for image in (fresh.depth, fresh.radiance, fresh.normal, fresh.alpha, *fresh.terms.values()):
        image.fill(np.nan)
    fresh.ids.fill(12345)
    addresses = {name: getattr(fresh, name).ctypes.data for name in IMAGES}
    del fresh, image
    again = renderer.render(scene, method, terms=True)
    assert {name: getattr(again, name).ctypes.data for name in IMAGES} == addresses
    _assert_same(again, expected)


def test_a_frame_still_held_is_never_drawn_over():
    kept = renderer.render(_scene("spheres-kd.toml"))
    expected = _copies(kept)
    other = renderer.render(_scene("cornell-box.toml"))
    for name in IMAGES:
        assert not np.shares_memory(getattr(kept, name), getattr(other, name)), name
    _assert_same(kept, expected)


def test_a_view_of_a_dropped_frame_keeps_its_memory():
    frame = renderer.render(_scene("spheres-kd.toml"))
    red = frame.radiance[..., 0]
    expected = red.copy()
    del frame
    renderer.render(_scene("cornell-box.toml"))
    assert np.array_equal(red, expected)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="two threads need two cores")
def test_threads_draw_into_recycled_frames_to_the_same_bits():
    scene = _scene("cornell-box.toml")
    expected = _copies(renderer.render(scene, terms=True))
    for _ in range(2):  # the second draws into the first's memory
        _assert_same(renderer.render(scene, terms=True, threads=2), expected)
