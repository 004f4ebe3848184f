"""The working arrays each thread keeps from frame to frame, and the soup built into them."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from crossrender.renderer.camera import to_view, view_of
from crossrender.renderer.runtime import scratch
from crossrender.renderer.stages import triangle_soup

from crossrender import scenes


@pytest.fixture(autouse=True)
def empty_pool():
    scratch.release()
    yield
    scratch.release()


def test_a_name_gets_its_kept_memory_back_and_grows_for_more():
    first = scratch.reused("t", (4, 3))
    assert first.shape == (4, 3) and first.dtype == np.float64 and first.flags.c_contiguous
    first[...] = 7.0
    smaller = scratch.reused("t", 5)
    assert np.shares_memory(first, smaller) and smaller.shape == (5,)
    other = scratch.reused("u", (4, 3))
    assert not np.shares_memory(first, other)
    larger = scratch.reused("t", (10, 3))
    assert larger.shape == (10, 3) and not np.shares_memory(first, larger)
    assert np.shares_memory(scratch.reused("t", 30), larger)
    as_int = scratch.reused("t", 30, np.int32)
    assert as_int.dtype == np.int32 and not np.shares_memory(as_int, larger)
    assert scratch.kept_bytes() == as_int.nbytes + other.nbytes


def test_what_is_too_large_is_not_kept_and_release_drops_the_rest(monkeypatch):
    monkeypatch.setattr(scratch, "KEEP_BYTES", 800)
    kept = scratch.reused("small", 100)
    big = scratch.reused("big", 101)
    assert not np.shares_memory(big, scratch.reused("big", 101))
    assert scratch.kept_bytes() == kept.nbytes
    scratch.release()
    assert scratch.kept_bytes() == 0
    assert not np.shares_memory(kept, scratch.reused("small", 100))


def test_threads_never_share_what_they_keep():
    mine = scratch.reused("t", 1000)
    theirs = []
    worker = threading.Thread(target=lambda: theirs.append(scratch.reused("t", 1000)))
    worker.start()
    worker.join()
    assert not np.shares_memory(mine, theirs[0])


def _soup_by_concatenation(scene, view):
    """The soup as it was built before the reused arrays: one concatenation per column."""
    verts, normals, tris, has_n, mats, polys, ids, cull = [], [], [], [], [], [], [], []
    vertex_offset = polygon_offset = 0
    for mesh_index, mesh in enumerate(scene.meshes):
        n = len(mesh.triangles)
        verts.append(mesh.vertices)
        normals.append(mesh.normals if mesh.normals is not None else np.zeros_like(mesh.vertices))
        tris.append(mesh.triangles + vertex_offset)
        vertex_offset += len(mesh.vertices)
        has_n.append(np.full(n, mesh.normals is not None))
        mats.append(np.full(n, mesh.material_index))
        polys.append(mesh.triangle_polygon + polygon_offset)
        polygon_offset += int(mesh.triangle_polygon.max()) + 1 if n else 0
        ids.append((mesh_index << 32) | np.arange(n))
        cull.append(np.full(n, bool(mesh.closed and scene.materials[mesh.material].opaque)))
    vertices = np.concatenate(verts) - view.eye
    return dict(vertices=vertices, view_vertices=vertices @ view.rotation.T, normals=np.concatenate(normals),
                triangles=np.concatenate(tris), has_vertex_normals=np.concatenate(has_n),
                material=np.concatenate(mats), polygon=np.concatenate(polys), ids=np.concatenate(ids),
                cullable=np.concatenate(cull), polygon_count=polygon_offset)


@pytest.mark.parametrize("name", ["cornell-box", "spheres-kd", "backface-polyhedron", "abuffer-panes", "blue-surface"])
def test_the_soup_in_kept_arrays_is_the_soup_by_concatenation(name):
    """Every column, with meshes with and without normals, one mesh or several, and the
    kept arrays first filled by another scene's soup."""
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    view = view_of(scene.camera)
    triangle_soup(scenes.load(scenes.library_dir() / "warn-studio.toml"), view, reuse="soup")
    soup = triangle_soup(scene, view, reuse="soup")
    fresh = triangle_soup(scene, view)
    expected = _soup_by_concatenation(scene, view)
    for column, want in expected.items():
        got = getattr(soup, column)
        if column == "view_vertices":
            # a product in a different order of operations than the matrix product's
            scale = np.abs(want).max()
            np.testing.assert_allclose(got, want, rtol=0, atol=4 * np.finfo(float).eps * scale)
        else:
            np.testing.assert_array_equal(got, want, err_msg=column)
        np.testing.assert_array_equal(getattr(fresh, column), got, err_msg=column)
    np.testing.assert_array_equal(to_view(view, np.concatenate([m.vertices for m in scene.meshes])),
                                  soup.view_vertices)


