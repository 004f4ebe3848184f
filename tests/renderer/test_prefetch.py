"""renderer.prefetch: a hint that must reach the machine code and change nothing."""

import numpy as np
import pytest
from crossrender.renderer.fast.prefetch import prefetch_row
from numba import njit


@njit(cache=False)
def _sum_with_prefetch(values, ahead):
    total = 0.0
    for r in range(values.shape[0]):
        if r + ahead < values.shape[0]:
            prefetch_row(values, r + ahead)
        total += values[r:r + 1].sum()
    return total


@njit(cache=False)
def _sum_without_prefetch(values):
    total = 0.0
    for r in range(values.shape[0]):
        total += values[r:r + 1].sum()
    return total


@pytest.mark.parametrize("shape", [(50,), (50, 4), (50, 3, 2)])
def test_a_prefetch_changes_no_value_and_reaches_the_machine_code(shape):
    values = np.random.default_rng(1).normal(size=shape)
    before = values.copy()
    # to the bit against the same loop without the hint, a separate function
    assert _sum_with_prefetch(values, 6) == _sum_without_prefetch(values)
    assert np.array_equal(values, before)
    code = "\n".join(_sum_with_prefetch.inspect_asm().values())
    assert "prefetcht0" in code  # the hint is an instruction, not optimised away


def test_a_strided_array_takes_the_hint_and_keeps_its_values():
    values = np.arange(200.0).reshape(20, 10)[:, ::2]  # not contiguous
    assert _sum_with_prefetch(values, 3) == _sum_without_prefetch(values)
    assert _sum_with_prefetch(values, 3) == pytest.approx(values.sum(), rel=1e-12)
