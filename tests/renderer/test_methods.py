"""renderer.METHODS, the one table of the methods: every method renders with every
kernel it lists, leaves out what the table says it cannot simulate, and the settings it
does not have are refused."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer.pipeline import VISIBILITY
from crossrender.scenes.errors import BadInput

from crossrender import renderer, scenes

PANES = scenes.library_dir() / "abuffer-panes.toml"  # transparency and edges: what methods differ in


def test_the_table_names_each_method_once_with_its_visibility_kernels():
    assert list(renderer.METHODS) == ["zbuffer", "scanline", "abuffer"]
    for name, method in renderer.METHODS.items():
        assert method.name == name
        assert set(method.kernels) == set(renderer.KERNELS)
        if not method.subsamples:  # its visibility stage is a row of pipeline.VISIBILITY per kernel
            assert {k for m, k in VISIBILITY if m == name} == set(method.kernels)


@pytest.mark.parametrize("kernel", renderer.KERNELS)
@pytest.mark.parametrize("name", list(renderer.METHODS))
def test_every_method_renders_with_every_kernel_and_leaves_out_what_the_table_says(name, kernel):
    scene = scenes.load(PANES)
    frame = renderer.render(scene, name, kernel=kernel)
    assert frame.source["method"] == name and frame.source["settings"]["kernel"] == kernel
    method = renderer.METHODS[name]
    for effect, why in method.not_simulated.items():
        assert effect not in frame.effects["simulated"]
        assert frame.effects["skipped"][effect] == why
    assert ("transparency" in frame.effects["simulated"]) == ("transparency" not in method.not_simulated)


def test_the_settings_a_method_does_not_have_are_refused():
    scene = scenes.load(PANES)
    with pytest.raises(BadInput, match="kernel = 'quick'"):
        renderer.render(scene, "zbuffer", kernel="quick")
    with pytest.raises(BadInput, match="subsample_ids: the zbuffer method has no subsamples"):
        renderer.render(scene, "zbuffer", subsample_ids=True)
    frame = renderer.render(scene, "abuffer", subsample_ids=True, samples=4)
    assert frame.source["subsample_ids"].shape == (*frame.ids.shape, 4)


def test_a_method_without_threads_renders_on_one():
    scene = scenes.load(PANES)
    if (__import__("os").cpu_count() or 1) < 2:
        pytest.skip("two threads need two cores")
    one, two = renderer.render(scene, "abuffer"), renderer.render(scene, "abuffer", threads=2)
    assert two.counters.get("threads", 1) == one.counters.get("threads", 1)
    np.testing.assert_array_equal(one.radiance, two.radiance)
