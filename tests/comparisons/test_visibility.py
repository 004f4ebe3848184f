"""Visibility comparison: every disagreement is a tie, a reference crack, or a real error."""

from __future__ import annotations

import dataclasses
import json
import textwrap

import numpy as np
import pytest
from crossrender.comparisons.visibility import (
    CLASSES,
    LEGEND,
    VISIBILITY_TOLERANCES,
    class_image,
    classify,
    depth_error,
)
from crossrender.references import embree
from crossrender.scenes.sampling import GRIDS, subsample_offsets

from crossrender import renderer, scenes

CODE = {name: k for k, name in enumerate(CLASSES)}
MATERIAL = """
[[materials]]
name = "m"
"""


def ortho(width=8, height=8, eye_z=5.0) -> str:
    """Looking down -z with one scene unit per pixel: screen x = world x + width/2,
    screen y = height/2 - world y."""
    return f"""
    [camera]
    eye = [0.0, 0.0, {eye_z}]
    target = [0.0, 0.0, {eye_z - 1.0}]
    projection = "orthographic"
    ortho_height = {float(height)}
    width = {width}
    height = {height}
    """


def mesh(name, vertices, faces) -> str:
    return f"""
    [[meshes]]
    name = "{name}"
    material = "m"
    vertices = {json.dumps([[float(c) for c in v] for v in vertices])}
    faces = {json.dumps(faces)}
    """


def rect(name, x0, x1, y0, y1, z=lambda x, y: 0.0, faces=([0, 1, 2], [0, 2, 3])) -> str:
    """A rectangle as two triangles split along the diagonal (x0, y0)-(x1, y1)."""
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return mesh(name, [(x, y, z(x, y)) for x, y in corners], [list(f) for f in faces])


def load(*parts) -> scenes.Scene:
    return scenes.loads('name = "t"\n' + "\n".join(textwrap.dedent(p) for p in parts))


def surface(mesh_index, triangle):
    return (mesh_index << 32) | triangle


def test_identical_ids_all_agree():
    scene = load(ortho(), MATERIAL, rect("q", -2.0, 3.0, -1.0, 2.0))
    ids = embree.render(scene).ids
    result = classify(scene, ids, ids.copy())
    assert result.classes.shape == ids.shape and result.classes.dtype == np.uint8
    assert (result.classes == CODE["agree"]).all()
    assert result.counts == {name: (ids.size if name == "agree" else 0) for name in CLASSES}
    assert result.covered == int((ids >= 0).sum()) == 15
    assert result.strict_agreement == 1.0 and result.agreement_up_to_ties == 1.0
    assert result.tolerances == dataclasses.asdict(VISIBILITY_TOLERANCES)


def test_nothing_covered_is_full_agreement():
    scene = load(ortho(), MATERIAL, rect("q", 10.0, 12.0, 10.0, 12.0))
    empty = np.full((8, 8), -1, dtype=np.int64)
    result = classify(scene, empty, empty)
    assert result.covered == 0 and result.strict_agreement == 1.0 and result.agreement_up_to_ties == 1.0


def test_swapped_ids_on_a_shared_edge_are_an_edge_tie_and_far_from_it_a_wrong_surface():
    # the diagonal runs from screen (0, 8) to (8, 0): pixel centres with i + j = 7 lie on it
    scene = load(ortho(), MATERIAL, rect("q", -4.0, 4.0, -4.0, 4.0))
    ours = renderer.render(scene, "zbuffer").ids
    assert set(np.unique(ours)) == {surface(0, 0), surface(0, 1)}
    other = {surface(0, 0): surface(0, 1), surface(0, 1): surface(0, 0)}
    ref = ours.copy()
    on_edge, far = (4, 3), (1, 1)  # (row, column); far: 1.5 px from the border, 3.5 from the diagonal
    for pixel in (on_edge, far):
        ref[pixel] = other[int(ours[pixel])]
    result = classify(scene, ours, ref)
    assert result.classes[on_edge] == CODE["edge_tie"]
    assert result.classes[far] == CODE["wrong_surface"]
    assert result.counts["agree"] == 62 and result.counts["edge_tie"] == 1 and result.counts["wrong_surface"] == 1
    assert result.covered == 64
    assert result.strict_agreement == pytest.approx(62 / 64)
    assert result.agreement_up_to_ties == pytest.approx(63 / 64)


