"""comparisons.metrics: published test data (Sharma's CIEDE2000 pairs), hand-computed
numbers, and the statistics of the z-test on noise whose distribution is known."""

from __future__ import annotations

import json
import math

import colour
import numpy as np
import pytest
from crossrender.comparisons import metrics
from scipy.stats import norm

# Sharma, Wu, Dalal (2005), Table 1: the 34 CIELAB pairs and their CIEDE2000 differences
# (kL = kC = kH = 1), as colour-science's own tests carry them. Pair 14 sits exactly on
# the hue discontinuity the paper discusses and is checked on its own below.
SHARMA_2005 = [
    ((50.0000, 2.6772, -79.7751), (50.0000, 0.0000, -82.7485), 2.0425),
    ((50.0000, 3.1571, -77.2803), (50.0000, 0.0000, -82.7485), 2.8615),
    ((50.0000, 2.8361, -74.0200), (50.0000, 0.0000, -82.7485), 3.4412),
    ((50.0000, -1.3802, -84.2814), (50.0000, 0.0000, -82.7485), 1.0000),
    ((50.0000, -1.1848, -84.8006), (50.0000, 0.0000, -82.7485), 1.0000),
    ((50.0000, -0.9009, -85.5211), (50.0000, 0.0000, -82.7485), 1.0000),
    ((50.0000, 0.0000, 0.0000), (50.0000, -1.0000, 2.0000), 2.3669),
    ((50.0000, -1.0000, 2.0000), (50.0000, 0.0000, 0.0000), 2.3669),
    ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0009), 7.1792),
    ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0010), 7.1792),
    ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0011), 7.2195),
    ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0012), 7.2195),
    ((50.0000, -0.0010, 2.4900), (50.0000, 0.0009, -2.4900), 4.8045),
    ((50.0000, -0.0010, 2.4900), (50.0000, 0.0010, -2.4900), 4.8045),
    ((50.0000, -0.0010, 2.4900), (50.0000, 0.0011, -2.4900), 4.7461),
    ((50.0000, 2.5000, 0.0000), (50.0000, 0.0000, -2.5000), 4.3065),
    ((50.0000, 2.5000, 0.0000), (73.0000, 25.0000, -18.0000), 27.1492),
    ((50.0000, 2.5000, 0.0000), (61.0000, -5.0000, 29.0000), 22.8977),
    ((50.0000, 2.5000, 0.0000), (56.0000, -27.0000, -3.0000), 31.9030),
    ((50.0000, 2.5000, 0.0000), (58.0000, 24.0000, 15.0000), 19.4535),
    ((50.0000, 2.5000, 0.0000), (50.0000, 3.1736, 0.5854), 1.0000),
    ((50.0000, 2.5000, 0.0000), (50.0000, 3.2972, 0.0000), 1.0000),
    ((50.0000, 2.5000, 0.0000), (50.0000, 1.8634, 0.5757), 1.0000),
    ((50.0000, 2.5000, 0.0000), (50.0000, 3.2592, 0.3350), 1.0000),
    ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
    ((63.0109, -31.0961, -5.8663), (62.8187, -29.7946, -4.0864), 1.2630),
    ((61.2901, 3.7196, -5.3901), (61.4292, 2.2480, -4.9620), 1.8731),
    ((35.0831, -44.1164, 3.7933), (35.0232, -40.0716, 1.5901), 1.8645),
    ((22.7233, 20.0904, -46.6940), (23.0331, 14.9730, -42.5619), 2.0373),
    ((36.4612, 47.8580, 18.3852), (36.2715, 50.5065, 21.2231), 1.4146),
    ((90.8027, -2.0831, 1.4410), (91.1528, -1.6435, 0.0447), 1.4441),
    ((90.9257, -0.5406, -0.9208), (88.6381, -0.8985, -0.7239), 1.5381),
    ((6.7747, -0.2908, -2.4247), (5.8714, -0.0985, -2.2286), 0.6377),
    ((2.0776, 0.0795, -1.1350), (0.9033, -0.0636, -0.5514), 0.9082),
]
SHARMA_DISCONTINUITY = 13  # 0-based index of pair 14


