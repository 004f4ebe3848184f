"""The Embree reference: same question, same answer, independently obtained."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.references import embree

from crossrender import renderer, scenes

EDGE_PX = 1e-3
TIE = 1e-5


def projected_triangles(scene, ids):
    """Screen-space vertices (N, 3, 2) of the triangles named by surface ids (float64)."""
    cam = scene.camera
    w = cam.eye - cam.target
    w /= np.linalg.norm(w)
    u = np.cross(cam.up, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    out = np.zeros((len(ids), 3, 2))
    for k, surface in enumerate(ids):
        mesh = scene.meshes[int(surface) >> 32]
        p = mesh.vertices[mesh.triangles[int(surface) & 0xFFFFFFFF]] - cam.eye
        x, y, z = p @ u, p @ v, p @ w
        if cam.projection == "perspective":
            f = 1.0 / np.tan(np.radians(cam.fov_y) / 2)
            xn, yn = f / cam.aspect * x / -z, f * y / -z
        else:
            h = cam.ortho_height / 2
            xn, yn = x / (h * cam.aspect), y / h
        out[k, :, 0] = (xn + 1) / 2 * cam.width
        out[k, :, 1] = (1 - yn) / 2 * cam.height
    return out


def edge_distance(points, tris):
    """Pixel distance from each point (N, 2) to the nearest edge of its triangle (N, 3, 2)."""
    best = np.full(len(points), np.inf)
    for k in range(3):
        a, b = tris[:, k], tris[:, (k + 1) % 3]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def classify(scene, z, e):
    differ = z.ids != e.ids
    rows, cols = np.nonzero(differ)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=1).astype(float)
    near_edge = np.zeros(len(rows), dtype=bool)
    for frame in (z, e):
        surfaces = frame.ids[rows, cols]
        has = surfaces >= 0
        if has.any():
            d = edge_distance(centres[has], projected_triangles(scene, surfaces[has]))
            near_edge[np.flatnonzero(has)] |= d < EDGE_PX
    both = (z.ids[rows, cols] >= 0) & (e.ids[rows, cols] >= 0)
    tie = np.zeros(len(rows), dtype=bool)
    tie[both] = np.abs(z.depth[rows, cols][both] - e.depth[rows, cols][both]) <= TIE * z.depth[rows, cols][both]
    return len(rows), int(near_edge.sum()), int((tie & ~near_edge).sum()), int((~near_edge & ~tie).sum())


@pytest.mark.parametrize("path", scenes.bundled_scenes(), ids=lambda p: p.stem)
def test_embree_ids_and_depth_equal_the_depth_buffer_on_bundled_scenes(path):
    scene = scenes.load(path)
    z = renderer.render(scene, "zbuffer")
    e = embree.render(scene)
    differ, near_edge, ties, unexplained = classify(scene, z, e)
    print(f"{scene.name}: {differ} pixels differ ({near_edge} within {EDGE_PX} px of an edge, {ties} ties)")
    assert unexplained == 0
    same = (z.ids == e.ids) & (z.ids >= 0)
    np.testing.assert_allclose(e.depth[same], z.depth[same], rtol=1e-5)
    assert e.radiance is None and e.ids.dtype == np.int64
    assert {"geometry copy", "bvh build", "ray generation", "tracing"} <= set(e.timings)


def test_a_scene_translated_by_1e5_keeps_its_ids_and_depths():
    scene = scenes.load(scenes.library_dir() / "spheres-ka-kd.toml")
    shift = np.array([1e5, -1e5, 1e5])
    moved = dataclasses.replace(
        scene,
        camera=dataclasses.replace(scene.camera, eye=scene.camera.eye + shift, target=scene.camera.target + shift),
        meshes=[dataclasses.replace(m, vertices=m.vertices + shift) for m in scene.meshes],
        lights=[dataclasses.replace(l, position=None if l.position is None else l.position + shift) for l in scene.lights],
    )
    a, b = embree.render(scene), embree.render(moved)
    np.testing.assert_array_equal(a.ids, b.ids)
    hit = a.ids >= 0
    np.testing.assert_allclose(b.depth[hit], a.depth[hit], rtol=1e-6)


def test_culled_back_faces_are_passed_like_the_renderer_does():
    # from inside a closed box every face is a back face: nothing is visible
    text = """
    name = "inside"
    [camera]
    eye = [0.2, 0.1, 0.3]
    target = [0.0, 0.0, -1.0]
    width = 16
    height = 16
    near = 0.01
    [[materials]]
    name = "m"
    [[meshes]]
    name = "cube"
    material = "m"
    closed = true
    box = { min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
    """
    frame = embree.render(scenes.loads(text.replace("\n    ", "\n")))
    assert (frame.ids == -1).all() and frame.counters["recast_past_culled_back_faces"] == 256
    opened = embree.render(scenes.loads(text.replace("\n    ", "\n").replace("closed = true", "closed = false")))
    assert (opened.ids >= 0).all()


def test_near_and_far_planes_bound_what_is_visible():
    text = """
    name = "planes"
    [camera]
    eye = [0.0, 0.0, 0.0]
    target = [0.0, 0.0, -1.0]
    projection = "orthographic"
    ortho_height = 4.0
    width = 16
    height = 4
    near = 1.0
    far = 9.0
    [[materials]]
    name = "m"
    [[meshes]]
    name = "ramp"
    material = "m"
    vertices = [[-8.0, -2.0, 0.0], [8.0, -2.0, -10.0], [8.0, 2.0, -10.0], [-8.0, 2.0, 0.0]]
    faces = [[0, 1, 2, 3]]
    """
    scene = scenes.loads(text.replace("\n    ", "\n"))
    e, z = embree.render(scene), renderer.render(scene, "zbuffer")
    np.testing.assert_array_equal(e.ids >= 0, z.ids >= 0)
    np.testing.assert_allclose(e.depth[e.ids >= 0], z.depth[z.ids >= 0], rtol=1e-6)


@pytest.mark.parametrize("samples", [4, 16])
def test_centre_only_traces_the_reported_subsample_alone(samples):
    scene = scenes.load(scenes.library_dir() / "abuffer-slivers.toml")
    full = embree.render(scene, samples=samples)
    alone = embree.render(scene, samples=samples, centre_only=True)
    assert alone.counters["rays"] * samples == full.counters["rays"]
    assert "subsample_ids" not in alone.source
    np.testing.assert_array_equal(alone.ids, full.ids)
    np.testing.assert_array_equal(alone.depth, full.depth)
    np.testing.assert_array_equal(alone.normal, full.normal)
    # and it is not simply the pixel centre: the 4x4 grid's reported subsample is off-centre
    assert not np.array_equal(alone.depth, embree.render(scene).depth)


def test_subsample_mode_hits_exactly_the_abuffer_subsamples():
    from crossrender.renderer import geometry
    from crossrender.renderer.abuffer import _edges_of, pixel_mask
    from crossrender.renderer.camera import view_of
    from crossrender.renderer.scanline import polygon_table
    from crossrender.renderer.stages import triangle_soup
    from crossrender.scenes.sampling import subsample_offsets

    scene = scenes.load(scenes.library_dir() / "abuffer-slivers.toml")
    samples = 16
    e = embree.render(scene, samples=samples)
    sub = e.source["subsample_ids"]
    assert sub.shape == (scene.camera.height, scene.camera.width, samples)
    # the A-buffer's masks of the front-most triangle (the slivers lie at distinct depths)
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    screen, q, source, *_ = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    plane, bounds, vertices, _ = polygon_table(screen, q, view.width, view.height)
    offsets = subsample_offsets(samples)
    full = np.uint64((1 << samples) - 1)
    agree = total = 0
    depth_order = np.argsort([-np.mean(soup.view_vertices[soup.triangles[t], 2]) for t in source])  # near first
    for j in range(view.height):
        for i in range(view.width):
            for k in range(samples):
                expected = -1
                for r in depth_order:
                    if int(pixel_mask(_edges_of(vertices, r), i, j, offsets, full)) >> k & 1:
                        expected = int(soup.ids[source[r]])
                        break
                total += 1
                agree += expected == sub[j, i, k]
    assert agree / total > 0.999, (agree, total)


def test_threads_do_not_change_the_answer():
    scene = scenes.load(scenes.library_dir() / "coloured-lights.toml")
    one, many = embree.render(scene, threads=1), embree.render(scene, threads=4)
    np.testing.assert_array_equal(one.ids, many.ids)
    np.testing.assert_array_equal(one.depth, many.depth)


def sphere_scene(light_toml, subdivisions=7):
    return scenes.loads(f"""
name = "sphere-over-plane"
[camera]
eye = [0.0, 10.0, 0.1]
target = [0.0, 0.0, 0.0]
[[materials]]
name = "m"
[[meshes]]
name = "ball"
material = "m"
closed = true
sphere = {{ center = [0.0, 2.0, 0.0], radius = 1.0, subdivisions = {subdivisions} }}
[[meshes]]
name = "floor"
material = "m"
quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [20.0, 20.0] }}
{light_toml}
""")


def test_shadow_rays_give_the_analytic_sphere_shadow_away_from_its_boundary():
    scene = sphere_scene('[[lights]]\ntype = "directional"\ndirection = [0.3, -1.0, 0.2]\nintensity = 1.0')
    light = scene.lights[0]
    rng = np.random.default_rng(1)
    points = np.column_stack([rng.uniform(-3, 3, 20000), np.zeros(20000), rng.uniform(-3, 3, 20000)])
    s = embree.shadow_factor(scene, points, light, normals=np.tile([0.0, 1.0, 0.0], (len(points), 1)))
    to_light = -light.direction / np.linalg.norm(light.direction)
    c = np.array([0.0, 2.0, 0.0])
    along = (c - points) @ to_light
    closest = np.linalg.norm((c - points) - along[:, None] * to_light, axis=1)
    decided = np.abs(closest - 1.0) > 1e-4
    analytic = (closest < 1.0) & (along > 0)
    assert analytic[decided].sum() > 1000
    np.testing.assert_array_equal(s[decided, 0] == 0.0, analytic[decided])
    np.testing.assert_array_equal(s[decided & ~analytic, 0], 1.0)


LIGHTS = {
    "point": '[[lights]]\ntype = "point"\nposition = [4.0, 0.6, 0.0]\nintensity = 1.0',
    "spot": '[[lights]]\ntype = "spot"\nposition = [4.0, 0.6, 0.0]\ndirection = [-1.0, -0.1, 0.0]\nintensity = 1.0\ncutoff = 80.0',
    "directional": '[[lights]]\ntype = "directional"\ndirection = [-1.0, -0.087, 0.0]\nintensity = 1.0',
}


@pytest.mark.parametrize("kind", sorted(LIGHTS))
def test_no_acne_and_contact_shadows_for_every_light_type(kind):
    # a box standing on the floor, lit at a grazing angle (about 5 degrees)
    scene = scenes.loads(f"""
