"""One scene's comparison as a suite runs it, wherever it runs (a worker process of
suite.py, a Dask worker of dask_executor.py): a Python exception in a renderer or
reference is that scene's error Result, with its last line and place."""

from __future__ import annotations

import errno
import time
import traceback
from pathlib import Path

from crossrender.comparisons.result import Result

# a full or read-only output folder: the suite stops rather than record an error per scene
OUTPUT_ERRNOS = (errno.ENOSPC, errno.EROFS, errno.EFBIG, errno.EDQUOT, errno.EACCES, errno.EPERM)


def compare_scene(scene_path, settings: dict, key: str, out: Path, cache: str | None = None) -> Result:
    """One scene's comparison as a suite runs it, wherever it runs: a Python exception in
    a renderer or reference is that scene's error, with its last line and place."""
    from crossrender.comparisons.harness import compare
    from crossrender.reports.pairing_images import PairingImages

    from crossrender import scenes

    from .cache import ReferenceCache

    started = time.perf_counter()
    scene = scenes.load(scene_path)
    try:
        result = compare(scene, settings["methods"], settings["references"], repeats=settings["repeats"],
                         mitsuba_spp=settings["mitsuba_spp"], flip=settings["flip"], images=PairingImages(out),
                         cache=None if cache is None else ReferenceCache(cache).open_for_use())
    except OSError as err:
        if err.errno in OUTPUT_ERRNOS:
            raise  # the output folder is full or read-only: the suite stops (_worker)
        result = _crash_result(scene_path, scene, err, key, started)
    except Exception as err:  # noqa: BLE001 - any failure of a renderer is this scene's error
        result = _crash_result(scene_path, scene, err, key, started)
    result.settings["suite_key"] = key
    return result


def _crash_result(scene_path, scene, err: BaseException, key: str, started: float) -> Result:
    last = traceback.format_exception_only(err)[-1].strip()
    result = _error_result(Path(scene_path), scene, "crash", f"{last} (in {_where(err)})", key,
                           time.perf_counter() - started)
    result.settings["traceback"] = "".join(traceback.format_exception(err))
    return result


def _where(err: BaseException) -> str:
    frames = traceback.extract_tb(err.__traceback__)
    return f"{Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else "unknown"


def _error_result(scene_path: Path, scene, kind: str, message: str, key: str | None, seconds: float) -> Result:
    record = {"name": scene.name if scene is not None else scene_path.stem, "path": str(scene_path),
              "description": scene.description if scene is not None else "",
              "sha256": None, "triangles": scene.triangle_count if scene is not None else None,
              "width": scene.camera.width if scene is not None else None,
              "height": scene.camera.height if scene is not None else None}
    effects = scene.effects().as_dict() if scene is not None else {}
    return Result(scene=record, effects=effects, pairings=[], runs=[], provenance={},
                  settings={"suite_key": key, "error_kind": kind}, verdict="error", error=message,
                  wall_seconds=seconds)