def test_constant_and_counting_are_written_again_only_when_they_change():
    ones = scratch.constant("c", 6, 1, np.int64)
    np.testing.assert_array_equal(ones, 1)
    again = scratch.constant("c", 4, 1, np.int64)
    assert np.shares_memory(again, ones) and again.shape == (4,)
    ones[0] = 5  # a broken contract shows: nothing wrote it back
    assert scratch.constant("c", 4, 1, np.int64)[0] == 5
    np.testing.assert_array_equal(scratch.constant("c", 6, 2, np.int64), 2)  # another value
    np.testing.assert_array_equal(scratch.constant("c", 9, 2, np.int64), 2)  # longer
    np.testing.assert_array_equal(scratch.constant("c", (3, 3), 2.5, np.float64), 2.5)  # another type
    scratch.reused("c", (3, 3))[...] = 0.0  # a plain reuse makes the next ask write it again
    np.testing.assert_array_equal(scratch.constant("c", (3, 3), 2.5, np.float64), 2.5)
    np.testing.assert_array_equal(scratch.counting("n", 5), np.arange(5))
    np.testing.assert_array_equal(scratch.counting("n", 3), np.arange(3))
    np.testing.assert_array_equal(scratch.counting("n", 8), np.arange(8))
    scratch.reused("n", 8, np.int64)[...] = -1
    np.testing.assert_array_equal(scratch.counting("n", 8), np.arange(8))


def _crossing_scene():
    """cornell-box with its near plane pushed into the room (eye depths 800 to 1359), so
    triangles cross it."""
    import dataclasses

    scene = scenes.load(scenes.library_dir() / "cornell-box.toml")
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, near=1000.0))


@pytest.mark.parametrize("scene", [scenes.load(scenes.library_dir() / "cornell-box.toml"), _crossing_scene()],
                         ids=["inside", "crossing near"])
def test_the_depth_range_spares_the_crossing_count_only_where_nothing_crosses(scene, monkeypatch):
    from crossrender.renderer import geometry

    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    depth = -soup.view_vertices[:, 2]
    assert soup.depth_range == (depth.min(), depth.max())
    args = (soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
            view.width, view.height, view.near, view.far)
    counted = geometry.geometry_stage(*args)
    inside = view.near <= depth.min() and depth.max() <= view.far
    assert inside == (counted[7] == 0 and counted[8] == 0)  # clipped, clipped away
    calls = []
    real = geometry.raster_capacity
    monkeypatch.setattr(geometry, "raster_capacity", lambda *a: calls.append(1) or real(*a))
    spared = geometry.geometry_stage(*args, depth_range=soup.depth_range)
    assert len(calls) == (0 if inside else 1)
    for a, b in zip(counted, spared):
        np.testing.assert_array_equal(a, b)


def test_a_nan_vertex_makes_the_depth_range_nan():
    from crossrender.renderer.camera import camera_space

    points = np.array([[0.0, 0.0, 1.0], [np.nan, 0.0, 0.0], [0.0, 0.0, -2.0]])
    out = np.empty_like(points), np.empty_like(points)
    low, high = camera_space(points, np.zeros(3), np.eye(3), *out)
    assert low != low and high != high
    assert camera_space(points[[0, 2]], np.zeros(3), np.eye(3), *out) == (-1.0, 2.0)


def test_a_wrong_depth_range_is_refused_not_written_past_the_buffers():
    from crossrender.renderer import geometry

    scene = _crossing_scene()
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    with pytest.raises(ValueError, match="more clipped triangles than the buffers were sized for"):
        geometry.geometry_stage(soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx,
                                view.sy, view.width, view.height, view.near, view.far,
                                depth_range=(view.near, view.far))


def test_a_buffer_far_larger_than_asked_is_made_again_at_the_asked_size(monkeypatch):
    monkeypatch.setattr(scratch, "SHRINK_FLOOR", 10)
    large = scratch.reused("t", 1000)
    assert np.shares_memory(large, scratch.reused("t", 1000 // scratch.SHRINK_FACTOR))
    small = scratch.reused("t", 1000 // scratch.SHRINK_FACTOR - 1)
    assert not np.shares_memory(large, small)
    assert scratch.kept_bytes() == small.nbytes
    np.testing.assert_array_equal(scratch.constant("c", 1000, 2, np.int64), 2)
    np.testing.assert_array_equal(scratch.constant("c", 20, 2, np.int64), 2)  # shrunk, so written again


def test_a_shadowed_frame_does_not_see_the_last_one_through_its_kept_maps():
    """The shadow maps' depths are kept arrays: every texel must be written again, so a
    frame drawn after the kept maps were spoilt equals the first."""
    from crossrender import renderer

    scene = scenes.load(scenes.library_dir() / "shadows-several-lights.toml")
    first = renderer.render(scene, "zbuffer")
    assert first.counters["shadow_maps"]
    kept = first.radiance.copy()
    for name in ("shadow second nearest", "shadow nearest", "shadow first", "shadow second"):
        buffer = scratch._buffers()[name]
        # a valid row where rows are kept (so that a texel not written again would be read)
        buffer[...] = 0 if buffer.dtype.kind == "i" else -1.0
    again = renderer.render(scene, "zbuffer")
    np.testing.assert_array_equal(first.radiance, kept)
    np.testing.assert_array_equal(again.radiance, kept)


@pytest.mark.skipif((__import__("os").cpu_count() or 1) < 2, reason="one core: no pool of threads")
def test_release_also_drops_what_the_pools_threads_keep():
    from crossrender.renderer.runtime.threads import on_every_thread

    from crossrender import renderer

    scene = scenes.load(scenes.library_dir() / "shadows-several-lights.toml")
    renderer.render(scene, threads=2)  # its shadow maps' faces rendered on the pool's threads
    kept = on_every_thread(scratch.kept_bytes)
    assert len(kept) >= 2 and sum(kept) > 0
    scratch.release()
    assert scratch.kept_bytes() == 0 and on_every_thread(scratch.kept_bytes) == [0] * len(kept)
