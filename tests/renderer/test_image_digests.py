"""Every image of every method on every bundled and hard scene, and the settings matrix,
bit-identical to the digests taken before issue 43's redesign (tests/image_digests.py).
A digest changed since by a fix, not by the redesign, is listed under "amended" with
what it was and why."""

from __future__ import annotations

import json

import pytest

from tests import image_digests

STORED = json.loads(image_digests.STORE.read_text())
CASES = {name: (path, kwargs) for name, path, kwargs in image_digests.cases()}


def test_the_matrix_covers_every_scene_and_method():
    assert set(CASES) == set(STORED["digests"])
    for path in image_digests.scene_paths():
        name = path.relative_to(image_digests.LIBRARY).with_suffix("").as_posix()
        for method in image_digests.METHODS:
            assert f"{name} method={method} terms" in CASES


@pytest.mark.parametrize("name", sorted(CASES))
def test_image_is_bit_identical_to_its_stored_digest(name):
    if image_digests.machine() != STORED["machine"]:
        pytest.skip(f"image digests were taken on {STORED['machine']}; this machine is {image_digests.machine()}")
    path, kwargs = CASES[name]
    expected = STORED.get("amended", {}).get(name, {}).get("digest", STORED["digests"][name])
    assert image_digests.frame_digest(image_digests.render_case(path, kwargs)) == expected


def test_every_amendment_says_what_it_was_and_why():
    for name, amended in STORED.get("amended", {}).items():
        assert amended["was"] == STORED["digests"][name] != amended["digest"] and len(amended["why"]) > 40


def test_a_changed_bit_changes_the_digest():
    path, kwargs = CASES["cornell-box"]
    frame = image_digests.render_case(path, kwargs)
    before = image_digests.frame_digest(frame)
    frame.radiance.view("uint32")[0, 0, 0] ^= 1
    assert image_digests.frame_digest(frame) != before


TEXTBOOK_CASES = [f"{path.relative_to(image_digests.LIBRARY).with_suffix('').as_posix()} method={method} terms"
                  for path in image_digests.scene_paths() for method in image_digests.METHODS]


@pytest.mark.parametrize("name", TEXTBOOK_CASES)
def test_the_textbook_kernel_makes_the_fast_kernels_images(name):
    """render.kernel = "textbook": the seed's loops give every image, terms included, of
    the fast kernels to the bit."""
    if image_digests.machine() != STORED["machine"]:
        pytest.skip(f"image digests were taken on {STORED['machine']}; this machine is {image_digests.machine()}")
    path, kwargs = CASES[name]
    frame = image_digests.render_case(path, {**kwargs, "kernel": "textbook"})
    assert frame.source["settings"]["kernel"] == "textbook"
    expected = STORED.get("amended", {}).get(name, {}).get("digest", STORED["digests"][name])
    assert image_digests.frame_digest(frame) == expected
