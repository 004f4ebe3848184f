"""A content-addressed cache of reference renders, shared by every worker of a suite or sweep.

Key: sha256 of the scene's content (the model as the reference sees it and every file
its loader read), the reference and its settings, the versions of the reference library
and of crossrender, the digest of the sources a reference render depends on (scenes/
and references/, digests.py: an edit of the renderer or of the metrics leaves the
cached references valid), and what float32 results depend on: the Mitsuba variant, the
libLLVM it runs on and the CPU architecture. Results from workers that differ in any of these are never mixed.
Value: the Frame (radiance, ids, depth, normal, alpha, variance and the arrays of its
source, in one .npz; timings, counters, effects and the rest of its source in JSON),
written to a temporary file and renamed, so a reader never sees half an entry; the JSON
holds the sha256 of the .npz and of its own fields, both checked on every read. An entry that cannot be read, or
whose digest or fields are wrong, is a miss, reported (`corrupt`) and rewritten; a
write that fails (a full or read-only disk) is reported (`put_failures`) and leaves
nothing behind, the comparison going on without it.

A directory, `--cache DIR` (default: none, nothing cached), marked as a cache by a
CACHEDIR.TAG (the Cache Directory Tagging convention, which backup tools honour) written
when crossrender creates it. `clear` removes only what the cache wrote, and refuses a
folder without the marker unless every file in it has an entry's layout.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import platform
import re
from pathlib import Path

import numpy as np
from crossrender.comparisons.digests import (
    REFERENCE_SOURCES,
    scene_digest,
    source_digest,
)
from crossrender.comparisons.machine import library_versions, plain
from crossrender.files.atomic import write_bytes_atomically as _write_atomically
from crossrender.scenes.errors import BadInput
from crossrender.scenes.frame import Frame

ARRAYS = ("ids", "depth", "radiance", "normal", "alpha", "variance")
REQUIRED_ARRAYS = ("ids", "depth")  # Embree frames have no radiance
MARKER = "CACHEDIR.TAG"
MARKER_TEXT = ("Signature: 8a477f597d28d172789f06886806bc55\n"
               "# This folder is a crossrender reference cache (runs/cache.py).\n"
               "# crossrender cache clear removes what it wrote here.\n")
ENTRY_FOLDER = re.compile(r"[0-9a-f]{2}")
ENTRY_FILE = re.compile(r"(\.)?(?P<key>[0-9a-f]{64})\.(npz|json)(?(1)\..+)")
def environment(reference: str) -> dict:
    """What a reference's float32 results depend on, besides the scene."""
    versions = library_versions()
    env = {"crossrender": versions["crossrender"], "code": source_digest(REFERENCE_SOURCES), "arch": platform.machine(),
           "numpy": versions["numpy"]}
    if reference == "mitsuba":
        from crossrender.references.mitsuba import select_variant

        choice = select_variant()
        env.update(mitsuba=versions["mitsuba"], drjit=versions["drjit"], variant=choice.variant,
                   libllvm=os.path.basename(choice.library) if choice.library else None)
    else:
        env.update(embreex=versions["embreex"])
    return env


class CacheError(BadInput):
    """A folder crossrender will not treat as its cache: bad input (exit 2)."""


def _meta_digest(meta: dict) -> str:
    """sha256 of an entry's JSON fields but this digest itself, in a canonical form."""
    fields = {k: v for k, v in meta.items() if k != "meta_digest"}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


def _is_entry(relative: Path) -> bool:
    """Whether a path inside a cache folder has the layout of an entry (or of one being
    written): XX/<key>.npz or .json, XX the key's first two hex digits."""
    if len(relative.parts) != 2 or not ENTRY_FOLDER.fullmatch(relative.parts[0]):
        return False
    match = ENTRY_FILE.fullmatch(relative.parts[1])
    return bool(match) and match["key"].startswith(relative.parts[0])


