"""The scan-line visible-surface method, as the seed gives it.

Source: the seed, "Scan line method" (an image-space method that keeps depth
information for one scan line at a time; Fig. 13-10). Its data structures, by name:

- the **edge table** (scanline.edge_table): every non-horizontal edge, bucketed by its
  first scan line, with its x there, its inverse slope 1/m, its last scan line and the
  surface it bounds;
- the **polygon table** (scanline.polygon_table): per surface its plane, solved for
  depth (depth_keys.depth_plane), and its pixel bounds;
- the **active edge list**: the edges that cross the current scan line, sorted by
  increasing x. It is kept from one scan line to the next: edges whose last line has
  passed are dropped, the others step x += 1/m, the edge table's bucket for the new
  line is added, and the list is sorted by x again;
- the **flag** per surface: turned on at the surface's left edge, off at its right
  edge. Walking a line's crossings from left to right, the flags are read along each
  span between consecutive crossings: with one flag on, the span takes that surface
  and no depth is calculated; with several on, depth is calculated at each pixel for
  every surface whose flag is on, and the nearest wins.

Where a surface's flag turns on and off on a line is decided by the depth buffer's own
predicate (raster.row_span at pixel centres, never the accumulated x of the active
edge list, which only orders the crossings), depths by the same key (depth_keys via
scanline._depth_at) and ties by the same rule (the smaller index, the surface drawn
first, wins), so the winners are the depth buffer's and scanline.scan_lines' to the
bit. This is `render.kernel = "textbook"`; scanline.scan_lines is the fast kernel.

`trace_scan_line` runs the same loop and also returns what it did: the active edge
list of every line, and one line's flag toggles and spans, for tests to read.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .raster import row_span
from .scanline import (
    ENTER,
    LEAVE,
    _depth_at,
    edge_table,
    polygon_table,
    update_active_edges,
)


@njit(cache=True, error_model="numpy")
def _scan(screen, q, width, height, perspective, near, far, mode, trace_line):
    """The method over every raster triangle; with trace_line >= 0 it also records the
    active edge list of every line and trace_line's flag toggles and spans."""
    plane, bounds, vertices, degenerate = polygon_table(screen, q, width, height)
    bucket_start, et_x, et_inverse_slope, et_first, et_last, et_surface = edge_table(vertices, bounds, height)
    winner = np.full((height, width), -1, dtype=np.int32)  # the frame buffer: the background
    n_surfaces = screen.shape[0]
    n_edges = et_x.shape[0]
    flag = np.zeros(n_surfaces, dtype=np.bool_)
    active_edges = np.empty(n_edges, dtype=np.int64)
    x = et_x.copy()  # each edge's x at the current line, stepped by 1/m
    n_active = 0
    # per surface on this line: its left and right edge in the active edge list, its span
    on_line = np.full(n_surfaces, -1, dtype=np.int64)
    left_edge = np.empty(n_surfaces, dtype=np.int64)
    right_edge = np.empty(n_surfaces, dtype=np.int64)
    span_lo = np.empty(n_surfaces, dtype=np.int64)
    span_hi = np.empty(n_surfaces, dtype=np.int64)
    line_surfaces = np.empty(n_surfaces, dtype=np.int64)
    # the line's crossings: pixel, surface, ENTER (flag on) or LEAVE (flag off), edge
    cross_at = np.empty(2 * n_surfaces, dtype=np.int64)
    cross_surface = np.empty(2 * n_surfaces, dtype=np.int64)
    cross_kind = np.empty(2 * n_surfaces, dtype=np.int64)
    cross_edge = np.empty(2 * n_surfaces, dtype=np.int64)
    entered = np.empty(n_surfaces, dtype=np.int64)  # surfaces whose left edge was passed
    tracing = trace_line >= 0
    ael_total = 0
    if tracing:
        for e in range(n_edges):
            ael_total += et_last[e] - et_first[e] + 1
    ael_start = np.zeros(height + 1 if tracing else 1, dtype=np.int64)
    ael_edge = np.empty(ael_total, dtype=np.int64)
    ael_x = np.empty(ael_total)
    n_toggles = 0
    toggles = np.empty((2 * n_surfaces if tracing else 0, 4), dtype=np.int64)  # pixel, surface, on, edge
    n_traced_spans = 0
    traced_spans = np.empty((2 * n_surfaces if tracing else 0, 4), dtype=np.int64)  # start, end, flags on, depths
    spans = 0
    coherent_pixels = 0
    depth_calculations = 0
    for j in range(height):
        py = j + 0.5
        n_active = update_active_edges(active_edges, n_active, x, j, bucket_start, et_inverse_slope, et_last)
        if tracing:
            for k in range(n_active):
                ael_edge[ael_start[j] + k] = active_edges[k]
                ael_x[ael_start[j] + k] = x[active_edges[k]]
            ael_start[j + 1] = ael_start[j] + n_active
        # a surface's first edge in the active edge list is its left edge, its last the
        # right one (a vertex on the line can put a third edge between them)
        n_line = 0
        for k in range(n_active):
            e = active_edges[k]
            s = et_surface[e]
            if on_line[s] != j:
                on_line[s] = j
                left_edge[s] = e
                line_surfaces[n_line] = s
                n_line += 1
            right_edge[s] = e
        # the pixels where the flags turn on and off: the depth buffer's predicate
        for k in range(n_line):
            s = line_surfaces[k]
            span_lo[s], span_hi[s] = row_span(
                vertices[s, 0, 0], vertices[s, 0, 1], vertices[s, 1, 0], vertices[s, 1, 1],
                vertices[s, 2, 0], vertices[s, 2, 1], py, bounds[s, 0], bounds[s, 1],
            )
        # the crossings in active edge list order, then stably by pixel: the list's x
        # is accumulated, so it may order two crossings in one pixel either way
        n_cross = 0
        for k in range(n_active):
            e = active_edges[k]
            s = et_surface[e]
            if span_lo[s] >= span_hi[s]:
                continue  # no pixel centre of this line inside: the flag never turns on
            if e == left_edge[s]:
                cross_at[n_cross], cross_surface[n_cross], cross_kind[n_cross], cross_edge[n_cross] = (
                    span_lo[s], s, ENTER, e)
                n_cross += 1
            if e == right_edge[s]:  # not elif: with one active edge it is both
                cross_at[n_cross], cross_surface[n_cross], cross_kind[n_cross], cross_edge[n_cross] = (
                    span_hi[s], s, LEAVE, e)
                n_cross += 1
        for k in range(1, n_cross):
            at, s, kind, e = cross_at[k], cross_surface[k], cross_kind[k], cross_edge[k]
            m = k - 1
            while m >= 0 and cross_at[m] > at:
                cross_at[m + 1], cross_surface[m + 1] = cross_at[m], cross_surface[m]
                cross_kind[m + 1], cross_edge[m + 1] = cross_kind[m], cross_edge[m]
                m -= 1
            cross_at[m + 1], cross_surface[m + 1], cross_kind[m + 1], cross_edge[m + 1] = at, s, kind, e
        # walk the crossings left to right, toggling flags; each span between two
        # crossing pixels is decided by the flags that are on along it
        n_entered = 0
        k = 0
        while k < n_cross:
            start = cross_at[k]
            while k < n_cross and cross_at[k] == start:
                s = cross_surface[k]
                flag[s] = cross_kind[k] == ENTER
                if flag[s]:
                    entered[n_entered] = s
                    n_entered += 1
                if tracing and j == trace_line:
                    toggles[n_toggles, 0], toggles[n_toggles, 1] = start, s
                    toggles[n_toggles, 2], toggles[n_toggles, 3] = cross_kind[k], cross_edge[k]
                    n_toggles += 1
                k += 1
            if k >= n_cross:
                break  # past the last crossing every flag is off again
            end = cross_at[k]
            # read the flags: of the surfaces entered so far, those whose flag is on
            # (one turned off stays off on this line, so it is dropped from the list)
            n_on = 0
            for m in range(n_entered):
                s = entered[m]
                if flag[s]:
                    entered[n_on] = s
                    n_on += 1
            n_entered = n_on
            if n_on == 0:
                continue  # a gap between surfaces: the background stays
            spans += 1
            span_depths = 0
            if n_on == 1:  # one flag on: the surface is visible without depth calculations
                s = entered[0]
                for i in range(start, end):
                    winner[j, i] = s
                coherent_pixels += end - start
            else:  # several flags on: compare depths at each pixel
                for i in range(start, end):
                    px = i + 0.5
                    best = -1
                    best_key = np.inf
                    for m in range(n_on):
                        s = entered[m]
                        key = _depth_at(plane, s, px, py, perspective, near, far, mode)
                        span_depths += 1
                        if key < best_key or (key == best_key and s < best):
                            best, best_key = s, key
                    winner[j, i] = best
                depth_calculations += span_depths
            if tracing and j == trace_line:
                traced_spans[n_traced_spans, 0], traced_spans[n_traced_spans, 1] = start, end
                traced_spans[n_traced_spans, 2], traced_spans[n_traced_spans, 3] = n_on, span_depths
                n_traced_spans += 1
    return (winner, spans, coherent_pixels, depth_calculations, degenerate,
            ael_start, ael_edge, ael_x, toggles[:n_toggles], traced_spans[:n_traced_spans])