# --------------------------------------------------------------------------- CIEDE2000


def test_sharma_has_34_pairs():
    assert len(SHARMA_2005) == 34


def test_colour_delta_e_reproduces_sharma_2005():
    rows = [row for i, row in enumerate(SHARMA_2005) if i != SHARMA_DISCONTINUITY]
    lab_1 = np.array([row[0] for row in rows])
    lab_2 = np.array([row[1] for row in rows])
    expected = np.array([row[2] for row in rows])
    np.testing.assert_allclose(colour.delta_E(lab_1, lab_2, method="CIE 2000"), expected, atol=1e-4)
    # symmetric, as the formula is
    np.testing.assert_allclose(colour.delta_E(lab_2, lab_1, method="CIE 2000"), expected, atol=1e-4)


def test_sharma_pair_14_lands_on_one_side_of_the_hue_discontinuity():
    # |h1 - h2| is 180 degrees up to rounding: the mean hue jumps by 180 degrees there, and
    # the two published neighbours (pairs 13 and 15) are the two values it can take.
    lab_1, lab_2, expected = SHARMA_2005[SHARMA_DISCONTINUITY]
    value = float(colour.delta_E(np.array(lab_1), np.array(lab_2), method="CIE 2000"))
    assert expected == 4.8045
    assert min(abs(value - 4.8045), abs(value - 4.7461)) < 1e-4


# IEC 61966-2-1's linear sRGB -> XYZ matrix (the one colour-science carries) and the CIE
# 1976 L*a*b* formulas, written out here so the check does not go through colour.
_SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
_D65_XY = (0.3127, 0.3290)


def _lab_by_hand(rgb):
    xyz = np.asarray(rgb, dtype=np.float64) @ _SRGB_TO_XYZ.T
    x, y = _D65_XY
    white = np.array([x / y, 1.0, (1.0 - x - y) / y])
    t = xyz / white
    delta = 6.0 / 29.0
    f = np.where(t > delta ** 3, np.cbrt(t), t / (3.0 * delta ** 2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])],
                    axis=-1)


def test_ciede2000_of_an_rgb_image_is_delta_e_of_its_labs():
    ours = np.array([[[0.2, 0.4, 0.6], [1.0, 1.0, 1.0], [0.001, 0.002, 0.0005]],
                     [[3.0, 0.5, 0.1], [0.18, 0.18, 0.18], [0.0, 0.0, 0.0]]])
    ref = np.array([[[0.25, 0.4, 0.55], [0.9, 1.0, 1.1], [0.002, 0.002, 0.002]],
                    [[2.5, 0.6, 0.1], [0.18, 0.18, 0.18], [0.05, 0.0, 0.0]]])
    expected = colour.delta_E(_lab_by_hand(ours), _lab_by_hand(ref), method="CIE 2000")
    got = metrics.ciede2000(ours, ref)
    assert got.shape == (2, 3)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
    assert got[1, 1] == 0.0
    assert np.all(got[[0, 0, 0, 1, 1], [0, 1, 2, 0, 2]] > 0.1)


def test_ciede2000_is_linear_input_relative_to_white_y_1():
    # white against black: only L* differs, 100 against 0, and S_L = 1 at L-bar = 50
    np.testing.assert_allclose(metrics.ciede2000(np.ones((1, 1, 3)), np.zeros((1, 1, 3))), [[100.0]], atol=1e-3)
    # linear 0.18 grey has L* = 116 * 0.18^(1/3) - 16 = 49.496 (a*, b* ~ 0); read as
    # sRGB-encoded (decoded to 0.027 first) it would have L* = 18.9
    grey = np.full((1, 1, 3), 0.18)
    lightness = 116.0 * 0.18 ** (1.0 / 3.0) - 16.0
    expected = colour.delta_E(np.array([lightness, 0.0, 0.0]), np.zeros(3), method="CIE 2000")
    np.testing.assert_allclose(metrics.ciede2000(grey, np.zeros((1, 1, 3))), [[expected]], atol=1e-2)
    encoded = colour.delta_E(np.array([18.9, 0.0, 0.0]), np.zeros(3), method="CIE 2000")
    assert abs(metrics.ciede2000(grey, np.zeros((1, 1, 3)))[0, 0] - encoded) > 10.0
    # HDR: 8x the white is L* = 116 * 2 - 16 = 216
    np.testing.assert_allclose(metrics._linear_srgb_to_lab(np.full(3, 8.0))[0], 216.0, atol=1e-3)


