"""Suites on a Dask `distributed` cluster: each scene a job whose inputs are resolved to
content, so that a worker on another machine needs no access to the submitter's files.

A job carries the scene file's text and the bytes of every mesh file it names; the
worker writes them into a temporary folder, runs `compare` there (with the shared
reference cache, when the suite has one and the workers can reach its folder), and
returns the Result as JSON and its images as bytes; the submitter writes them into
OUT/scenes/<slug>/ atomically. A job whose worker is lost (killed, machine gone) is
retried (Dask reschedules it, up to `RETRIES` more times), then recorded as that
scene's error; the rest go on. Dask is an optional extra: `pip install 'crossrender[dask]'`.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from .atomic import write_bytes_atomically

RETRIES = 2


def job_inputs(path: Path, scene) -> dict[str, bytes]:
    """The scene file and every mesh file it names, by path relative to the scene's folder."""
    files = {path.name: path.read_bytes()}
    for mesh in scene.meshes:
        if mesh.source.startswith("file:"):
            relative = mesh.source[len("file:"):]
            files[relative] = (path.parent / relative).read_bytes()
    return files


def run_job(job: dict) -> dict:
    """On a worker: compare one scene from its content; the Result JSON and the image bytes."""
    from .suite import compare_scene

    with tempfile.TemporaryDirectory(prefix="crossrender-job-") as folder:
        root = Path(folder)
        for relative, data in job["files"].items():
            target = (root / relative).resolve()
            if root.resolve() not in target.parents:
                raise ValueError(f"{relative}: a job's file must stay inside its folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        out = root / "out"
        result = compare_scene(root / job["scene"], job["settings"], job["key"], out, job.get("cache"))
        result.settings["worker"] = {"pid": os.getpid(), "host": os.uname().nodename}
        images = {p.name: p.read_bytes() for p in out.glob("*") if p.is_file()} if out.exists() else {}
        return {"result": result.to_json(), "images": images}


def run_on_dask(pending, settings: dict, spec, address: str, jobs: int, say):
    """Yield (index, Result) as the jobs finish."""
    from distributed import Client, LocalCluster, as_completed

    from reports.json_result import write_result

    from .result import Result
    from .suite import _error_result

    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        futures = {}
        for index, path, scene, scene_dir, key in pending:
            job = {"files": job_inputs(path, scene), "scene": path.name, "settings": settings, "key": key,
                   "cache": spec.cache}
            future = client.submit(run_job, job, retries=RETRIES, pure=False, key=f"crossrender-{scene_dir.name}-{index}")
            futures[future] = (index, path, scene, scene_dir, key, time.perf_counter())
            say(scene.name, "running")
        for future in as_completed(list(futures)):
            index, path, scene, scene_dir, key, begun = futures[future]
            scene_dir.mkdir(parents=True, exist_ok=True)
            try:
                answer = future.result()
                for name, data in answer["images"].items():
                    write_bytes_atomically(scene_dir / name, data)
                result = Result.from_json(answer["result"])
            except Exception as err:  # noqa: BLE001 - a lost worker or a job error is this scene's error
                result = _error_result(path, scene, "crash", f"dask job failed after {RETRIES} retries: "
                                       f"{type(err).__name__}: {err}", key, time.perf_counter() - begun)
            write_result(result, scene_dir / "result.json")
            say(scene.name, result.verdict)
            yield index, result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