def test_a_background_sample_on_the_reference_triangles_edge_is_an_edge_tie():
    # a triangle whose hypotenuse passes through pixel centres (i + j = 7)
    scene = load(ortho(), MATERIAL, rect("q", -4.0, 4.0, -4.0, 4.0, faces=([0, 1, 2],)))
    ref = renderer.render(scene, "zbuffer").ids
    ours = ref.copy()
    ours[4, 3] = -1  # on the hypotenuse
    ours[6, 5] = -1  # inside, 1.4 px from it
    result = classify(scene, ours, ref)
    assert result.classes[4, 3] == CODE["edge_tie"]
    assert result.classes[6, 5] == CODE["missing"]


def tilted(x, y):
    return 0.3 * x - 0.2 * y


PERSPECTIVE = """
[camera]
eye = [0.7, 0.4, 6.0]
target = [0.0, 0.0, 0.0]
fov_y = 40.0
width = 48
height = 40
"""


def only(scene, keep):
    """The same scene with every mesh but `keep` moved out of view: mesh and triangle
    indices stay, so the ids are those of `keep` alone."""
    away = [m if k == keep else dataclasses.replace(m, vertices=m.vertices + 1e3) for k, m in enumerate(scene.meshes)]
    return dataclasses.replace(scene, meshes=away)


@pytest.mark.parametrize("offset, expected", [(0.0, "depth_tie"), (0.01, "wrong_surface")], ids=["coplanar", "apart"])
def test_z_fighting_coplanar_quads_are_depth_ties(offset, expected):
    scene = load(PERSPECTIVE, MATERIAL, rect("a", -2.0, 1.0, -2.0, 1.0, z=tilted),
                 rect("b", -1.0, 2.0, -1.0, 2.0, z=lambda x, y: tilted(x, y) + offset))
    ours = renderer.render(scene, "zbuffer").ids
    disagreements = 0
    for keep in (0, 1):
        alone = renderer.render(only(scene, keep), "zbuffer").ids
        # the reference that picked the other surface wherever both overlap
        ref = np.where((ours >= 0) & (alone >= 0), alone, ours)
        result = classify(scene, ours, ref)
        differ = ours != ref
        disagreements += int(differ.sum())
        names = {CLASSES[c] for c in np.unique(result.classes[differ])}
        assert names <= {expected, "edge_tie"}, names
        if differ.any():
            assert result.counts[expected] > 0.8 * differ.sum()
    assert disagreements > 50  # the overlap really was z-fought


def test_reference_misses_inside_a_mesh_are_cracks_but_not_at_its_silhouette():
    scene = load(ortho(), MATERIAL, rect("big", -6.0, 6.0, -6.0, 6.0), rect("small", -2.0, 2.0, -2.0, 2.0, z=lambda x, y: 1.0))
    ours = renderer.render(scene, "zbuffer").ids
    assert (ours[2:6, 2:6] >> 32 == 1).all() and (ours[0] >> 32 == 0).all()
    ref = ours.copy()
    inside, corner, border, silhouette = (3, 3), (0, 0), (7, 3), (5, 4)
    for pixel in (inside, corner, border, silhouette):
        ref[pixel] = -1
    result = classify(scene, ours, ref)
    assert result.classes[inside] == CODE["reference_crack"]  # the small quad all around
    assert result.classes[corner] == CODE["reference_crack"]  # 3 neighbours, all the big quad
    assert result.classes[border] == CODE["reference_crack"]  # 5 neighbours
    # ours sees the small quad but the reference sees the big one below: no crack of "small"
    assert result.classes[silhouette] == CODE["unexpected"]
    assert result.agreement_up_to_ties == pytest.approx(63 / 64)


