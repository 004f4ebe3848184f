"""The A-buffer: exact agreement with the depth buffer at one sample, watertight coverage at
every mask size, the seed's transparency rule, antialiasing that converges, a memory budget."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.renderer import abuffer, depth_keys, geometry
from crossrender.renderer.abuffer import (
    GRIDS,
    FragmentMemoryError,
    coverage_sum,
    subsample_offsets,
)
from crossrender.renderer.camera import view_of
from crossrender.renderer.fast.subsample_masks import (
    STATE_ROW_PIXELS,
    WHOLE_ROW_PIXELS,
    corner_tests,
    row_corner_states,
    row_whole_pixels,
)
from crossrender.renderer.raster import covers, edge_value, triangle_edges
from crossrender.renderer.scanline import polygon_table
from crossrender.renderer.stages import triangle_soup
from numba import njit

from crossrender import renderer, scenes

from .conftest import ortho_camera, toml_array

SAMPLES = sorted(GRIDS)


def opaque(scene):
    switches = dataclasses.replace(scene.effect_switches, transparency=False)
    return dataclasses.replace(scene, effect_switches=switches)


@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_one_sample_without_transparency_is_exactly_the_depth_buffer(path):
    scene = opaque(scenes.load(path))
    z = renderer.render(scene, "zbuffer")
    a = renderer.render(scene, "abuffer", samples=1)
    np.testing.assert_array_equal(a.ids, z.ids)
    np.testing.assert_array_equal(a.depth, z.depth)
    np.testing.assert_array_equal(a.radiance, z.radiance)
    np.testing.assert_array_equal(a.normal, z.normal)
    np.testing.assert_array_equal(a.alpha, z.alpha)
    assert "transparency" not in a.effects["simulated"] and "antialiasing" not in a.effects["simulated"]


def raster_of(scene):
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, q, *_ = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    plane, bounds, vertices, _ = polygon_table(screen, q, view.width, view.height)
    from crossrender.renderer.abuffer import _cover_bounds

    return vertices, _cover_bounds(vertices, plane, view.width, view.height), view


@pytest.mark.parametrize("samples", SAMPLES)
def test_a_tiling_of_the_screen_sums_to_exactly_one_coverage_everywhere(make_scene, samples):
    from .test_raster import grid_mesh_toml

    mesh, _ = grid_mesh_toml(10, -6.0, 6.0, 0.3, np.random.default_rng(samples), snap=0.5)
    material = '[[materials]]\nname = "white"\nka = 1.0\n'
    scene = make_scene(ortho_camera(width=12, height=12, ortho_height=12.0), material, mesh)
    vertices, bounds, view = raster_of(scene)
    total = coverage_sum(vertices, bounds, subsample_offsets(samples), view.width, view.height)
    assert (total == 1.0).all(), total


@pytest.mark.parametrize("samples", SAMPLES)
def test_a_closed_mesh_seen_from_outside_covers_its_interior_exactly_once(make_scene, samples):
    mesh = """
    [[materials]]
    name = "m"
    ka = 1.0

    [[meshes]]
    name = "ball"
    material = "m"
    closed = true
    sphere = { center = [0.0, 0.0, 0.0], radius = 1.0, subdivisions = 2 }
    """
    camera = """
    [camera]
    eye = [0.3, 0.4, 3.5]
    target = [0.0, 0.0, 0.0]
    fov_y = 45.0
    width = 40
    height = 40
    """
    scene = make_scene(camera, mesh)
    vertices, bounds, view = raster_of(scene)  # back faces culled: the front half only
    total = coverage_sum(vertices, bounds, subsample_offsets(samples), view.width, view.height)
    assert total.max() <= 1.0 + 1e-12, "no subsample is covered twice"
    covered = total > 0
    interior = covered.copy()
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            interior &= np.roll(np.roll(covered, dj, axis=0), di, axis=1)
    interior[[0, -1], :] = interior[:, [0, -1]] = False
    assert interior.sum() > 400
    np.testing.assert_array_equal(total[interior], 1.0)


def panes(kt_front, kt_back, samples, background=(0.1, 0.2, 0.3)):
    return f"""
    [render]
    method = "abuffer"
    samples = {samples}
    background = {toml_array(background)}

    [ambient]
    intensity = 1.0

    [[materials]]
    name = "front"
    ka = [0.8, 0.6, 0.4]
    kd = 0.0
    kt = {toml_array(kt_front)}

    [[materials]]
    name = "back"
    ka = [0.2, 0.5, 0.9]
    kd = 0.0
    kt = {toml_array(kt_back)}

    [[meshes]]
    name = "front"
    material = "front"
    vertices = [[-3.0, -3.0, 1.0], [1.0, -3.0, 1.0], [1.0, 1.0, 1.0], [-3.0, 1.0, 1.0]]
    faces = [[0, 1, 2, 3]]

    [[meshes]]
    name = "back"
    material = "back"
    vertices = [[-1.0, -1.0, 0.0], [3.0, -1.0, 0.0], [3.0, 3.0, 0.0], [-1.0, 3.0, 0.0]]
    faces = [[0, 1, 2, 3]]
    """


@pytest.mark.parametrize("samples", [1, 16])
@pytest.mark.parametrize("kt_front, kt_back", [(0.5, 0.0), (0.3, 0.6), ([0.1, 0.5, 0.9], [0.7, 0.2, 0.0]), (1.0, 1.0)])
def test_two_overlapping_panes_match_the_closed_form_composite(make_scene, samples, kt_front, kt_back):
    bg = np.array([0.1, 0.2, 0.3])
    scene = make_scene(ortho_camera(), panes(kt_front, kt_back, samples))
    frame = renderer.render(scene)
    ktf, ktb = np.broadcast_to(kt_front, 3), np.broadcast_to(kt_back, 3)
    front, back = np.array([0.8, 0.6, 0.4]), np.array([0.2, 0.5, 0.9])
    only_front = (1 - ktf) * front + ktf * bg
    only_back = (1 - ktb) * back + ktb * bg
    both = (1 - ktf) * front + ktf * ((1 - ktb) * back + ktb * bg)
    # screen x = world x + 4, y = 4 - world y: front covers columns 1-4, rows 3-6;
    # back covers columns 3-6, rows 1-4; both: columns 3-4, rows 3-4
    np.testing.assert_allclose(frame.radiance[3:5, 3:5], np.broadcast_to(both, (2, 2, 3)), atol=1e-6)
    np.testing.assert_allclose(frame.radiance[5:7, 1:3], np.broadcast_to(only_front, (2, 2, 3)), atol=1e-6)
    np.testing.assert_allclose(frame.radiance[1:3, 5:7], np.broadcast_to(only_back, (2, 2, 3)), atol=1e-6)
    np.testing.assert_allclose(frame.radiance[0, 0], bg, atol=1e-7)
    np.testing.assert_allclose(frame.alpha[3, 3], 1 - np.mean(ktf * ktb), atol=1e-6)
    assert (frame.ids[3:5, 3:5] >> 32 == 0).all(), "ids are those of the nearest fragment"


def test_partial_coverage_blends_with_the_background(make_scene):
    # an opaque quad whose right edge runs through the middle of column 4 (world x = 0.5)
    mesh = """
    [render]
    method = "abuffer"
    samples = 16
    background = [0.0, 0.0, 1.0]

    [ambient]
    intensity = 1.0

    [[materials]]
    name = "red"
    ka = [1.0, 0.0, 0.0]

    [[meshes]]
    name = "half"
    material = "red"
    vertices = [[-4.0, -4.0, 0.0], [0.5, -4.0, 0.0], [0.5, 4.0, 0.0], [-4.0, 4.0, 0.0]]
    faces = [[0, 1, 2, 3]]
    """
    frame = renderer.render(make_scene(ortho_camera(), mesh))
    np.testing.assert_allclose(frame.radiance[:, 4], np.broadcast_to([0.5, 0.0, 0.5], (8, 3)), atol=1e-7)
    np.testing.assert_allclose(frame.alpha[:, 4], 0.5)
    np.testing.assert_allclose(frame.radiance[:, 3], np.broadcast_to([1.0, 0.0, 0.0], (8, 3)))


def test_a_hundred_layers_composite_front_to_back():
    scene = scenes.load(scenes.library_dir() / "abuffer-layers.toml")
    frame = renderer.render(scene)
    assert frame.counters["longest_list"] >= 101
    layer = 0.03 * np.array([0.02, 0.01, 0.0])
    expected = sum(0.97**k * layer for k in range(100)) + 0.97**100 * np.array([0.1, 0.3, 0.9])
    j, i = scene.camera.height // 2, scene.camera.width // 2
    np.testing.assert_allclose(frame.radiance[j, i], expected, rtol=1e-6)


def supersampled_reference(scene, factor=64):
    """A depth-buffer render at factor x factor resolution, box-filtered down."""
    camera = dataclasses.replace(scene.camera, width=scene.camera.width * factor, height=scene.camera.height * factor)
    big = renderer.render(dataclasses.replace(scene, camera=camera), "zbuffer")
    h, w = scene.camera.height, scene.camera.width
    return big.radiance.astype(np.float64).reshape(h, factor, w, factor, 3).mean(axis=(1, 3))


def test_antialiasing_converges_to_the_supersampled_image_as_masks_grow():
    scene = scenes.load(scenes.library_dir() / "abuffer-slivers.toml")
    reference = supersampled_reference(scene)
    errors = {}
    for samples in SAMPLES:
        frame = renderer.render(scene, "abuffer", samples=samples)
        errors[samples] = float(np.abs(frame.radiance - reference).mean())
    print("mean |A-buffer - 64x64 supersampled|:", errors)
    square = [errors[s] for s in (1, 4, 16, 64)]
    assert all(a > b for a, b in zip(square, square[1:])), errors
    assert errors[64] < 0.25 * errors[1]
    assert errors[32] < errors[4]  # Carpenter's 4x8, anisotropic, between the square ones


def test_sample_rate_shading_antialiases_highlights_that_fragment_rate_does_not(make_scene):
    mesh = """
    [render]
    method = "abuffer"
    samples = 16

    [[materials]]
    name = "shiny"
    ka = 0.0
    kd = 0.2
    ks = 1.0
    shininess = 200.0

    [[meshes]]
    name = "plane"
    material = "shiny"
    vertices = [[-4.0, -4.0, 0.0], [4.0, -4.0, 0.0], [4.0, 4.0, 0.0], [-4.0, 4.0, 0.0]]
    faces = [[0, 1, 2, 3]]

    [[lights]]
    type = "point"
    position = [0.3, 0.2, 1.0]
    intensity = 1.0
    attenuation = [1.0, 0.0, 0.0]
    casts_shadows = false
    """
    scene = make_scene(ortho_camera(), mesh)
    per_fragment = renderer.render(scene, shading_rate="fragment")
    per_sample = renderer.render(scene, shading_rate="sample")
    assert np.abs(per_fragment.radiance - per_sample.radiance).max() > 1e-3
    # per-sample shading is the average of the model over the pixel's 16 subsamples
    from crossrender.renderer.abuffer import subsample_offsets as offsets

    j, i = 3, 4
    values = []
    for ox, oy in offsets(16):
        x, y = i + ox - 4.0, 4.0 - (j + oy)
        l = np.array([0.3 - x, 0.2 - y, 1.0])
        l /= np.linalg.norm(l)
        h = l + np.array([0.0, 0.0, 1.0])
        h /= np.linalg.norm(h)
        values.append(0.2 * l[2] + h[2] ** 200.0)
    np.testing.assert_allclose(per_sample.radiance[j, i, 0], np.mean(values), rtol=1e-5)


def test_the_memory_budget_refuses_before_rendering(make_scene, tmp_path, capsys):
    text = (scenes.library_dir() / "abuffer-panes.toml").read_text()
    small = text.replace("samples = 16", "samples = 16\nfragment_memory = 0.001")
    with pytest.raises(FragmentMemoryError, match=r"estimated .* GiB .* limit is 0.00 GiB"):
        renderer.render(scenes.loads(small))
    path = tmp_path / "small.toml"
    path.write_text(small)
    from crossrender.cli.commands import main

    assert main(["render", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "fragment_memory" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_counters_and_the_opaque_prepass():
    scene = scenes.load(scenes.library_dir() / "abuffer-panes.toml")
    frame = renderer.render(scene)
    c = frame.counters
    for name in ("fragments_stored", "fragments_discarded", "longest_list", "bytes_used", "samples"):
        assert name in c
    assert c["fragments_discarded"] > 0, "fragments behind opaque full coverage stay out of the lists"
    assert c["samples"] == 16 and c["longest_list"] >= 3
    assert {"transparency", "antialiasing"} <= set(frame.effects["simulated"])
    assert frame.source["settings"]["shading_rate"] == "fragment"


@pytest.mark.parametrize("samples", [1, 16, 64])
def test_the_fragment_estimate_bounds_the_fragments_made(samples):
    """The memory check refuses on the estimate, so it must not fall below the
    fragments the pass makes (stored or discarded behind opaque coverage). Nor should
    it be far above what 8x8 masks make (the pixels a triangle touches anywhere; at
    fewer samples a small triangle misses some of them): up to 1.8x on these scenes."""
    chosen = [scenes.load(path) for path in scenes.bundled_scenes()] + [_overlapping()]
    for scene in chosen:
        c = renderer.render(scene, "abuffer", samples=samples).counters
        made = c["fragments_stored"] + c["fragments_discarded"]
        assert made <= c["fragment_estimate"], (scene.name, made, c["fragment_estimate"])
        if samples == 64:
            assert c["fragment_estimate"] <= 2 * made + 100, (scene.name, "so loose it would refuse for nothing")


def _overlapping(count=120, size=96):
    from crossrender.benchmarks.workloads import overlapping_triangles

    return overlapping_triangles(count, size)


@pytest.mark.parametrize("name", ["abuffer-panes", "abuffer-layers", "shadows-tinted-pane", "overlapping"])
def test_one_sample_discards_behind_the_nearest_opaque_key_change_no_pixel(name, monkeypatch):
    import crossrender.renderer.abuffer_frame as abuffer_frame

    scene = _overlapping() if name == "overlapping" else scenes.load(scenes.library_dir() / f"{name}.toml")
    kept = renderer.render(scene, "abuffer", samples=1)
    if name == "overlapping":
        assert kept.counters["fragments_discarded"] > 5 * kept.counters["fragments_stored"]
        z = renderer.render(scene, "zbuffer")  # opaque: exactly the depth buffer, at depth complexity ~30
        np.testing.assert_array_equal(kept.ids, z.ids)
        np.testing.assert_array_equal(kept.radiance, z.radiance)
    monkeypatch.setattr(abuffer_frame, "opaque_prepass", lambda vertices, bounds, plane, opaque, offsets, width, height,
                        *rest: np.full((height, width), np.inf))
    # and its fast path at one sample (fast/centre_fragments.py)
    monkeypatch.setattr(abuffer_frame.centre_fragments, "opaque_centre_bound",
                        lambda screen, q, opaque, width, height, *rest: np.full((height, width), np.inf))
    every = renderer.render(scene, "abuffer", samples=1)
    assert every.counters["fragments_discarded"] == 0
    assert every.counters["fragments_stored"] >= kept.counters["fragments_stored"]
    for field in ("ids", "depth", "radiance", "normal", "alpha"):
        np.testing.assert_array_equal(getattr(kept, field), getattr(every, field))


@njit(cache=False)
def _whole_coverage_disagreements(screen, offsets, size):
    full = np.uint64((1 << offsets.shape[0]) - 1) if offsets.shape[0] < 64 else ~np.uint64(0)
    x_lo, x_hi, y_lo, y_hi = abuffer.subsample_grid(offsets)
    whole = disagree = 0
    for r in range(screen.shape[0]):
        edge_a, edge_b, edge_c = edges = triangle_edges(screen[r, 0, 0], screen[r, 0, 1], screen[r, 1, 0],
                                                        screen[r, 1, 1], screen[r, 2, 0], screen[r, 2, 1])
        for j in range(size):
            for i_first in range(-3, size, WHOLE_ROW_PIXELS):  # rows that start off the frame too
                row = row_whole_pixels(edge_a, edge_b, edge_c, float(i_first), x_lo, x_hi, j + y_lo, j + y_hi)
                for k in range(WHOLE_ROW_PIXELS):
                    by_mask = abuffer.pixel_mask(edges, i_first + k, j, offsets, full) == full
                    whole += by_mask
                    disagree += by_mask != ((row >> k) & 1)
    return whole, disagree


@pytest.mark.parametrize("samples", SAMPLES)
def test_whole_coverage_from_the_grid_corners_is_the_full_mask(samples):
    """The opaque prepass asks whether a pixel's mask is full by testing only the four
    corners of the subsample grid against each edge, eight pixels of a row at once
    (row_whole_pixels): the same answer as the mask itself, with vertices and edges on
    subsample positions, where ties decide."""
    rng = np.random.default_rng(samples)
    nx, ny = GRIDS[samples]
    screen = rng.uniform(-2, 14, (300, 3, 2))
    screen[::2, :, 0] = np.round(screen[::2, :, 0] * nx * 2) / (nx * 2)  # on subsample columns
    screen[::2, :, 1] = np.round(screen[::2, :, 1] * ny * 2) / (ny * 2)
    # clockwise on screen (y down), as every method orients them
    area2 = ((screen[:, 1, 0] - screen[:, 0, 0]) * (screen[:, 2, 1] - screen[:, 0, 1])
             - (screen[:, 1, 1] - screen[:, 0, 1]) * (screen[:, 2, 0] - screen[:, 0, 0]))
    screen[area2 < 0, 1], screen[area2 < 0, 2] = screen[area2 < 0, 2].copy(), screen[area2 < 0, 1].copy()
    whole, disagree = _whole_coverage_disagreements(np.ascontiguousarray(screen), subsample_offsets(samples), 12)
    assert disagree == 0
    assert whole > 500


@njit(cache=False)
def _vector_against_looped(screen, offsets, size):
    full = np.uint64((1 << offsets.shape[0]) - 1) if offsets.shape[0] < 64 else ~np.uint64(0)
    differ = crossing = 0
    for r in range(screen.shape[0]):
        for edge in triangle_edges(screen[r, 0, 0], screen[r, 0, 1], screen[r, 1, 0], screen[r, 1, 1],
                                   screen[r, 2, 0], screen[r, 2, 1]):
            for j in range(size):
                for i in range(size):
                    mask = abuffer.looped_edge_mask(edge, i, j, offsets)
                    differ += abuffer._edge_mask(edge, i, j, offsets) != mask
                    crossing += (mask != 0) & (mask != full)
    return differ, crossing


@njit(cache=False)
def _corner_tests_against_scalar(screen, size, x_lo, x_hi, y_lo, y_hi):
    differ = 0
    kinds = np.zeros(3, dtype=np.int64)
    for r in range(screen.shape[0]):
        edges = triangle_edges(screen[r, 0, 0], screen[r, 0, 1], screen[r, 1, 0], screen[r, 1, 1],
                               screen[r, 2, 0], screen[r, 2, 1])
        for j in range(size):
            for i in range(size):
                got = corner_tests(edges[0], edges[1], edges[2], i + x_lo, i + x_hi, j + y_lo, j + y_hi)
                want = np.uint64(0)
                for e in range(3):
                    ox, oy, dx, dy, sign, top_left = edges[e]
                    for c in range(4):
                        value = edge_value(ox, oy, dx, dy, sign, i + (x_hi if c % 2 else x_lo),
                                           j + (y_hi if c // 2 else y_lo))
                        bit = np.uint64(4 * e + c)
                        if value > 0.0:
                            want |= np.uint64(1) << bit
                            kinds[0] += 1
                        if value < 0.0:
                            want |= np.uint64(1) << (bit + np.uint64(16))
                            kinds[1] += 1
                        if covers(value, top_left):
                            want |= np.uint64(1) << (bit + np.uint64(32))
                        if value == 0.0:
                            kinds[2] += 1
                differ += got != want
    return differ, kinds


@pytest.mark.parametrize("corners", [(0.0, 1.0), (0.125, 0.875)], ids=["pixel", "4x4 grid"])
def test_the_corner_tests_on_vectors_are_the_scalar_ones(corners):
    """subsample_masks.corner_tests, lane by lane, against raster.edge_value and
    raster.covers at a pixel's corners and at the 4x4 grid's, with vertices on those
    positions (values exactly 0, where the top-left rule decides)."""
    lo, hi = corners
    rng = np.random.default_rng(45)
    screen = rng.uniform(-2, 14, (200, 3, 2))
    screen[::2] = np.round(screen[::2] * 8) / 8
    differ, kinds = _corner_tests_against_scalar(np.ascontiguousarray(screen), 12, lo, hi, lo, hi)
    assert differ == 0
    assert kinds.min() > 100, kinds


@pytest.mark.parametrize("samples", [s for s in SAMPLES if s > 1])
def test_the_vector_edge_masks_are_the_looped_ones_to_the_bit(samples):
    """Each grid's edge masks on vectors (subsample_masks.py) equal the loop over
    subsample_offsets, bit for bit, with vertices on subsample positions and pixel
    corners (where the top-left rule decides) and edges of every direction."""
    rng = np.random.default_rng(44)
    screen = rng.uniform(-2, 14, (300, 3, 2))
    screen[::3] = np.round(screen[::3] * 16) / 16  # on subsample positions and pixel corners
    screen[1::6, 1, 1] = screen[1::6, 0, 1]  # horizontal edges
    screen[2::6, 1, 0] = screen[2::6, 0, 0]  # vertical edges
    differ, crossing = _vector_against_looped(np.ascontiguousarray(screen), subsample_offsets(samples), 12)
    assert differ == 0
    assert crossing > 5000


@njit(cache=False)
def _row_states_against_corner_tests(screen, size):
    differ = 0
    kinds = np.zeros(3, dtype=np.int64)  # pixels dead, edges wholly passed, edges crossing
    for r in range(screen.shape[0]):
        edge_a, edge_b, edge_c = triangle_edges(screen[r, 0, 0], screen[r, 0, 1], screen[r, 1, 0], screen[r, 1, 1],
                                                screen[r, 2, 0], screen[r, 2, 1])
        for j in range(size):
            for i_first in range(-3, size, STATE_ROW_PIXELS):
                states = row_corner_states(edge_a, edge_b, edge_c, float(i_first), float(j))
                for k in range(STATE_ROW_PIXELS):
                    i = i_first + k
                    tests = corner_tests(edge_a, edge_b, edge_c, i * 1.0, i + 1.0, j * 1.0, j + 1.0)
                    dead = False
                    for e in range(3):
                        edge_bits = np.uint64(0xF) << np.uint64(4 * e)
                        dead |= ((tests >> np.uint64(16)) & edge_bits) == edge_bits
                        passed = (tests & edge_bits) == edge_bits
                        differ += ((states >> (8 + 8 * e + k)) & 1) != passed
                        kinds[1] += passed
                        kinds[2] += not passed and ((tests >> np.uint64(16)) & edge_bits) != edge_bits
                    differ += ((states >> k) & 1) != dead
                    kinds[0] += dead
                differ += (states >> STATE_ROW_PIXELS) & 1  # no stray bits
                differ += (states >> (8 + 8 * 3)) != 0
    return differ, kinds


def test_a_row_s_corner_states_are_the_corner_tests_of_each_pixel():
    """The fragment pass takes each pixel's corner states from row_corner_states, seven
    pixels of a row at once: for every pixel and edge, the same states (all four
    corners < 0, all > 0) as corner_tests at that pixel's corners, with vertices on
    pixel corners and edges along rows and columns (values exactly 0)."""
    rng = np.random.default_rng(46)
    screen = rng.uniform(-3, 15, (300, 3, 2))
    screen[::2] = np.round(screen[::2] * 2) / 2  # on pixel corners and mid-lines
    screen[1::6, 1, 1] = screen[1::6, 0, 1]  # horizontal edges
    screen[3::6, 1, 0] = screen[3::6, 0, 0]  # vertical edges
    differ, kinds = _row_states_against_corner_tests(np.ascontiguousarray(screen), 12)
    assert differ == 0
    assert kinds.min() > 1000, kinds


def _overlapping_polygon_table():
    """(view, plane, centre bounds, vertices) of the overlapping triangles' raster triangles."""
    scene = _overlapping()
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, q = geometry.geometry_stage(soup.view_vertices, soup.triangles, soup.cullable, view.perspective,
                                        view.sx, view.sy, view.width, view.height, view.near, view.far)[:2]
    plane, centre_bounds, vertices, _ = polygon_table(screen, q, view.width, view.height)
    return view, plane, centre_bounds, vertices