def test_ciede2000_refuses_nan_and_unequal_shapes():
    image = np.zeros((2, 2, 3))
    with pytest.raises(ValueError):
        metrics.ciede2000(image, np.zeros((2, 3, 3)))
    bad = image.copy()
    bad[0, 0, 1] = np.nan
    with pytest.raises(ValueError):
        metrics.ciede2000(bad, image)


# --------------------------------------------------------------------------- RMSE, PSNR, relMSE


def test_rmse_and_psnr_by_hand():
    ref = np.array([1.0, 2.0, 3.0, 4.0])
    # differences (0, 0, 0, 2): MSE = 4 / 4 = 1, peak = max(ref) = 4, PSNR = 10 log10(16) dB
    ours = np.array([1.0, 2.0, 3.0, 6.0])
    assert metrics.rmse(ours, ref) == pytest.approx(1.0)
    assert metrics.psnr(ours, ref) == pytest.approx(12.041199826559248)
    # differences (0, 1, 0, 0): MSE = 0.25, RMSE = 0.5; PSNR at data_range 1 = 10 log10(4)
    ours = np.array([1.0, 3.0, 3.0, 4.0])
    assert metrics.rmse(ours, ref) == pytest.approx(0.5)
    assert metrics.psnr(ours, ref, data_range=1.0) == pytest.approx(6.020599913279624)
    assert metrics.psnr(ref, ref) == math.inf
    # a black reference has no peak: undefined, not -inf
    assert metrics.psnr(np.array([0.0, 1.0]), np.zeros(2)) is None


def test_relmse_by_hand():
    ref = np.array([0.0, 1.0])
    ours = np.array([0.1, 1.5])
    # (0.01 / (0 + 0.01) + 0.25 / (1 + 0.01)) / 2
    assert metrics.RELMSE_EPSILON == 1e-2
    assert metrics.relmse(ours, ref) == pytest.approx((1.0 + 0.25 / 1.01) / 2)


# --------------------------------------------------------------------------- relative error


def test_radiance_floor_is_1e_3_of_the_99th_percentile():
    ref = np.arange(100.0).reshape(5, 20, 1).repeat(3, axis=2)
    # P99 of 0..99 (each thrice) with linear interpolation is 98.01 -> eps = 0.09801
    assert metrics.radiance_floor(ref) == pytest.approx(1e-3 * 98.01)
    # |radiance|: a negative reference has the same floor
    assert metrics.radiance_floor(-ref) == pytest.approx(1e-3 * 98.01)
    assert metrics.radiance_floor(np.zeros((4, 4, 3))) == 1e-12


def test_relative_error_of_a_black_reference_pixel_is_ours_over_eps():
    ref = np.arange(100.0).reshape(5, 20, 1).repeat(3, axis=2)
    ours = ref.copy()
    ours[0, 0] = [0.5, 0.0, 0.02]  # ref is 0 there
    ours[4, 19] = 99.0 * 1.01  # ref is 99 there
    eps = metrics.radiance_floor(ref)
    rel = metrics.relative_error(ours, ref, eps)
    np.testing.assert_allclose(rel[0, 0], [0.5 / 0.09801, 0.0, 0.02 / 0.09801])
    np.testing.assert_allclose(rel[4, 19], 0.01)
    assert np.count_nonzero(rel) == 5
    with pytest.raises(ValueError):
        metrics.relative_error(ours, ref, 0.0)