class ReferenceCache:
    def __init__(self, root):
        self.root = Path(root)
        self.hits = 0
        self.misses = 0
        self.corrupt: list[dict] = []
        self.put_failures: list[dict] = []

    def key(self, scene, reference: str, settings: dict) -> str:
        text = json.dumps({"scene": scene_digest(scene), "reference": reference, "settings": settings,
                           "environment": environment(reference)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npz", folder / f"{key}.json"

    def get(self, key: str) -> Frame | None:
        arrays_path, meta_path = self._paths(key)
        if not (arrays_path.exists() or meta_path.exists()):
            self.misses += 1
            return None
        try:
            frame = self._read(key, arrays_path, meta_path)
        except Exception as err:  # noqa: BLE001 - whatever is wrong with an entry, it is a miss
            self.misses += 1
            self.corrupt.append({"key": key, "why": f"{type(err).__name__}: {err}"})
            return None
        self.hits += 1
        return frame

    def _read(self, key: str, arrays_path: Path, meta_path: Path) -> Frame:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        for field in ("digest", "meta_digest", "source", "timings", "counters", "effects"):
            if field not in meta:
                raise ValueError(f"{meta_path.name}: no {field!r}")
        if _meta_digest(meta) != meta["meta_digest"]:
            raise ValueError(f"{meta_path.name}: its fields are not the ones its digest records")
        data_bytes = arrays_path.read_bytes()
        if hashlib.sha256(data_bytes).hexdigest() != meta["digest"]:
            raise ValueError(f"{arrays_path.name}: its sha256 is not the one its JSON records")
        with np.load(io.BytesIO(data_bytes), allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        missing = [name for name in REQUIRED_ARRAYS if name not in arrays]
        if missing:
            raise ValueError(f"{arrays_path.name}: no {', '.join(missing)}")
        source = dict(meta["source"])
        for name in list(arrays):
            if name.startswith("source__"):
                source[name[len("source__"):]] = arrays.pop(name)
        frame = Frame(**{name: arrays.get(name) for name in ARRAYS}, timings=meta["timings"],
                      counters=meta["counters"], effects=meta["effects"], source={**source, "cached": key})
        return frame.check()

    def put(self, key: str, frame: Frame) -> bool:
        """Store `frame`; False (and the failure reported) where the disk refuses."""
        arrays_path, meta_path = self._paths(key)
        arrays = {name: getattr(frame, name) for name in ARRAYS if getattr(frame, name) is not None}
        source = {}
        for name, value in frame.source.items():
            if isinstance(value, np.ndarray):
                arrays[f"source__{name}"] = value
            else:
                source[name] = value
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        data = buffer.getvalue()
        record = json.loads(json.dumps({"digest": hashlib.sha256(data).hexdigest(), "timings": frame.timings,
                                        "counters": plain(frame.counters), "effects": frame.effects,
                                        "source": plain(source)}, default=str))
        meta = json.dumps({**record, "meta_digest": _meta_digest(record)})
        try:
            self._create()
            arrays_path.parent.mkdir(exist_ok=True)
            _write_atomically(arrays_path, data)
            _write_atomically(meta_path, meta.encode())
        except OSError as err:
            with contextlib.suppress(OSError):
                arrays_path.parent.rmdir()  # only where this write made it and left it empty
            self.put_failures.append({"key": key, "why": f"{type(err).__name__}: {err}"})
            return False
        return True

    def _create(self) -> None:
        """The folder and its marker, where the folder is new (or empty)."""
        self.root.mkdir(parents=True, exist_ok=True)  # workers of a suite create it at once
        if not (self.root / MARKER).exists() and not any(self.root.iterdir()):
            _write_atomically(self.root / MARKER, MARKER_TEXT.encode())

    def open_for_use(self) -> "ReferenceCache":
        """Self, once the folder is known to be a cache, a new or empty one, or one of
        entries alone (adopted: its marker written); CacheError otherwise, before a
        comparison writes anything into a folder that is not its own."""
        if self.root.exists() and not self.is_marked():
            if self.root.is_dir() and not any(self.root.iterdir()):
                return self
            self._check_is_cache()
            _write_atomically(self.root / MARKER, MARKER_TEXT.encode())
        return self

    def is_marked(self) -> bool:
        try:
            return (self.root / MARKER).read_text(encoding="utf-8") == MARKER_TEXT
        except (OSError, UnicodeDecodeError):
            return False

    def _files(self) -> list[Path]:
        """Every file below the folder, a link counted as a file and never followed."""
        found = []
        for folder, subfolders, names in os.walk(self.root, followlinks=False):
            found += [Path(folder) / name for name in names]
            found += [Path(folder) / name for name in subfolders if (Path(folder) / name).is_symlink()]
        return found

    def _check_is_cache(self) -> list[Path]:
        """The folder's files, after making sure it is a cache (CacheError if not)."""
        if not self.root.is_dir():
            raise CacheError(f"{self.root}: not a folder")
        files = self._files()
        if self.is_marked():
            return files
        entries = [p for p in files if _is_entry(p.relative_to(self.root)) and not p.is_symlink()]
        if not files or len(entries) != len(files):
            raise CacheError(f"{self.root}: not a crossrender cache (no {MARKER}, and not every file is a cache "
                             "entry): nothing removed")
        return files

    def info(self) -> dict:
        if not self.root.exists():
            return {"root": str(self.root), "entries": 0, "bytes": 0}
        files = self._check_is_cache()
        entries = [p for p in files if p.suffix == ".npz" and _is_entry(p.relative_to(self.root))
                   and not p.name.startswith(".")]
        return {"root": str(self.root), "entries": len(entries), "bytes": sum(p.stat().st_size for p in files)}

    def clear(self) -> int:
        """Remove the entries, then the marker and the folder where nothing else is left;
        CacheError, with nothing touched, for a folder that is not a cache."""
        if not self.root.exists():
            return 0
        files = self._check_is_cache()
        count = 0
        for path in files:
            if _is_entry(path.relative_to(self.root)) and not path.is_symlink():
                count += path.suffix == ".npz" and not path.name.startswith(".")
                path.unlink()
        for folder in {p.parent for p in files if p.parent != self.root}:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only where empty
        if not [p for p in self.root.iterdir() if p.name != MARKER]:
            if self.is_marked():
                (self.root / MARKER).unlink()
            self.root.rmdir()
        return count
