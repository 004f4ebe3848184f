"""One pass over a radiance image and its reference: the error sums, maxima and relative
errors that `metrics.radiance_metrics_by_mask` reduces, under several masks at once.

In numpy the same numbers took five whole-image temporaries and a gather per mask and
array, as much time as CIEDE2000 (docs/decisions/code-history.md). Here each value is read
once. Maxima and relative errors are the same to the bit as numpy's (the same IEEE
operations in the same order per value); sums are taken per row, then over rows, which
keeps their rounding error within about (3W + H) ulps, near numpy's pairwise sums.
"""

from __future__ import annotations

import numba
import numpy as np

from crossrender.renderer.runtime import kernel_cache

kernel_cache.install()  # before this kernel is defined: its cache is keyed by content too

# columns of the per-mask table `error_pass` fills
VALUES, SUM_ABS, MAX_ABS, SUM_SQUARED, SUM_RELATIVE_SQUARED, MAX_RELATIVE, OUTLIER_PIXELS = range(7)
COLUMNS = 7


@numba.njit(cache=True, nogil=True)
def error_pass(ours, ref, eps, masks, relmse_epsilon, outlier_rel, relative_out, table):
    """Fill `table` (k, COLUMNS) and, per mask, `relative_out[k, :values]` with the
    relative errors |ours - ref| / max(|ref|, eps) of the values it selects.

    ours, ref: (H, W, 3) float32 or float64; masks: (k, H, W) bool; relative_out:
    (k, 3 H W) float64. A pixel is an outlier where its largest channel's relative error
    exceeds outlier_rel. Returns 0, or 1 / 2 at the first non-finite value of ours / ref
    (the table is then incomplete).
    """
    height, width = ref.shape[0], ref.shape[1]
    k = masks.shape[0]
    table[:] = 0.0
    filled = np.zeros(k, np.int64)
    row = np.zeros((k, 3))  # the row's partial sums: abs, squared, relative squared
    for y in range(height):
        row[:] = 0.0
        for x in range(width):
            worst = 0.0
            for c in range(3):
                o = np.float64(ours[y, x, c])
                r = np.float64(ref[y, x, c])
                if not np.isfinite(o):
                    return 1
                if not np.isfinite(r):
                    return 2
                diff = o - r
                absolute = abs(diff)
                relative = absolute / max(abs(r), eps)
                squared = diff * diff
                relative_squared = squared / (r * r + relmse_epsilon)
                worst = max(worst, relative)
                for m in range(k):
                    if masks[m, y, x]:
                        row[m, 0] += absolute
                        row[m, 1] += squared
                        row[m, 2] += relative_squared
                        table[m, MAX_ABS] = max(table[m, MAX_ABS], absolute)
                        table[m, MAX_RELATIVE] = max(table[m, MAX_RELATIVE], relative)
                        relative_out[m, filled[m]] = relative
                        filled[m] += 1
            if worst > outlier_rel:
                for m in range(k):
                    if masks[m, y, x]:
                        table[m, OUTLIER_PIXELS] += 1.0
        for m in range(k):
            table[m, SUM_ABS] += row[m, 0]
            table[m, SUM_SQUARED] += row[m, 1]
            table[m, SUM_RELATIVE_SQUARED] += row[m, 2]
    for m in range(k):
        table[m, VALUES] = filled[m]
    return 0


def warm_up() -> None:
    """Compile (or load from the kernel cache) `error_pass` for the types the metrics
    pass it: float32 images, a float64 floor, boolean masks."""
    image = np.zeros((2, 2, 3), dtype=np.float32)
    error_pass(image, image, 1.0, np.ones((1, 2, 2), dtype=bool), 1e-2, np.inf, np.empty((1, 12)),
               np.empty((1, COLUMNS)))
