"""Stored results follow the code and the files: after an edit, `--resume` and `--cache`
reuse nothing stale (issue 40: crossrender's version string never changes, so keys hash
the sources and every file a scene reads)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from crossrender.comparisons.digests import (
    REFERENCE_SOURCES,
    RESULT_SOURCES,
    scene_digest,
    source_digest,
)

import crossrender
from crossrender import scenes
from tests.llvm import needs_llvm

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("crossrender", *crossrender.PARTS)


def copy_project(target: Path) -> Path:
    """The project's packages in `target`, their __pycache__ included with the times
    kept, so Numba's cached kernels still match their sources there."""
    for package in PACKAGES:
        shutil.copytree(ROOT / package, target / package, copy_function=shutil.copy2)
    return target


def digest_now(packages, root):
    source_digest.cache_clear()  # it is kept for the process: the sources of a run do not change under it
    return source_digest(packages, root)


def test_every_source_a_verdict_depends_on_is_in_the_digest(tmp_path):
    project = copy_project(tmp_path / "project")
    before = {packages: digest_now(packages, project) for packages in (RESULT_SOURCES, REFERENCE_SOURCES)}
    for package in RESULT_SOURCES:
        edited = next(p for p in sorted((project / package).rglob("*.py")) if "__pycache__" not in p.parts)
        original = edited.read_bytes()
        edited.write_bytes(original + b"\n# an edit\n")
        assert digest_now(RESULT_SOURCES, project) != before[RESULT_SOURCES], package
        references_changed = digest_now(REFERENCE_SOURCES, project) != before[REFERENCE_SOURCES]
        assert references_changed == (package in REFERENCE_SOURCES), package
        edited.write_bytes(original)
    # a modification time alone (a fresh clone) changes nothing
    os.utime(project / "renderer" / "depth_buffer.py", (1, 1))
    assert digest_now(RESULT_SOURCES, project) == before[RESULT_SOURCES]
    source_digest.cache_clear()


def test_the_scene_digest_follows_mesh_files_and_the_loaded_values(tmp_path):
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(textwrap.dedent("""
        name = "s"
        [camera]
        eye = [0.0, 0.0, 3.0]
        target = [0.0, 0.0, 0.0]
        width = 8
        height = 8
        [[materials]]
        name = "m"
        [[meshes]]
        name = "tri"
        material = "m"
        file = "tri.obj"
        [[lights]]
        type = "directional"
        direction = [0.0, 0.0, -1.0]
    """))
    first = scenes.load(scene_file)
    assert str(mesh) in first.files and str(scene_file) in first.files
    mesh.write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    assert scene_digest(scenes.load(scene_file)) != scene_digest(first)


def test_the_digest_of_a_mitsuba_scene_follows_its_includes(tmp_path):
    pytest.importorskip("mitsuba")
    (tmp_path / "parts").mkdir()
    material = tmp_path / "parts" / "material.xml"
    material.write_text('<scene version="3.0.0"><bsdf type="diffuse" id="white"><rgb name="reflectance" '
                        'value="0.5"/></bsdf></scene>')
    (tmp_path / "rectangle.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n")
    top = tmp_path / "scene.xml"
    top.write_text(textwrap.dedent("""
        <scene version="3.0.0">
            <include filename="parts/material.xml"/>
            <sensor type="perspective">
                <float name="fov" value="40"/>
                <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
                <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
            </sensor>
            <shape type="obj"><string name="filename" value="rectangle.obj"/><ref id="white"/></shape>
            <emitter type="directional"><vector name="direction" value="0, 0, -1"/></emitter>
        </scene>
    """))
    first = scenes.load(top)
    assert {Path(f).name for f in first.files} == {"scene.xml", "material.xml", "rectangle.obj"}
    material.write_text(material.read_text().replace('value="0.5"', 'value="0.25"'))
    assert scene_digest(scenes.load(top)) != scene_digest(first)


def _suite(project: Path, out: Path, cache: Path, scene_dir: Path, resume: bool) -> dict:
    command = [sys.executable, "-m", "crossrender.cli", "suite", str(scene_dir), "--out", str(out), "--methods",
               "zbuffer", "--against", "embree,mitsuba", "--cache", str(cache)] + (["--resume"] if resume else [])
    environment = {**os.environ, "PYTHONPATH": str(project)}
    run = subprocess.run(command, cwd=project, env=environment, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    return json.loads((out / "suite.json").read_text())


@pytest.mark.slow
@needs_llvm
def test_after_a_source_edit_resume_renders_again_and_the_cache_misses(tmp_path):
    project = copy_project(tmp_path / "project")
    scene_dir = tmp_path / "scenes"
    scene_dir.mkdir()
    shutil.copy(ROOT / "scenes" / "library" / "abuffer-slivers.toml", scene_dir)
    out, cache = tmp_path / "out", tmp_path / "cache"
    first = _suite(project, out, cache, scene_dir, resume=False)
    assert first["counts"]["reference_renders"] == 2 and first["counts"]["reference_cache_hits"] == 0
    unchanged = _suite(project, out, cache, scene_dir, resume=True)
    assert unchanged["counts"]["resumed"] == 1
    # a reference's code changes: the scene is compared again and both references rendered again
    with open(project / "references" / "embree.py", "a") as source:
        source.write("\n# an edit of a reference\n")
    after_reference = _suite(project, out, cache, scene_dir, resume=True)
    assert after_reference["counts"]["resumed"] == 0
    assert after_reference["counts"]["reference_renders"] == 2 and after_reference["counts"]["reference_cache_hits"] == 0
    # the metrics change: compared again, the references still valid in the cache
    with open(project / "comparisons" / "metrics.py", "a") as source:
        source.write("\n# an edit of the metrics\n")
    after_metrics = _suite(project, out, cache, scene_dir, resume=True)
    assert after_metrics["counts"]["resumed"] == 0
    assert after_metrics["counts"]["reference_renders"] == 0 and after_metrics["counts"]["reference_cache_hits"] == 2
    assert np.isfinite(after_metrics["wall_seconds"])