def test_two_adjacent_misses_are_not_cracks_and_our_own_misses_are_never_excused():
    scene = load(ortho(), MATERIAL, rect("big", -6.0, 6.0, -6.0, 6.0))
    ids = renderer.render(scene, "zbuffer").ids
    ref = ids.copy()
    ref[3, 2] = ref[3, 3] = -1
    ours = ids.copy()
    ours[5, 5] = -1
    result = classify(scene, ours, ref)
    assert result.classes[3, 2] == result.classes[3, 3] == CODE["unexpected"]
    assert result.classes[5, 5] == CODE["missing"]


@pytest.mark.filterwarnings("error")
def test_a_triangle_through_the_near_plane_is_clipped_and_its_cut_is_an_edge():
    # a floor at y = -0.1 from behind the eye to far ahead; fov 90 and near 0.2 put its cut
    # by the near plane at y_ndc = -0.5, i.e. exactly on the centres of row 7 of 10
    scene = load("""
    [camera]
    eye = [0.0, 0.0, 0.0]
    target = [0.0, 0.0, -1.0]
    fov_y = 90.0
    width = 10
    height = 10
    near = 0.2
    """, MATERIAL, mesh("floor", [(-100.0, -0.1, 5.0), (100.0, -0.1, 5.0), (0.0, -0.1, -200.0)], [[0, 1, 2]]))
    floor = surface(0, 0)
    ours = renderer.render(scene, "zbuffer").ids
    assert (ours[5:7] == floor).all() and (ours[8:] == -1).all()
    ref = ours.copy()
    ref[7] = np.where(ours[7] == -1, floor, -1)
    ref[8, 3] = floor  # a whole pixel nearer than the near plane: no tie
    ref[5, 4] = -1  # in the visible floor, half a pixel from its far edges, the sky above: no crack
    result = classify(scene, ours, ref)
    assert (result.classes[7] == CODE["edge_tie"]).all()
    assert result.classes[8, 3] == CODE["missing"]
    assert result.classes[5, 4] == CODE["unexpected"]
    assert np.isfinite(result.strict_agreement) and np.isfinite(result.agreement_up_to_ties)


@pytest.mark.filterwarnings("error")
def test_orthographic_triangles_crossing_the_near_plane_stay_finite():
    scene = load(ortho(eye_z=0.0), MATERIAL, mesh("wedge", [(-3.0, -3.0, 4.0), (3.0, -3.0, 4.0), (0.0, 3.0, -8.0)], [[0, 1, 2]]))
    ours = renderer.render(scene, "zbuffer").ids
    assert (ours >= 0).any()
    ref = np.full_like(ours, -1)
    result = classify(scene, ours, ref)
    differ = ours != ref
    assert set(np.unique(result.classes[differ])) <= {CODE["edge_tie"], CODE["unexpected"], CODE["reference_crack"]}


REAL = ["shadows-sphere-directional", "cornell-box", "backface-polyhedron"]


def zbuffer_against_embree(path):
    scene = scenes.load(path)
    ours, ref = renderer.render(scene, "zbuffer"), embree.render(scene)
    return scene, classify(scene, ours.ids, ref.ids, ours.depth, ref.depth)


@pytest.mark.parametrize("name", REAL)
def test_the_depth_buffer_agrees_with_embree_up_to_ties(name):
    scene, result = zbuffer_against_embree(scenes.library_dir() / f"{name}.toml")
    print(name, {k: v for k, v in result.counts.items() if v})
    assert result.agreement_up_to_ties == 1.0, result.counts
    assert result.counts["agree"] + result.counts["edge_tie"] == scene.camera.width * scene.camera.height
    assert result.depth["count"] > 0 and result.depth["p99"] < 1e-6  # Embree's float32 depth


@pytest.mark.slow
@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_every_bundled_scene_agrees_with_embree_up_to_ties(path):
    _, result = zbuffer_against_embree(path)
    assert result.agreement_up_to_ties == 1.0, result.counts


