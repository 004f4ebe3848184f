"""A content-addressed cache of reference renders, shared by every worker of a suite or sweep.

Key: sha256 of the scene's content (the model as the reference sees it and every file
its loader read), the reference and its settings, the versions of the reference library
and of crossrender, the digest of the sources a reference render depends on (scenes/
and references/, digests.py: an edit of the renderer or of the metrics leaves the
cached references valid), and what float32 results depend on: the Mitsuba variant, the
libLLVM it runs on and the CPU architecture. Results from workers that differ in any of these are never mixed.
Value: the Frame (radiance, ids, depth, normal, alpha, variance and the arrays of its
source, in one .npz; timings, counters, effects and the rest of its source in JSON),
written to a temporary file and renamed, so a reader never sees half an entry.

A directory, `--cache DIR` (default: none, nothing cached).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from scenes.frame import Frame

from .digests import REFERENCE_SOURCES, scene_digest, source_digest
from .machine import library_versions, plain

ARRAYS = ("ids", "depth", "radiance", "normal", "alpha", "variance")
def environment(reference: str) -> dict:
    """What a reference's float32 results depend on, besides the scene."""
    versions = library_versions()
    env = {"crossrender": versions["crossrender"], "code": source_digest(REFERENCE_SOURCES), "arch": platform.machine(),
           "numpy": versions["numpy"]}
    if reference == "mitsuba":
        from references.mitsuba import select_variant

        choice = select_variant()
        env.update(mitsuba=versions["mitsuba"], drjit=versions["drjit"], variant=choice.variant,
                   libllvm=os.path.basename(choice.library) if choice.library else None)
    else:
        env.update(embreex=versions["embreex"])
    return env


class ReferenceCache:
    def __init__(self, root):
        self.root = Path(root)
        self.hits = 0
        self.misses = 0

    def key(self, scene, reference: str, settings: dict) -> str:
        text = json.dumps({"scene": scene_digest(scene), "reference": reference, "settings": settings,
                           "environment": environment(reference)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npz", folder / f"{key}.json"

    def get(self, key: str) -> Frame | None:
        arrays_path, meta_path = self._paths(key)
        if not (arrays_path.exists() and meta_path.exists()):
            self.misses += 1
            return None
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
            with np.load(arrays_path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
        except (OSError, ValueError, KeyError):
            self.misses += 1
            return None
        source = dict(meta["source"])
        for name in list(arrays):
            if name.startswith("source__"):
                source[name[len("source__"):]] = arrays.pop(name)
        frame = Frame(**{name: arrays.get(name) for name in ARRAYS}, timings=meta["timings"],
                      counters=meta["counters"], effects=meta["effects"], source={**source, "cached": key})
        self.hits += 1
        return frame.check()

    def put(self, key: str, frame: Frame) -> None:
        arrays_path, meta_path = self._paths(key)
        arrays_path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(frame, name) for name in ARRAYS if getattr(frame, name) is not None}
        source = {}
        for name, value in frame.source.items():
            if isinstance(value, np.ndarray):
                arrays[f"source__{name}"] = value
            else:
                source[name] = value
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        meta = json.dumps({"timings": frame.timings, "counters": plain(frame.counters), "effects": frame.effects,
                           "source": plain(source)}, default=str)
        for path, data in ((arrays_path, buffer.getvalue()), (meta_path, meta.encode())):
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            with os.fdopen(fd, "wb") as out:
                out.write(data)
            os.replace(tmp, path)

    def info(self) -> dict:
        entries = list(self.root.rglob("*.npz")) if self.root.exists() else []
        size = sum(p.stat().st_size for p in self.root.rglob("*") if p.is_file()) if self.root.exists() else 0
        return {"root": str(self.root), "entries": len(entries), "bytes": size}

    def clear(self) -> int:
        count = self.info()["entries"]
        if self.root.exists():
            shutil.rmtree(self.root)
        return count

