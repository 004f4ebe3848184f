"""Property-based tests over random scenes and cameras, for every visible-surface method
and both references: no NaN or Inf, determinism, invariances, watertightness, energy.

CI runs a fixed, seeded set of examples (tests/conftest.py's "ci" profile); `pytest
--slow` runs many more random ones.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from crossrender.comparisons import visibility
from crossrender.references import embree, mitsuba
from hypothesis import assume, given
from hypothesis import strategies as st

from crossrender import renderer, scenes
from tests.llvm import LLVM

from .strategies import camera, scene_text

METHODS = ("zbuffer", "scanline", "abuffer")


def _renders(scene, with_mitsuba=True):
    frames = {m: renderer.render(scene, m) for m in METHODS}
    frames["embree"] = embree.render(scene)
    if with_mitsuba and LLVM:
        frames["mitsuba"] = mitsuba.render(scene, effects=set(frames["zbuffer"].effects["simulated"]))
    return frames


def _classify(scene, name, a, b):
    """Ids compared where each renderer reports them: the A-buffer's antialiased ids are
    those of the subsample nearest the pixel centre."""
    offsets = None
    samples = int(a.counters.get("samples", 1) or 1) if name == "abuffer" else 1
    if samples > 1:
        from crossrender.scenes.sampling import centre_subsample, subsample_offsets

        offsets = subsample_offsets(samples)[centre_subsample(samples)][None, :]
    return visibility.classify(scene, a.ids, b.ids, a.depth, b.depth, sample_offsets=offsets)


def _untied(result) -> np.ndarray:
    """Pixels where the classification found no tie of any kind (radiance is compared there)."""
    return result.classes == visibility.AGREE


def translated(scene, offset):
    offset = np.asarray(offset, dtype=np.float64)
    meshes = [dataclasses.replace(m, vertices=m.vertices + offset) for m in scene.meshes]
    lights = [dataclasses.replace(l, position=None if l.position is None else np.asarray(l.position) + offset)
              for l in scene.lights]
    cam = dataclasses.replace(scene.camera, eye=scene.camera.eye + offset, target=scene.camera.target + offset)
    return dataclasses.replace(scene, meshes=meshes, lights=lights, camera=cam)


@given(scene_text(transparent=True, shadows=True))
def test_no_nan_or_inf_reaches_a_frame(text):
    scene = scenes.loads(text)
    for name, frame in _renders(scene).items():
        frame.check()  # the Frame's own invariants (finite radiance, +inf depth exactly at background)
        if frame.radiance is not None:
            assert np.all(np.isfinite(frame.radiance)), name
        assert np.all(np.isfinite(frame.depth[frame.ids >= 0])), name


@given(scene_text(transparent=True, shadows=True))
def test_rendering_twice_is_bit_identical(text):
    scene = scenes.loads(text)
    first, second = _renders(scene), _renders(scene)
    for name in first:
        a, b = first[name], second[name]
        assert np.array_equal(a.ids, b.ids), name
        assert np.array_equal(a.depth, b.depth), name
        if a.radiance is not None:
            assert np.array_equal(a.radiance, b.radiance), name


@given(scene_text(), st.tuples(*[st.floats(-200.0, 200.0, allow_nan=False)] * 3))
def test_translating_everything_together_changes_ids_only_within_ties(text, offset):
    _check_translation(text, offset)


COPLANAR_QUADS = """name = "coplanar"
[camera]
eye = [0.4010187889983781, 2.9067372651319343, 0.6245497597178283]
target = [0.0, 0.0, 0.0]
fov_y = 20.0
width = 8
height = 10
[[materials]]
name = "black"
[[materials]]
name = "green"
ka = [0.0, 1.0, 0.0]
[ambient]
intensity = [0.0, 0.25, 0.0]
[[meshes]]
name = "box"
material = "black"
box = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }
[[meshes]]
name = "big"
material = "black"
quad = { center = [0.0, 1.0, 0.0], normal = [1.0, 0.1, 0.0], size = [1.0, 2.0] }
[[meshes]]
name = "small"
material = "green"
quad = { center = [0.0, 1.0, 0.0], normal = [1.0, 0.1, 0.0], size = [1.0, 1.0] }
[[lights]]
type = "point"
position = [0.0, 2.5, 0.0]
intensity = [0.0, 0.0, 0.0]
"""


def test_coplanar_quads_under_the_antialiased_abuffer_stay_ties_when_translated():
    # found by the translation property (--slow): two coplanar quads z-fight, and the
    # A-buffer's subsamples flip between them when everything moves by 1; the pixel's
    # reported id is its centre subsample's, so the tie is judged there
    _check_translation(COPLANAR_QUADS, (0.0, 0.0, 1.0))


def _check_translation(text, offset):
    scene = scenes.loads(text)
    moved = translated(scene, offset)
    before, after = _renders(scene), _renders(moved)
    for name in before:
        a, b = before[name], after[name]
        result = _classify(scene, name, a, b)
        assert result.agreement_up_to_ties == 1.0, (name, result.counts)
        same = (a.ids == b.ids) & (a.ids >= 0) & _untied(result)
        if name == "abuffer":
            # an antialiased pixel averages subsamples, any of which may sit on a tie that
            # the centre subsample does not show: its radiance is compared where no depth
            # tie exists anywhere in the frame
            same &= result.counts["depth_tie"] == 0
        if a.radiance is not None and same.any():
            x, y = a.radiance[same].astype(np.float64), b.radiance[same].astype(np.float64)
            floor = 1e-3 * max(float(np.abs(x).max()), 1e-6)
            rel = np.abs(x - y) / np.maximum(np.abs(x), floor)
            # float64 shading; Mitsuba and Embree work camera-relative in float32
            assert np.quantile(rel, 0.999) <= (1e-4 if name == "mitsuba" else 1e-6), (name, rel.max())


@given(scene_text(), st.randoms(use_true_random=False))
def test_reordering_triangles_changes_ids_only_through_the_permutation(text, rng):
    scene = scenes.loads(text)
    permutations, meshes = [], []
    for mesh in scene.meshes:
        order = list(range(len(mesh.triangles)))
        rng.shuffle(order)
        permutations.append(np.asarray(order, dtype=np.int64))
        meshes.append(dataclasses.replace(mesh, triangles=mesh.triangles[order]))
    shuffled = dataclasses.replace(scene, meshes=meshes)
    before, after = _renders(scene), _renders(shuffled)
    for name in before:
        a, b = before[name], after[name]
        ids = b.ids.copy()
        hit = ids >= 0
        mesh, triangle = ids[hit] >> 32, ids[hit] & 0xFFFFFFFF
        original = np.array([permutations[m][t] for m, t in zip(mesh, triangle)], dtype=np.int64)
        ids[hit] = (mesh << 32) | original
        result = _classify(scene, name, a, dataclasses.replace(b, ids=ids))
        assert result.agreement_up_to_ties == 1.0, (name, result.counts)


@given(scene_text(transparent=True, shadows=True))
def test_no_radiance_exceeds_the_bound_the_lights_and_coefficients_imply(text):
    scene = scenes.loads(text)
    ambient = np.asarray(scene.ambient, dtype=np.float64)
    lights = sum((np.asarray(l.intensity, dtype=np.float64) for l in scene.lights), np.zeros(3))
    # f(d) <= 1, N.L <= 1, spec <= 1, W <= 1, S <= 1, and compositing is a convex mix
    reflect = max(float(np.max(np.asarray(m.ka) * ambient + (np.asarray(m.kd) + np.asarray(m.ks)) * lights))
                  for m in scene.materials.values())
    bound = max(reflect, float(np.max(scene.render.background)))
    for name, frame in _renders(scene).items():
        if frame.radiance is not None:
            assert float(frame.radiance.max()) <= bound * (1 + 1e-5) + 1e-7, name
            assert float(frame.radiance.min()) >= 0.0, name


@st.composite
def closed_mesh_scene(draw):
    cam = draw(camera())
    eye = cam["eye"]
    if draw(st.booleans()):
        geometry = f"sphere = {{ center = [0, 0, 0], radius = {draw(st.floats(0.5, 2.0))}, subdivisions = {draw(st.integers(0, 3))} }}"
    else:
        half = [draw(st.floats(0.3, 1.5)) for _ in range(3)]
        geometry = f"box = {{ min = {[-h for h in half]}, max = {half} }}"
    return (f'name = "closed"\n[camera]\neye = {list(eye)}\ntarget = [0.0, 0.0, 0.0]\nfov_y = {cam["fov"]}\n'
            f'width = {cam["width"]}\nheight = {cam["height"]}\n'
            '[[materials]]\nname = "m"\nkd = [0.5, 0.5, 0.5]\n'
            f'[[meshes]]\nname = "solid"\nmaterial = "m"\nclosed = true\n{geometry}\n'
            '[[lights]]\ntype = "directional"\ndirection = [-0.3, -1.0, -0.2]\nintensity = [1, 1, 1]\n')


@given(closed_mesh_scene())
def test_a_closed_mesh_from_outside_has_no_hole_and_no_pixel_covered_twice(text):
    scene = scenes.loads(text)
    assume(np.linalg.norm(scene.camera.eye) > 2.0 * np.abs(scene.meshes[0].vertices).max() + 0.2)
    from crossrender.scenes.sampling import centre_subsample, subsample_offsets

    reference = embree.render(scene)
    for method, samples in (("zbuffer", 1), ("scanline", 1), ("abuffer", 1), ("abuffer", 16)):
        frame = renderer.render(scene, method, samples=samples)
        ref, offsets = reference, None
        if samples > 1:  # the A-buffer reports the subsample nearest the centre: compare like with like
            ref = embree.render(scene, samples=samples)
            offsets = subsample_offsets(samples)[centre_subsample(samples)][None, :]
        result = visibility.classify(scene, frame.ids, ref.ids, frame.depth, ref.depth, sample_offsets=offsets)
        # a hole would be "missing" (background where Embree sees the mesh) away from an edge
        assert result.counts["missing"] == 0 and result.counts["unexpected"] == 0, (method, samples, result.counts)
    zbuffer = renderer.render(scene, "zbuffer")
    # every covered pixel centre lies in exactly one front face of a closed mesh
    assert zbuffer.counters["fragments"] == zbuffer.counters["pixels_covered"]