def supersampled_ids(scene, samples):
    """Per-subsample ids of the depth buffer: a render nx x ny times larger puts its pixel
    centres exactly on the subsample grid of scenes.sampling, numbered a + nx * b."""
    nx, ny = GRIDS[samples]
    camera = scene.camera
    big = dataclasses.replace(scene, camera=dataclasses.replace(camera, width=camera.width * nx, height=camera.height * ny))
    ids = renderer.render(big, "zbuffer").ids
    return ids.reshape(camera.height, ny, camera.width, nx).transpose(0, 2, 1, 3).reshape(camera.height, camera.width, samples)


@pytest.mark.parametrize("name, samples", [("abuffer-slivers", 16), ("scanline-cyclic-overlap", 4)])
def test_per_subsample_ids_agree_with_embree_subsamples(name, samples):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    ours = supersampled_ids(scene, samples)
    ref = embree.render(scene, samples=samples).source["subsample_ids"]
    assert ours.shape == ref.shape == (scene.camera.height, scene.camera.width, samples)
    result = classify(scene, ours, ref)
    assert result.classes.shape == ours.shape
    assert sum(result.counts.values()) == ours.size
    assert result.agreement_up_to_ties == 1.0, result.counts
    assert class_image(result).shape == (scene.camera.height, scene.camera.width, 3)


def test_subsample_positions_decide_the_tie():
    # 2x2 subsamples of pixel (row 4, column 3): (0.75, 0.25) lies on the diagonal i + j = 8
    # in screen units, (0.25, 0.25) a third of a pixel off it (the centre is on it too)
    scene = load(ortho(), MATERIAL, rect("q", -4.0, 4.0, -4.0, 4.0))
    ours = supersampled_ids(scene, 4)
    other = {surface(0, 0): surface(0, 1), surface(0, 1): surface(0, 0)}
    ref = ours.copy()
    for k in (0, 1):
        ref[4, 3, k] = other[int(ours[4, 3, k])]
    result = classify(scene, ours, ref, sample_offsets=subsample_offsets(4))
    assert result.classes[4, 3, 1] == CODE["edge_tie"]
    assert result.classes[4, 3, 0] == CODE["wrong_surface"]
    assert result.covered == 256
    assert tuple(class_image(result)[4, 3]) == LEGEND["wrong_surface"]  # a pixel shows its worst sample
    # the same ids judged at the pixel centre for every subsample: both are ties
    centres = np.full((4, 2), 0.5)
    assert (classify(scene, ours, ref, sample_offsets=centres).classes[4, 3, :2] == CODE["edge_tie"]).all()


def test_pixel_ids_sampled_off_centre_are_judged_at_their_sample():
    # an A-buffer Frame's ids are those of one subsample: (H, W) ids with a (1, 2) offset
    scene = load(ortho(), MATERIAL, rect("q", -4.0, 4.0, -4.0, 4.0))
    ours = renderer.render(scene, "zbuffer").ids
    ref = ours.copy()
    ref[4, 3] = surface(0, 0) if ours[4, 3] == surface(0, 1) else surface(0, 1)
    assert classify(scene, ours, ref).classes[4, 3] == CODE["edge_tie"]
    off_centre = classify(scene, ours, ref, sample_offsets=np.array([[0.25, 0.25]]))
    assert off_centre.classes.shape == (8, 8)
    assert off_centre.classes[4, 3] == CODE["wrong_surface"]


def test_class_image_uses_the_legend():
    assert tuple(LEGEND) == CLASSES
    assert len(set(LEGEND.values())) == len(CLASSES)
    n = len(CLASSES)
    scene = load(ortho(width=n, height=1), MATERIAL, rect("q", -9.0, 9.0, -9.0, 9.0))
    result = classify(scene, np.zeros((1, n), np.int64), np.zeros((1, n), np.int64))
    result.classes[0] = np.arange(n)
    image = class_image(result)
    assert image.dtype == np.uint8 and image.shape == (1, n, 3)
    for k, name in enumerate(CLASSES):
        assert tuple(image[0, k]) == LEGEND[name]