def test_radiance_metrics_by_hand():
    ref = np.array([[[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]])
    ours = np.array([[[1.1, 1.0, 1.0], [0.0, 0.0, 0.002]]])
    result = metrics.radiance_metrics(ours, ref)
    # values 0,0,0,1,1,1: P99 = 1, eps = 1e-3; relative errors 0.1, 0, 0, 0, 0, 2
    assert result["pixels"] == 2
    assert result["rel_max"] == pytest.approx(2.0)
    assert result["rel_p50"] == pytest.approx(0.0)
    assert result["abs_max"] == pytest.approx(0.1)
    assert result["abs_mean"] == pytest.approx(0.102 / 6)
    assert result["rmse"] == pytest.approx(math.sqrt((0.01 + 0.002 ** 2) / 6))
    assert result["relmse"] == pytest.approx((0.01 / 1.01 + 0.002 ** 2 / 0.01) / 6)
    assert result["psnr"] == pytest.approx(10 * math.log10(1.0 / ((0.01 + 0.002 ** 2) / 6)))
    # the mask picks the black pixel; the floor still comes from the whole reference
    masked = metrics.radiance_metrics(ours, ref, mask=np.array([[False, True]]))
    assert masked["pixels"] == 1
    assert masked["rel_max"] == pytest.approx(2.0)
    assert masked["abs_max"] == pytest.approx(0.002)
    # and the PSNR peak too (max of the whole reference, 1)
    assert masked["psnr"] == pytest.approx(10 * math.log10(1.0 / (0.002 ** 2 / 3)))
    assert set(result) == {"pixels", "rel_p50", "rel_p99", "rel_p999", "rel_max", "abs_mean", "abs_max", "rmse",
                           "relmse", "psnr", "ciede2000_mean", "ciede2000_max", "flip_mean"}


def test_radiance_metrics_of_identical_images():
    rng = np.random.default_rng(1)
    ref = rng.random((16, 16, 3)).astype(np.float32)
    result = metrics.radiance_metrics(ref, ref)
    assert result["psnr"] == math.inf
    assert all(result[k] == 0.0 for k in result if k not in ("pixels", "psnr"))


def test_an_empty_mask_gives_no_pixels_and_no_nan():
    rng = np.random.default_rng(2)
    ref = rng.random((8, 8, 3))
    result = metrics.radiance_metrics(ref * 1.1, ref, mask=np.zeros((8, 8), dtype=bool))
    assert result["pixels"] == 0
    assert all(value is None for key, value in result.items() if key != "pixels")
    json.dumps(result, allow_nan=False)


def test_a_black_reference_gives_json_safe_metrics():
    ref = np.zeros((8, 8, 3))
    ours = np.full((8, 8, 3), 0.5)
    result = metrics.radiance_metrics(ours, ref)
    assert result["psnr"] is None
    assert result["rel_max"] == pytest.approx(0.5 / 1e-12)
    assert result["flip_mean"] > 0.5
    json.dumps(result, allow_nan=False)


def test_radiance_metrics_refuses_bad_input():
    ref = np.zeros((4, 4, 3))
    bad = ref.copy()
    bad[1, 1, 1] = np.inf
    with pytest.raises(ValueError):
        metrics.radiance_metrics(bad, ref)
    with pytest.raises(ValueError):
        metrics.radiance_metrics(ref, ref, mask=np.ones((4, 4), dtype=np.int64))
    with pytest.raises(ValueError):
        metrics.radiance_metrics(ref[..., :2], ref[..., :2])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_metrics_by_mask_equal_the_numpy_formulas_mask_by_mask(dtype):
    # the one-pass kernel against the definitions written out in numpy, per mask
    rng = np.random.default_rng(7)
    ref = (rng.random((37, 53, 3)) ** 3).astype(dtype)
    ours = (ref * (1 + 1e-3 * rng.standard_normal(ref.shape))).astype(dtype)
    ours[3, 4] = ref[3, 4]  # a pixel equal on both sides
    ours[10, 10, 1] += 0.5  # an outlier
    masks = [None, rng.random((37, 53)) < 0.3, np.zeros((37, 53), dtype=bool)]
    eps = metrics.radiance_floor(ref)
    results = metrics.radiance_metrics_by_mask(ours, ref, masks, eps=eps, with_flip=False, outlier_rel=1e-2)
    o, r = ours.astype(np.float64), ref.astype(np.float64)
    relative = np.abs(o - r) / np.maximum(np.abs(r), eps)
    delta_e = metrics.ciede2000(o, r)
    for mask, result in zip(masks, results):
        selected = np.ones((37, 53), dtype=bool) if mask is None else mask
        assert result == metrics.radiance_metrics(ours, ref, mask=mask, eps=eps, with_flip=False, outlier_rel=1e-2)
        assert result["pixels"] == int(selected.sum())
        if not selected.any():
            assert all(v is None for k, v in result.items() if k != "pixels")
            continue
        rel, diff = relative[selected].ravel(), (o - r)[selected].ravel()
        assert [result["rel_p50"], result["rel_p99"], result["rel_p999"]] == list(np.percentile(rel, [50, 99, 99.9]))
        assert result["rel_max"] == rel.max() and result["abs_max"] == np.abs(diff).max()
        assert result["abs_mean"] == pytest.approx(np.abs(diff).mean(), rel=1e-12)
        assert result["rmse"] == pytest.approx(math.sqrt(np.mean(diff ** 2)), rel=1e-12)
        assert result["relmse"] == pytest.approx(np.mean(diff ** 2 / (r[selected].ravel() ** 2 + 1e-2)), rel=1e-12)
        assert result["ciede2000_max"] == delta_e[selected].max()
        assert result["ciede2000_mean"] == pytest.approx(delta_e[selected].mean(), rel=1e-12)
        assert result["outlier_fraction"] == np.mean(relative.max(axis=2)[selected] > 1e-2)
    assert results[0]["outlier_fraction"] > 0


@pytest.mark.parametrize("share", [0.25, 0.75])
def test_ciede2000_converts_the_differing_pixels_or_all_alike(share):
    # below half the pixels differing only those are converted, above it all are: same map
    import colour

    rng = np.random.default_rng(11)
    ref = rng.random((40, 30, 3))
    ours = ref.copy()
    differ = rng.random((40, 30)) < share
    ours[differ] *= 1.05
    expected = np.zeros((40, 30))
    with colour.domain_range_scale("reference"):
        expected[differ] = colour.delta_E(metrics._linear_srgb_to_lab(ours[differ]),
                                          metrics._linear_srgb_to_lab(ref[differ]), method="CIE 2000")
    np.testing.assert_allclose(metrics.ciede2000(ours, ref), expected, rtol=1e-12, atol=0)
    assert np.all(metrics.ciede2000(ours, ref)[~differ] == 0.0)


def test_metrics_by_mask_name_the_image_holding_nan():
    ref = np.ones((4, 4, 3), dtype=np.float32)
    bad = ref.copy()
    bad[2, 3, 0] = np.nan
    for ours, image, name in ((bad, ref, "ours"), (ref, bad, "ref")):
        for eps in (None, 1e-3):
            with pytest.raises(ValueError, match=f"^{name}: holds NaN or Inf"):
                metrics.radiance_metrics_by_mask(ours, image, [None], eps=eps, with_flip=False)


# --------------------------------------------------------------------------- FLIP


def _test_image(shape=(48, 48), seed=3):
    rng = np.random.default_rng(seed)
    image = np.zeros(shape + (3,), dtype=np.float32)
    image[8:40, 8:40] = [0.8, 0.4, 0.2]
    return image + 0.05 * rng.random(shape + (3,)).astype(np.float32)


def test_flip_of_an_image_with_itself_is_zero():
    image = _test_image()
    mean, error_map = metrics.flip(image, image)
    assert mean == 0.0
    assert error_map.shape == (48, 48)
    assert np.all(error_map == 0.0)


def test_flip_of_a_different_image_is_positive_where_it_differs():
    ref = _test_image()
    ours = ref.copy()
    ours[20:28, 20:28] *= 2.0
    mean, error_map = metrics.flip(ours, ref)
    assert 0.0 < mean < 1.0
    assert error_map[24, 24] > 0.1
    assert error_map[24, 24] > 10 * error_map[2, 2]
    assert np.all((error_map >= 0.0) & (error_map <= 1.0))
    assert mean == pytest.approx(float(error_map.mean()), rel=1e-5)


def test_flip_clamps_negative_radiance_to_zero():
    ref = _test_image()
    ours = ref.copy()
    ours[0:4, 0:4] = -1.0
    clamped = np.maximum(ours, 0.0)
    np.testing.assert_array_equal(metrics.flip(ours, ref)[1], metrics.flip(clamped, ref)[1])


def test_flip_against_a_black_reference_does_not_exit():
    # the evaluator itself calls exit(-1) for an all-black reference
    ref = np.zeros((16, 16, 3))
    mean, error_map = metrics.flip(np.full((16, 16, 3), 0.5), ref)
    assert mean > 0.5
    assert metrics.flip(ref, ref)[0] == 0.0
    # two very dark images are compared after a common power-of-two scaling
    dark = metrics.flip(_test_image() * 1e-9, _test_image(seed=4) * 1e-9)
    bright = metrics.flip(_test_image(), _test_image(seed=4))
    assert dark[0] == pytest.approx(bright[0], rel=1e-3)


@pytest.mark.parametrize("ours, ref", [
    (np.zeros((8, 8, 3)), np.zeros((8, 9, 3))),
    (np.zeros((8, 8, 4)), np.zeros((8, 8, 4))),
    (np.zeros((8, 8)), np.zeros((8, 8))),
    (np.full((8, 8, 3), np.nan), np.zeros((8, 8, 3))),
    (np.zeros((8, 8, 3)), np.full((8, 8, 3), np.inf)),
    (np.full((8, 8, 3), 1e39), np.zeros((8, 8, 3))),
    (np.zeros((0, 8, 3)), np.zeros((0, 8, 3))),
])
def test_flip_refuses_bad_input_with_value_error(ours, ref):
    with pytest.raises(ValueError):
        metrics.flip(ours, ref)


# --------------------------------------------------------------------------- z-test


def test_deterministic_spp_is_mitsubas_budget():
    assert metrics.deterministic_spp(48 * 48) == 2_000_000 // 2304 == 868
    assert metrics.deterministic_spp(512 * 512) == 7
    assert metrics.deterministic_spp(1920 * 1080) == 1  # 0 would pass anything


def test_z_score_and_p_value_at_one_pixel():
    mean = np.array([[[0.53, 0.501, 0.5]]])
    ref = np.array([[[0.50, 0.500, 0.5]]])
    var = np.array([[[0.04, 0.0, 0.3]]])
    z, p = metrics.z_scores(mean, ref, var, 16)
    # z = 0.03 * sqrt(16 / 0.04) = 0.6; the floor 1e-4 replaces a zero variance:
    # z = 0.001 * sqrt(16 / 1e-4) = 0.4
    np.testing.assert_allclose(z[0, 0], [0.6, 0.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(p[0, 0], 2.0 * (1.0 - norm.cdf(z[0, 0])), rtol=1e-12)
    np.testing.assert_allclose(p[0, 0, 0], 0.5485062355001472, rtol=1e-12)


def _noisy(seed, shape=(256, 256, 3), spp=64):
    rng = np.random.default_rng(seed)
    ref = 0.2 + rng.random(shape)
    # per-sample variance well above Mitsuba's floor of 1e-4, so the floor does not act
    variance = 0.01 + 0.09 * rng.random(shape)
    mean = ref + rng.normal(size=shape) * np.sqrt(variance / spp)
    return mean, ref, variance, spp


def test_z_test_passes_a_mean_with_the_stated_variance():
    mean, ref, variance, spp = _noisy(5)
    result = metrics.z_test(mean, ref, variance, spp)
    pixels = 256 * 256
    assert result["sidak_level"] == pytest.approx(1.0 - 0.99 ** (1.0 / pixels), rel=1e-9)
    assert result["passed"] is True
    # expected failures: 3 * 65536 * 1.5e-7 = 0.03
    assert result["fraction_passing"] >= 1.0 - 3.0 / (3 * pixels)
    assert result["map"].shape == (256, 256) and result["map"].dtype == bool
    assert result["spp"] == spp and result["pixel_fraction"] == 0.9975
    assert 3.0 < result["z_max"] < result_z_threshold(result["sidak_level"])


def result_z_threshold(level):
    return float(norm.isf(level / 2.0))


def test_z_test_false_positive_rate_is_the_sidak_level():
    # At alpha = 0.01 the per-value level (1.5e-7) is too small to count failures of, so
    # choose alpha for a level of 5e-4 (the largest that 1 - alpha keeps in float64 at
    # this size): then about 98 of the 196608 values fail.
    mean, ref, variance, spp = _noisy(6)
    values = 3 * 256 * 256
    alpha = 1.0 - (1.0 - 5e-4) ** (256 * 256)
    result = metrics.z_test(mean, ref, variance, spp, alpha=alpha)
    level = result["sidak_level"]
    assert level == pytest.approx(5e-4, rel=1e-3)
    failing = round((1.0 - result["fraction_passing"]) * values)
    assert abs(failing - level * values) < 4.5 * math.sqrt(level * (1.0 - level) * values)
    assert result["passed"] is True  # 98 failing values are far below 0.25% of the pixels


def test_z_test_fails_a_biased_mean():
    mean, ref, variance, spp = _noisy(7)
    sigma = np.sqrt(variance / spp)
    result = metrics.z_test(mean + 8.0 * sigma, ref, variance, spp)
    assert result["passed"] is False
    assert result["fraction_passing"] < 0.01
    assert result["z_max"] > 8.0


def test_z_test_pixel_fraction_is_99_75_percent_of_pixels():
    mean, ref, variance, spp = _noisy(8)
    sigma = np.sqrt(variance / spp)
    flat_mean, flat_sigma = mean.reshape(-1, 3), sigma.reshape(-1, 3)
    pixels = 256 * 256

    def with_biased_pixels(count, channels=slice(None)):
        biased = flat_mean.copy()
        biased[:count, channels] += 10.0 * flat_sigma[:count, channels]
        return metrics.z_test(biased.reshape(mean.shape), ref, variance, spp)

    assert with_biased_pixels(int(0.002 * pixels))["passed"] is True
    assert with_biased_pixels(int(0.003 * pixels))["passed"] is False
    # Mitsuba counts passing channels / 3: 0.6% of pixels failing in one channel only is
    # 0.2% of a pixel count and passes, though those pixels are marked failing in the map
    one_channel = with_biased_pixels(int(0.006 * pixels), channels=slice(0, 1))
    assert one_channel["passed"] is True
    assert one_channel["fraction_passing"] == pytest.approx(1.0 - int(0.006 * pixels) / (3 * pixels), abs=1e-5)
    assert one_channel["map"].mean() == pytest.approx(1.0 - int(0.006 * pixels) / pixels, abs=1e-5)


def test_z_test_refuses_bad_input():
    image = np.zeros((4, 4, 3))
    # slightly negative variances (cancellation in E[x^2] - E[x]^2) are floored, not refused
    assert metrics.z_test(image, image, np.full((4, 4, 3), -1e-9), 4)["passed"]
    with pytest.raises(ValueError):
        metrics.z_test(image, image, image, 0)
    with pytest.raises(ValueError):
        metrics.z_test(image, image[:, :3], image, 4)
    nan = image.copy()
    nan[0, 0, 0] = np.nan
    with pytest.raises(ValueError):
        metrics.z_test(nan, image, image, 4)


def test_ciede2000_works_in_a_child_forked_after_the_parent_used_it():
    # a suite's worker forked from a process whose metric threads exist only in the parent
    import multiprocessing

    rng = np.random.default_rng(5)
    ours, ref = rng.random((70, 1000, 3)), rng.random((70, 1000, 3))  # several blocks
    expected = metrics.ciede2000(ours, ref)
    with multiprocessing.get_context("fork").Pool(1) as pool:
        got = pool.apply_async(metrics.ciede2000, (ours, ref)).get(timeout=120)
    np.testing.assert_array_equal(got, expected)
