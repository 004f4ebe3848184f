"""The A-buffer's fragment stage as the seed gives it: the accumulation buffer and its
fragment lists.

Source: the seed, "A-buffer method": "the key data structure in the A-buffer is the
accumulation buffer"; each position has a depth field and an intensity field. Depth
>= 0: a single surface overlaps the pixel and the number is its depth; depth < 0:
several surfaces contribute, and the intensity field points to a linked list of
surface data: RGB intensity, opacity, depth, percent of area coverage, surface
identifier, and a pointer to the next. "The algorithm proceeds just like the depth
buffer algorithm": each triangle one at a time, in drawing order, and each pixel of its
bounds in turn (depth_buffer.py's loop), a fragment wherever the triangle covers a
subsample of the pixel.

The data structure, `FragmentList` (numpy structured arrays, which Numba compiles as
records):

- `buffer`, (height, width) records of ACCUMULATION, the accumulation buffer:
  `depth` the depth field: the single surface's eye depth at the pixel centre (>= 0),
  -1.0 once a second surface arrives (< 0: a list), +inf where no surface does (the
  depth buffer's farthest start); `head` the intensity field's pointer, the index of
  the list's first fragment (-1: none); `length` the fragments in the list;
- `fragments`, (stored,) records of FRAGMENT, the surface data: `surface` the surface
  identifier (the raster triangle); `depth` its eye depth at the pixel centre (its
  plane there, clamped at 0 where the plane is extrapolated behind the eye);
  `coverage` the subsample mask, whose popcount / S is the percent of area coverage;
  `opacity` 1 - kt per RGB channel; `next` the pointer to the next fragment (-1: the
  list ends).

A new fragment goes to the head of its pixel's list, so a list runs from the surface
drawn last to the one drawn first; the RGB intensity is not stored here: the resolve
shades every fragment it composites (abuffer.resolve, shared with the fast kernel), so
a list of one stands for the seed's single-surface intensity field too.

Which fragments are kept is the fast kernel's rule (abuffer._fragments_from): the
coverage masks are abuffer.pixel_mask's (the depth buffer's edge functions and
top-left rule at every subsample), and a fragment that lies entirely behind the opaque
pre-pass bound never enters a list. This is `render.kernel = "textbook"`;
tests/renderer/test_abuffer_textbook.py holds its lists and frames equal to the fast
kernel's.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .abuffer import (
    _NOT_FOUND,
    _corner_key,
    _edges_of,
    _one_centre_sample,
    _popcount,
    pixel_mask,
)
from .depth_keys import depth_key, plane_q

ACCUMULATION = np.dtype([("depth", np.float64), ("head", np.int64), ("length", np.int64)])
FRAGMENT = np.dtype([("surface", np.int64), ("depth", np.float64), ("coverage", np.uint64),
                     ("opacity", np.float64, (3,)), ("next", np.int64)])
SEVERAL_SURFACES = -1.0  # the depth field's value once a pixel's list has two fragments or more


class FragmentList(NamedTuple):
    """The accumulation buffer and its fragments (the module docstring gives the fields)."""

    buffer: np.ndarray  # (height, width) ACCUMULATION
    fragments: np.ndarray  # (stored,) FRAGMENT
    samples: int  # S, the bits of a coverage mask

    def pixel(self, i: int, j: int) -> list:
        """Pixel (i, j)'s fragments in list order, from its head along `next`."""
        out = []
        f = self.buffer[j, i]["head"]
        while f != _NOT_FOUND:
            out.append(self.fragments[f])
            f = self.fragments[f]["next"]
        return out

    def coverage_fraction(self, fragment) -> float:
        """The seed's percent of area coverage (as a fraction) of one fragment record."""
        return _popcount(np.uint64(fragment["coverage"])) / self.samples

    def as_lists(self):
        """(head, length, surface, coverage, link): the parallel arrays abuffer.resolve
        takes, contiguous, so the resolve compiled for the fast kernel serves this one."""
        return (np.ascontiguousarray(self.buffer["head"]), np.ascontiguousarray(self.buffer["length"]),
                np.ascontiguousarray(self.fragments["surface"]), np.ascontiguousarray(self.fragments["coverage"]),
                np.ascontiguousarray(self.fragments["next"]))


