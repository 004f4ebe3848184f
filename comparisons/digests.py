"""What a stored result depends on, as digests: the code that produced it and the scene it read.

A suite's `--resume` reuses a scene's stored Result, and `--cache` a reference render,
only while these are unchanged. crossrender's version string never changes between
commits, so it cannot say that the code did; these digests hash the sources
themselves, by path and content (never by modification time, which a fresh clone
resets):

- `source_digest(RESULT_SOURCES)`: scenes/, renderer/, references/ and comparisons/,
  everything a verdict depends on (the renderer, the references, the metrics and the
  tolerances). A suite's resume key holds it;
- `source_digest(REFERENCE_SOURCES)`: scenes/ and references/, everything a reference
  render depends on. The reference cache's key holds it: an edit of the renderer or of
  the metrics leaves the cached references valid, which is what the cache is for.

`scene_digest` hashes the scene as loaded (every field of the model, arrays by their
bytes) and every file the loader read (the scene file, its mesh files, a Mitsuba XML
scene's includes), so an edit of any of them is seen.
"""

from __future__ import annotations

import dataclasses
import hashlib
from functools import lru_cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULT_SOURCES = ("scenes", "renderer", "references", "comparisons")
REFERENCE_SOURCES = ("scenes", "references")


@lru_cache(maxsize=None)
def source_digest(packages: tuple[str, ...] = RESULT_SOURCES, root: Path = ROOT) -> str:
    """sha256 of every Python source under the packages, by relative path and content."""
    digest = hashlib.sha256()
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _feed(digest, value) -> None:
    """Every field of a model value, in a fixed order, into `digest`."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        digest.update(type(value).__name__.encode())
        for field in dataclasses.fields(value):
            digest.update(field.name.encode() + b"=")
            _feed(digest, getattr(value, field.name))
    elif isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        digest.update(f"array{array.dtype}{array.shape}".encode())
        digest.update(array.tobytes())
    elif isinstance(value, dict):
        digest.update(b"{")
        for key in sorted(value, key=str):
            digest.update(repr(key).encode() + b":")
            _feed(digest, value[key])
        digest.update(b"}")
    elif isinstance(value, (list, tuple)):
        digest.update(b"[")
        for item in value:
            _feed(digest, item)
        digest.update(b"]")
    else:
        digest.update(repr(value).encode() + b";")


def scene_digest(scene) -> str:
    """sha256 of what the scene renders: the loaded model, field by field, and the bytes
    of every file its loader read (`scene.files`)."""
    digest = hashlib.sha256()
    _feed(digest, dataclasses.replace(scene, path=None, files=()))
    for file in getattr(scene, "files", ()) or ():
        digest.update(f"file:{Path(file).name}".encode())
        try:
            digest.update(Path(file).read_bytes())
        except OSError:
            digest.update(b"unreadable")
    return digest.hexdigest()
