"""Mitsuba's two variants give the same pixel-centre references, on every bundled and hard scene.

Each variant renders in a subprocess of its own (variant_parity_worker.py): a Python
plugin binds to the variant active when it is registered, and the variant is chosen
once per process. Both trace the same camera rays (references/mitsuba/camera.py,
rounded to float32 once), through the same float32 geometry; what differs is the order
of Mitsuba's own float32 operations (Embree's single-ray and packet kernels, Dr.Jit's
fused multiply-adds, and for opaque scenes the wide estimator's float32 sums against
the numpy estimator's float64 ones). So ids, eye depths and alpha agree exactly, and
radiance agrees to a few float32 ulps times the pixel's conditioning: the bound below,
PARITY_REL_P999, is 1e-5 (a tenth of the verdicts' radiance_rel_p999), scaled by ns / 64
for a specular exponent ns from 64 to 512, since spec = cos^ns multiplies the relative
error of the cosine by ns (capped there: the hard scene's ns of thousands lights few
pixels, and a looser bound would let a straying variant through on it). Pixels beyond
the bound whose shadow ray, for some light, is a tie of the shadow-ray rule
(shadow_ties.py) are left out, up to MAX_TIED_FRACTION of a scene's pixels. CI runs it
at 4096 pixels a scene; `--slow` at full resolution.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossrender import scenes
from tests.llvm import needs_llvm

ROOT = Path(__file__).resolve().parents[2]
SCENES = list(scenes.bundled_scenes()) + sorted((scenes.library_dir() / "hard").glob("*.toml"))
REDUCED_PIXELS = 4096
PARITY_REL_P999 = 1e-5
PARITY_REL_MAX = 1e-4
# a shadow ray on a tie of the rule may go either way in either variant (shadow_ties.py)
MAX_TIED_FRACTION = 1e-2


def shadow_tie_pixels(scene, ids, depth, candidates) -> np.ndarray:
    """Which of the `candidates` pixels (a mask) are shadow ties for some light, on the
    camera the worker rendered (the scene's, reduced to the images' size)."""
    from crossrender.comparisons.shadows import geometric_normals
    from crossrender.references import embree
    from crossrender.scenes.camera_rays import surface_points

    from .shadow_ties import shadow_ties

    camera = dataclasses.replace(scene.camera, height=ids.shape[0], width=ids.shape[1])
    scene = dataclasses.replace(scene, camera=camera)
    rows = candidates & (ids >= 0)
    tied = np.zeros(ids.shape, dtype=bool)
    if "shadows" not in scene.effects().enabled or not rows.any():
        return tied
    points = surface_points(camera, depth)[rows]
    normals = geometric_normals(scene, ids)[rows]
    tracer = embree.EmbreeScene(scene, camera.eye)
    found = np.zeros(len(points), dtype=bool)
    for light in scene.lights:
        if light.casts_shadows:
            found |= shadow_ties(scene, light, tracer, points, normals)
    tied[rows] = found
    return tied


def render_in_subprocess(out: Path, variant: str, max_pixels: int) -> None:
    environment = dict(os.environ)
    if variant == "scalar_rgb":
        environment["CROSSRENDER_MITSUBA_VARIANT"] = "scalar_rgb"
    else:
        environment.pop("CROSSRENDER_MITSUBA_VARIANT", None)
    run = subprocess.run([sys.executable, "-m", "tests.references.variant_parity_worker", str(out), str(max_pixels),
                          *map(str, SCENES)], cwd=ROOT, env=environment, capture_output=True, text=True,
                         timeout=1800)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.split()[-1] == variant, run.stdout


def shininess_scale(scene) -> float:
    exponents = [m.shininess for m in scene.materials.values() if np.any(np.asarray(m.ks) > 0)]
    return min(max(1.0, max(exponents, default=1.0) / 64.0), 8.0)


def check_parity(llvm_dir: Path, scalar_dir: Path) -> list[str]:
    problems = []
    for path in SCENES:
        a, b = np.load(llvm_dir / f"{path.stem}.npz"), np.load(scalar_dir / f"{path.stem}.npz")
        assert str(a["variant"]) == "llvm_ad_rgb" and str(b["variant"]) == "scalar_rgb"
        if not np.array_equal(a["ids"], b["ids"]):
            problems.append(f"{path.stem}: ids differ on {(a['ids'] != b['ids']).sum()} pixels")
            continue
        np.testing.assert_array_equal(a["alpha"], b["alpha"], err_msg=path.stem)
        hit = a["ids"] >= 0
        depth = np.abs(a["depth"][hit] - b["depth"][hit]) / np.abs(a["depth"][hit])
        if depth.size and depth.max() > 1e-6:
            problems.append(f"{path.stem}: eye depths differ by {depth.max():.2e} relative")
        ra, rb = a["radiance"].astype(np.float64), b["radiance"].astype(np.float64)
        eps = 1e-3 * max(np.percentile(np.abs(ra), 99), 1e-30)  # DESIGN.md's floor
        relative = (np.abs(ra - rb) / np.maximum(np.abs(ra), eps)).max(axis=2)
        scene = scenes.load(path)
        scale = shininess_scale(scene)
        beyond = relative > PARITY_REL_MAX * scale
        if beyond.any() and beyond.sum() <= MAX_TIED_FRACTION * relative.size:
            tied = shadow_tie_pixels(scene, a["ids"], a["depth"], beyond)
            relative = relative[~tied]
        p999, worst = np.percentile(relative, 99.9), relative.max()
        if p999 > PARITY_REL_P999 * scale or worst > PARITY_REL_MAX * scale:
            problems.append(f"{path.stem}: radiance differs by p99.9 {p999:.2e}, max {worst:.2e} relative "
                            f"(bound {PARITY_REL_P999 * scale:.1e}, {PARITY_REL_MAX * scale:.1e})")
    return problems




@needs_llvm
def test_both_variants_give_the_same_pixel_centre_references_at_a_reduced_resolution(tmp_path):
    render_in_subprocess(tmp_path / "llvm", "llvm_ad_rgb", REDUCED_PIXELS)
    render_in_subprocess(tmp_path / "scalar", "scalar_rgb", REDUCED_PIXELS)
    assert check_parity(tmp_path / "llvm", tmp_path / "scalar") == []


@needs_llvm
@pytest.mark.slow_only
def test_both_variants_give_the_same_pixel_centre_references_at_full_resolution(tmp_path):
    render_in_subprocess(tmp_path / "llvm", "llvm_ad_rgb", 0)
    render_in_subprocess(tmp_path / "scalar", "scalar_rgb", 0)
    assert check_parity(tmp_path / "llvm", tmp_path / "scalar") == []


def test_the_parity_check_catches_a_variant_that_strays(tmp_path):
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        (tmp_path / variant).mkdir()
    rng = np.random.default_rng(1)
    for path in SCENES:
        radiance = rng.random((8, 8, 3)).astype(np.float32)
        ids = np.zeros((8, 8), dtype=np.int64)
        for variant, image in (("llvm_ad_rgb", radiance), ("scalar_rgb", radiance * np.float32(1 + 3e-4))):
            np.savez(tmp_path / variant / f"{path.stem}.npz", radiance=image, ids=ids, depth=np.ones((8, 8)),
                     alpha=np.ones((8, 8), np.float32), variant=np.array(variant))
    problems = check_parity(tmp_path / "llvm_ad_rgb", tmp_path / "scalar_rgb")
    assert len(problems) == len(SCENES) and "radiance differs" in problems[0]
