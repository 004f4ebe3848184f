"""Against a peer's own test: Mitsuba's `test_directional_direct` (../shared/data), imported
from its XML and rendered in area mode, passes Mitsuba's test criterion against the
reference and variance images Mitsuba ships."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from crossrender.references.mitsuba import render

from crossrender import scenes
from tests.llvm import needs_llvm

SCENE_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mitsuba-data" / "tests" / "scenes" / \
    "floating_sphere"

pytestmark = needs_llvm


def read_exr(path: Path) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:
        return np.asarray(exr.channels()["RGB"].pixels, dtype=np.float64)


def mitsuba_criterion(mean, ref, var, spp):
    """Mitsuba's render-test criterion (comparisons.metrics.z_test, after Mitsuba's own test suite)."""
    from crossrender.comparisons.metrics import z_test

    test = z_test(mean, ref, var, spp)
    return test["passed"], test["fraction_passing"]


@pytest.fixture(scope="module")
def floating_sphere():
    xml = SCENE_DIR / "test_directional_direct.xml"
    if not xml.exists():
        pytest.skip(f"shared test data not present: {xml} (the mitsuba-data copy under ../shared/data)")
    return scenes.load(xml), read_exr(SCENE_DIR / "refs" / "test_directional_ref_rgb.exr"), \
        read_exr(SCENE_DIR / "refs" / "test_directional_ref_rgb_var.exr")


@pytest.mark.parametrize("integrator", ["direct", "estimator"])
def test_the_imported_test_scene_passes_mitsubas_own_criterion(floating_sphere, integrator):
    scene, ref, var = floating_sphere
    spp = 256
    frame = render(scene, mode="area", spp=spp, integrator=integrator)
    assert frame.source["settings"]["spp"] == spp
    passed, fraction = mitsuba_criterion(frame.radiance.astype(np.float64), ref, var, spp)
    assert passed, f"{fraction:.4%} of pixels pass"
    # the criterion has teeth: a 2% brighter image fails it
    assert not mitsuba_criterion(frame.radiance * 1.02, ref, var, spp)[0]
