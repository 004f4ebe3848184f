"""Numba's cache of crossrender's kernels, keyed by the content of their sources.

Numba checks a cached kernel against the source file of the function it compiled, and
against nothing that function calls from other files: a kernel in
fast/banded_depth_buffer.py inlines the intrinsics of fast/span_depth_test.py and the
scalar helpers of raster.py, and after an edit of one of those alone Numba ran the old
code (docs/decisions/code-history.md). It also files a kernel under a folder named after
its source's absolute path, so a clone at another path, a CI job that restored the cache,
finds nothing.

So a locator here (`ContentKeyedLocator`, placed first in Numba's list of locators) files
every kernel of a part of crossrender (`renderer`, `comparisons`) under the digest of all
of that part's sources: an edit anywhere in the part leads to a folder of its own, and the
same sources at any path, on any machine, lead to the same folder. Numba's own index still
keys each kernel by its signature, its bytecode and the CPU it was compiled for.

The hook is private to Numba (its `CacheImpl._locator_classes`), so it is used only with
the Numba versions in TESTED_NUMBA. With any other, `install` warns and returns False,
and the renderer falls back to Numba's own locators with `drop_stale_kernels`: a digest
beside the kernels that deletes them when any source changed.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import time
import warnings
from pathlib import Path

STAMP = "renderer-sources.sha256"
ENVIRONMENT = "CROSSRENDER_KERNEL_CACHE"
# Numba versions whose caching module this locator was read against and tested with
TESTED_NUMBA = ("0.68",)
# source states kept per part; an older one goes once it has not been used for a day
KEEP = 4
UNUSED_SECONDS = 24 * 3600

# the folder holding crossrender's parts: the repository root in a checkout, the package
# folder when installed
PARTS_ROOT = Path(__file__).resolve().parents[2]
CONTENT_KEYED_PARTS = ("renderer", "comparisons")


def sources_digest(package: Path) -> str:
    """The digest of every Python source of `package` and of its sub-packages, by path
    and content (a kernel may inline code from any of them)."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def cache_root() -> Path:
    """Where crossrender's kernels are cached: $CROSSRENDER_KERNEL_CACHE, else
    $NUMBA_CACHE_DIR, else the user's cache folder (shared by every clone and install)."""
    explicit = os.environ.get(ENVIRONMENT) or os.environ.get("NUMBA_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    user = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(user) / "crossrender" / "kernels"


@functools.lru_cache(maxsize=None)
def part_folder(part: str, root: Path) -> Path:
    """The folder of `part`'s kernels for its sources as they are now (once per process);
    marks it used and removes the part's folders that are neither among the KEEP most
    recently used nor used within a day."""
    folder = root / f"crossrender-{part}-{sources_digest(PARTS_ROOT / part)[:20]}"
    folder.mkdir(parents=True, exist_ok=True)
    os.utime(folder)
    others = sorted(root.glob(f"crossrender-{part}-*"), key=_last_used, reverse=True)
    for old in others[KEEP:]:
        if old != folder and time.time() - _last_used(old) > UNUSED_SECONDS:
            shutil.rmtree(old, ignore_errors=True)
    return folder


def _last_used(folder: Path) -> float:
    try:
        return folder.stat().st_mtime
    except OSError:
        return 0.0


def _part_of(py_file: str) -> tuple[str, Path] | None:
    """The part of crossrender (`renderer`, `comparisons`) that holds `py_file`, and the
    file's folder within it; None for any other file."""
    try:
        relative = Path(py_file).resolve().relative_to(PARTS_ROOT)
    except (OSError, ValueError):
        return None
    if len(relative.parts) < 2 or relative.parts[0] not in CONTENT_KEYED_PARTS:
        return None
    return relative.parts[0], relative.parent.relative_to(relative.parts[0])


def _locator_class():
    from numba.core import caching

    class ContentKeyedLocator(caching._CacheLocator):
        """Files a kernel of crossrender under its part's sources digest, and stamps it
        with that digest and the module's import name (a kernel compiled under another
        import name refers to modules by that name)."""

        def __init__(self, py_func, folder: Path, digest: str):
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(folder)
            self._stamp = (digest, py_func.__module__)

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return self._stamp

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            found = _part_of(py_file)
            if found is None:
                return None  # not crossrender's: Numba's own locators take it
            part, within = found
            try:
                folder = part_folder(part, cache_root())
                self = cls(py_func, folder / within, folder.name)
                self.ensure_cache_path()
            except OSError:
                return None  # an unwritable cache: Numba's own locators, or none
            return self

    return ContentKeyedLocator


_installed = None


def install() -> bool:
    """Put the content-keyed locator first in Numba's list (once), before any kernel of
    crossrender is defined. Returns whether it is in use; False, with a warning, on a
    Numba version it is not tested with or where NUMBA_CACHE_LOCATOR_CLASSES overrides
    the list."""
    global _installed
    if _installed is not None:
        return _installed is not False
    import numba
    from numba.core import caching, config

    impl = getattr(caching, "CacheImpl", None)
    version = ".".join(numba.__version__.split(".")[:2])
    if version not in TESTED_NUMBA or not isinstance(getattr(impl, "_locator_classes", None), list) \
            or config.CACHE_LOCATOR_CLASSES:
        warnings.warn(f"crossrender keys its kernel cache by content only with Numba {', '.join(TESTED_NUMBA)} "
                      f"and Numba's default locators; with Numba {numba.__version__} it uses Numba's own "
                      "(a clone at another path compiles afresh)", RuntimeWarning, stacklevel=2)
        _installed = False
        return False
    _installed = _locator_class()
    impl._locator_classes.insert(0, _installed)
    return True


def locator_in_use():
    """The content-keyed locator class, or None where Numba's own are in use."""
    return _installed or None


def merge_caches(sources, target: Path) -> int:
    """Add every kernel cached under each of `sources` (kernel cache roots, each filled
    by a process of its own) to the cache under `target`, keeping what `target` holds;
    returns how many compiled kernels (signatures) were added.

    Numba's index of a function (*.nbi: Numba's version, then its source stamp and a
    table from each signature's key to a data file) is not safe for two processes
    writing it at once, so parallel compilation gives each worker a root of its own and
    merges them here: each new entry's data file copied under a name the target's index
    does not use, then the index written whole under another name and renamed. An index
    of another Numba version or stamp in the target is replaced."""
    import pickle

    import numba
    from numba.core.serialize import dumps

    added = 0
    for source in map(Path, sources):
        for index in sorted(source.rglob("*.nbi")):
            version, stamp, overloads = _read_index(index)
            if version != numba.__version__:
                continue
            into = target / index.relative_to(source)
            into.parent.mkdir(parents=True, exist_ok=True)
            kept = {}
            if into.is_file():
                their_version, their_stamp, theirs = _read_index(into)
                if their_version == version and their_stamp == stamp:
                    kept = theirs
            base = index.name[: -len(".nbi")]
            used = set(kept.values())
            number = 0
            for key, data_name in overloads.items():
                if key in kept:
                    continue
                number += 1
                while f"{base}.{number}.nbc" in used:
                    number += 1
                name = f"{base}.{number}.nbc"
                partial = into.parent / f"{name}.{os.getpid()}"
                shutil.copyfile(index.parent / data_name, partial)
                os.replace(partial, into.parent / name)
                kept[key] = name
                used.add(name)
                added += 1
            partial = into.parent / f"{into.name}.{os.getpid()}"
            with open(partial, "wb") as out:
                pickle.dump(version, out, protocol=-1)
                out.write(dumps((stamp, kept)))
            os.replace(partial, into)
    return added


def _read_index(path: Path):
    """(Numba's version, source stamp, {key: data file}) of a Numba cache index."""
    import pickle

    with open(path, "rb") as f:
        version = pickle.load(f)
        data = f.read()
    try:
        stamp, overloads = pickle.loads(data)
    except Exception:  # noqa: BLE001 - another version's index need not unpickle here
        return version, None, {}
    return version, stamp, overloads


def drop_stale_kernels(package: Path, caches, import_name: str = "") -> bool:
    """The fallback with Numba's own locators: delete the cached kernels (Numba's *.nbi
    and *.nbc files) in each of `caches` (one per folder of the package that holds
    kernels) unless its stamp names the digest of `package`'s sources, then write the
    stamp. Returns whether it deleted any. A cache None (Numba keeps none) is skipped;
    one that cannot be written is left as it is: Numba cannot write it either.
    `import_name` is the name the package is imported under: a kernel compiled under
    another name refers to modules by that name."""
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
    """Where Numba keeps `dispatcher`'s cached kernels, or None if it keeps none."""
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    return Path(path) if path else None
