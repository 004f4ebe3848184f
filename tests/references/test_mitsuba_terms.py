"""Per-term images from Mitsuba's estimator: each is Mitsuba's own lobe, they sum to the
total, and they match the renderer's terms term by term."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.references.mitsuba import render
from crossrender.scenes.frame import term_names

from crossrender import renderer, scenes
from tests.llvm import LLVM

VARIANTS = ["scalar_rgb"] + (["llvm_ad_rgb"] if LLVM else [])


def small(name, width=40, height=30, shadows=True):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))
    if not shadows:
        scene = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=False))
    return scene


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", ["warn-studio", "abuffer-panes", "cornell-box"])
def test_the_terms_sum_to_the_total(variant, name):
    scene = small(name, 20, 15) if variant == "scalar_rgb" else small(name)
    frame = render(scene, terms=True, variant=variant)
    assert list(frame.terms) == term_names(len(scene.lights))
    total = sum(image.astype(np.float64) for image in frame.terms.values())
    reflected = frame.ids >= 0
    if "transparency" in frame.effects["simulated"]:
        # the background seen through panes is in the total and in no term
        reflected &= frame.alpha >= 1.0
    scale = np.abs(frame.radiance).max()
    assert np.abs(total - frame.radiance)[reflected].max() <= 1e-5 * scale
    assert any(np.any(image[reflected] > 0) for name, image in frame.terms.items() if name.endswith(".specular")) \
        == any(np.any(m.ks > 0) for m in scene.materials.values())


@pytest.mark.parametrize("name", ["warn-studio", "coloured-lights", "phong-exponents-blinn", "spheres-ka-kd"])
def test_each_term_matches_the_renderers_term(name):
    scene = small(name, 64, 48, shadows=False)
    ours = renderer.render(scene, "zbuffer", terms=True)
    ref = render(scene, effects=set(ours.effects["simulated"]), terms=True)
    agree = (ours.ids == ref.ids) & (ours.ids >= 0)
    assert agree.mean() > 0.2
    floor = 1e-3 * max(np.abs(image).max() for image in ref.terms.values())
    # scalar_rgb, where no libLLVM >= 16 is installed, finds shading normals up to 1.2e-5
    # away from ours (llvm_ad_rgb: 2.1e-6); at grazing incidence that alone is 0.4% of a
    # diffuse term, and spheres-ka-kd's 99.9th percentile was 1.3e-3 (2.1e-4 with llvm)
    bound = 3e-4 if LLVM else 2e-3
    for term, image in ref.terms.items():
        a, b = ours.terms[term][agree].astype(np.float64), image[agree].astype(np.float64)
        rel = np.abs(a - b) / np.maximum(np.abs(b), floor)
        assert np.quantile(rel, 0.999) <= bound, term


def test_terms_need_the_pixel_centre_mode():
    with pytest.raises(ValueError, match="mode='center'"):
        render(small("spheres-kd"), mode="area", spp=4, terms=True)
