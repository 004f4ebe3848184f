"""The scene's triangle soup (stages.triangle_soup) against the list written out by
numpy as the pipeline defines it: every mesh's vertices made camera-relative and turned
to view space, its triangles, ids, polygons and per-triangle constants in scene order.
Held to the bit, for scenes of several meshes (one kernel call a mesh,
mesh_into_soup.py), of one mesh, and for meshes with and without normals, with
polygons numbered from other than 0, and with NaN vertices."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.renderer.camera import view_of
from crossrender.renderer.stages import triangle_soup
from crossrender.scenes.model import Mesh

from crossrender import scenes


def soup_by_numpy(scene, view) -> dict:
    parts = {k: [] for k in ("vertices", "view_vertices", "normals", "triangles", "has_vertex_normals", "material",
                             "polygon", "ids", "cullable")}
    vertex_offset = polygon_offset = 0
    for index, mesh in enumerate(scene.meshes):
        n, v = len(mesh.triangles), len(mesh.vertices)
        relative = mesh.vertices - view.eye
        r = view.rotation
        dx, dy, dz = relative[:, 0], relative[:, 1], relative[:, 2]
        parts["vertices"].append(relative)
        parts["view_vertices"].append(np.stack([r[k, 0] * dx + r[k, 1] * dy + r[k, 2] * dz for k in range(3)], 1))
        parts["normals"].append(np.zeros((v, 3)) if mesh.normals is None else mesh.normals)
        parts["triangles"].append(mesh.triangles + vertex_offset)
        parts["has_vertex_normals"].append(np.full(n, mesh.normals is not None))
        parts["material"].append(np.full(n, mesh.material_index))
        parts["polygon"].append(mesh.triangle_polygon + polygon_offset)
        parts["ids"].append((index << 32) + np.arange(n))
        parts["cullable"].append(np.full(n, bool(mesh.closed and scene.materials[mesh.material].opaque)))
        vertex_offset += v
        polygon_offset += int(mesh.triangle_polygon.max()) + 1 if n else 0
    soup = {k: np.concatenate(p) for k, p in parts.items()}
    soup["polygon_count"] = polygon_offset
    return soup


def _with_extra_meshes(scene):
    """The scene and two more meshes: one without normals whose polygons start at 5 and
    skip some, one with a NaN vertex."""
    rng = np.random.default_rng(3)
    plain = Mesh(name="extra", material=scene.meshes[0].material, material_index=scene.meshes[0].material_index,
                 closed=False, vertices=rng.normal(size=(6, 3)), triangles=np.array([[0, 1, 2], [3, 4, 5], [0, 2, 4]]),
                 triangle_polygon=np.array([5, 5, 9]), normals=None, source="inline")
    vertices = rng.normal(size=(3, 3))
    vertices[1, 2] = np.nan
    unit = rng.normal(size=(3, 3))
    broken = dataclasses.replace(plain, name="nan", vertices=vertices, triangles=np.array([[0, 1, 2]]),
                                 triangle_polygon=np.array([0]), normals=unit / np.linalg.norm(unit, axis=1)[:, None])
    return dataclasses.replace(scene, meshes=[*scene.meshes, plain, broken])


@pytest.mark.parametrize("name", ["cornell-box", "spheres-kd", "cornell-extra-meshes", "one-mesh"])
def test_the_soup_is_the_meshes_in_scene_order_to_the_bit(name):
    if name == "cornell-extra-meshes":
        scene = _with_extra_meshes(scenes.load(scenes.library_dir() / "cornell-box.toml"))
    elif name == "one-mesh":
        cornell = scenes.load(scenes.library_dir() / "cornell-box.toml")
        scene = dataclasses.replace(cornell, meshes=cornell.meshes[-1:])
    else:
        scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    view = view_of(scene.camera)
    expected = soup_by_numpy(scene, view)
    for reuse in (None, "test soup", "test soup"):  # fresh arrays, then kept ones, twice
        soup = triangle_soup(scene, view, reuse=reuse)
        for field, want in expected.items():
            got = getattr(soup, field)
            if field == "polygon_count":
                assert got == want
                continue
            assert got.shape == want.shape, field
            np.testing.assert_array_equal(got, want, err_msg=field)
        depths = -expected["view_vertices"][:, 2]
        if np.isnan(depths).any():
            assert np.isnan(soup.depth_range[0]) and np.isnan(soup.depth_range[1])
        else:
            assert soup.depth_range == (depths.min(), depths.max())
    if name == "cornell-extra-meshes":
        assert np.isnan(soup.depth_range[0])
