"""Random raster-triangle workloads shared by the visible-surface kernel tests: screen
vertices and affine depths q, as the renderer's kernels take them."""

from __future__ import annotations

import numpy as np


def workload(seed: int, count: int, width: int, height: int, perspective: bool):
    """Random screen triangles, small and large, hitting the special cases: snapped
    vertices (edges through pixel centres), exact repeats (ties), a far-off vertex and
    degenerate triangles. Returns (screen (count, 3, 2), q (count, 3))."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform([-20, -20], [width + 20, height + 20], (count, 1, 2))
    size = np.where(rng.random((count, 1, 1)) < 0.5, rng.uniform(1, 12, (count, 1, 1)),
                    rng.uniform(20, 0.8 * max(width, height), (count, 1, 1)))
    screen = centre + size * rng.uniform(-1, 1, (count, 3, 2))
    # snapped vertices: edges through pixel centres, where the top-left rule decides
    screen[::3] = np.round(screen[::3] * 2) / 2
    if perspective:
        q = 1.0 / rng.uniform(0.5, 50.0, (count, 3))
    else:
        q = rng.uniform(0.5, 50.0, (count, 3))
    # exact repeats (ties go to the first drawn), a far-off vertex, degenerate triangles
    screen[5], q[5] = screen[2], q[2]
    screen[7, 0] = (-1e7, 3e6)
    screen[9, 2] = screen[9, 1]
    screen[11, 1] = screen[11, 0] + 1e-300
    return np.ascontiguousarray(screen), np.ascontiguousarray(q)


def with_interpenetrating_pairs(screen, q, seed: int):
    """The workload with three interpenetrating pairs: a triangle moved a little, its
    depths reversed, so the two depth planes cross inside it."""
    rng = np.random.default_rng(seed + 1000)
    screen, q = screen.copy(), q.copy()
    for a, b in ((13, 14), (20, 21), (30, 31)):
        screen[b] = screen[a] + rng.uniform(-3, 3, 2)
        q[b] = q[a][::-1]
    return np.ascontiguousarray(screen), np.ascontiguousarray(q)
