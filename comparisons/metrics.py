"""Image metrics for comparing a radiance image with a reference: numpy on arrays, with
the per-value error sums in one Numba pass (error_sums.py).

Sources and conventions:

- Relative error with a floor: DESIGN.md ("Radiance error"), |ours - ref| / max(|ref|, eps)
  with eps = 1e-3 x the reference's 99th-percentile |radiance|.
- relMSE: Rousselle, Knaus, Zwicker, "Adaptive sampling and reconstruction using greedy
  error minimization", SIGGRAPH Asia 2011 (the relative MSE of the denoising literature).
- CIEDE2000: Sharma, Wu, Dalal, "The CIEDE2000 color-difference formula: implementation
  notes, supplementary test data, and mathematical observations", Color Res. Appl. 30(1),
  2005; computed by colour-science (`colour.delta_E(method="CIE 2000")`).
- FLIP: Andersson et al., "FLIP: A Difference Evaluator for Alternating Images", HPG 2020,
  and "Visualizing Errors in Rendered High Dynamic Range Images", Eurographics 2021
  (HDR-FLIP); computed by NVIDIA's `flip_evaluator` package.
- z-test: Mitsuba 3's render tests, src/render/tests/test_renders.py (`z_test` and the
  Sidak-corrected acceptance in `test_render`).

Every image is linear RGB, (H, W, 3); the metrics compute in float64 whatever the input
precision. Inputs holding NaN or Inf are refused with ValueError, so no NaN or Inf comes
out, with one documented exception: PSNR is +inf for identical images.
"""

from __future__ import annotations

import math

import numpy as np

# DESIGN.md's floor: a fraction of a high percentile of the reference, so a few very
# bright pixels do not set it and black pixels do not divide by zero.
FLOOR_FRACTION = 1e-3
FLOOR_PERCENTILE = 99.0
# An all-black reference still needs a positive floor.
FLOOR_MINIMUM = 1e-12

# The usual relMSE regulariser (Rousselle et al. 2011), for radiance of order 1.
RELMSE_EPSILON = 1e-2

# Mitsuba's test_renders.py: variance floor, per-image sample budget, significance level,
# fraction of pixels that must pass.
Z_TEST_VARIANCE_FLOOR = 1e-4
Z_TEST_SAMPLE_BUDGET = 2_000_000
Z_TEST_ALPHA = 0.01
Z_TEST_PIXEL_FRACTION = 0.9975

_CIE_1931_2 = "CIE 1931 2 Degree Standard Observer"


# --------------------------------------------------------------------------- validation


