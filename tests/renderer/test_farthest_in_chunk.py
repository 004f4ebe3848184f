"""renderer.farthest_in_chunk: the largest key of a whole chunk of a row, as
banded_depth_buffer._farthest_key finds it, on every chunk of rows that hold what a depth buffer
holds (finite keys, ties, inf where nothing was drawn, +0 and -0)."""

import numpy as np
import pytest
from crossrender.renderer.fast import banded_depth_buffer
from crossrender.renderer.fast.farthest_in_chunk import farthest_in_chunk
from numba import njit

_of_chunk = farthest_in_chunk(banded_depth_buffer.HIZ_COLUMNS)


@njit(cache=False)
def _both(depth, j, a):
    return _of_chunk(depth, j, a), banded_depth_buffer._farthest_key(depth, j, a, a + banded_depth_buffer.HIZ_COLUMNS)


@pytest.mark.parametrize("seed", range(6))
def test_the_chunk_on_vectors_is_the_scalar_loop(seed):
    rng = np.random.default_rng(seed)
    chunks = 5
    width = chunks * banded_depth_buffer.HIZ_COLUMNS + 7
    depth = rng.uniform(0.0, 1.0, (3, width))
    depth[rng.random(depth.shape) < 0.3] = np.inf if seed % 2 else 0.25
    depth[rng.random(depth.shape) < 0.1] = -0.0
    depth[1, : banded_depth_buffer.HIZ_COLUMNS] = 0.0  # a chunk of zeros of both signs
    depth[1, : banded_depth_buffer.HIZ_COLUMNS : 3] = -0.0
    for j in range(3):
        for c in range(chunks):
            for a in (c * banded_depth_buffer.HIZ_COLUMNS, c * banded_depth_buffer.HIZ_COLUMNS + 5):  # and one not on a chunk's border
                if a + banded_depth_buffer.HIZ_COLUMNS > width:
                    continue
                got, expected = _both(depth, j, a)
                assert got == expected == depth[j, a:a + banded_depth_buffer.HIZ_COLUMNS].max(), (j, a)
    # the largest in each lane position of the chunk's registers, in turn
    for place in range(banded_depth_buffer.HIZ_COLUMNS):
        row = np.zeros((1, banded_depth_buffer.HIZ_COLUMNS))
        row[0, place] = 2.0
        assert _both(row, 0, 0) == (2.0, 2.0)
