"""The scan-line method agrees with the depth buffer, pixel for pixel, and shows its coherence."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer import geometry
from crossrender.renderer.camera import view_of
from crossrender.renderer.raster import coverage_count
from crossrender.renderer.scanline import TIE_TOLERANCE
from crossrender.renderer.stages import triangle_soup
from crossrender.scenes.model import (
    Camera,
    EffectSwitches,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crossrender import renderer, scenes


def compare(scene, **settings):
    """(zbuffer frame, scanline frame, mismatched pixels that are not ties)."""
    z = renderer.render(scene, "zbuffer", **settings)
    s = renderer.render(scene, "scanline", **settings)
    differ = z.ids != s.ids
    both = differ & (z.ids >= 0) & (s.ids >= 0)
    tie = np.zeros_like(differ)
    tie[both] = np.abs(z.depth[both] - s.depth[both]) <= TIE_TOLERANCE * z.depth[both]
    return z, s, differ & ~tie, differ & tie


@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_bundled_scenes_agree_with_the_depth_buffer(path):
    scene = scenes.load(path)
    z, s, wrong, ties = compare(scene)
    assert wrong.sum() == 0
    assert ties.sum() == 0  # no coplanar surfaces in the library
    same = z.ids == s.ids
    np.testing.assert_allclose(s.depth[same & (s.ids >= 0)], z.depth[same & (z.ids >= 0)], rtol=1e-9)
    np.testing.assert_array_equal(s.radiance[same], z.radiance[same])
    assert s.source["method"] == "scanline"
    for counter in ("spans", "pixels_without_depth", "depth_calculations", "span_splits"):
        assert counter in s.counters


def surface_sets(scene):
    """Per pixel, the set of raster triangles covering it (by the shared predicate)."""
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, *_ = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    masks = [coverage_count(screen[r : r + 1], view.width, view.height) > 0 for r in range(len(screen))]
    return np.stack(masks)  # (R, H, W)


def test_fig_13_10_needs_depth_only_in_the_overlap():
    scene = scenes.load(scenes.library_dir() / "scanline-fig-13-10.toml")
    frame = renderer.render(scene, "scanline")
    masks = surface_sets(scene)
    count = masks.sum(axis=0)
    s1 = masks[:2].any(axis=0)  # S1 is mesh 0: raster triangles 0 and 1
    s2 = masks[2:].any(axis=0)
    assert (s1 & s2).any() and (s1 & ~s2).any() and (s2 & ~s1).any()
    # scan line 1 (the top rows that cross both polygons) has no overlap at all
    rows_with_both = np.flatnonzero(s1.any(axis=1) & s2.any(axis=1))
    assert not (s1 & s2)[rows_with_both[0]].any()
    # the geometry implies a run of pixels per set of covering surfaces (their planes are
    # parallel: no splits). A run of k > 1 surfaces costs at least two depth calculations
    # (the winner and a surface turning on), at most 2 k + 1 (the k surfaces turned on
    # each compared with the winner, then all k compared again); one surface costs none
    fewest = most = 0
    expected_spans = 0
    for j in range(count.shape[0]):
        key = [tuple(np.flatnonzero(masks[:, j, i])) for i in range(count.shape[1])]
        previous = ()
        for surfaces in key:
            if surfaces and surfaces != previous:
                expected_spans += 1
                if len(surfaces) > 1:
                    fewest += 2
                    most += 2 * len(surfaces) + 1
            previous = surfaces
    assert fewest > 0 and fewest <= frame.counters["depth_calculations"] <= most
    assert frame.counters["pixels_without_depth"] == int((count == 1).sum())
    assert frame.counters["spans"] == expected_spans
    assert frame.counters["span_splits"] == 0
    # and S1, nearer, wins the whole overlap
    assert ((frame.ids[s1 & s2] >> 32) == 0).all()


def test_interpenetrating_polygons_split_spans_and_still_agree():
    scene = scenes.load(scenes.library_dir() / "scanline-interpenetrating.toml")
    z, s, wrong, ties = compare(scene)
    assert s.counters["span_splits"] > 0
    assert wrong.sum() == 0 and ties.sum() == 0
    owners = set(np.unique(s.ids[s.ids >= 0] >> 32))
    assert owners == {0, 1}


def test_cyclic_overlap_is_resolved_per_pixel():
    scene = scenes.load(scenes.library_dir() / "scanline-cyclic-overlap.toml")
    z, s, wrong, _ = compare(scene)
    assert wrong.sum() == 0
    assert np.array_equal(z.ids, s.ids)


def test_method_is_selected_by_the_scene_render_settings():
    text = (scenes.library_dir() / "scanline-fig-13-10.toml").read_text()
    text = text.replace("[ambient]", '[render]\nmethod = "scanline"\n\n[ambient]')
    frame = renderer.render(scenes.loads(text))
    assert frame.source["method"] == "scanline" and "spans" in frame.counters


def random_scene(data) -> Scene:
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="seed"))
    n = data.draw(st.integers(1, 10), label="triangles")
    tris = rng.uniform(-2.0, 2.0, (n, 3, 3))
    if data.draw(st.booleans(), label="coplanar copy"):
        tris = np.concatenate([tris, tris[:1]])  # an exact duplicate: z-fighting
    if data.draw(st.booleans(), label="interpenetrating pair"):
        a = rng.uniform(-2, 2, (3, 3))
        b = a.copy()
        b[:, 2] = -b[:, 2] + rng.uniform(-0.3, 0.3)  # mirrored in depth: crosses a
        tris = np.concatenate([tris, a[None], b[None]])
    meshes = [
        Mesh(name=f"t{k}", material="m", material_index=0, closed=False, vertices=t,
             triangles=np.array([[0, 1, 2]]), triangle_polygon=np.array([0]), normals=None, source="inline")
        for k, t in enumerate(tris)
    ]
    ortho = data.draw(st.booleans(), label="orthographic")
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    eye = direction * rng.uniform(4.0, 9.0)
    camera = Camera(
        eye=eye, target=rng.uniform(-0.5, 0.5, 3), up=np.array([0.0, 1.0, 0.0]) if abs(direction[1]) < 0.9 else np.array([1.0, 0.0, 0.0]),
        projection="orthographic" if ortho else "perspective", fov_y=float(rng.uniform(20, 90)),
        ortho_height=float(rng.uniform(3, 8)), width=int(rng.integers(8, 48)), height=int(rng.integers(8, 48)),
        near=0.5, far=30.0,
    )
    grey = np.full(3, 0.5)
    return Scene(
        name="random", description="", camera=camera, render=RenderSettings(), effect_switches=EffectSwitches(),
        ambient=np.full(3, 0.3), shadows=ShadowSettings(),
        materials={"m": Material(name="m", ka=grey, kd=grey, ks=grey)}, meshes=meshes,
        lights=[Light(type="point", intensity=np.full(3, 5.0), position=np.array([1.0, 5.0, 3.0]))],
        tolerances={},
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_random_scenes_agree_up_to_ties(data):
    scene = random_scene(data)
    z, s, wrong, ties = compare(scene)
    assert wrong.sum() == 0, f"{int(wrong.sum())} pixels differ by more than the tie tolerance"
    same = z.ids == s.ids
    np.testing.assert_array_equal(s.radiance[same], z.radiance[same])
    np.testing.assert_array_equal(s.depth[same], z.depth[same])
    if len(scene.meshes) == len({m.vertices.tobytes() for m in scene.meshes}):
        assert ties.sum() == 0, "ties need coplanar surfaces"


def test_the_active_surface_list_buckets_every_covering_surface_by_its_first_line_in_drawing_order():
    from crossrender.renderer.scanline import surface_buckets

    rng = np.random.default_rng(5)
    height = 30
    j_lo = rng.integers(0, height, 200)
    bounds = np.stack([rng.integers(0, 5, 200), rng.integers(0, 9, 200) - 2, j_lo,
                       j_lo + rng.integers(-2, 6, 200)], axis=1)
    bounds[7] = (0, -1, 0, -1)  # degenerate, or no pixel centre
    bounds[-1, 2:] = (height - 1, height - 1)  # the last line's bucket
    start, bucketed = surface_buckets(np.ascontiguousarray(bounds), height)
    covering = (bounds[:, 0] <= bounds[:, 1]) & (bounds[:, 2] <= bounds[:, 3])
    assert len(bucketed) == start[-1] == covering.sum() and not covering[7]
    for j in range(height):
        expected = [s for s in range(len(bounds)) if covering[s] and bounds[s, 2] == j]
        assert list(bucketed[start[j]:start[j + 1]]) == expected