name = "contact"
[camera]
eye = [0.0, 5.0, 5.0]
target = [0.0, 0.0, 0.0]
[[materials]]
name = "m"
[[meshes]]
name = "floor"
material = "m"
quad = {{ center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [20.0, 20.0] }}
[[meshes]]
name = "block"
material = "m"
closed = true
box = {{ min = [-0.5, 0.0, -0.5], max = [0.5, 1.0, 0.5] }}
{LIGHTS[kind]}
""")
    light = scene.lights[0]
    rng = np.random.default_rng(2)
    floor = np.column_stack([rng.uniform(-8, 8, 5000), np.zeros(5000), rng.uniform(-8, 8, 5000)])
    up = np.tile([0.0, 1.0, 0.0], (len(floor), 1))
    # no acne: floor points away from the block's shadow are fully lit
    far_side = floor[:, 0] > 0.6
    s = embree.shadow_factor(scene, floor[far_side], light, normals=up[far_side])
    np.testing.assert_array_equal(s, 1.0)
    # contact: just beside the block on the light's side lit, just behind it shadowed
    lit_side = np.array([[0.5 + 1e-3, 0.0, 0.0], [0.5 + 1e-3, 0.0, 0.3]])
    dark_side = np.array([[-0.5 - 1e-3, 0.0, 0.0], [-0.5 - 1e-3, 0.0, 0.3]])
    n2 = np.tile([0.0, 1.0, 0.0], (2, 1))
    np.testing.assert_array_equal(embree.shadow_factor(scene, lit_side, light, normals=n2), 1.0)
    np.testing.assert_array_equal(embree.shadow_factor(scene, dark_side, light, normals=n2), 0.0)
    # the block's own lit face does not shadow itself
    face = np.array([[0.5, 0.5, 0.0], [0.5, 0.9, -0.4]])
    np.testing.assert_array_equal(embree.shadow_factor(scene, face, light, normals=np.tile([1.0, 0.0, 0.0], (2, 1))), 1.0)


def test_transparent_occluders_multiply_their_kt_and_the_receiver_is_excluded():
    scene = scenes.loads("""
