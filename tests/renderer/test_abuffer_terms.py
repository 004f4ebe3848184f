"""The A-buffer's per-term images: composited like its radiance, so they add up to it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crossrender import renderer, scenes


def small(name, width=64, height=48, **render):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))
    return dataclasses.replace(scene, render=dataclasses.replace(scene.render, background=np.zeros(3), **render))


def test_one_sample_terms_are_the_depth_buffers_to_the_bit():
    scene = small("warn-studio")
    ours = renderer.render(scene, "abuffer", samples=1, terms=True)
    depth_buffer = renderer.render(scene, "zbuffer", terms=True)
    same = ours.ids == depth_buffer.ids
    assert same.mean() > 0.99
    assert list(ours.terms) == list(depth_buffer.terms)
    for name, image in ours.terms.items():
        assert np.array_equal(image[same], depth_buffer.terms[name][same]), name


@pytest.mark.parametrize("name,rate", [("coloured-lights", "fragment"), ("abuffer-panes", "fragment"),
                                       ("abuffer-panes", "sample")])
def test_antialiased_terms_add_up_to_the_radiance_over_a_black_background(name, rate):
    scene = small(name, shading_rate=rate)
    frame = renderer.render(scene, "abuffer", samples=16, terms=True)
    total = sum(image.astype(np.float64) for image in frame.terms.values())
    scale = float(np.abs(frame.radiance).max())
    assert np.abs(total - frame.radiance).max() <= 1e-5 * scale
    assert frame.terms["ambient"].max() > 0 or scene.ambient.max() == 0