def _image(array, name: str, channels: int | None = 3) -> np.ndarray:
    """`array` as finite float64, (H, W, channels) when channels is given."""
    try:
        image = np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: not a numeric array ({err})") from None
    if channels is not None and (image.ndim != 3 or image.shape[2] != channels):
        raise ValueError(f"{name}: expected an (H, W, {channels}) image, got shape {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ValueError(f"{name}: holds NaN or Inf")
    return image


def _float_image(array, name: str) -> np.ndarray:
    """`array` as a C-contiguous (H, W, 3) float32 or float64 image, not checked for
    NaN or Inf (for callers that check it in their own pass)."""
    try:
        image = np.asarray(array)
        if image.dtype not in (np.float32, np.float64):
            image = image.astype(np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: not a numeric array ({err})") from None
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name}: expected an (H, W, 3) image, got shape {image.shape}")
    return np.ascontiguousarray(image)


def _same_shape(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{names}: shapes differ, {a.shape} and {b.shape}")


def _positive(value, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return value


# --------------------------------------------------------------------------- relative error


def radiance_floor(reference) -> float:
    """The floor eps of the relative radiance error (DESIGN.md, "Radiance error").

    Definition: eps = 1e-3 * P99(|reference|), the 99th percentile (numpy's default,
    linear interpolation) over every pixel and channel given, not over a mask. When that
    is 0 (a reference black in more than 99% of its values, or an empty one), eps = 1e-12:
    the floor is never 0. Raises ValueError for NaN or Inf.
    """
    values = _image(reference, "reference", channels=None)
    if values.size == 0:
        return FLOOR_MINIMUM
    eps = FLOOR_FRACTION * float(np.percentile(np.abs(values), FLOOR_PERCENTILE))
    return eps if eps > 0.0 else FLOOR_MINIMUM


def relative_error(ours, ref, eps) -> np.ndarray:
    """Elementwise relative error with a floor: |ours - ref| / max(|ref|, eps).

    Any equal shapes; float64 result of that shape. eps must be finite and > 0 (see
    `radiance_floor`), so a pixel whose reference is 0 gets |ours| / eps, never a division
    by zero. Raises ValueError for NaN/Inf, unequal shapes or a bad eps.
    """
    ours = _image(ours, "ours", channels=None)
    ref = _image(ref, "ref", channels=None)
    _same_shape(ours, ref, "ours and ref")
    eps = _positive(eps, "eps")
    return np.abs(ours - ref) / np.maximum(np.abs(ref), eps)


def excess_error(ours, value, slack, reference, mask, outlier_rel: float = 1e-2, eps=None) -> dict:
    """The relative error beyond a slack: max(|ours - value| - slack, 0) / max(|reference|, eps).

    For a result that the reference predicts only to within a per-pixel, per-channel
    `slack` (an A-buffer shading once per fragment: references/mitsuba/subsamples.py),
    `value` is the prediction and `reference` the image whose floor eps (default
    `radiance_floor(reference)`) scales the error, as `relative_error` does. Over the
    pixels where `mask` (H, W) holds, each pixel's largest channel: p50, p99, p999 and max
    (None where no pixel qualifies), `outlier_fraction` (the share above `outlier_rel`),
    `slack_mean` (the mean of slack / max(|reference|, eps): 0 is a judgement as strict as
    `relative_error`'s), and `count`. Raises ValueError for NaN/Inf or unequal shapes.
    """
    ours = _image(ours, "ours", channels=None)
    value = _image(value, "value", channels=None)
    slack = _image(slack, "slack", channels=None)
    reference = _image(reference, "reference", channels=None)
    for name, array in (("value", value), ("slack", slack), ("reference", reference)):
        _same_shape(ours, array, f"ours and {name}")
    if np.any(slack < 0):
        raise ValueError("slack must be >= 0")
    eps = radiance_floor(reference) if eps is None else _positive(eps, "eps")
    scale = np.maximum(np.abs(reference), eps)
    excess = (np.maximum(np.abs(ours - value) - slack, 0.0) / scale).max(axis=-1)
    mask = np.asarray(mask, dtype=bool)
    chosen = excess[mask]
    relative_slack = (slack / scale).max(axis=-1)[mask]
    if chosen.size == 0:
        return {"p50": None, "p99": None, "p999": None, "max": None, "outlier_fraction": None, "slack_mean": None,
                "count": 0, "eps": eps}
    p50, p99, p999 = (float(v) for v in np.percentile(chosen, [50, 99, 99.9]))
    return {"p50": p50, "p99": p99, "p999": p999, "max": float(chosen.max()),
            "outlier_fraction": float(np.mean(chosen > outlier_rel)), "slack_mean": float(relative_slack.mean()),
            "count": int(chosen.size), "eps": eps}


# --------------------------------------------------------------------------- MSE family


def rmse(ours, ref) -> float:
    """Root-mean-square error: sqrt(mean((ours - ref)^2)) over every element.

    Any equal shapes with at least one element. Raises ValueError for NaN/Inf, unequal or
    empty arrays.
    """
    ours = _image(ours, "ours", channels=None)
    ref = _image(ref, "ref", channels=None)
    _same_shape(ours, ref, "ours and ref")
    if ours.size == 0:
        raise ValueError("rmse of empty arrays")
    return float(np.sqrt(np.mean((ours - ref) ** 2)))


def psnr(ours, ref, data_range=None) -> float | None:
    """Peak signal-to-noise ratio in dB: 10 log10(data_range^2 / MSE), MSE over every element.

    data_range defaults to max(ref) over every element given (HDR radiance has no fixed
    peak; the reference's brightest value stands in for it). Returns float('inf') when
    MSE == 0 (identical images; the one Inf any metric here returns, which a JSON writer
    must handle), and None when the ratio is undefined: MSE > 0 with data_range <= 0 (a
    black or negative reference). Raises ValueError for NaN/Inf, unequal or empty arrays,
    or a non-finite data_range.
    """
    ours = _image(ours, "ours", channels=None)
    ref = _image(ref, "ref", channels=None)
    _same_shape(ours, ref, "ours and ref")
    if ours.size == 0:
        raise ValueError("psnr of empty arrays")
    peak = float(np.max(ref)) if data_range is None else float(data_range)
    if not math.isfinite(peak):
        raise ValueError(f"data_range must be finite, got {peak}")
    return _psnr(float(np.mean((ours - ref) ** 2)), peak)


def _psnr(mse: float, peak: float) -> float | None:
    if mse == 0.0:
        return float("inf")
    if peak <= 0.0:
        return None
    return float(10.0 * math.log10(peak * peak / mse))


def relmse(ours, ref) -> float:
    """Relative MSE: mean((ours - ref)^2 / (ref^2 + RELMSE_EPSILON)), RELMSE_EPSILON = 1e-2.

    Per element (pixel and channel), averaged over every element. Raises ValueError for
    NaN/Inf, unequal or empty arrays.
    """
    ours = _image(ours, "ours", channels=None)
    ref = _image(ref, "ref", channels=None)
    _same_shape(ours, ref, "ours and ref")
    if ours.size == 0:
        raise ValueError("relmse of empty arrays")
    return float(np.mean((ours - ref) ** 2 / (ref * ref + RELMSE_EPSILON)))


# --------------------------------------------------------------------------- CIEDE2000


def _linear_srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    import colour

    illuminant = colour.CCS_ILLUMINANTS[_CIE_1931_2]["D65"]
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    # Pinned to colour's "reference" scale: RGB and XYZ in [0, 1] nominal, Lab L in
    # [0, 100], whatever a caller set globally.
    with colour.domain_range_scale("reference"):
        # The radiance is already linear: no decoding CCTF. sRGB's whitepoint is D65, the
        # illuminant asked for, so there is nothing to adapt.
        xyz = colour.RGB_to_XYZ(rgb, srgb, illuminant=srgb.whitepoint,
                                chromatic_adaptation_transform=None, apply_cctf_decoding=False)
        return colour.XYZ_to_Lab(xyz, illuminant=illuminant)


def _delta_e_2000(ours_rgb: np.ndarray, ref_rgb: np.ndarray) -> np.ndarray:
    import colour

    return np.asarray(colour.delta_E(_linear_srgb_to_lab(ours_rgb), _linear_srgb_to_lab(ref_rgb), method="CIE 2000"),
                      dtype=np.float64)


# colour-science computes with a dozen whole-array temporaries: blocks that stay in cache,
# one thread per core (numpy releases the GIL), run faster (docs/decisions/code-history.md).
# Every operation is elementwise, so the result does not depend on the blocking.
_CIEDE2000_BLOCK = 32768
_POOL = None  # (the process id it was made in, the pool)


def _pool():
    import os

    global _POOL
    # a forked child (a suite's worker) inherits the pool object but not its threads
    if _POOL is None or _POOL[0] != os.getpid():
        from concurrent.futures import ThreadPoolExecutor

        _POOL = (os.getpid(), ThreadPoolExecutor(max_workers=os.cpu_count() or 1,
                                                 thread_name_prefix="crossrender-metrics"))
    return _POOL[1]


def ciede2000(ours, ref) -> np.ndarray:
    """Per-pixel CIEDE2000 colour difference (Sharma, Wu, Dalal 2005) of two linear-sRGB images.

    Both images (..., 3), usually (H, W, 3), linear sRGB (IEC 61966-2-1 primaries, D65
    white). Each goes linear sRGB -> CIE XYZ (colour.RGB_to_XYZ with the sRGB colourspace,
    its D65 whitepoint, no chromatic adaptation and apply_cctf_decoding=False, since the
    values are already linear) -> CIE L*a*b* (colour.XYZ_to_Lab with illuminant D65 of the
    CIE 1931 2 degree observer), then colour.delta_E(method="CIE 2000") with
    kL = kC = kH = 1. Lab is relative to a white of Y = 1: RGB (1, 1, 1) has L* = 100,
    and HDR values above 1 are allowed (L* > 100 follows the same cube-root law). Returns
    float64 of shape (...). Raises ValueError for NaN/Inf or unequal shapes.
    """
    ours = _image(ours, "ours", channels=None)
    ref = _image(ref, "ref", channels=None)
    _same_shape(ours, ref, "ours and ref")
    if ours.ndim < 1 or ours.shape[-1] != 3:
        raise ValueError(f"ours and ref: expected (..., 3) RGB, got shape {ours.shape}")
    return _ciede2000(ours, ref)


def _ciede2000(ours: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """`ciede2000` of finite (..., 3) float arrays of one shape, unchecked."""
    import colour

    # identical colours differ by exactly 0: where at most half the pixels differ (a
    # background both sides share is often half the image) only those are converted;
    # otherwise gathering them costs more than converting the rest
    differ = (ours[..., 0] != ref[..., 0]) | (ours[..., 1] != ref[..., 1]) | (ours[..., 2] != ref[..., 2])
    delta_e = np.zeros(ours.shape[:-1])
    count = int(np.count_nonzero(differ))
    if count == 0:
        return delta_e
    if 2 * count <= differ.size:
        ours_rgb, ref_rgb = ours[differ], ref[differ]
    else:
        ours_rgb, ref_rgb = ours.reshape(-1, 3), ref.reshape(-1, 3)
    starts = range(0, len(ours_rgb), _CIEDE2000_BLOCK)
    # colour's scale is one global: set once here, never entered and left by the workers
    with colour.domain_range_scale("reference"):
        blocks = list(_pool().map(lambda i: _delta_e_2000(ours_rgb[i:i + _CIEDE2000_BLOCK],
                                                          ref_rgb[i:i + _CIEDE2000_BLOCK]), starts))
    if 2 * count <= differ.size:
        delta_e[differ] = np.concatenate(blocks)
    else:
        delta_e = np.concatenate(blocks).reshape(delta_e.shape)
        delta_e[~differ] = 0.0
    return delta_e


# --------------------------------------------------------------------------- FLIP

# flip_evaluator 1.7 derives HDR-FLIP's exposure range from the reference: start =
# log2(x_max / Y_max), stop = log2(x_max / max(Y_median, FLT_EPSILON)), and calls exit(-1)
# when start > stop, i.e. whenever the reference's largest luminance is below FLT_EPSILON
# (an all-black reference). Keep clear of that edge by a factor of 2.
_FLT_EPSILON = float(np.finfo(np.float32).eps)
_FLIP_MIN_LUMINANCE = 2.0 * _FLT_EPSILON
# FLIP.h's ACES coefficients (0.6 cancels its pre-exposure) and the tone-mapped value
# 0.85 that the brightest pixel is exposed to.
_ACES = (0.6 * 0.6 * 2.51, 0.6 * 0.03, 0.0, 0.6 * 0.6 * 2.43, 0.6 * 0.59, 0.14)
_FLIP_TARGET = 0.85


def _flip_input(array, name: str) -> np.ndarray:
    image = _image(array, name)
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name}: empty image {image.shape}")
    # HDR-FLIP wants non-negative linear RGB; float32 is what the C++ side reads, and a
    # float64 above float32's range would become Inf there.
    with np.errstate(over="ignore"):
        image = np.ascontiguousarray(np.maximum(image, 0.0), dtype=np.float32)
    if not np.all(np.isfinite(image)):
        raise ValueError(f"{name}: values beyond float32's range")
    return image


def _flip_luminance(image: np.ndarray) -> np.ndarray:
    return 0.2126 * image[..., 0].astype(np.float64) + 0.7152 * image[..., 1] + 0.0722 * image[..., 2]


def _flip_exposure_range(image: np.ndarray) -> tuple[float, float]:
    """FLIP's own start/stop exposures, computed from `image` instead of the reference."""
    a0, b0, c0, a1, b1, c1 = _ACES
    a, b, c = a0 - _FLIP_TARGET * a1, b0 - _FLIP_TARGET * b1, c0 - _FLIP_TARGET * c1
    d1 = -0.5 * b / a
    x_max = d1 + math.sqrt(d1 * d1 - c / a)
    luminance = _flip_luminance(image)
    start = math.log2(x_max / float(luminance.max()))
    # the median over pixels that are not black: a black background (most renders have
    # one) would otherwise set the stop exposure near 24 and cost ~23 LDR-FLIP passes
    lit = luminance[luminance > 0.0]
    stop = math.log2(x_max / max(float(np.median(lit)) if lit.size else 0.0, _FLT_EPSILON))
    return start, max(start, stop)


def flip(ours, ref) -> tuple[float, np.ndarray]:
    """HDR-FLIP (Andersson et al. 2020, 2021) of `ours` against the reference `ref`.

    Both (H, W, 3) linear RGB, finite; negative values are clamped to 0 first (HDR-FLIP is
    defined on non-negative radiance), then the images go to the C++ evaluator as
    C-contiguous float32. Calls `flip_evaluator.evaluate(ref, ours, "HDR",
    inputsRGB=False, applyMagma=False, computeMeanError=True, parameters=...)` and returns
    (mean FLIP, error map (H, W) float32), each pixel's error in [0, 1], 0 where the
    images are identical.

    Parameters are flip_evaluator's defaults (67.02 pixels per degree: a 0.7 m wide,
    3840-pixel monitor seen from 0.7 m; the ACES tone mapper) except for one change to
    the exposure range: FLIP's rule start = log2(x_max / Y_max), stop = log2(x_max /
    max(Y_median, FLT_EPSILON)) (Y the reference's luminance, Rec. 709 weights; x_max
    the ACES input that maps to 0.85; max(2, ceil(stop - start)) steps) is applied with
    Y_median the median over the reference's *non-black* pixels. With FLIP's plain rule a
    reference that is mostly black background has Y_median = 0, a stop exposure near 24
    and about 23 steps, each a full LDR-FLIP (4 to 11 s at 512x512 here, against 0.5 s).

    Two cases the evaluator cannot take are handled here: where the reference's largest
    luminance is below 2 * FLT_EPSILON (it would exit the process), the same exposure
    rule is applied to `ours` and passed explicitly; where both images are that dark they
    are first scaled by a common power of two (the brighter one's largest luminance to
    [1, 2)). Two all-black images give (0.0, zeros).

    Raises ValueError (never SystemExit) for shapes other than equal (H, W, 3), empty
    images, NaN/Inf or values beyond float32.
    """
    test = _flip_input(ours, "ours")
    reference = _flip_input(ref, "ref")
    _same_shape(test, reference, "ours and ref")
    ref_max = float(_flip_luminance(reference).max())
    test_max = float(_flip_luminance(test).max())
    if ref_max == 0.0 and test_max == 0.0:
        return 0.0, np.zeros(reference.shape[:2], dtype=np.float32)
    if max(ref_max, test_max) < _FLIP_MIN_LUMINANCE:
        # a power of two keeps the scaling exact in float32
        scale = 2.0 ** -math.floor(math.log2(max(ref_max, test_max)))
        return flip(test.astype(np.float64) * scale, reference.astype(np.float64) * scale)
    start, stop = _flip_exposure_range(test if ref_max < _FLIP_MIN_LUMINANCE else reference)
    parameters = {"startExposure": start, "stopExposure": stop}

    import flip_evaluator

    error_map, mean, _ = flip_evaluator.evaluate(reference, test, "HDR", inputsRGB=False, applyMagma=False,
                                                 computeMeanError=True, parameters=parameters)
    error_map = np.asarray(error_map, dtype=np.float32).reshape(reference.shape[:2])
    return float(mean), error_map


# --------------------------------------------------------------------------- all at once


def radiance_metrics(ours, ref, mask=None, eps=None, data_range=None, *, flip_map=None, with_flip: bool = True,
                     delta_e_map=None, outlier_rel=None) -> dict[str, float | int | None]:
    """Every radiance metric of `ours` against the reference `ref` over the pixels `mask` selects.

    ours, ref: (H, W, 3) linear RGB, finite. mask: (H, W) bool, None for every pixel.
    "Selected values" below are the 3 channels of every selected pixel. Keys:

    - "pixels": number of selected pixels (int).
    - "rel_p50", "rel_p99", "rel_p999", "rel_max": the 50th, 99th, 99.9th percentiles
      (numpy's linear interpolation) and the maximum of `relative_error(ours, ref, eps)`
      over the selected values; eps defaults to `radiance_floor(ref)` over ALL pixels of
      ref (the floor is a property of the reference image, not of the mask).
    - "abs_mean", "abs_max": mean and maximum of |ours - ref| over the selected values.
    - "rmse": sqrt(mean((ours - ref)^2)) over the selected values.
    - "relmse": mean((ours - ref)^2 / (ref^2 + RELMSE_EPSILON)), RELMSE_EPSILON = 1e-2.
    - "psnr": 10 log10(data_range^2 / MSE) with MSE over the selected values; data_range
      defaults to max(ref) over ALL pixels and channels. float('inf') where MSE == 0
      (the only Inf in the dict), None where MSE > 0 and data_range <= 0.
    - "ciede2000_mean", "ciede2000_max": mean and maximum over the selected pixels of
      `ciede2000(ours, ref)` (linear sRGB to Lab under D65, white Y = 1).
    - "flip_mean": mean over the selected pixels of `flip(ours, ref)`'s error map,
      computed on the whole images (FLIP filters spatially, so pixels outside the mask
      still inform those inside). With mask None it is FLIP's own mean. `flip_map`, an
      (H, W) map from an earlier `flip(ours, ref)`, is used instead of computing it again;
      `with_flip=False` (and no map) leaves "flip_mean" None, for callers that skip the
      slowest metric.
    - `delta_e_map`, an (H, W) map from an earlier `ciede2000(ours, ref)`, is used the same
      way.
    - "outlier_fraction", only when `outlier_rel` is given: the share of selected pixels
      whose largest channel's relative error exceeds outlier_rel.

    Values are Python floats (JSON-ready). With no pixel selected, "pixels" is 0 and every
    other value is None. Raises ValueError for NaN/Inf, unequal or non-(H, W, 3) shapes, a
    mask that is not (H, W) bool, or an eps that is not finite and > 0.
    """
    return radiance_metrics_by_mask(ours, ref, [mask], eps, data_range, flip_map=flip_map, with_flip=with_flip,
                                    delta_e_map=delta_e_map, outlier_rel=outlier_rel)[0]


def radiance_metrics_by_mask(ours, ref, masks, eps=None, data_range=None, *, flip_map=None, with_flip: bool = True,
                             delta_e_map=None, outlier_rel=None) -> list[dict[str, float | int | None]]:
    """`radiance_metrics` over each mask of `masks` (None: every pixel), in that order.

    The per-value errors, CIEDE2000 and FLIP are computed once for all the masks; each
    dict equals what `radiance_metrics` returns for its mask alone.
    """
    from .error_sums import (
        COLUMNS,
        MAX_ABS,
        MAX_RELATIVE,
        OUTLIER_PIXELS,
        SUM_ABS,
        SUM_RELATIVE_SQUARED,
        SUM_SQUARED,
        VALUES,
        error_pass,
    )

    ours, ref = _float_image(ours, "ours"), _float_image(ref, "ref")
    _same_shape(ours, ref, "ours and ref")
    height, width = ref.shape[:2]
    layers = []
    for mask in masks:
        if mask is None:
            mask = np.ones((height, width), dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (height, width):
                raise ValueError(f"mask: expected ({height}, {width}) bool, got {mask.shape} {mask.dtype}")
        layers.append(mask)
    if eps is None:
        for name, image in (("ours", ours), ("ref", ref)):
            if not np.isfinite(image).all():
                raise ValueError(f"{name}: holds NaN or Inf")
        eps = radiance_floor(ref)
    else:
        eps = _positive(eps, "eps")
    for name, given in (("flip_map", flip_map), ("delta_e_map", delta_e_map)):
        if given is not None:
            given = np.asarray(given, dtype=np.float64)
            if given.shape != (height, width) or not np.all(np.isfinite(given)):
                raise ValueError(f"{name}: expected a finite ({height}, {width}) map, got {given.shape}")
    selections = np.ascontiguousarray(np.stack(layers)) if layers else np.zeros((0, height, width), dtype=bool)
    relative = np.empty((len(layers), 3 * height * width))
    table = np.empty((len(layers), COLUMNS))
    failed = error_pass(ours, ref, eps, selections, RELMSE_EPSILON,
                        np.inf if outlier_rel is None else float(outlier_rel), relative, table)
    if failed:
        raise ValueError(f"{('ours', 'ref')[failed - 1]}: holds NaN or Inf")
    peak = float(np.max(ref)) if (data_range is None and ref.size) else data_range
    if peak is not None and not math.isfinite(float(peak)):
        raise ValueError(f"data_range must be finite, got {peak}")

    keys = ("rel_p50", "rel_p99", "rel_p999", "rel_max", "abs_mean", "abs_max", "rmse", "relmse", "psnr",
            "ciede2000_mean", "ciede2000_max", "flip_mean") + (("outlier_fraction",) if outlier_rel is not None else ())
    counts = [int(table[m, VALUES]) // 3 for m in range(len(layers))]
    results: list[dict[str, float | int | None]] = [{"pixels": n} for n in counts]
    if not any(counts):
        for result in results:
            result.update(dict.fromkeys(keys))
        return results
    delta_e = _ciede2000(ours, ref) if delta_e_map is None else np.asarray(delta_e_map, np.float64)
    if flip_map is None and with_flip:
        _, flip_map = flip(ours, ref)
    flip_values = None if flip_map is None else np.asarray(flip_map, dtype=np.float64)

    for m, (mask, pixels, result) in enumerate(zip(layers, counts, results)):
        if pixels == 0:
            result.update(dict.fromkeys(keys))
            continue
        values = 3 * pixels
        # the buffer is ours: partitioned in place instead of copied
        p50, p99, p999 = np.percentile(relative[m, :values], [50.0, 99.0, 99.9], overwrite_input=True)
        mse = table[m, SUM_SQUARED] / values
        de = delta_e[mask]
        result.update({
            "rel_p50": float(p50), "rel_p99": float(p99), "rel_p999": float(p999),
            "rel_max": float(table[m, MAX_RELATIVE]),
            "abs_mean": float(table[m, SUM_ABS] / values), "abs_max": float(table[m, MAX_ABS]),
            "rmse": math.sqrt(mse),
            "relmse": float(table[m, SUM_RELATIVE_SQUARED] / values),
            "psnr": _psnr(float(mse), float(peak)),
            "ciede2000_mean": float(de.mean()), "ciede2000_max": float(de.max()),
            "flip_mean": None if flip_values is None else float(flip_values[mask].mean()),
        })
        if outlier_rel is not None:
            result["outlier_fraction"] = float(table[m, OUTLIER_PIXELS] / pixels)
    return results


# --------------------------------------------------------------------------- z-test


def deterministic_spp(pixels: int) -> int:
    """The sample count Mitsuba's render tests give an image of `pixels` pixels: 2_000_000 // pixels.

    A deterministic render (no variance of its own) is judged by `z_test` as if it were a
    mean of that many samples, as Mitsuba's suite judges its renders. For images above
    2e6 pixels the quotient is 0, which would make every z zero and every pixel pass;
    the count is clamped to at least 1 instead. Raises ValueError for pixels < 1.
    """
    pixels = int(pixels)
    if pixels < 1:
        raise ValueError(f"pixels must be >= 1, got {pixels}")
    return max(1, Z_TEST_SAMPLE_BUDGET // pixels)


def z_scores(mean, ref, variance, spp) -> tuple[np.ndarray, np.ndarray]:
    """Mitsuba's per-value z statistic and two-sided p-value (test_renders.py, `z_test`).

    z = |mean - ref| * sqrt(spp / max(variance, 1e-4)) and p = 2 (1 - Phi(z)), Phi the
    standard normal CDF, elementwise over equal-shaped arrays (usually (H, W, 3)).
    `variance` is the per-sample variance (Mitsuba passes its reference's), so
    variance / spp is the variance of a mean of `spp` samples. p is computed as erfc(z /
    sqrt 2), the same function without the cancellation of 1 - Phi in float32 that
    Mitsuba's version has for large z. Returns (z, p) as float64.
    """
    from scipy.special import erfc

    mean = _image(mean, "mean", channels=None)
    ref = _image(ref, "ref", channels=None)
    variance = _image(variance, "variance", channels=None)
    _same_shape(mean, ref, "mean and ref")
    _same_shape(mean, variance, "mean and variance")
    # variance images hold slightly negative values where E[x^2] - E[x]^2 cancelled
    # (Mitsuba's own shipped references do); the floor max(var, 1e-4) covers them
    spp = int(spp)
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    z = np.abs(mean - ref) * np.sqrt(spp / np.maximum(variance, Z_TEST_VARIANCE_FLOOR))
    return z, erfc(z / math.sqrt(2.0))


def sidak_level(alpha: float, tests: int) -> float:
    """Sidak-corrected per-test level: 1 - (1 - alpha)^(1 / tests).

    Computed as -expm1(log1p(-alpha) / tests), which keeps its digits when tests is large.
    alpha in (0, 1), tests >= 1.
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if tests < 1:
        raise ValueError(f"tests must be >= 1, got {tests}")
    return -math.expm1(math.log1p(-alpha) / tests)


def z_test(mean, ref, variance, spp, alpha=Z_TEST_ALPHA, pixel_fraction=Z_TEST_PIXEL_FRACTION) -> dict:
    """Mitsuba 3's render-test criterion (src/render/tests/test_renders.py, `test_render`).

    mean, ref, variance: (H, W, C) (usually C = 3; (H, W) is taken as C = 1), finite, with
    `variance` the per-sample variance of the reference and `spp` the samples behind
    `mean` (`deterministic_spp` for a deterministic render). Per pixel and channel,
    z and p as in `z_scores`; a value passes where p > alpha_sidak = 1 - (1 - alpha)^(1 /
    pixels), the Sidak correction over the H*W pixels (pixels, not pixel-channels, as
    Mitsuba). As Mitsuba, the image passes when (passing values) / C >= pixel_fraction *
    pixels: it counts passing channels, so a pixel with one failing channel of three
    counts as 2/3 of a pixel. Mitsuba runs this on XYZ-converted images; here it runs on
    the channels given.

    Returns {"fraction_passing": passing values / (C * pixels), "passed": bool,
    "sidak_level": alpha_sidak, "spp": spp, "pixel_fraction": pixel_fraction,
    "z_max": the largest z, "map": (H, W) bool, True where every channel of the pixel
    passes} (strip "map" before writing JSON; its mean can be below fraction_passing).
    Raises ValueError for NaN/Inf, unequal shapes, spp < 1, alpha not
    in (0, 1) or pixel_fraction not in [0, 1].
    """
    if not 0.0 <= pixel_fraction <= 1.0:
        raise ValueError(f"pixel_fraction must be in [0, 1], got {pixel_fraction}")
    z, p = z_scores(mean, ref, variance, spp)
    if z.ndim == 2:
        z, p = z[..., None], p[..., None]
    if z.ndim != 3 or z.shape[0] * z.shape[1] == 0 or z.shape[2] == 0:
        raise ValueError(f"expected non-empty (H, W) or (H, W, C) images, got shape {z.shape}")
    height, width, channels = z.shape
    pixels = height * width
    level = sidak_level(float(alpha), pixels)
    success = p > level
    count = int(np.count_nonzero(success))
    return {
        "fraction_passing": count / (channels * pixels),
        "passed": bool(count / channels >= pixel_fraction * pixels),
        "sidak_level": level,
        "spp": int(spp),
        "pixel_fraction": float(pixel_fraction),
        "z_max": float(z.max()),
        "map": np.all(success, axis=2),
    }
