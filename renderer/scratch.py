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
does. The price: a thread keeps what its largest frame needed (243 MiB after a
1M-triangle frame) until `release`. (Keeping all freed memory in the allocator
instead, by mallopt, made a whole render of the height field 25% slower: calloc then
clears what fresh pages gave zeroed.)

The contract: a caller asks under its own name, and is done with what it got before it
asks under that name again; nothing from here is handed to a user (no Frame holds it).
Each thread keeps its own, so threads never share one.
"""

from __future__ import annotations

import threading

import numpy as np

# Larger arrays than this are allocated fresh every time: a 1M-triangle mesh's largest
# (48 MB of raster triangles) is kept, a 2048^2 frame's pair (48 MB) too.
KEEP_BYTES = 64 << 20

_local = threading.local()


def reused(name: str, shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised C-contiguous array of `shape`, the front of the buffer this
    thread keeps under `name` (grown, never shrunk, up to KEEP_BYTES)."""
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(int(n) for n in shape)
    dtype = np.dtype(dtype)
    count = 1
    for n in shape:
        count *= n
    kept = _buffers().get(name)
    if kept is None or kept.dtype != dtype or kept.size < count:
        kept = np.empty(count, dtype=dtype)
        if kept.nbytes <= KEEP_BYTES:
            _buffers()[name] = kept
        else:
            _buffers().pop(name, None)
    return kept[:count].reshape(shape)


def kept_bytes() -> int:
    """What this thread keeps, in bytes."""
    return sum(buffer.nbytes for buffer in _buffers().values())


def release() -> None:
    """Drops everything this thread keeps (the next frame allocates afresh)."""
    _buffers().clear()


def _buffers() -> dict:
    buffers = getattr(_local, "buffers", None)
    if buffers is None:
        buffers = _local.buffers = {}
    return buffers