@njit(cache=True, error_model="numpy")
def scan_lines_textbook(screen, q, width, height, perspective, near, far, mode):
    """The scan-line method over every raster triangle, as the seed gives it.

    Returns (winner (H, W) int32 raster index or -1, spans filled, pixels filled without
    a depth calculation, depth calculations, degenerate triangles).
    """
    winner, spans, coherent_pixels, depth_calculations, degenerate, _, _, _, _, _ = _scan(
        screen, q, width, height, perspective, near, far, mode, -1)
    return winner, spans, coherent_pixels, depth_calculations, degenerate


def trace_scan_line(screen, q, width, height, perspective, near, far, mode, j):
    """`scan_lines_textbook`, run with a record of what it did, as a dict:

    - "winner", "spans", "pixels_without_depth", "depth_calculations", "degenerate":
      its results;
    - "edge_table": the edge table (bucket_start, x, inverse_slope, first, last,
      surface), edges numbered as the active edge list numbers them;
    - "active_edges": per scan line, (edge numbers, their x) in list order;
    - "toggles": scan line j's flag toggles in the order applied, (pixel, surface,
      True for on, the active edge it happened at);
    - "line_spans": scan line j's spans, (start, end, flags on, depth calculations).
    """
    if not 0 <= j < height:
        raise ValueError(f"scan line {j} is not in 0..{height - 1}")
    screen, q = np.ascontiguousarray(screen, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64)
    (winner, spans, coherent, depths, degenerate, ael_start, ael_edge, ael_x, toggles,
     line_spans) = _scan(screen, q, width, height, perspective, near, far, mode, j)
    _, bounds, vertices, _ = polygon_table(screen, q, width, height)
    return {
        "winner": winner, "spans": int(spans), "pixels_without_depth": int(coherent),
        "depth_calculations": int(depths), "degenerate": int(degenerate),
        "edge_table": dict(zip(("bucket_start", "x", "inverse_slope", "first", "last", "surface"),
                               edge_table(vertices, bounds, height))),
        "active_edges": [(ael_edge[ael_start[line]:ael_start[line + 1]], ael_x[ael_start[line]:ael_start[line + 1]])
                         for line in range(height)],
        "toggles": [(int(p), int(s), bool(kind == ENTER), int(e)) for p, s, kind, e in toggles],
        "line_spans": [tuple(int(v) for v in span) for span in line_spans],
    }
