"""Working arrays kept by each thread from one frame to the next.

A frame's large working arrays (the geometry stage's raster triangles, the depth
buffer's per-triangle set-up and bins, the depth buffer pair) live only while the frame
is drawn. Allocated fresh, each costs a page fault every 4 KiB on first touch, about a
microsecond each on this machine; and whether glibc hands a big block back to the
kernel on free, and so faults again next frame, depends on what the caller happens to
keep alive between frames. Measured on the 99k height field at 1024x1024, in a loop
that drops each frame: 5000 faults in the stages before shading, which took 28.5-28.8
ms, and 20.9-21.7 ms without them; a loop that keeps the last frame was spared most of
them already. Reusing the arrays makes a frame's cost the same whatever the caller
does. The price: a thread keeps what its frames need between them (304 MiB after a
1M-triangle frame, 225 MiB after four shadowed point lights at 1024^2) until
`release`, or until a far smaller frame shrinks it. (Keeping all freed memory in the
allocator instead, by mallopt, made a whole render of the height field 25% slower:
calloc then clears what fresh pages gave zeroed.)

The contract: a caller asks under its own name, and is done with what it got before it
asks under that name again; nothing from `reused`, `constant` or `counting` is handed to
a user (no Frame holds it). Each thread keeps its own, so threads never share one.

A Frame's own arrays come from `recycled`: the array a thread last handed out under a
name, again, only once nothing but this module holds it any more (the Frame it went out
in, and every view of it, dropped). A loop that drops each frame so draws its images
into memory already mapped; one that keeps its frames gets new arrays, as before.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

from .threads import on_every_thread

# Larger arrays than this are allocated fresh every time. A 1M-triangle mesh's largest
# (72 MB of interpolation planes) is kept, and so is a shadowed frame's map of four
# point lights at 1024^2 (200 MB), which fresh made renders erratic
# (docs/decisions/code-history.md).
KEEP_BYTES = 256 << 20
# A kept buffer more than this many times what is asked of it is given back and made
# again at the asked size (buffers of up to SHRINK_FLOOR elements never are): a thread
# keeps about what its current frames need, not what its largest one did.
SHRINK_FACTOR = 8
SHRINK_FLOOR = 1 << 16

_local = threading.local()


def reused(name: str, shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised C-contiguous array of `shape`, the front of the buffer this
    thread keeps under `name` (grown as asked, up to KEEP_BYTES; shrunk when far
    larger than asked, SHRINK_FACTOR)."""
    shape = _as_shape(shape)
    dtype = np.dtype(dtype)
    count = 1
    for n in shape:
        count *= n
    _filled().pop(name, None)  # whatever constant or counting wrote there, the caller may overwrite
    kept = _buffers().get(name)
    if (kept is None or kept.dtype != dtype or kept.size < count
            or kept.size > SHRINK_FACTOR * max(count, SHRINK_FLOOR)):
        kept = np.empty(count, dtype=dtype)
        if kept.nbytes <= KEEP_BYTES:
            _buffers()[name] = kept
        else:
            _buffers().pop(name, None)
    return kept[:count].reshape(shape)


def constant(name: str, shape, value, dtype) -> np.ndarray:
    """An array of `shape` holding `value` everywhere, the front of the buffer this
    thread keeps under `name`, filled again only where it last held something else or
    was shorter. The caller must not write to it."""
    return _written_when_changed(name, shape, dtype, ("constant", value), lambda array: array.fill(value))


def counting(name: str, count: int) -> np.ndarray:
    """0, 1, ..., count - 1 (int64), the front of the buffer this thread keeps under
    `name`, written again only where it was shorter. The caller must not write to it."""
    def write(array):
        array[...] = np.arange(array.size, dtype=np.int64)

    return _written_when_changed(name, count, np.int64, ("counting",), write)