def test_the_fragment_pass_stores_a_fragment_exactly_where_a_subsample_is_inside():
    """The fragment pass, which masks only the pixels its rows' corner states leave
    alive, stores a fragment at exactly the pixels where a pass over every pixel of each
    box finds a subsample inside."""
    view, plane, _, vertices = _overlapping_polygon_table()
    bounds = abuffer._cover_bounds(vertices, plane, view.width, view.height)
    offsets = subsample_offsets(16)
    nowhere_opaque = np.full((view.height, view.width), np.inf)
    # stale lists and too little room to start with: the pass clears the one and grows the other
    heads, lengths = (np.full((view.height, view.width), 5, dtype=np.int64) for _ in range(2))
    room = [np.full(1024, 3, dtype=dtype) for dtype in (np.int64, np.uint64, np.int64)]
    cut = abuffer.build_fragments(vertices, bounds, plane, nowhere_opaque, offsets, view.width, view.height,
                                  view.perspective, view.near, view.far, depth_keys.DEPTH_MODES["float64"], heads,
                                  lengths, *room, 10**8)
    every_length, every_count = _uncut_fragments(vertices, bounds, offsets, view.width, view.height)
    assert cut[5] == every_count > 10_000
    np.testing.assert_array_equal(cut[1], every_length)  # per-pixel list lengths


