"""The A-buffer's textbook kernel (abuffer_textbook.py): the seed's accumulation buffer and
fragment lists hold the fast kernel's fragments, list by list, and the frames drawn from
them are the fast kernel's to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.renderer import abuffer, abuffer_textbook, depth_keys
from crossrender.renderer.abuffer import subsample_offsets
from crossrender.renderer.scanline import polygon_table

from crossrender import renderer, scenes

from .conftest import ortho_camera

SAMPLES = (1, 4, 16, 32, 64)
FIELDS = ("ids", "depth", "radiance", "alpha", "normal")
LIST_SCENES = ("abuffer-layers", "abuffer-panes", "abuffer-slivers", "cornell-box")
ALL_SCENES = scenes.bundled_scenes() + sorted((scenes.library_dir() / "hard").glob("*.toml"))


def list_levels(head, length, surface, coverage, link):
    """Per list position k, the (surface, coverage) of every pixel's k-th fragment (where its
    list is that long): two builds with equal levels hold the same lists in the same order."""
    levels = []
    current = head.copy()
    for k in range(int(length.max(initial=0))):
        live = length > k
        at = current[live]
        levels.append((live, surface[at], coverage[at]))
        current[live] = link[at]
    return levels


def assert_same_lists(textbook, fast):
    """`textbook` and `fast`: (head, length, surface, coverage, link, ...) as build_fragments returns."""
    np.testing.assert_array_equal(textbook[1], fast[1])  # list lengths
    for (live_t, surface_t, coverage_t), (live_f, surface_f, coverage_f) in zip(list_levels(*textbook[:5]),
                                                                                  list_levels(*fast[:5])):
        np.testing.assert_array_equal(live_t, live_f)
        np.testing.assert_array_equal(surface_t, surface_f)
        np.testing.assert_array_equal(coverage_t, coverage_f)


def fast_lists(vertices, bounds, plane, bound, offsets, width, height, perspective, near, far, mode):
    lists = [np.empty((height, width), dtype=np.int64) for _ in range(2)]
    storage = [np.empty(1024, dtype=dtype) for dtype in (np.int64, np.uint64, np.int64)]
    return abuffer.build_fragments(vertices, bounds, plane, bound, offsets, width, height, perspective, near, far,
                                   mode, *lists, *storage, 10**9)


def recorded_lists(monkeypatch, scene, **settings):
    """Render with the textbook kernel, keeping the FragmentList it built and its inputs."""
    kept = []
    built = abuffer_textbook.fragment_list

    def record(*args):
        out = built(*args)
        kept.append((args, out))
        return out

    # the warm-up's tiny scene first, so that only this scene's lists are kept
    renderer.warm_up(renderer.resolve_settings(scene, "abuffer", kernel="textbook", **settings),
                     subsample_ids=settings.get("subsample_ids", False))
    monkeypatch.setattr(abuffer_textbook, "fragment_list", record)
    frame = renderer.render(scene, "abuffer", kernel="textbook", **settings)
    monkeypatch.undo()
    assert len(kept) == 1
    return frame, kept[0]


@pytest.mark.parametrize("samples", SAMPLES)
@pytest.mark.parametrize("name", LIST_SCENES)
def test_the_textbook_lists_are_the_fast_lists_on_the_bundled_scenes(monkeypatch, name, samples):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    frame, (args, (lists, discarded, status)) = recorded_lists(monkeypatch, scene, samples=samples)
    vertices, bounds, plane, bound, _opacity, offsets, *view, _capacity, _limit = args
    fast = fast_lists(vertices, bounds, plane, bound, offsets, *view)
    assert status == fast[7] == 0
    assert lists.fragments.shape[0] == fast[5] > 0 and discarded == fast[6]
    assert frame.counters["fragments_stored"] == fast[5]
    assert_same_lists(lists.as_lists(), fast)


def random_raster(rng, count, size, perspective):
    """Screen triangles with vertices on a grid of eighths (edges through subsamples and
    pixel corners: the top-left rule decides), duplicated triangles (equal depth keys: the
    drawing order decides) and degenerate ones (repeated or collinear vertices)."""
    screen = np.round(rng.uniform(-3.0, size + 3.0, (count, 3, 2)) * 8.0) / 8.0
    z = rng.choice([2.0, 3.0, 4.0, 5.0], (count, 3))
    z[rng.random(count) < 0.3] = rng.choice([2.0, 4.0])  # planes facing the eye: many exact ties
    twins = rng.choice(count, count // 6, replace=False)
    screen[twins[1:]], z[twins[1:]] = screen[twins[:-1]], z[twins[:-1]]
    repeated = rng.choice(count, count // 12, replace=False)
    screen[repeated, 1] = screen[repeated, 0]
    collinear = rng.choice(count, count // 12, replace=False)
    screen[collinear, 2] = 2.0 * screen[collinear, 1] - screen[collinear, 0]
    q = 1.0 / z if perspective else z
    return screen, q


@pytest.mark.parametrize("perspective", [False, True])
@pytest.mark.parametrize("depth", ["float64", "fixed24", "reversed32"])
@pytest.mark.parametrize("samples", SAMPLES)
def test_the_textbook_lists_are_the_fast_lists_on_random_triangles_with_ties_and_degenerates(samples, depth,
                                                                                               perspective):
    rng = np.random.default_rng(samples * 7 + len(depth) + perspective)
    size, near, far = 24, 0.5, 50.0
    screen, q = random_raster(rng, 240, size, perspective)
    plane, centre_bounds, vertices, degenerate = polygon_table(screen, q, size, size)
    assert degenerate >= 240 // 12
    bounds = centre_bounds if samples == 1 else abuffer._cover_bounds(vertices, plane, size, size)
    offsets = subsample_offsets(samples)
    mode = depth_keys.DEPTH_MODES[depth]
    opaque = rng.random(len(screen)) < 0.4
    bound = abuffer.opaque_prepass(vertices, bounds, plane, opaque, offsets, size, size, perspective, near, far,
                                   mode, np.empty((size, size)))
    fast = fast_lists(vertices, bounds, plane, bound, offsets, size, size, perspective, near, far, mode)
    # from room for one fragment: the textbook grows its storage as it goes
    lists, discarded, status = abuffer_textbook.fragment_list(
        vertices, bounds, plane, bound, np.ones((len(screen), 3)), offsets, size, size, perspective, near, far,
        mode, 1, 10**9)
    assert status == 0 and lists.fragments.shape[0] == fast[5] > 500 and discarded == fast[6] > 0
    assert_same_lists(lists.as_lists(), fast)
    # past its limit it stops, as the fast kernel does
    cut = abuffer_textbook.fragment_list(vertices, bounds, plane, bound, np.ones((len(screen), 3)), offsets, size,
                                         size, perspective, near, far, mode, 1, fast[5] // 2)
    assert cut[2] == 1 and cut[0].fragments.shape[0] == fast[5] // 2


def assert_same_frames(textbook, fast):
    for field in FIELDS:
        assert np.array_equal(getattr(textbook, field), getattr(fast, field)), field


@pytest.mark.parametrize("path", ALL_SCENES, ids=lambda p: p.stem)
def test_every_bundled_scene_renders_the_same_with_either_kernel(path):
    scene = scenes.load(path)
    assert_same_frames(renderer.render(scene, "abuffer", kernel="textbook"), renderer.render(scene, "abuffer"))


@pytest.mark.parametrize("name", ["abuffer-panes", "abuffer-slivers", "cornell-box", "shadows-tinted-pane"])
def test_four_samples_shaded_per_sample_render_the_same_with_either_kernel(name):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    settings = {"samples": 4, "shading_rate": "sample"}
    assert_same_frames(renderer.render(scene, "abuffer", kernel="textbook", **settings),
                       renderer.render(scene, "abuffer", **settings))


@pytest.mark.parametrize("samples", [1, 16])
@pytest.mark.parametrize("name", ["abuffer-layers", "abuffer-slivers", "cornell-box"])
def test_the_subsample_ids_are_the_same_with_either_kernel(name, samples):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    textbook = renderer.render(scene, "abuffer", kernel="textbook", samples=samples, subsample_ids=True)
    fast = renderer.render(scene, "abuffer", samples=samples, subsample_ids=True)
    assert_same_frames(textbook, fast)
    assert textbook.source["subsample_ids"].shape[2] == samples
    np.testing.assert_array_equal(textbook.source["subsample_ids"], fast.source["subsample_ids"])


# screen x = world x + 4, y = 4 - world y (ortho_camera), the eye at world z = 5: an opaque
# triangle whose vertical edge halves column 4, and three transparent layers over rows 5-7
STRUCTURE_SCENE = """
[render]
method = "abuffer"
samples = 16