def test_depth_error_on_a_hand_example():
    inf = np.inf
    ref = np.array([[1.0, 2.0, inf], [4.0, 8.0, 3.0]])
    ours = np.array([[1.1, 2.0, inf], [5.0, 8.0, 9.0]])
    mask = np.array([[True, True, True], [True, False, True]])
    mask[1, 2] = False  # a disagreeing pixel: its depth is another surface's
    result = depth_error(ours, ref, mask)
    # errors 0.1, 0, 0.25; background skipped
    assert result["count"] == 3
    assert result["max"] == pytest.approx(0.25)
    assert result["p50"] == pytest.approx(0.1)
    assert result["p99"] == pytest.approx(0.1 + 0.98 * 0.15)
    assert result["p999"] == pytest.approx(0.1 + 0.998 * 0.15)
    empty = depth_error(ours, ref, np.zeros_like(mask))
    assert empty == {"max": None, "p50": None, "p99": None, "p999": None, "count": 0}


def test_bad_input_is_refused():
    scene = load(ortho(), MATERIAL, rect("q", -4.0, 4.0, -4.0, 4.0))
    ids = np.zeros((8, 8), np.int64)
    with pytest.raises(ValueError, match="shape"):
        classify(scene, ids, ids[:4])
    with pytest.raises(ValueError, match="camera"):
        classify(scene, ids[:4], ids[:4])
    bogus = ids.copy()
    bogus[0, 0] = surface(3, 0)
    with pytest.raises(ValueError, match="mesh 3"):
        classify(scene, ids, bogus)
    bogus[0, 0] = surface(0, 7)
    with pytest.raises(ValueError, match="triangle 7"):
        classify(scene, ids, bogus)
    with pytest.raises(ValueError, match="below -1"):
        classify(scene, ids, ids - 2)
    with pytest.raises(ValueError, match="sample_offsets"):
        classify(scene, ids[..., None].repeat(4, 2), ids[..., None].repeat(4, 2), sample_offsets=np.zeros((3, 2)))


def test_thousands_of_disagreements_on_a_megapixel_are_fast():
    import time

    scene = scenes.load(scenes.library_dir() / "spheres-ka-kd.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=1024, height=1024))
    ours = embree.render(scene).ids
    rng = np.random.default_rng(7)
    ref = ours.copy()
    picked = rng.choice(ref.size, 12_000, replace=False)
    ref.flat[picked] = ref.flat[rng.choice(ref.size, len(picked))]
    assert (ours != ref).sum() > 8_000
    start = time.perf_counter()
    result = classify(scene, ours, ref)
    elapsed = time.perf_counter() - start
    assert sum(result.counts.values()) == ours.size
    assert elapsed < 1.0, elapsed


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_a_surface_on_a_clipping_plane_to_float32_precision_is_a_clip_tie(projection):
    near, far = 1.0, 9.0
    camera = f"""
    [camera]
    eye = [0.0, 0.0, 5.0]
    target = [0.0, 0.0, 4.0]
    projection = "{projection}"
    {'ortho_height = 8.0' if projection == 'orthographic' else 'fov_y = 90.0'}
    width = 8
    height = 8
    near = {near}
    far = {far}
    """
    # in front of the near plane by 3e-7 of it (float32 cannot say which side), by 1e-4
    # (it can), and beyond the far plane by 3e-7 of it
    on_near = rect("on-near", -1.0, 1.0, -1.0, 1.0, z=lambda x, y: 5.0 - near * (1.0 - 3e-7))
    off_near = rect("off-near", -1.0, 1.0, -1.0, 1.0, z=lambda x, y: 5.0 - near * (1.0 - 1e-4))
    on_far = rect("on-far", -9.0, 9.0, -9.0, 9.0, z=lambda x, y: 5.0 - far * (1.0 + 3e-7))
    for part, expected in ((on_near, "clip_tie"), (off_near, "unexpected"), (on_far, "clip_tie")):
        scene = load(camera, MATERIAL, part)
        ref = np.full((8, 8), -1, dtype=np.int64)
        ref[4, 4] = surface(0, 0)  # the reference kept it; ours clipped it away
        ours = np.full((8, 8), -1, dtype=np.int64)
        result = classify(scene, ref, ours)
        assert CLASSES[result.classes[4, 4]] == expected, (projection, expected)
        assert result.agreement_up_to_ties == (1.0 if expected == "clip_tie" else 0.0)
