"""The textbook scan-line method (renderer/scanline_textbook.py) against the fast one,
the depth buffer, and the seed's description of it.

The winners must be scanline.scan_lines' and the depth buffer's to the bit, on random
workloads in every depth mode and projection, and every bundled scene must render the
same Frame with `kernel = "textbook"` as with "fast". The counters must count what the
textbook loop does, which the pixel coverage of the triangles predicts exactly. And the
loop must work the seed's way: an active edge list carried from line to line, and
flags turned on and off at the surfaces' span ends, read to decide where depth is
compared.
"""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer.depth_buffer import depth_buffer
from crossrender.renderer.depth_keys import (
    DEPTH_FLOAT64,
    DEPTH_MODES,
)
from crossrender.renderer.raster import coverage_count, row_span
from crossrender.renderer.scanline import polygon_table, scan_lines
from crossrender.renderer.scanline_textbook import scan_lines_textbook, trace_scan_line

from crossrender import renderer, scenes
from tests.renderer import screen_workloads
from tests.renderer.screen_workloads import with_interpenetrating_pairs

NEAR, FAR = 0.5, 50.0


def workload(seed: int, count: int, width: int, height: int, perspective: bool):
    """The depth buffer's kernel workload (ties, a far-off vertex, degenerate triangles)
    with interpenetrating pairs added."""
    return with_interpenetrating_pairs(*screen_workloads.workload(seed, count, width, height, perspective), seed)


def expected_counters(screen, width, height):
    """(spans, pixels without depth, depth calculations) of the textbook loop, from the
    pixel coverage alone: a span is a run of pixels covered by the same surfaces, one
    surface is filled without depth, several cost one depth calculation each a pixel."""
    masks = np.stack([coverage_count(screen[r:r + 1], width, height) > 0 for r in range(len(screen))])
    count = masks.sum(axis=0)
    changed = np.ones_like(count, dtype=bool)
    changed[:, 1:] = (masks[:, :, 1:] != masks[:, :, :-1]).any(axis=0)
    return int((changed & (count > 0)).sum()), int((count == 1).sum()), int(count[count >= 2].sum())


