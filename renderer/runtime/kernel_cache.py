"""Numba's cache of the renderer's kernels, dropped whole when any of the package's
sources has changed since it was filled.

Numba checks a cached kernel against the source file of the function it compiled, and
against nothing that function calls from other files. A kernel in
fast/banded_depth_buffer.py inlines the intrinsics of fast/span_depth_test.py and the
scalar helpers of raster.py; after an edit of one of those alone, Numba loaded the old kernel from the
cache and ran the old code
(docs/decisions/code-history.md). A researcher who changes an algorithm and
measures it would measure the old one. So each cache directory (one per folder of the
package) holds a digest of every source of the package beside the kernels, and where it differs, the kernels there are
deleted before any is loaded: the next calls compile afresh and fill the cache again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "renderer-sources.sha256"


def sources_digest(package: Path) -> str:
    """The digest of every Python source of `package` and of its sub-packages, by path
    and content (a kernel may inline code from any of them)."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def drop_stale_kernels(package: Path, caches, import_name: str = "") -> bool:
    """Delete the cached kernels (Numba's *.nbi and *.nbc files) in each of `caches`
    (one per folder of the package that holds kernels) unless its stamp names the
    digest of `package`'s sources, then write the stamp. Returns whether it deleted any.
    A cache None (Numba keeps none) is skipped; one that cannot be written is left as it
    is: Numba cannot write it either. `import_name` is the name the package is imported
    under: a kernel compiled under another name refers to modules by that name."""
    digest = sources_digest(package) + (f" {import_name}" if import_name else "")
    return any([_drop_unless_stamped(cache, digest) for cache in caches if cache is not None])


def _drop_unless_stamped(cache: Path, digest: str) -> bool:
    stamp = cache / STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for kernel in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            kernel.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        # written whole under another name, then renamed: a process started at the
        # same time reads the old stamp or the new one, never half of one
        partial = cache / f"{STAMP}.{os.getpid()}"
        partial.write_text(digest)
        os.replace(partial, stamp)
    except OSError:
        return False
    return True


def cache_directory(dispatcher) -> Path | None:
    """Where Numba keeps `dispatcher`'s cached kernels (the package's __pycache__, or
    under NUMBA_CACHE_DIR), or None if it keeps none."""
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    return Path(path) if path else None
