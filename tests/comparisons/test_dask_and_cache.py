"""Suites past one machine: the Dask executor and the shared cache of reference renders."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest
from crossrender.runs.cache import ReferenceCache
from crossrender.runs.suite import run_suite, spec_from

from crossrender import scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm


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
        interrupted = set(client.processing()[busy])
        pid = client.run(os.getpid, workers=[busy])[busy]
        os.kill(pid, 9)
        thread.join(timeout=600)
        suite = outcome["suite"]
    finally:
        client.close()
        cluster.close()
    assert {r.scene["name"] for r in suite.results} == {"warn-studio", "coloured-lights", "spheres-kd"}
    assert suite.counts["scenes"] == 3 and suite.counts["errors"] == 0, [r.error for r in suite.results]
    assert all(r.verdict == "pass" for r in suite.results), [(r.scene["name"], r.verdict) for r in suite.results]
    # the job the kill interrupted ran again, to its end, on a worker that lived
    retried = [r for r in suite.results if r.settings["dask_task"] in interrupted]
    assert retried and all(r.settings["worker"]["pid"] != pid for r in retried)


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
    from crossrender.comparisons.sweep import sweep

    path = scenes.library_dir() / "abuffer-slivers.toml"
    here = sweep(path, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                 reference_spp=64)
    there = sweep(path, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                  reference_spp=64, jobs=2, dask="local")
    assert [p.metrics for p in here.points] == [p.metrics for p in there.points]
    assert any("Dask" in note for note in there.notes)


MITSUBA_SCENE = """
<scene version="3.0.0">
    <include filename="parts/material.xml"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <shape type="obj"><string name="filename" value="meshes/rectangle.obj"/><ref id="white"/></shape>
    <emitter type="directional"><vector name="direction" value="0, 0, -1"/></emitter>
</scene>
"""


def _mitsuba_scene(folder: Path) -> Path:
    (folder / "parts").mkdir(parents=True)
    (folder / "meshes").mkdir()
    (folder / "parts" / "material.xml").write_text(
        '<scene version="3.0.0"><bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.5"/></bsdf></scene>')
    (folder / "meshes" / "rectangle.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n")
    path = folder / "scene.xml"
    path.write_text(MITSUBA_SCENE)
    return path


def _mesh_scene(folder: Path, file: str) -> Path:
    path = folder / "with-mesh.toml"
    path.write_text(f"""
name = "with-mesh"
[camera]
eye = [0.0, 0.0, 4.0]
target = [0.0, 0.0, 0.0]
width = 16
height = 16
[[materials]]
name = "m"
kd = 0.5
[[meshes]]
name = "rectangle"
material = "m"
file = "{file}"
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
intensity = 1.0
""")
    return path


def test_dask_jobs_carry_includes_and_mesh_files_and_refuse_files_outside(tmp_path):
    from crossrender.runs.dask_executor import (
        JobInputError,
        job_folder,
        job_inputs,
    )

    xml = _mitsuba_scene(tmp_path / "xml")
    files = job_inputs(xml, scenes.load(xml))
    assert set(files) == {"scene.xml", "parts/material.xml", "meshes/rectangle.obj"}
    with job_folder(files) as folder:  # the worker's copy loads the same scene
        assert scenes.load(folder / "scene.xml").meshes[0].triangles.tolist() == \
            scenes.load(xml).meshes[0].triangles.tolist()
    inside = tmp_path / "toml"
    (inside / "meshes").mkdir(parents=True)
    (inside / "meshes" / "rectangle.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n")
    path = _mesh_scene(inside, "meshes/rectangle.obj")
    assert set(job_inputs(path, scenes.load(path))) == {"with-mesh.toml", "meshes/rectangle.obj"}
    outside = tmp_path / "elsewhere.obj"
    outside.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\n")
    for name in (str(outside), "../elsewhere.obj"):
        path = _mesh_scene(inside, name)
        with pytest.raises(JobInputError, match="Dask job"):
            job_inputs(path, scenes.load(path))


@pytest.mark.slow
def test_on_dask_a_bad_scene_and_a_timeout_are_that_scenes_errors_and_suites_keep_their_own_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    folder = tmp_path / "scenes"
    folder.mkdir()
    _scene(folder, "spheres-kd", 80, 20)
    (tmp_path / "elsewhere.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\n")
    _mesh_scene(folder, str(tmp_path / "elsewhere.obj"))
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        spec = spec_from(folder, methods=["zbuffer"], references=["embree"])
        first = run_suite(spec, tmp_path / "a", dask=cluster.scheduler_address)
        by_name = {r.scene["name"]: r for r in first.results}
        assert by_name["spheres-kd"].verdict == "pass"
        assert by_name["with-mesh"].verdict == "error" and "Dask job" in by_name["with-mesh"].error
        assert by_name["with-mesh"].settings["error_kind"] == "bad input"
        # another suite's settings on the same scheduler: its own task keys, its own results
        other = spec_from(folder, methods=["scanline"], references=["embree"])
        second = run_suite(other, tmp_path / "b", dask=cluster.scheduler_address)
        tasks = {r.settings["dask_task"] for r in first.results + second.results if "dask_task" in r.settings}
        assert len(tasks) == 2
        assert [p.method for r in second.results for p in r.pairings] == ["scanline"]
        # a job past the suite's timeout is cancelled and is that scene's error
        big = tmp_path / "big"
        big.mkdir()
        _scene(big, "warn-studio", 1600, 1200)
        slow = spec_from(big, methods=["zbuffer", "scanline", "abuffer"])
        slow.timeout = 1.0
        begun = time.monotonic()
        timed_out = run_suite(slow, tmp_path / "c", dask=cluster.scheduler_address)
        assert time.monotonic() - begun < 60
        (result,) = timed_out.results
        assert result.verdict == "error" and result.settings["error_kind"] == "timeout", result.error
    finally:
        cluster.close()
