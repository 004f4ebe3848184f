"""Where a pixel is sampled: the conventions every renderer and reference shares.

DESIGN.md: pixel (i, j) has its centre at (i + 0.5, j + 0.5), row 0 at the top. The
A-buffer's subsamples (and the references' subsample modes, which must hit exactly the
same points) lie on a regular grid of nx x ny points,
(i + (a + 0.5)/nx, j + (b + 0.5)/ny), a = 0..nx-1, b = 0..ny-1, numbered a + nx*b.
Sizes: 1 (the pixel centre), 4 = 2x2, 16 = 4x4, 32 = 8 wide by 4 tall (Carpenter's
4x8), 64 = 8x8.
"""

from __future__ import annotations

import numpy as np

GRIDS = {1: (1, 1), 4: (2, 2), 16: (4, 4), 32: (8, 4), 64: (8, 8)}


def subsample_offsets(samples: int) -> np.ndarray:
    """(S, 2) offsets in [0, 1)^2 of the subsamples inside a pixel, in bit order."""
    nx, ny = GRIDS[samples]
    b, a = np.mgrid[0:ny, 0:nx]
    return np.stack([(a.ravel() + 0.5) / nx, (b.ravel() + 0.5) / ny], axis=1)


def centre_subsample(samples: int) -> int:
    """The subsample nearest the pixel centre (the lowest number among equally near ones)."""
    offsets = subsample_offsets(samples)
    distance = np.round(((offsets - 0.5) ** 2).sum(axis=1), 12)
    return int(np.flatnonzero(distance == distance.min())[0])
