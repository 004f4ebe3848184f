"""The banded, vectorised depth buffer against the textbook loop it replaces.

The oracle is the depth buffer as the seed describes it (renderer/depth_buffer.py,
`render.kernel = "textbook"`): every triangle in drawing
order, every pixel of its bounding box tested with the shared predicate, the key
compared strictly. The fast kernel must give the same buffers, winners and counters to
the bit, in every depth mode, on workloads built to hit its special paths: narrow and
wide triangles, spans that cross band borders, exact depth ties, off-screen vertices and
degenerate triangles.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from crossrender.renderer.depth_buffer import depth_buffer as textbook_depth_buffer
from crossrender.renderer.depth_keys import DEPTH_MODES
from crossrender.renderer.fast import banded_depth_buffer
from crossrender.renderer.fast.narrow_depth_test import pair_row_width
from crossrender.renderer.raster import (
    _edge_row,
    _edge_rows_setup,
    _edge_run,
    band_spans,
    oriented_triangle,
    pixel_bounds,
    row_span,
)
from numba import njit

from tests.renderer.screen_workloads import workload

# Bands of 4 and 16 rows as well as the renderer's: small frames then cross band borders.
BAND_SHIFTS = (2, 4, banded_depth_buffer.BAND_SHIFT)


def drawn_into_bands(screen, q, width, height, perspective, near, far, mode, band_shift, threads=1):
    """The pipeline's way: each of `threads` threads draws its bands into a depth buffer
    of one band's rows (pipeline.depth_buffer_on_threads). Returns (those buffers,
    winner, fragments, writes, degenerate, bounded)."""
    from crossrender.renderer.pipeline import depth_buffer_on_threads

    rows = min(height, 1 << band_shift)
    depth = np.full((threads * rows, width), np.nan)  # whatever it held
    winner = np.full((height, width), 7, dtype=np.int32)
    count = len(screen)
    return depth_buffer_on_threads(threads, depth, winner, np.empty((count, 2), np.int32), np.empty(2 * count, np.int64),
                                   screen, q, width, height, perspective, near, far, mode, band_shift)


def textbook_equals_fast(*args):
    """The fast kernel's result in the renderer's bands, after holding its buffers and
    counters to the textbook loop's to the bit in bands of every height in BAND_SHIFTS
    (the chunk bound's count alone may differ between them); and its winners and
    counters drawn into a band's depth buffer, on one thread and two, the buffer holding
    the last band's keys."""
    expected = textbook_depth_buffer(*args)
    height = args[3]
    for band_shift in BAND_SHIFTS:
        got = banded_depth_buffer.depth_buffer(*args, band_shift)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
        assert got[2:5] == expected[2:]
        rows = 1 << band_shift
        last = (height - 1) // rows
        for threads in (1, 2):
            banded = drawn_into_bands(*args, band_shift, threads)
            np.testing.assert_array_equal(banded[1], expected[1])
            assert banded[2:5] == expected[2:]
            if rows < height:
                drawn_last = banded[0][(last % threads) * rows:][:height - last * rows]
                np.testing.assert_array_equal(drawn_last, expected[0][last * rows:])
    return got


@pytest.mark.parametrize("perspective", [True, False], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
@pytest.mark.parametrize("size", [(64, 64), (97, 41)], ids=["64x64", "97x41"])
def test_the_fast_depth_buffer_is_the_textbook_one_to_the_bit(mode, perspective, size):
    width, height = size
    near, far = (0.5, 50.0)
    for seed in range(4):
        screen, q = workload(seed, 120, width, height, perspective)
        got = textbook_equals_fast(screen, q, width, height, perspective, near, far, DEPTH_MODES[mode])
        assert 0 <= got[5] <= got[2]
        assert got[2] > 0 and got[4] >= 2  # the workload did reach pixels and degenerate cases


@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
def test_ties_between_screen_parallel_triangles_go_to_the_first_drawn(mode):
    """Screen-parallel triangles at three depths tie exactly wherever two of a depth
    overlap, narrow and wide ones, in the span path, the narrow path and against the
    chunk bound (an equal key is never nearer)."""
    width, height = 150, 70
    rng = np.random.default_rng(3)
    count = 300
    centre = rng.uniform([0, 0], [width, height], (count, 1, 2))
    size = np.where(rng.random((count, 1, 1)) < 0.5, rng.uniform(2, 10, (count, 1, 1)),
                    rng.uniform(20, 90, (count, 1, 1)))
    screen = np.ascontiguousarray(centre + size * rng.uniform(-1, 1, (count, 3, 2)))
    q = np.ascontiguousarray(np.repeat(1.0 / rng.choice([2.0, 3.0, 5.0], (count, 1)), 3, axis=1))
    got = textbook_equals_fast(screen, q, width, height, True, 0.5, 50.0, DEPTH_MODES[mode])
    assert got[5] > 0  # the bound decided some


def test_bands_and_spans_are_exercised():
    """The workload is not all narrow triangles, nor all inside one band, and its narrow
    ones take both narrow paths: boxes at most NARROW // 2 wide (two rows at once) and
    wider ones (a row at a time)."""
    screen, _ = workload(0, 120, 64, 64, True)
    widths = screen[..., 0].max(axis=1) - screen[..., 0].min(axis=1)
    heights = screen[..., 1].max(axis=1) - screen[..., 1].min(axis=1)
    assert (widths > banded_depth_buffer.NARROW).sum() > 20 and (widths < banded_depth_buffer.NARROW // 2 - 1).sum() > 20
    assert ((widths > banded_depth_buffer.NARROW // 2 + 1) & (widths < banded_depth_buffer.NARROW - 1)).sum() > 3
    assert (heights > 2 << BAND_SHIFTS[1]).sum() > 10
    # the pair of rows runs on 2, 4 or 8 lanes a row, by the box's width in pixels, and
    # takes the scalar path where those lanes would pass the frame's right edge
    boxes = {2: 0, 4: 0, 8: 0}
    at_right_edge = 0
    for r in range(len(screen)):
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(*screen[r].ravel(), 64, 64)
        box = i_hi - i_lo + 1
        if 1 <= box <= banded_depth_buffer.NARROW // 2 and j_lo <= j_hi:
            boxes[pair_row_width(box)] += 1
            at_right_edge += i_lo + pair_row_width(box) > 64
    assert min(boxes.values()) >= 5, boxes
    assert at_right_edge >= 1


@pytest.mark.parametrize("perspective", [True, False], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
def test_the_chunk_depth_bound_rejects_only_what_the_test_would(mode, perspective):
    """Deep stacks of wide triangles, so that most chunk pieces are skipped by their
    bound: the buffers still equal the textbook loop's, ties included (every fifth
    triangle repeats an earlier one exactly, and must lose to it)."""
    width, height = 3 * banded_depth_buffer.HIZ_COLUMNS + 17, 40
    rng = np.random.default_rng(7)
    count = 150
    centre = rng.uniform([0, 0], [width, height], (count, 1, 2))
    screen = centre + rng.uniform(0.6, 1.5) * width * rng.uniform(-1, 1, (count, 3, 2))
    q = rng.uniform(0.5, 50.0, (count, 3))
    if perspective:
        q = 1.0 / q
    screen[5::5], q[5::5] = screen[: len(screen[5::5])], q[: len(q[5::5])]
    screen, q = np.ascontiguousarray(screen), np.ascontiguousarray(q)
    got = textbook_equals_fast(screen, q, width, height, perspective, 0.5, 50.0, DEPTH_MODES[mode])
    assert got[5] > 0.5 * got[2], "the bound rejected too little for this workload to test it"


def test_the_chunk_bound_is_the_maximum_of_every_pixel_of_the_chunk():
    rng = np.random.default_rng(11)
    depth = rng.random((3, 2 * banded_depth_buffer.HIZ_COLUMNS + 5))
    for j in range(3):
        for a in range(0, 9):
            for b in range(a + 1, depth.shape[1] + 1, 7):
                assert banded_depth_buffer._farthest_key(depth, j, a, b) == depth[j, a:b].max(), (j, a, b)


@njit(cache=False)
def _band_spans_against_row_span(screen, width, height, band_rows):
    span_lo = np.empty(band_rows, dtype=np.int64)
    span_hi = np.empty(band_rows, dtype=np.int64)
    unsettled = np.empty(band_rows, dtype=np.bool_)
    q = np.ones((screen.shape[0], 3))
    rows = redone = wrong = 0
    for r in range(screen.shape[0]):
        xa, ya, xb, yb, xc, yc, _, _, _, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            continue
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        for j0 in range(j_lo, j_hi + 1, band_rows):
            n = min(band_rows, j_hi + 1 - j0)
            redone += band_spans(xa, ya, xb, yb, xc, yc, j0, n, i_lo, i_hi, span_lo, span_hi, unsettled)
            for t in range(n):
                lo, hi = row_span(xa, ya, xb, yb, xc, yc, j0 + t + 0.5, i_lo, i_hi)
                wrong += lo != span_lo[t] or hi != span_hi[t]
            rows += n
    return rows, redone, wrong


@njit(cache=False)
def _edge_rows_against_edge_run(edges, i_lo, i_hi, rows):
    redone = wrong = 0
    for k in range(edges.shape[0]):
        ax, ay, bx, by = edges[k, 0], edges[k, 1], edges[k, 2], edges[k, 3]
        edge = _edge_rows_setup(ax, ay, bx, by)
        for t in range(rows):
            lo, hi, settled = _edge_row(edge, t + 0.5, i_lo, i_hi)
            if settled:
                wrong += (lo, hi) != _edge_run(ax, ay, bx, by, t + 0.5, i_lo, i_hi)
            else:
                redone += 1
    return redone, wrong


def test_each_edge_is_settled_only_where_its_guess_was_right():
    """One edge over every row, vertices within a few ulps of pixel centres: a row
    that _edge_row calls settled has _edge_run's answer where the analytic guess
    missed. (It missed here only ever by one pixel too far right; a search of a
    million near-centre and near-horizontal edges found no miss to the left inside a
    row's pixel range, so the two tests for that side are kept as _edge_run's own
    loops have them, untested by any case found.)"""
    rng = np.random.default_rng(8)
    edges = np.round(rng.uniform(0, 100, (100_000, 4)) * 2) / 2 + rng.integers(-3, 4, (100_000, 4)) * 2.0**-46
    redone, wrong = _edge_rows_against_edge_run(edges, 0, 99, 100)
    assert wrong == 0
    assert redone > 1000


@pytest.mark.parametrize("band_shift", BAND_SHIFTS[1:])
def test_band_spans_are_row_span_to_the_pixel(band_shift):
    """Every row of a band, for triangles with vertices on pixel centres and edges,
    within a few ulps of them (where the analytic guess of a crossing can be off),
    with horizontal edges and far-off vertices: the spans found for all
    rows at once equal row_span's, one row at a time."""
    rng = np.random.default_rng(5)
    count = 40000
    screen = rng.uniform(-30, 130, (count, 3, 2))
    kind = np.arange(count) % 4
    screen[kind == 0] = np.round(screen[kind == 0] * 2) / 2
    near = kind == 3
    screen[near] = np.round(screen[near] * 2) / 2 + rng.integers(-3, 4, screen[near].shape) * 2.0**-46
    screen[kind == 1, 1, 1] = screen[kind == 1, 0, 1]  # a horizontal edge
    screen[::97, 2] = (-1e7, 4e6)
    rows, redone, wrong = _band_spans_against_row_span(screen, 100, 100, 1 << band_shift)
    assert wrong == 0
    assert rows > 500_000 and 0 < redone < 0.2 * rows


@pytest.mark.parametrize("band_shift", BAND_SHIFTS)
def test_each_band_lists_the_triangles_with_a_pixel_centre_in_their_box_there(band_shift):
    """The set-up's lists, against the definition: band b lists, in drawing order, every
    triangle that is not degenerate and whose pixel box holds a centre on one of the
    band's rows; each triangle's band range says the same (0, -1 where it is listed in
    none). Boxes with no pixel centre and degenerate triangles are listed nowhere, though
    the drawing would find nothing in them either."""
    width, height = 97, 41
    screen, q = workload(4, 400, width, height, True)
    screen[20] = [[10.6, 10.6], [11.4, 10.6], [10.6, 11.4]]  # a box between pixel centres
    band_range = np.full((len(screen), 2), 9, dtype=np.int32)
    degenerate, start, listed, _ = banded_depth_buffer.depth_buffer_setup(band_range, np.empty(3, dtype=np.int64), screen, width,
                                                              height, band_shift)
    bands = ((height - 1) >> band_shift) + 1
    expected = [[] for _ in range(bands)]
    expected_degenerate = 0
    for r in range(len(screen)):
        xa, ya, xb, yb, xc, yc, _, _, _, area2 = oriented_triangle(screen, q, r)
        if not area2 > 0.0:
            expected_degenerate += 1
            assert tuple(band_range[r]) == (0, -1)
            continue
        i_lo, i_hi, j_lo, j_hi = pixel_bounds(xa, ya, xb, yb, xc, yc, width, height)
        touched = [b for b in range(bands) if i_lo <= i_hi and j_lo <= j_hi
                   and j_lo <= (b << band_shift) + (1 << band_shift) - 1 and (b << band_shift) <= j_hi]
        for b in touched:
            expected[b].append(r)
        assert tuple(band_range[r]) == ((touched[0], touched[-1]) if touched else (0, -1))
    assert tuple(band_range[20]) == (0, -1)
    assert degenerate == expected_degenerate >= 2
    assert start[0] == 0 and len(start) == bands + 1
    for b in range(bands):
        assert listed[start[b]:start[b + 1]].tolist() == expected[b]
    assert sum(len(e) for e in expected) > len(screen) // 2


def test_buffers_the_caller_reuses_give_the_same_frame_whatever_they_held():
    """depth_buffer_into clears what it is given, NaN and stale winners included, and
    overwrites the stale set-up and bins it is given room for: too little room for the
    bins (the second case) makes it allocate them."""
    width, height = 97, 41
    screen, q = workload(2, 120, width, height, True)
    args = (screen, q, width, height, True, 0.5, 50.0, DEPTH_MODES["float64"], BAND_SHIFTS[1])
    fresh = banded_depth_buffer.depth_buffer(*args)
    for bins in (10 * len(screen), 3):
        depth = np.full((height, width), np.nan)
        winner = np.full((height, width), 7, dtype=np.int32)
        band_range = np.full((len(screen), 2), 5, dtype=np.int32)
        listed = np.full(bins, 1, dtype=np.int64)
        reused = banded_depth_buffer.depth_buffer_into(depth, winner, band_range, listed, *args)
        assert reused[0] is depth and reused[1] is winner
        np.testing.assert_array_equal(reused[0], fresh[0])
        np.testing.assert_array_equal(reused[1], fresh[1])
        assert reused[2:] == fresh[2:]


@pytest.mark.parametrize("method, samples", [("zbuffer", None), ("abuffer", 16), ("scanline", None)])
def test_a_frame_does_not_see_the_last_frame_through_the_reused_buffers(method, samples):
    """The pipeline hands the geometry stage and the depth buffer the same working
    arrays frame after frame (same thread): a frame rendered after another scene equals
    itself rendered first, and no frame's arrays change when the next is drawn."""
    from crossrender import renderer, scenes

    cornell = scenes.load(scenes.library_dir() / "cornell-box.toml")
    other = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    other = dataclasses.replace(other, camera=dataclasses.replace(other.camera, width=cornell.camera.width,
                                                                  height=cornell.camera.height))
    options = {"samples": samples} if samples else {}
    first = renderer.render(cornell, method, **options)
    kept = {name: getattr(first, name).copy() for name in ("ids", "depth", "radiance", "normal", "alpha")}
    between = renderer.render(other, method, **options)
    again = renderer.render(cornell, method, **options)
    assert not np.array_equal(between.ids, first.ids)
    for name, before in kept.items():
        np.testing.assert_array_equal(getattr(first, name), before)
        np.testing.assert_array_equal(getattr(again, name), before)


# Run in a child process, so that a read past the buffers is a failed test, not a
# crashed test run: buffers that end exactly where a page that may not be touched begins.
_GUARDED_BUFFERS = r'''
import ctypes, mmap, sys
import numpy as np
from crossrender.renderer import depth_keys
from crossrender.renderer.fast import banded_depth_buffer

libc = ctypes.CDLL(None, use_errno=True)
libc.mprotect.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
regions = []

def guarded(shape, dtype):
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    pages = -(-nbytes // mmap.PAGESIZE)
    region = mmap.mmap(-1, (pages + 1) * mmap.PAGESIZE)
    regions.append(region)
    start = ctypes.addressof(ctypes.c_char.from_buffer(region))
    if libc.mprotect(start + pages * mmap.PAGESIZE, mmap.PAGESIZE, 0) != 0:
        sys.exit("mprotect failed")
    return np.frombuffer(region, np.uint8, nbytes, pages * mmap.PAGESIZE - nbytes).view(dtype).reshape(shape)

width, height = int(sys.argv[1]), int(sys.argv[2])
corners = []
# narrow boxes, and wide ones whose spans' last step is not whole (span_depth_test.py)
for box in [*range(1, banded_depth_buffer.NARROW // 2 + 1), banded_depth_buffer.NARROW + 1, banded_depth_buffer.NARROW + 5, 41]:
    for rows in (1, 2, 3):  # boxes ending on the last column, over the last rows
        left, top = width - box, height - rows - 0.25
        corners.append([[left, top], [width + 40.0, top], [left, height + 40.0]])
screen = np.ascontiguousarray(corners, dtype=np.float64)
q = np.ascontiguousarray(np.linspace(0.5, 0.9, 3 * len(screen)).reshape(-1, 3))
count = len(screen)
args = (screen, q, width, height, True, 0.5, 50.0, depth_keys.DEPTH_FLOAT64, banded_depth_buffer.BAND_SHIFT)
got = banded_depth_buffer.depth_buffer_into(guarded((height, width), np.float64), guarded((height, width), np.int32),
                                np.empty((count, 2), np.int32), np.empty(2 * count, np.int64), *args)
expected = banded_depth_buffer.depth_buffer(*args)
same = np.array_equal(got[0], expected[0]) and np.array_equal(got[1], expected[1]) and got[2:] == expected[2:]
# a band's depth buffer (4 rows) ending at the page, as the pipeline draws
band_shift = 2
bands = banded_depth_buffer.depth_buffer_setup(np.empty((count, 2), np.int32), np.empty(2 * count, np.int64), screen, width,
                                   height, band_shift)
winner = guarded((height, width), np.int32)
counts = banded_depth_buffer.draw_bands_float64(guarded((1 << band_shift, width), np.float64), winner, bands[3], bands[1],
                                    bands[2], *args[:7], band_shift, 0, 1)
same = same and np.array_equal(winner, expected[1]) and counts[:2] == expected[2:4]
print("same" if same else "differ", got[2])
'''


@pytest.mark.parametrize("size", [(61, 37), (64, 33)], ids=["61x37", "64x33"])
def test_the_vector_rows_stay_inside_the_buffers(size):
    """Boxes 1 to 8 wide on the last column, over the last one to three rows: the narrow
    pair's lanes must not read or write past the buffers, on any row width (a row that
    would pass the right edge goes the scalar way; row j + 1 past the last row is not
    touched). Nor may the span's last step, in wider boxes (it ends at the row's end).
    The buffers end where a page with no access begins, so a stray access kills the
    child process."""
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    run = subprocess.run([sys.executable, "-c", _GUARDED_BUFFERS, *map(str, size)], capture_output=True, text=True,
                         env=env, cwd=root, timeout=600)
    assert run.returncode == 0, f"the child process ended with {run.returncode}: {run.stderr[-2000:]}"
    verdict, fragments = run.stdout.split()
    assert verdict == "same" and int(fragments) > 0