@pytest.mark.parametrize("perspective", [True, False], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
@pytest.mark.parametrize("size", [(64, 64), (97, 41)], ids=["64x64", "97x41"])
def test_winners_are_the_fast_kernels_and_the_depth_buffers_to_the_bit(mode, perspective, size):
    width, height = size
    for seed in range(4):
        screen, q = workload(seed, 120, width, height, perspective)
        args = (screen, q, width, height, perspective, NEAR, FAR, DEPTH_MODES[mode])
        winner, spans, coherent, depths, degenerate = scan_lines_textbook(*args)
        fast = scan_lines(*args)
        _, buffered, *_ = depth_buffer(*args)
        assert winner.dtype == np.int32
        np.testing.assert_array_equal(winner, fast[0])
        np.testing.assert_array_equal(winner, buffered)
        assert (spans, coherent, depths) == expected_counters(screen, width, height)
        assert (spans, coherent, degenerate) == (fast[1], fast[2], fast[5])
        assert degenerate >= 2 and depths > 0
        # the fast kernel's span splitting saves depth calculations only on affine keys
        if DEPTH_MODES[mode] == DEPTH_FLOAT64:
            assert depths > fast[3]
        else:
            assert depths == fast[3]


@pytest.mark.parametrize("perspective", [True, False], ids=["perspective", "orthographic"])
@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
def test_coplanar_surfaces_resolve_as_in_the_depth_buffer(mode, perspective):
    """Many triangles on three planes: their keys tie, up to rounding, wherever two of a
    plane overlap. The textbook loop compares every pixel, as the depth buffer does, and
    agrees with it to the bit; so does the fast kernel, whose span splitting decides a
    gap within the keys' rounding pixel by pixel (scanline.KEY_ROUNDING)."""
    width, height = 64, 64
    for seed in range(4):
        rng = np.random.default_rng(seed)
        count = 60
        screen = rng.uniform(-5, 70, (count, 1, 2)) + rng.uniform(-20, 20, (count, 3, 2))
        plane = rng.uniform([0.05, -0.002, -0.002], [0.1, 0.002, 0.002], (3, 3))[rng.integers(0, 3, count)]
        q = plane[:, None, 0] + plane[:, None, 1] * screen[..., 0] + plane[:, None, 2] * screen[..., 1]
        if not perspective:
            q = 1.0 / q
        screen, q = np.ascontiguousarray(screen), np.ascontiguousarray(q)
        args = (screen, q, width, height, perspective, NEAR, FAR, DEPTH_MODES[mode])
        winner = scan_lines_textbook(*args)[0]
        np.testing.assert_array_equal(winner, depth_buffer(*args)[1])
        np.testing.assert_array_equal(scan_lines(*args)[0], winner)


def _all_scenes():
    return scenes.bundled_scenes() + sorted((scenes.library_dir() / "hard").glob("*.toml"))


FRAME_ARRAYS = ("ids", "depth", "radiance", "alpha", "normal")


@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_every_bundled_scene_renders_the_same_frame_with_either_kernel(path):
    # every scene's images, hard ones too, against the stored digests: test_image_digests.py
    scene = scenes.load(path)
    fast = renderer.render(scene, "scanline")
    textbook = renderer.render(scene, "scanline", kernel="textbook")
    assert textbook.source["settings"]["kernel"] == "textbook"
    for counter in ("spans", "pixels_without_depth"):
        assert textbook.counters[counter] == fast.counters[counter]
    assert textbook.counters["depth_calculations"] >= fast.counters["depth_calculations"]
    assert textbook.counters["span_splits"] == 0
    for name in FRAME_ARRAYS:
        assert np.array_equal(getattr(textbook, name), getattr(fast, name)), name


@pytest.mark.parametrize("path", _all_scenes(), ids=lambda p: p.stem)
def test_every_scene_renders_the_depth_buffers_frame(path):
    """The textbook loop's frame is the textbook depth buffer's, to the bit."""
    scene = scenes.load(path)
    textbook = renderer.render(scene, "scanline", kernel="textbook")
    buffered = renderer.render(scene, "zbuffer", kernel="textbook")
    for name in FRAME_ARRAYS:
        assert np.array_equal(getattr(textbook, name), getattr(buffered, name)), name


# Hand-built screen triangles (orthographic: q is the eye depth, smaller nearer), 32 x 24.
# As the seed's Fig. 13-10: S1 (nearer) and S2 share the top scan lines without
# overlapping; S1's right edge slants right and S2's left edge left, so lower down they
# overlap.
WIDTH, HEIGHT = 32, 24
FIG_13_10 = np.array([[[1.0, 1.0], [9.0, 1.0], [20.0, 23.0]],
                      [[22.0, 1.0], [30.0, 1.0], [10.0, 23.0]]])
FIG_13_10_DEPTH = np.array([[2.0, 2.0, 2.0], [5.0, 5.0, 5.0]])
APART = np.array([[[1.0, 1.0], [11.0, 1.0], [6.0, 22.0]],
                  [[20.0, 1.0], [30.0, 1.0], [25.0, 22.0]]])
# interpenetrating: S2 lies at depth 5, S1 tilts from depth 2 on the left to 8 on the right
INTERPENETRATING = np.array([[[1.0, 2.0], [30.0, 2.0], [15.0, 22.0]],
                             [[3.0, 4.0], [28.0, 3.0], [16.0, 21.0]]])
INTERPENETRATING_DEPTH = np.array([[2.0, 8.0, 5.0], [5.0, 5.0, 5.0]])


def trace(screen, q, j, mode=DEPTH_FLOAT64):
    return trace_scan_line(np.ascontiguousarray(screen), np.ascontiguousarray(q), WIDTH, HEIGHT, False, NEAR, FAR,
                           mode, j)


def check_line(screen, q, j):
    """The seed's rules on scan line j; returns the trace."""
    got = trace(screen, q, j)
    _, bounds, vertices, _ = polygon_table(np.ascontiguousarray(screen), np.ascontiguousarray(q), WIDTH, HEIGHT)
    table = got["edge_table"]
    edges, _ = got["active_edges"][j]
    surfaces = table["surface"][edges]
    toggles = got["toggles"]
    # each surface with pixel centres on the line toggles on at its left edge (its first
    # in the active edge list) at row_span's first pixel, and off at its right edge
    # (its last) at row_span's end; no other surface toggles
    expected = set()
    for s in sorted(set(surfaces.tolist())):
        lo, hi = row_span(*vertices[s].ravel(), j + 0.5, bounds[s, 0], bounds[s, 1])
        own = edges[surfaces == s]
        if lo < hi:
            expected |= {(lo, s, True, own[0]), (hi, s, False, own[-1])}
    assert set(toggles) == expected and len(toggles) == len(expected)
    assert [t[0] for t in toggles] == sorted(t[0] for t in toggles)  # applied left to right
    # replaying the toggles gives the flags on along each span; depth is calculated
    # only where two or more are on, once a pixel for each
    flags = set()
    k = 0
    for start, end, on, depths in got["line_spans"]:
        while k < len(toggles) and toggles[k][0] <= start:
            (flags.add if toggles[k][2] else flags.discard)(toggles[k][1])
            k += 1
        assert on == len(flags) >= 1
        assert depths == ((end - start) * on if on >= 2 else 0)
        assert (got["winner"][j, start:end] >= 0).all()
    return got


def test_the_active_edge_list_is_carried_from_line_to_line():
    screen, q = workload(3, 120, 64, 64, False)
    got = trace_scan_line(screen, q, 64, 64, False, NEAR, FAR, DEPTH_FLOAT64, 0)
    table = got["edge_table"]
    bucket = table["bucket_start"]
    checked = 0
    for j in range(64):
        edges, x = got["active_edges"][j]
        # the edges crossing line j, sorted by x
        assert set(edges.tolist()) == set(np.flatnonzero((table["first"] <= j) & (table["last"] >= j)).tolist())
        assert (np.diff(x) >= 0).all()
        if j == 0:
            continue
        before, x_before = got["active_edges"][j - 1]
        kept = table["last"][before] >= j
        new = np.arange(bucket[j], bucket[j + 1])
        # an edge from line j - 1 stays (same number) if it has not ended, with x
        # advanced by exactly 1/m; the others are the edge table's bucket for line j
        step = dict(zip(before[kept].tolist(), (x_before[kept] + table["inverse_slope"][before[kept]]).tolist()))
        assert set(edges.tolist()) == set(step) | set(new.tolist())
        assert not set(step) & set(new.tolist())
        for e, xe in zip(edges.tolist(), x.tolist()):
            assert xe == (step[e] if e in step else table["x"][e])
        checked += len(step)
    assert checked > 100


def test_fig_13_10_depth_only_in_the_overlap():
    top = check_line(FIG_13_10, FIG_13_10_DEPTH, 2)
    assert {s for _, s, _, _ in top["toggles"]} == {0, 1}
    assert [on for _, _, on, _ in top["line_spans"]] == [1, 1]  # two spans, no overlap
    low = check_line(FIG_13_10, FIG_13_10_DEPTH, 14)
    assert [on for _, _, on, _ in low["line_spans"]] == [1, 2, 1]  # S1, both, S2
    start, end, _, depths = low["line_spans"][1]
    assert depths == 2 * (end - start) > 0
    assert (low["winner"][14, start:end] == 0).all()  # S1 is nearer
    whole = scan_lines_textbook(FIG_13_10, FIG_13_10_DEPTH, WIDTH, HEIGHT, False, NEAR, FAR, DEPTH_FLOAT64)
    assert whole[3] == low["depth_calculations"] > 0
    assert (whole[1], whole[2], whole[3]) == expected_counters(FIG_13_10, WIDTH, HEIGHT)


def test_no_depth_calculation_where_no_spans_overlap():
    for j in (2, 12, 18):
        check_line(APART, FIG_13_10_DEPTH, j)
    winner, spans, coherent, depths, degenerate = scan_lines_textbook(
        APART, FIG_13_10_DEPTH, WIDTH, HEIGHT, False, NEAR, FAR, DEPTH_FLOAT64)
    assert depths == 0 and degenerate == 0
    assert coherent == int((winner >= 0).sum()) > 0
    assert spans == int((winner == 0).any(axis=1).sum() + (winner == 1).any(axis=1).sum())


@pytest.mark.parametrize("mode", sorted(DEPTH_MODES))
def test_interpenetrating_surfaces_change_winner_inside_one_span(mode):
    got = check_line(INTERPENETRATING, INTERPENETRATING_DEPTH, 8)
    overlap = [s for s in got["line_spans"] if s[2] == 2]
    assert len(overlap) == 1
    start, end, _, _ = overlap[0]
    owners = got["winner"][8, start:end]
    # S1 in front on the left, S2 on the right: one change, inside the span
    assert owners[0] == 0 and owners[-1] == 1 and np.count_nonzero(np.diff(owners)) == 1
    args = (INTERPENETRATING, INTERPENETRATING_DEPTH, WIDTH, HEIGHT, False, NEAR, FAR, DEPTH_MODES[mode])
    winner = scan_lines_textbook(*args)[0]
    np.testing.assert_array_equal(winner, depth_buffer(*args)[1])
    np.testing.assert_array_equal(winner, scan_lines(*args)[0])


def test_every_line_of_a_random_workload_follows_the_flag_rules():
    screen, q = workload(1, 60, 48, 40, True)
    depths = 0
    for j in range(40):
        got = trace_scan_line(screen, q, 48, 40, True, NEAR, FAR, DEPTH_FLOAT64, j)
        _, bounds, vertices, _ = polygon_table(screen, q, 48, 40)
        edges, _ = got["active_edges"][j]
        surfaces = got["edge_table"]["surface"][edges]
        expected = set()
        for s in set(surfaces.tolist()):
            lo, hi = row_span(*vertices[s].ravel(), j + 0.5, bounds[s, 0], bounds[s, 1])
            own = edges[surfaces == s]
            if lo < hi:
                expected |= {(lo, s, True, own[0]), (hi, s, False, own[-1])}
        assert set(got["toggles"]) == expected
        depths += sum(d for *_, d in got["line_spans"])
    assert depths == got["depth_calculations"] > 0
