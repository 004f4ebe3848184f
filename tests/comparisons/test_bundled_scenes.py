"""Issue 8's bar on every bundled scene, and issue 40's: every method agrees with Embree
and Mitsuba up to ties, every primary pairing judges something, and every A-buffer
configuration, at its own sample count, has a judged deterministic radiance metric."""

from __future__ import annotations

from pathlib import Path

import pytest
from crossrender.comparisons.harness import compare

from crossrender import scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm

RADIANCE_VERDICTS = ("radiance_rel_p999", "radiance_excess_p999", "shadow_outlier_fraction", "shadow_unexplained_fraction",
                     "shadow_agreeing_rel_p999")


@pytest.mark.slow
@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: Path(p).stem)
def test_every_bundled_scene_passes_and_every_method_is_judged(path):
    scene = scenes.load(path)
    result = compare(scene)
    failures = [(p.method, p.reference, m.name, m.value, m.tolerance) for p in result.pairings for m in p.failures()]
    assert result.verdict == "pass", (failures, result.unjudged)
    assert not [p for p in result.pairings if p.primary and p.verdict != "pass"]
    for pairing in result.pairings:
        if pairing.visibility is not None:
            assert pairing.visibility["up_to_ties"] == 1.0, (pairing.method, pairing.reference)
    abuffer = [p for p in result.pairings if p.method.startswith("abuffer") and p.reference == "mitsuba"
               and p.reference_mode in ("subsample", "center") and p.primary]
    assert abuffer, "the A-buffer has a deterministic pairing with Mitsuba"
    samples = next(r for r in result.runs if r.name.startswith("abuffer")).counters["samples"]
    assert all(p.reference_mode == ("subsample" if samples > 1 else "center") for p in abuffer)
    for pairing in abuffer:
        judged = [m for m in pairing.metrics if m.name in RADIANCE_VERDICTS and m.passed is not None]
        assert judged and all(m.passed for m in judged), (pairing.method, [m.name for m in pairing.metrics])
    for pairing in result.pairings:
        if pairing.reference == "mitsuba" and pairing.primary and pairing.radiance:
            assert any(m.passed for m in pairing.metrics if m.name in RADIANCE_VERDICTS), pairing.method
