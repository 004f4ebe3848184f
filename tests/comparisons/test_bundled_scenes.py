"""Issue 8's bar on every bundled scene: zbuffer and scanline agree with Embree and Mitsuba
up to ties on every pixel, and with Mitsuba's pixel-centre radiance within tolerance."""

from __future__ import annotations

from pathlib import Path

import pytest

import scenes
from comparisons.harness import compare
from references.mitsuba import select_variant

pytestmark = pytest.mark.skipif(select_variant().variant != "llvm_ad_rgb", reason="needs Mitsuba's llvm variant")


@pytest.mark.slow
@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: Path(p).stem)
def test_every_bundled_scene_passes_against_both_references(path):
    scene = scenes.load(path)
    result = compare(scene, methods=("zbuffer", "scanline"))
    failures = [(p.method, p.reference, m.name, m.value, m.tolerance) for p in result.pairings for m in p.failures()]
    assert result.verdict == "pass", failures
    for pairing in result.pairings:
        assert pairing.visibility["up_to_ties"] == 1.0
        if pairing.reference == "mitsuba" and "without shadows" not in pairing.method and pairing.radiance:
            judged = [m for m in pairing.metrics if m.name in ("radiance_rel_p999", "shadow_outlier_fraction")]
            assert any(m.passed for m in judged), "a radiance metric was judged"