@pytest.mark.parametrize("samples", [1, 16])
def test_the_fragment_pass_resumed_after_growing_its_storage_stores_the_same_lists(samples):
    """The storage is grown between passes, each resumed at the pixel where the last ran
    out (mid-row, mid-triangle): from room for one fragment the lists are those built with
    room for all, to the fragment; at the limit it stops with the first `limit` of them."""
    view, plane, centre_bounds, vertices = _overlapping_polygon_table()
    bounds = centre_bounds if samples == 1 else abuffer._cover_bounds(vertices, plane, view.width, view.height)
    offsets = subsample_offsets(samples)
    mode = depth_keys.DEPTH_MODES["float64"]
    # opaque where the first triangles cover, so that some fragments are discarded
    bound = abuffer.opaque_prepass(vertices[:20], bounds[:20], plane[:20], np.ones(20, dtype=bool), offsets,
                                   view.width, view.height, view.perspective, view.near, view.far, mode,
                                   np.empty((view.height, view.width)))

    def fragments(room, limit):
        lists = [np.empty((view.height, view.width), dtype=np.int64) for _ in range(2)]
        storage = [np.empty(room, dtype=dtype) for dtype in (np.int64, np.uint64, np.int64)]
        return abuffer.build_fragments(vertices, bounds, plane, bound, offsets, view.width, view.height,
                                       view.perspective, view.near, view.far, mode, *lists, *storage, limit)

    ample = fragments(10**6, 10**8)
    grown = fragments(1, 10**8)
    assert ample[7] == grown[7] == 0 and ample[5] > 20_000 and ample[6] > 1000
    for a, b in zip(ample[:7], grown[:7]):
        np.testing.assert_array_equal(a, b)
    limit = ample[5] // 2 + 17
    cut = fragments(1, limit)
    assert cut[7] == 1 and cut[5] == limit
    for stored, full in zip(cut[2:5], ample[2:5]):
        np.testing.assert_array_equal(stored[:limit], full[:limit])


@njit(cache=False)
def _uncut_fragments(vertices, bounds, offsets, width, height):
    full = np.uint64((1 << offsets.shape[0]) - 1) if offsets.shape[0] < 64 else ~np.uint64(0)
    length = np.zeros((height, width), dtype=np.int64)
    n = 0
    for r in range(vertices.shape[0]):
        edges = triangle_edges(vertices[r, 0, 0], vertices[r, 0, 1], vertices[r, 1, 0], vertices[r, 1, 1],
                               vertices[r, 2, 0], vertices[r, 2, 1])
        for j in range(bounds[r, 2], bounds[r, 3] + 1):
            for i in range(bounds[r, 0], bounds[r, 1] + 1):
                if abuffer.pixel_mask(edges, i, j, offsets, full) != 0:
                    length[j, i] += 1
                    n += 1
    return length, n
