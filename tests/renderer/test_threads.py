"""The depth buffer's bands and the shading pass on several threads: the same frames as on one, to the bit."""

from __future__ import annotations

import os

import numpy as np
import pytest

from crossrender import renderer, scenes

FIELDS = ("ids", "depth", "radiance", "normal", "alpha")
two_threads = pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: no second thread to shade on")


@two_threads
@pytest.mark.parametrize("name, method, settings", [
    ("cornell-box", "zbuffer", {}),  # shadow maps: their lookups counted per thread
    ("backface-polyhedron", "zbuffer", {"depth": "float32"}),
    ("warn-studio", "zbuffer", {"shading": "gouraud"}),
    ("spheres-ka-kd", "scanline", {"specular": "phong"}),
    ("shadows-tinted-pane", "zbuffer", {"shading": "flat"}),  # a transparent pane tints the shadow
])
def test_threads_shade_the_same_frame_as_one(name, method, settings):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    one = renderer.render(scene, method, terms=True, **settings)
    two = renderer.render(scene, method, terms=True, threads=2, **settings)
    for field in FIELDS:
        assert np.array_equal(getattr(one, field), getattr(two, field)), field
    assert one.terms.keys() == two.terms.keys()
    for term in one.terms:
        assert np.array_equal(one.terms[term], two.terms[term]), term
    assert two.counters.pop("threads") == 2 and one.counters.pop("threads") == 1
    # the depth buffer's fragments, writes and chunk-bound decisions and the shadow
    # lookups too, summed over the threads
    assert one.counters == two.counters
    # without terms: the light-by-light path on vectors
    plain_one = renderer.render(scene, method, **settings)
    plain_two = renderer.render(scene, method, threads=2, **settings)
    assert np.array_equal(plain_one.radiance, plain_two.radiance)


@pytest.mark.parametrize("threads", [0, -1, (os.cpu_count() or 1) + 1, 1.5, True, "2"])
def test_a_thread_count_that_is_not_one_to_the_cores_is_refused(threads):
    scene = scenes.load(scenes.library_dir() / "cornell-box.toml")
    with pytest.raises(ValueError, match="threads"):
        renderer.render(scene, threads=threads)


def test_the_abuffer_shades_on_one_thread_whatever_it_is_asked():
    scene = scenes.load(scenes.library_dir() / "abuffer-panes.toml")
    frame = renderer.render(scene, "abuffer", threads=os.cpu_count())
    assert "threads" not in frame.counters