[[materials]]
name = "opaque"
ka = 1.0

[[materials]]
name = "glass"
ka = 1.0
kt = 0.5

[[meshes]]
name = "opaque"
material = "opaque"
vertices = [[-4.0, 4.0, 0.0], [0.5, -0.5, 0.0], [0.5, 4.0, 0.0]]
faces = [[0, 1, 2]]
""" + "".join(f"""
[[meshes]]
name = "layer {k}"
material = "glass"
vertices = [[-4.0, -1.0, {z}], [-4.0, -4.0, {z}], [4.0, -1.0, {z}]]
faces = [[0, 1, 2]]
""" for k, z in enumerate((1.0, 0.0, -1.0)))


def test_the_accumulation_buffer_s_depth_field_and_fragment_lists(make_scene, monkeypatch):
    scene = make_scene(ortho_camera(), STRUCTURE_SCENE)
    frame, (_, (lists, _, _)) = recorded_lists(monkeypatch, scene)
    assert_same_frames(frame, renderer.render(scene, "abuffer"))
    buffer = lists.buffer
    assert buffer.dtype == abuffer_textbook.ACCUMULATION and lists.fragments.dtype == abuffer_textbook.FRAGMENT

    # one opaque surface over all of pixel (3, 0): depth field >= 0, its depth, a list of one
    pixel = buffer[0, 3]
    assert pixel["depth"] >= 0.0 and pixel["length"] == 1
    (only,) = lists.pixel(3, 0)
    assert pixel["head"] >= 0 and only["next"] == -1
    assert pixel["depth"] == only["depth"] == pytest.approx(5.0)
    assert lists.coverage_fraction(only) == 1.0
    np.testing.assert_array_equal(only["opacity"], 1.0)

    # the vertical edge at x = 4.5 halves pixel (4, 1): half its subsamples, half its area
    (cut,) = lists.pixel(4, 1)
    assert 0.0 < lists.coverage_fraction(cut) < 1.0
    assert lists.coverage_fraction(cut) == int(cut["coverage"]).bit_count() / 16 == 0.5
    assert buffer[1, 4]["depth"] >= 0.0  # still one surface, part of the pixel

    # three transparent layers over pixel (1, 5): depth field < 0 and a list of three,
    # linked from the layer drawn last (the farthest, world z = -1) to the first
    pixel = buffer[5, 1]
    assert pixel["depth"] < 0.0 and pixel["length"] == 3
    layers = lists.pixel(1, 5)
    assert len(layers) == 3 and layers[-1]["next"] == -1
    assert [f["surface"] for f in layers] == sorted((f["surface"] for f in layers), reverse=True)
    np.testing.assert_allclose([f["depth"] for f in layers], [6.0, 5.0, 4.0])
    for fragment in layers:
        assert lists.coverage_fraction(fragment) == 1.0
        np.testing.assert_array_equal(fragment["opacity"], 0.5)

    # nothing over pixel (7, 3): no list, the farthest depth
    assert buffer[3, 7]["length"] == 0 and buffer[3, 7]["head"] == -1 and buffer[3, 7]["depth"] == np.inf
