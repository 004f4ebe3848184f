"""Verdicts that do not depend on the machine: Mitsuba's scalar_rgb and llvm_ad_rgb give
the same verdict on every bundled and hard scene, pairing by pairing (every other scene by
default, all of them with `--slow`).

Each variant runs the whole suite in processes of its own (CROSSRENDER_MITSUBA_VARIANT
forces the scalar one). By default at most REDUCED_PIXELS pixels a scene (the camera
scaled, its aspect kept) and a 4-spp area mode, since the scalar variant asks Mitsuba
one ray at a time; `--slow` at full resolution, as `crossrender suite` runs them. What
is checked is that the verdicts agree, not that they pass: scaled down, a few hard
scenes whose tolerances are set for their own resolution fail in both variants alike.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from crossrender import scenes
from tests.llvm import needs_llvm

ROOT = Path(__file__).resolve().parents[2]
SCENES = list(scenes.bundled_scenes()) + sorted((scenes.library_dir() / "hard").glob("*.toml"))
REDUCED_PIXELS = 1024

pytestmark = needs_llvm


def scene_copies(folder: Path, max_pixels: int, chosen: list[Path]) -> list[Path]:
    """The scenes written into `folder`, each camera scaled to at most `max_pixels` (0:
    as they are); mesh files stay where they were, by absolute path."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for path in chosen:
        text = path.read_text(encoding="utf-8")
        scene = scenes.load(path)
        camera = scene.camera
        if max_pixels and camera.width * camera.height > max_pixels:
            scale = math.sqrt(max_pixels / (camera.width * camera.height))
            width, height = max(1, int(camera.width * scale)), max(1, int(camera.height * scale))
            text = re.sub(r"(?m)^width\s*=.*$", f"width = {width}", text, count=1)
            text = re.sub(r"(?m)^height\s*=.*$", f"height = {height}", text, count=1)
        text = re.sub(r'(?m)^file\s*=\s*"([^"]+)"', lambda m: f'file = "{(path.parent / m.group(1)).resolve()}"', text)
        target = folder / f"{'hard-' if path.parent.name == 'hard' else ''}{path.stem}.toml"
        target.write_text(text, encoding="utf-8")
        written.append(target)
    return written


def run_suite(folder: Path, out: Path, variant: str, spp: int | None) -> dict:
    environment = {k: v for k, v in os.environ.items() if k != "CROSSRENDER_MITSUBA_VARIANT"}
    if variant == "scalar_rgb":
        environment["CROSSRENDER_MITSUBA_VARIANT"] = "scalar_rgb"
    suite_file = folder.parent / f"suite-{variant}.toml"
    suite_file.write_text(f'name = "parity"\nscenes = ["{folder.name}/*.toml"]\n'
                          + (f"mitsuba_spp = {spp}\n" if spp else ""))
    run = subprocess.run([sys.executable, "-m", "crossrender.cli", "suite", str(suite_file), "--out", str(out),
                          "--jobs", "2", "--timeout", "7200"], cwd=ROOT, env=environment, capture_output=True,
                         text=True, timeout=4 * 3600)
    assert run.returncode in (0, 1), run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads((out / "suite.json").read_text())


def verdicts(suite: dict) -> dict:
    out = {}
    for result in suite["results"]:
        variant = result["provenance"].get("mitsuba_variant")
        out[result["scene"]["name"]] = {"verdict": result["verdict"], "variant": variant, "pairings": {
            (p["method"], p["reference"], p["reference_mode"]): p["verdict"] for p in result["pairings"]}}
    return out


def check_verdicts(llvm: dict, scalar: dict) -> list[str]:
    problems = []
    for name, ours in llvm.items():
        other = scalar[name]
        assert ours["variant"] == "llvm_ad_rgb" and other["variant"] == "scalar_rgb", name
        if ours["verdict"] != other["verdict"]:
            problems.append(f"{name}: {ours['verdict']} in llvm_ad_rgb, {other['verdict']} in scalar_rgb")
        for key, verdict in ours["pairings"].items():
            if other["pairings"].get(key) != verdict:
                problems.append(f"{name}: {' '.join(key)}: {verdict} in llvm_ad_rgb, {other['pairings'].get(key)} "
                                "in scalar_rgb")
    return problems


def _parity(tmp_path: Path, max_pixels: int, spp: int | None, chosen: list[Path]) -> None:
    scene_copies(tmp_path / "scenes", max_pixels, chosen)
    llvm = verdicts(run_suite(tmp_path / "scenes", tmp_path / "llvm", "llvm_ad_rgb", spp))
    scalar = verdicts(run_suite(tmp_path / "scenes", tmp_path / "scalar", "scalar_rgb", spp))
    assert len(llvm) == len(chosen)
    assert check_verdicts(llvm, scalar) == []


@pytest.mark.slow
def test_both_variants_give_the_same_verdicts_at_a_reduced_resolution(tmp_path):
    # every other scene, bundled and hard alike, to keep the default run short; --slow
    # runs the rest at this resolution and all of them at full resolution
    _parity(tmp_path, REDUCED_PIXELS, 4, SCENES[::2])


@pytest.mark.slow_only
def test_both_variants_give_the_same_verdicts_on_the_other_scenes_at_a_reduced_resolution(tmp_path):
    _parity(tmp_path, REDUCED_PIXELS, 4, SCENES[1::2])


@pytest.mark.slow_only
def test_both_variants_give_the_same_verdicts_at_full_resolution(tmp_path):
    _parity(tmp_path, 0, None, SCENES)


def test_the_verdict_check_names_a_pairing_that_differs():
    llvm = {"s": {"verdict": "pass", "variant": "llvm_ad_rgb", "pairings": {("zbuffer", "mitsuba", "center"): "pass"}}}
    scalar = {"s": {"verdict": "fail", "variant": "scalar_rgb", "pairings": {("zbuffer", "mitsuba", "center"): "fail"}}}
    assert check_verdicts(llvm, scalar) == ["s: pass in llvm_ad_rgb, fail in scalar_rgb",
                                            "s: zbuffer mitsuba center: pass in llvm_ad_rgb, fail in scalar_rgb"]