name = "panes"
[camera]
eye = [0.0, 0.0, 10.0]
target = [0.0, 0.0, 0.0]
[[materials]]
name = "a"
kt = [0.5, 0.25, 0.8]
[[materials]]
name = "b"
kt = 0.4
[[materials]]
name = "floor"
[[meshes]]
name = "pane-a"
material = "a"
quad = { center = [0.0, 0.0, 2.0], normal = [0.0, 0.0, 1.0], size = [4.0, 4.0] }
[[meshes]]
name = "pane-b"
material = "b"
quad = { center = [0.0, 0.0, 1.0], normal = [0.0, 0.0, 1.0], size = [4.0, 4.0] }
[[meshes]]
name = "floor"
material = "floor"
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0], size = [8.0, 8.0] }
[[lights]]
type = "point"
position = [0.0, 0.0, 5.0]
intensity = 1.0
""")
    light = scene.lights[0]
    s = embree.shadow_factor(scene, np.array([[0.1, 0.2, 0.0], [0.1, 0.2, 1.0], [0.1, 0.2, 2.0]]), light,
                             normals=np.tile([0.0, 0.0, 1.0], (3, 1)))
    np.testing.assert_allclose(s[0], [0.5 * 0.4, 0.25 * 0.4, 0.8 * 0.4])  # floor: behind both
    np.testing.assert_allclose(s[1], [0.5, 0.25, 0.8])  # pane B: behind A only
    np.testing.assert_allclose(s[2], [1.0, 1.0, 1.0])  # pane A: nothing in front
