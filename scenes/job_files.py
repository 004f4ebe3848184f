"""A scene as content that travels: the scene file and every file its loader read,
packaged for a worker that may not share this machine's disk (a Dask job, a sweep's
point), and unpacked into a folder of its own there."""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

from .errors import BadInput


class JobInputError(BadInput):
    """A scene's files cannot travel to a worker as they are named."""


def job_inputs(path: Path, scene) -> dict[str, bytes]:
    """The scene file and every file its loader read (meshes; a Mitsuba scene's includes
    and shape files), by path relative to the scene's folder: each must lie inside it,
    named there without `~`, so that the worker's copy of the folder reads the same."""
    path = Path(path)
    folder = path.resolve().parent
    files = {path.name: path.read_bytes()}
    for mesh in scene.meshes:
        written = mesh.source[len("file:"):] if mesh.source.startswith("file:") else None
        if written is not None and (written.startswith("~") or Path(written).is_absolute()):
            raise JobInputError(f"{path}: {mesh.name}: file {written!r}: a Dask job carries the files beside its "
                                "scene, so a mesh file must be named relative to the scene's folder")
    for read in getattr(scene, "files", ()) or ():
        resolved = Path(read).resolve()
        if resolved == path.resolve():
            continue
        if not resolved.is_relative_to(folder):
            raise JobInputError(f"{path}: {read}: a Dask job carries the files inside its scene's folder; this one "
                                "is outside it")
        try:
            files[resolved.relative_to(folder).as_posix()] = resolved.read_bytes()
        except OSError as err:
            raise JobInputError(f"{path}: {read}: cannot read: {err.strerror or err}") from None
    return files


@contextlib.contextmanager
def job_folder(files: dict[str, bytes]):
    """A temporary folder holding a job's files, each kept inside it."""
    with tempfile.TemporaryDirectory(prefix="crossrender-job-") as folder:
        root = Path(folder).resolve()
        for relative, data in files.items():
            target = (root / relative).resolve()
            if root not in target.parents:
                raise ValueError(f"{relative}: a job's file must stay inside its folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        yield root
