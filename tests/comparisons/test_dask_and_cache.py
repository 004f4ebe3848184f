"""Suites past one machine: the Dask executor and the shared cache of reference renders."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

import scenes
from comparisons.cache import ReferenceCache
from comparisons.suite import run_suite, spec_from
from references.mitsuba import select_variant

pytestmark = pytest.mark.skipif(select_variant().variant != "llvm_ad_rgb", reason="needs Mitsuba's llvm variant")


def _scene(folder: Path, name: str, width: int, height: int, replace: tuple[str, str] | None = None) -> Path:
    text = (scenes.library_dir() / f"{name}.toml").read_text()
    lines = [f"width = {width}" if l.startswith("width =") else f"height = {height}" if l.startswith("height =")
             else l for l in text.splitlines()]
    text = "\n".join(lines) + "\n"
    if replace:
        text = text.replace(*replace)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _metrics(suite) -> dict:
    return {r.scene["name"]: [(p.method, p.reference, [(m.name, m.value) for m in p.metrics]) for p in r.pairings]
            for r in suite.results}


@pytest.mark.slow
def test_jobs_and_dask_local_give_identical_results(tmp_path):
    pytest.importorskip("distributed")
    folder = tmp_path / "scenes"
    folder.mkdir()
    _scene(folder, "spheres-kd", 80, 20)
    _scene(folder, "coloured-lights", 64, 48)
    spec = spec_from(folder, methods=["zbuffer", "abuffer"])
    local = run_suite(spec, tmp_path / "jobs", jobs=2)
    distributed = run_suite(spec, tmp_path / "dask", jobs=2, dask="local")
    assert _metrics(local) == _metrics(distributed)
    assert all(r.settings["worker"]["pid"] != os.getpid() for r in distributed.results)
    # the images were written by the submitter, beside each result
    assert any((tmp_path / "dask" / d).glob("*.png") for d in distributed.scene_dirs)


@pytest.mark.slow
def test_a_killed_dask_worker_is_retried_and_every_scene_is_reported(tmp_path):
    distributed = pytest.importorskip("distributed")
    folder = tmp_path / "scenes"
    folder.mkdir()
    for name in ("warn-studio", "coloured-lights", "spheres-kd"):
        _scene(folder, name, 320, 240)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        outcome = {}
        thread = threading.Thread(target=lambda: outcome.update(
            suite=run_suite(spec_from(folder, methods=["zbuffer"]), tmp_path / "out", dask=cluster.scheduler_address)))
        thread.start()
        deadline = time.monotonic() + 120
        while not any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        busy = next(address for address, tasks in client.processing().items() if tasks)
        pid = client.run(os.getpid, workers=[busy])[busy]
        os.kill(pid, 9)
        thread.join(timeout=600)
        suite = outcome["suite"]
    finally:
        client.close()
        cluster.close()
    assert {r.scene["name"] for r in suite.results} == {"warn-studio", "coloured-lights", "spheres-kd"}
    assert all(r.verdict in ("pass", "fail", "error") for r in suite.results)
    assert suite.counts["scenes"] == 3 and suite.counts["errors"] == 0, [r.error for r in suite.results]


@pytest.mark.slow
def test_a_warm_cache_renders_no_reference_and_a_changed_material_only_its_own(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    _scene(folder, "spheres-kd", 80, 20)
    changed = _scene(folder, "coloured-lights", 64, 48)
    spec = spec_from(folder, methods=["zbuffer"])
    spec.cache = str(tmp_path / "cache")
    cold = run_suite(spec, tmp_path / "a", jobs=2)
    assert cold.counts["reference_cache_hits"] == 0 and cold.counts["reference_renders"] > 0
    warm = run_suite(spec, tmp_path / "b", jobs=2)
    assert warm.counts["reference_renders"] == 0
    assert warm.counts["reference_cache_hits"] == cold.counts["reference_renders"]
    assert _metrics(warm) == _metrics(cold)
    text = changed.read_text()
    changed.write_text(text.replace("kd = ", "kd = [0.31, 0.32, 0.33] # was ", 1))
    again = run_suite(spec, tmp_path / "c", jobs=2)
    by_scene = {r.scene["name"]: r.settings["cache"] for r in again.results}
    assert by_scene["spheres-kd"]["misses"] == 0
    assert by_scene["coloured-lights"]["misses"] > 0
    info = ReferenceCache(spec.cache).info()
    assert info["entries"] == cold.counts["reference_renders"] + by_scene["coloured-lights"]["misses"]


@pytest.mark.slow
def test_a_sweep_on_dask_gives_the_same_errors_as_in_process():
    pytest.importorskip("distributed")
    from comparisons.sweep import sweep

    path = scenes.library_dir() / "abuffer-slivers.toml"
    here = sweep(path, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                 reference_spp=64)
    there = sweep(path, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                  reference_spp=64, jobs=2, dask="local")
    assert [p.metrics for p in here.points] == [p.metrics for p in there.points]
    assert any("Dask" in note for note in there.notes)
