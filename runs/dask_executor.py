"""Suites on a Dask `distributed` cluster: each scene a job whose inputs are resolved to
content, so that a worker on another machine needs no access to the submitter's files.

A job carries the scene file's text and the bytes of every mesh file it names; the
worker writes them into a temporary folder, runs `compare` there (with the shared
reference cache, when the suite has one and the workers can reach its folder), and
returns the Result as JSON and its images as bytes; the submitter writes them into
OUT/scenes/<slug>/ atomically. A job whose worker is lost (killed, machine gone) is
retried (Dask reschedules it, up to `RETRIES` more times), then recorded as that
scene's error; so is a job past the suite's timeout (cancelled), and a scene whose files
cannot travel; the rest go on. Tasks are keyed by the scene's suite key (its content,
crossrender's sources and the settings), and a returned Result must carry that key, so
two suites on one scheduler never receive each other's results. Dask is an optional
extra: `pip install 'crossrender[dask]'`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from crossrender.files.atomic import write_bytes_atomically
from crossrender.scenes.job_files import JobInputError, job_folder, job_inputs  # noqa: F401 - the executor's API

RETRIES = 2


def run_job(job: dict) -> dict:
    """On a worker: compare one scene from its content; the Result JSON and the image bytes."""
    from .scene_comparison import compare_scene

    with job_folder(job["files"]) as root:
        out = root / "out"
        result = compare_scene(root / job["scene"], job["settings"], job["key"], out, job.get("cache"))
        result.settings["worker"] = {"pid": os.getpid(), "host": os.uname().nodename}
        images = {p.name: p.read_bytes() for p in out.glob("*") if p.is_file()} if out.exists() else {}
        return {"result": result.to_json(), "images": images, "key": job["key"]}


POLL_SECONDS = 0.2


def run_on_dask(pending, settings: dict, spec, address: str, jobs: int, say):
    """Yield (index, Result) as the jobs finish, fail, or pass the suite's timeout."""
    from crossrender.comparisons.result import Result
    from crossrender.reports.json_result import write_result
    from distributed import Client, LocalCluster, wait

    from .scene_comparison import _error_result

    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1")
        client = Client(cluster)
    else:
        client = Client(address)

    def finish(index, path, scene, scene_dir, result):
        scene_dir.mkdir(parents=True, exist_ok=True)
        write_result(result, scene_dir / "result.json")
        say(scene.name, result.verdict)
        return index, result

    try:
        futures = []  # (future, its scene): a list, since scenes of equal content share one task
        for index, path, scene, scene_dir, key in pending:
            try:
                files = job_inputs(path, scene)
            except (JobInputError, OSError) as err:
                yield finish(index, path, scene, scene_dir, _error_result(path, scene, "bad input", str(err), key, 0.0))
                continue
            job = {"files": files, "scene": path.name, "settings": settings, "key": key, "cache": spec.cache}
            task = f"crossrender-{key}"
            future = client.submit(run_job, job, retries=RETRIES, pure=False, key=task)
            futures.append((future, (index, path, scene, scene_dir, key, task)))
            say(scene.name, "running")
        started: dict[str, float] = {}
        while futures:
            try:
                done, _ = wait([future for future, _ in futures], timeout=POLL_SECONDS,
                               return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within the poll
                done = set()
            now = time.perf_counter()
            for tasks in client.processing().values():
                for task in tasks:
                    started.setdefault(task, now)
            for entry in list(futures):
                future, (index, path, scene, scene_dir, key, task) = entry
                elapsed = now - started.get(task, now)
                if future not in done and elapsed <= spec.timeout:
                    continue
                futures.remove(entry)
                if future not in done:
                    future.cancel()
                    result = _error_result(path, scene, "timeout", f"timed out after {spec.timeout:g} s on a Dask "
                                           "worker (cancelled)", key, elapsed)
                    yield finish(index, path, scene, scene_dir, result)
                    continue
                try:
                    answer = future.result()
                    if answer.get("key") != key:
                        raise RuntimeError(f"the worker returned the result of another task ({answer.get('key')})")
                    result = Result.from_json(answer["result"])
                    for name, data in answer["images"].items():
                        write_bytes_atomically(scene_dir / Path(name).name, data)
                    result.settings["dask_task"] = task
                except Exception as err:  # noqa: BLE001 - a lost worker or a job error is this scene's error
                    result = _error_result(path, scene, "crash", f"dask job failed after {RETRIES} retries: "
                                           f"{type(err).__name__}: {err}", key, elapsed)
                yield finish(index, path, scene, scene_dir, result)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
