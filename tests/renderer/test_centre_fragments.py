"""The A-buffer's one-sample fast path (fast/centre_fragments.py) against the passes it
speeds up (abuffer.opaque_prepass and abuffer._centre_fragments_from), to the bit: the
bound, every list in the same storage order, the counts, and the place where a pass that
runs out of storage resumes."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer import abuffer
from crossrender.renderer.depth_keys import DEPTH_MODES
from crossrender.renderer.fast import centre_fragments
from crossrender.renderer.fast.banded_depth_buffer import HIZ_COLUMNS
from crossrender.renderer.scanline import polygon_table
from crossrender.scenes.sampling import subsample_offsets

from .screen_workloads import with_interpenetrating_pairs, workload

NEAR, FAR = 0.5, 50.0
ONE_SAMPLE = subsample_offsets(1)
# wider than a vector of lanes and than two chunks, with a part chunk at the right; and a
# frame narrower than one chunk
SIZES = [(150, 70), (40, 33)]


def _case(seed, size, perspective, opaque_share):
    width, height = size
    screen, q = with_interpenetrating_pairs(*workload(seed, 160, width, height, perspective), seed)
    # a wide screen-parallel square drawn first and again later (an exact tie at every pixel)
    screen[0] = [[-5.0, -5.0], [width + 5.0, -5.0], [-5.0, height + 5.0]]
    screen[40], q[40] = screen[0], q[0]
    plane, bounds, vertices, _ = polygon_table(screen, q, width, height)
    opaque = np.random.default_rng(seed).random(len(screen)) < opaque_share
    return screen, q, plane, bounds, vertices, opaque


def _bound_both_ways(screen, q, plane, bounds, vertices, opaque, size, perspective, mode):
    width, height = size
    reference = abuffer.opaque_prepass(vertices, bounds, plane, opaque, ONE_SAMPLE, width, height, perspective, NEAR,
                                       FAR, mode, np.full((height, width), 7.0))
    count = len(screen)
    fast = centre_fragments.opaque_centre_bound(
        screen, q, opaque, width, height, perspective, NEAR, FAR, mode, np.full((height, width), np.nan),
        np.full((height, width), 9, dtype=np.int32), np.full((count, 2), 3, dtype=np.int32),
        np.empty(2, dtype=np.int64))
    return reference, fast


def _fragments(vertices, bounds, plane, bound, size, perspective, mode, room, limit, fragments_from):
    width, height = size
    lists = [np.full((height, width), 5, dtype=np.int64) for _ in range(2)]  # stale: the pass clears them
    storage = [np.full(room, 3, dtype=dtype) for dtype in (np.int64, np.uint64, np.int64)]
    return abuffer.build_fragments(vertices, bounds, plane, bound, ONE_SAMPLE, width, height, perspective, NEAR, FAR,
                                   mode, *lists, *storage, limit, fragments_from)


def _assert_same(a, b):
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x.view(np.uint64) if x.dtype == np.float64 else x,
                                          y.view(np.uint64) if y.dtype == np.float64 else y)
        else:
            assert x == y


@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
@pytest.mark.parametrize("perspective", [True, False])
@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_the_bound_is_the_opaque_prepass_to_the_bit(mode, perspective, size):
    for seed, opaque_share in ((0, 1.0), (1, 0.6), (2, 0.0)):
        case = _case(seed, size, perspective, opaque_share)
        reference, fast = _bound_both_ways(*case, size, perspective, DEPTH_MODES[mode])
        np.testing.assert_array_equal(fast.view(np.uint64), reference.view(np.uint64))
        if opaque_share > 0:
            assert np.isfinite(reference).mean() > 0.3  # the opaque surfaces did bound most pixels
        else:
            assert np.isinf(reference).all()


@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
@pytest.mark.parametrize("perspective", [True, False])
@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_the_chunked_pass_stores_the_same_lists_in_the_same_order(mode, perspective, size):
    """With ample room, grown from room for one (resumed mid-row, mid-triangle), and cut
    at a limit: every output of build_fragments the same as the reference pass's."""
    for seed in range(3):
        screen, q, plane, bounds, vertices, opaque = _case(seed, size, perspective, 0.7)
        _, bound = _bound_both_ways(screen, q, plane, bounds, vertices, opaque, size, perspective, DEPTH_MODES[mode])
        chunked = centre_fragments.chunked_fragments_from(centre_fragments.chunk_bounds(bound))
        args = (vertices, bounds, plane, bound, size, perspective, DEPTH_MODES[mode])
        ample = _fragments(*args, 10**5, 10**8, None)
        assert ample[7] == 0 and ample[5] > 500 and ample[6] > 500  # stored and discarded both
        assert ample[1].max() > 2  # lists, not only single fragments
        _assert_same(_fragments(*args, 10**5, 10**8, chunked), ample)
        _assert_same(_fragments(*args, 1, 10**8, chunked), ample)
        limit = ample[5] // 2 + 17
        cut = _fragments(*args, 1, limit, None)
        assert cut[7] == 1 and cut[5] == limit
        _assert_same(_fragments(*args, 1, limit, chunked), cut)


def test_pieces_behind_the_bound_are_discarded_by_chunk():
    """Behind a screen-filling opaque square drawn first, a far triangle's fragments are
    all discarded, and its wide pieces without a key per pixel: the discard counts agree."""
    width, height = 150, 70
    screen = np.array([[[-5.0, -5.0], [width + 5.0, -5.0], [-5.0, height + 5.0]],
                       [[width + 5.0, -5.0], [width + 5.0, height + 5.0], [-5.0, height + 5.0]],
                       [[3.0, 3.0], [140.0, 5.0], [20.0, 60.0]]])
    q = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.1, 0.2, 0.15]])  # 1/z: the third is farther
    plane, bounds, vertices, _ = polygon_table(screen, q, width, height)
    bound = np.empty((height, width))
    centre_fragments.opaque_centre_bound(screen, q, np.ones(3, dtype=bool), width, height, True, NEAR, FAR,
                                         DEPTH_MODES["float64"], bound, np.empty((height, width), dtype=np.int32),
                                         np.empty((3, 2), dtype=np.int32), np.empty(6, dtype=np.int64))
    farthest = centre_fragments.chunk_bounds(bound)
    expected = np.array([[bound[j, c * HIZ_COLUMNS:(c + 1) * HIZ_COLUMNS].max() for c in range(farthest.shape[1])]
                         for j in range(height)])
    np.testing.assert_array_equal(farthest, expected)
    args = (vertices, bounds, plane, bound, (width, height), True, DEPTH_MODES["float64"], 10**5, 10**8)
    reference = _fragments(*args, None)
    _assert_same(_fragments(*args, centre_fragments.chunked_fragments_from(farthest)), reference)
    assert reference[5] == width * height and reference[6] > 3000
