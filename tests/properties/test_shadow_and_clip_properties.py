"""Property-based tests of the hard classes: shadow maps against exact shadow rays where
occluders sit close to a light and receivers are coplanar, and triangles on the clipping
planes, seen alike by every method and both references.

CI runs a fixed, seeded set of examples (tests/conftest.py's "ci" profile); `pytest
--slow` runs many more random ones.
"""

from __future__ import annotations

import dataclasses

import pytest
from crossrender.comparisons import visibility
from crossrender.comparisons.shadows import classify_shadows
from crossrender.comparisons.tolerances import DEFAULTS
from crossrender.references import embree, mitsuba
from crossrender.scenes.sampling import subsample_offsets
from hypothesis import given

from crossrender import renderer, scenes

from .strategies import (
    clip_plane_scene,
    coplanar_receivers_scene,
    occluder_near_light_scene,
)
from .test_invariants import LLVM, _classify

UNEXPLAINED = DEFAULTS["shadow_unexplained_fraction"].value


def _shadow_comparison(text, method):
    scene = scenes.loads(text)
    shadowed = renderer.render(scene, method, terms=True)
    switches = dataclasses.replace(scene.effect_switches, shadows=False)
    unshadowed = renderer.render(dataclasses.replace(scene, effect_switches=switches), method, terms=True)
    return classify_shadows(scene, shadowed, shadowed.terms, unshadowed.terms)


@pytest.mark.parametrize("method", ["zbuffer", "scanline"])
@given(occluder_near_light_scene())
def test_shadow_maps_agree_with_exact_rays_with_occluders_near_a_light(method, text):
    found = _shadow_comparison(text, method)
    assert found["lit_pairs"] > 0, "the receiver is lit: something is judged"
    assert found["unexplained_fraction"] <= UNEXPLAINED, found


@pytest.mark.parametrize("method", ["zbuffer", "scanline"])
@given(coplanar_receivers_scene())
def test_shadow_maps_agree_with_exact_rays_on_coplanar_receivers(method, text):
    found = _shadow_comparison(text, method)
    assert found["lit_pairs"] > 0, "the receivers are lit: something is judged"
    assert found["unexplained_fraction"] <= UNEXPLAINED, found


@given(clip_plane_scene())
def test_triangles_on_the_clipping_planes_are_seen_alike(text):
    scene = scenes.loads(text)
    reference = embree.render(scene)
    assert (reference.ids >= 0).any()
    for method in ("zbuffer", "scanline"):
        result = _classify(scene, method, renderer.render(scene, method), reference)
        assert result.agreement_up_to_ties == 1.0, (method, result.counts)
    # the A-buffer at every subsample, against Embree's rays through the same positions
    frame = renderer.render(scene, "abuffer", subsample_ids=True)
    samples = int(frame.counters["samples"])
    at = embree.render(scene, samples=samples)
    result = visibility.classify(scene, frame.source["subsample_ids"], at.source["subsample_ids"],
                                 sample_offsets=subsample_offsets(samples))
    assert result.agreement_up_to_ties == 1.0, ("abuffer", result.counts)
    if LLVM:
        other = mitsuba.render(scene, mode="center", effects={"ambient"})
        result = _classify(scene, "mitsuba", other, reference)
        assert result.agreement_up_to_ties == 1.0, ("mitsuba", result.counts)
