"""renderer.span_depth_test against the loop it replaces, banded_depth_buffer._fill_span: the same
buffers and write count to the bit, on spans of every length and place in a row, with
keys that tie, lose, win and are NaN, and nothing outside the span touched; with the
float64 key in both projections, and the float32 one in perspective."""

import numpy as np
import pytest
from crossrender.renderer import depth_keys
from crossrender.renderer.fast import banded_depth_buffer
from crossrender.renderer.fast.span_depth_test import (
    SPAN_LANES,
    span_depth_test,
    span_depth_test_float32,
)
from numba import njit


@njit(cache=False, error_model="numpy")
def _by_vectors(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    if mode == depth_keys.DEPTH_FLOAT32:
        return span_depth_test_float32(depth, winner, j, depth_j, r, lo, hi, q_row, qx, True, near, far)
    if perspective:
        return span_depth_test(depth, winner, j, depth_j, r, lo, hi, q_row, qx, True, near, far)
    return span_depth_test(depth, winner, j, depth_j, r, lo, hi, q_row, qx, False, near, far)


@njit(cache=False, error_model="numpy")
def _by_scalar_loop(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode):
    return banded_depth_buffer._fill_span(depth, winner, j, depth_j, r, lo, hi, q_row, qx, perspective, near, far, mode)


def _spans(width):
    """Every (lo, hi) of short spans, and long ones that start and end anywhere."""
    short = [(lo, hi) for lo in range(width + 1) for hi in range(lo, min(width, lo + 2 * SPAN_LANES + 2) + 1)]
    rng = np.random.default_rng(width)
    long = [tuple(sorted(rng.integers(0, width + 1, 2))) for _ in range(40)]
    return short + long + [(0, width)]


@pytest.mark.parametrize("perspective, mode", [(True, "float64"), (False, "float64"), (True, "float32")],
                         ids=["perspective", "orthographic", "float32-perspective"])
@pytest.mark.parametrize("width", [SPAN_LANES, SPAN_LANES + 1, 13, 64, 131])
@pytest.mark.parametrize("j, depth_j", [(1, 1), (1, 2)], ids=["frame-depth", "band-depth"])
def test_the_span_on_vectors_is_the_scalar_loop_to_the_bit(perspective, mode, width, j, depth_j):
    mode = depth_keys.DEPTH_MODES[mode]
    rng = np.random.default_rng(width + perspective + mode)
    near, far = 0.5, 50.0
    height = 3
    qx = 1e-3 if perspective else 0.05
    q_row = 1.0 if perspective else 10.0
    # the stored keys: about half nearer than the span's, some equal to its key (a tie
    # never writes), some never written (inf)
    keys = np.array([depth_keys.depth_key(q_row + qx * (i + 0.5), perspective, near, far, mode) for i in range(width)])
    reached = 0
    for lo, hi in _spans(width):
        for q_shift in (0.0, np.nan):
            stored = np.where(rng.random((height, width)) < 0.5, keys - 1e-3, keys + 1e-3)
            stored[rng.random((height, width)) < 0.2] = np.inf
            ties = rng.random((height, width)) < 0.2
            stored[ties] = np.broadcast_to(keys, (height, width))[ties]
            winners = rng.integers(-1, 50, (height, width)).astype(np.int32)
            expected = (stored.copy(), winners.copy())
            got = (stored.copy(), winners.copy())
            args = (j, depth_j, 77, lo, hi, q_row + q_shift, qx, perspective, near, far, mode)
            expected_writes = _by_scalar_loop(*expected, *args)
            writes = _by_vectors(*got, *args)
            assert writes == expected_writes, (lo, hi)
            np.testing.assert_array_equal(got[0], expected[0])  # the rows outside the span as well
            np.testing.assert_array_equal(got[1], expected[1])
            # the keys in row depth_j, the winners in row j (a band's depth buffer), no other
            np.testing.assert_array_equal(np.delete(got[0], depth_j, axis=0), np.delete(stored, depth_j, axis=0))
            np.testing.assert_array_equal(np.delete(got[1], j, axis=0), np.delete(winners, j, axis=0))
            if q_shift != q_shift:
                assert writes == 0  # a NaN key never passes
            reached += writes
    assert reached > 0