class Arrays:
    """Where one caller's working arrays come from: fresh ones where `prefix` is None,
    else this thread's kept ones, each under "prefix part"."""

    def __init__(self, prefix: str | None):
        self.prefix = prefix

    def empty(self, part: str, shape, dtype=np.float64) -> np.ndarray:
        if self.prefix is None:
            return np.empty(shape, dtype)
        return reused(f"{self.prefix} {part}", shape, dtype)

    def constant(self, part: str, shape, value, dtype) -> np.ndarray:
        if self.prefix is None:
            return np.full(shape, value, dtype)
        return constant(f"{self.prefix} {part}", shape, value, dtype)

    def counting(self, part: str, count: int) -> np.ndarray:
        if self.prefix is None:
            return np.arange(count, dtype=np.int64)
        return counting(f"{self.prefix} {part}", count)


def _written_when_changed(name, shape, dtype, content, write) -> np.ndarray:
    """`reused`, written by `write` only where the buffer was made again, last held
    other `content`, or held it over fewer elements than asked."""
    kept = _buffers().get(name)
    filled = _filled().get(name)
    array = reused(name, shape, dtype)
    if (filled is None or kept is None or not np.shares_memory(kept, array) or filled[0] != content
            or filled[1] < array.size):
        write(array)
        filled = (content, array.size)
    _filled()[name] = filled
    return array


def recycled(name: str, shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised C-contiguous array of `shape` for a Frame to own: the one this
    thread handed out last under `name` where it has that shape and type and nothing
    else refers to it, or to any view or buffer of it; else a new one, kept in its
    place (none above KEEP_BYTES).

    Frames' images had been the only large arrays still allocated fresh every frame,
    each a page fault per page touched (docs/decisions/code-history.md).

    An address taken from the array's memory (ctypes, a C extension that keeps a raw
    pointer) is no reference: such a caller must keep the array too."""
    shape = _as_shape(shape)
    dtype = np.dtype(dtype)
    handed = _handed_out()
    kept = handed.get(name)
    # a Frame, a view (its base) or an exported buffer holding it adds a reference
    if kept is not None and kept.shape == shape and kept.dtype == dtype and _references(kept) == _UNHELD:
        return kept
    kept = np.empty(shape, dtype=dtype)
    if kept.nbytes <= KEEP_BYTES:
        handed[name] = kept
    else:
        handed.pop(name, None)
    return kept


def _references(array) -> int:
    return sys.getrefcount(array)


def _references_of_an_unheld_array() -> int:
    """What `_references` counts of an array that only a dict holds, reached as
    `recycled` reaches its own: measured, not assumed, since what the interpreter counts
    of its own locals and arguments differs between versions."""
    probe = {"probe": np.empty(1)}
    kept = probe.get("probe")
    return _references(kept)


_UNHELD = _references_of_an_unheld_array()


def kept_bytes() -> int:
    """What this thread keeps, in bytes (`recycled`'s arrays too, whoever holds them)."""
    return (sum(buffer.nbytes for buffer in _buffers().values())
            + sum(array.nbytes for array in _handed_out().values()))


def release() -> None:
    """Drops everything this thread keeps, and what each thread of the renderer's pools
    keeps (threads.py: the shadow maps' faces it rendered); the next frame allocates
    afresh."""
    _release_here()
    on_every_thread(_release_here)


def _as_shape(shape) -> tuple:
    return (int(shape),) if isinstance(shape, (int, np.integer)) else tuple(int(n) for n in shape)


def _release_here() -> None:
    _buffers().clear()
    _filled().clear()
    _handed_out().clear()


def _handed_out() -> dict:
    """name: the array `recycled` last handed out under it."""
    handed = getattr(_local, "handed_out", None)
    if handed is None:
        handed = _local.handed_out = {}
    return handed


def _filled() -> dict:
    """name: (content, count) of what constant or counting last wrote there."""
    filled = getattr(_local, "filled", None)
    if filled is None:
        filled = _local.filled = {}
    return filled


def _buffers() -> dict:
    buffers = getattr(_local, "buffers", None)
    if buffers is None:
        buffers = _local.buffers = {}
    return buffers