def fragment_list(vertices, bounds, plane, bound, opacity, offsets, width, height, perspective, near, far, mode,
                  capacity, limit):
    """The FragmentList of every raster triangle, in room for `capacity` fragments grown
    to at most `limit`; returns (FragmentList, fragments discarded behind opaque
    coverage, status: 0 ok, 1 the storage would pass `limit` fragments)."""
    buffer, fragments, n, discarded, status = accumulate(
        vertices, bounds, plane, bound, np.ascontiguousarray(opacity, dtype=np.float64), offsets, width, height,
        perspective, near, far, mode, max(int(capacity), 1), max(int(limit), 1))
    return FragmentList(buffer, fragments[:n], offsets.shape[0]), discarded, status


def build_fragments_textbook(vertices, bounds, plane, bound, opacity, offsets, width, height, perspective, near, far,
                             mode, capacity, limit):
    """abuffer.build_fragments' answer from the FragmentList: (head, length, surface,
    coverage, link, stored, discarded, status)."""
    lists, discarded, status = fragment_list(vertices, bounds, plane, bound, opacity, offsets, width, height,
                                             perspective, near, far, mode, capacity, limit)
    return (*lists.as_lists(), lists.fragments.shape[0], discarded, status)


@njit(cache=True, error_model="numpy")
def accumulate(vertices, bounds, plane, bound, opacity, offsets, width, height, perspective, near, far, mode,
               capacity, limit):
    """The seed's loop: every raster triangle in drawing order, every pixel of its
    bounds, a fragment into the accumulation buffer wherever it covers a subsample.

    Returns (accumulation buffer, fragment storage, fragments stored, discarded, status).
    """
    samples = offsets.shape[0]
    full = np.uint64((1 << samples) - 1) if samples < 64 else ~np.uint64(0)
    centre_only = _one_centre_sample(offsets)
    buffer = np.empty((height, width), dtype=ACCUMULATION)
    for j in range(height):
        for i in range(width):
            buffer[j, i].depth = np.inf  # no surface yet: the farthest depth
            buffer[j, i].head = _NOT_FOUND
            buffer[j, i].length = 0
    fragments = np.empty(capacity, dtype=FRAGMENT)
    n = 0
    discarded = 0
    for r in range(vertices.shape[0]):  # each polygon, one at a time
        edges = _edges_of(vertices, r)
        q0, dq_dx, dq_dy = plane[r, 0], plane[r, 1], plane[r, 2]
        for j in range(bounds[r, 2], bounds[r, 3] + 1):
            for i in range(bounds[r, 0], bounds[r, 1] + 1):  # each pixel position it may cover
                mask = pixel_mask(edges, i, j, offsets, full)
                if mask == 0:
                    continue
                # entirely behind the nearest opaque surface that covers the whole pixel
                if centre_only:
                    # one sample: the pixel is its centre, and the bound is the key there
                    key = depth_key(plane_q(q0, dq_dx, dq_dy, i + 0.5, j + 0.5), perspective, near, far, mode)
                    if key > bound[j, i]:
                        discarded += 1
                        continue
                elif bound[j, i] < np.inf and _corner_key(q0, dq_dx, dq_dy, i, j, perspective, near, far, mode,
                                                          True) > bound[j, i]:
                    discarded += 1  # its nearest corner is farther than the bound
                    continue
                if n == fragments.shape[0]:
                    grown = min(2 * n + 1024, limit)
                    if grown <= n:
                        return buffer, fragments, n, discarded, 1
                    fragments = _grown(fragments, n, grown)
                # the surface data, linked in at the head of the pixel's list
                z = _eye_depth(plane_q(q0, dq_dx, dq_dy, i + 0.5, j + 0.5), perspective)
                fragments[n].surface = r
                fragments[n].depth = z
                fragments[n].coverage = mask
                for c in range(3):
                    fragments[n].opacity[c] = opacity[r, c]
                fragments[n].next = buffer[j, i].head
                buffer[j, i].head = n
                buffer[j, i].length += 1
                # depth >= 0: the single surface's depth; < 0: several, the list holds them
                buffer[j, i].depth = z if buffer[j, i].length == 1 else SEVERAL_SURFACES
                n += 1
    return buffer, fragments, n, discarded, 0


@njit(cache=True, error_model="numpy")
def _grown(fragments, n, size):
    """Room for `size` fragments holding the first n of `fragments`."""
    out = np.empty(size, dtype=fragments.dtype)
    out[:n] = fragments[:n]
    return out


@njit(cache=True, error_model="numpy")
def _eye_depth(q, perspective):
    """The eye-space depth of affine depth q (1/z under perspective, z under
    orthographic), never negative: the depth field's sign is kept for "several"."""
    z = 1.0 / q if perspective else q
    return max(z, 0.0)
