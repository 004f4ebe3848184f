"""Image writers: EXR round trip, sRGB as colour-science encodes it, visualisations, atomic writes."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.files.atomic import write_atomically
from crossrender.reports.images import (
    depth_grey,
    id_colours,
    read_exr,
    slug,
    srgb8,
    srgb_encoding,
    write_exr,
    write_png,
)
from PIL import Image


def test_exr_round_trip_is_lossless_float32(tmp_path):
    rng = np.random.default_rng(0)
    radiance = rng.uniform(0, 5, (7, 9, 3)).astype(np.float32)
    path = write_exr(tmp_path / "a.exr", radiance)
    np.testing.assert_array_equal(read_exr(path), radiance)


def test_srgb_encoding_matches_the_standard_curve():
    linear = np.array([[[0.0, 0.0031308, 0.5], [1.0, 2.0, -1.0]]])
    encoded = srgb8(linear)
    # IEC 61966-2-1: 12.92 x below 0.0031308, 1.055 x^(1/2.4) - 0.055 above; clipped to [0, 1]
    expected = np.array([0.0, 12.92 * 0.0031308, 1.055 * 0.5 ** (1 / 2.4) - 0.055, 1.0, 1.0, 0.0])
    np.testing.assert_array_equal(encoded.ravel(), np.round(expected * 255).astype(np.uint8))


def test_srgb_encoding_is_colour_sciences_to_the_bit():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour

    rng = np.random.default_rng(7)
    float64 = np.concatenate([np.linspace(0.0, 1.0, 200_001), rng.random(200_000),
                              np.nextafter(0.0031308, [0.0, 1.0]), [0.0031308, 0.0, 1.0]])
    float32 = rng.random((300, 300, 3), dtype=np.float32)
    for linear in (float64, float32, float32 * np.float32(0.004)):
        ours = srgb_encoding(linear)
        theirs = np.asarray(colour.cctf_encoding(linear, function="sRGB"))
        assert ours.dtype == theirs.dtype == np.float64
        assert np.array_equal(ours.view(np.uint64), theirs.view(np.uint64))


def test_png_is_written_atomically_and_leaves_no_temporary_file(tmp_path):
    image = np.zeros((4, 5, 3), dtype=np.uint8)
    image[1, 2] = [255, 128, 7]
    path = write_png(tmp_path / "sub" / "x.png", image)
    assert np.array_equal(np.asarray(Image.open(path)), image)
    assert sorted(p.name for p in path.parent.iterdir()) == ["x.png"]


def test_failed_write_keeps_the_old_file_and_cleans_up(tmp_path):
    path = tmp_path / "keep.exr"
    good = np.ones((2, 2, 3), dtype=np.float32)
    write_exr(path, good)
    with pytest.raises(ValueError, match="H, W, 3"):
        write_exr(path, np.ones((2, 2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        write_exr(path, np.full((2, 2, 3), np.nan, dtype=np.float32))

    def crash(tmp):
        with open(tmp, "wb") as half:
            half.write(b"half an image")
        raise OSError("disk full")

    with pytest.raises(OSError):
        write_atomically(path, crash)
    np.testing.assert_array_equal(read_exr(path), good)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.exr"]


def test_id_colours_are_stable_distinct_and_background_black():
    ids = np.array([[-1, 0, 1], [(1 << 32) | 0, (1 << 32) | 1, 0]], dtype=np.int64)
    rgb = id_colours(ids)
    assert (rgb[0, 0] == 0).all()
    assert np.array_equal(rgb[0, 1], rgb[1, 2])
    colours = {tuple(rgb[j, i]) for j, i in [(0, 1), (0, 2), (1, 0), (1, 1)]}
    assert len(colours) == 4
    assert (rgb[ids >= 0] >= 40).all()


def test_depth_grey_is_brighter_nearer_and_black_for_background():
    depth = np.array([[1.0, 2.0, np.inf]])
    grey = depth_grey(depth)[..., 0]
    assert grey[0, 0] > grey[0, 1] > grey[0, 2] == 0


@pytest.mark.parametrize("name, expected", [("Spheres kd / ka", "spheres-kd-ka"), ("...", "scene"), ("Ünïcode 1", "ünïcode-1")])
def test_slug(name, expected):
    assert slug(name) == expected
