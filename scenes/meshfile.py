"""Mesh files (`file = "..."` in a scene): .ply and .obj, read with trimesh.

Sources: SCENE_FORMAT.md (`file`: .ply or .obj relative to the scene file; its normals
are used if it has them) and DESIGN.md (trimesh with `process=False`, so vertices are
not merged and faces keep the file's order, which is the triangle order of surface ids).

Two measured trimesh behaviours shape this module:

- trimesh computes vertex normals on demand for any mesh; a file without normals must
  give `None` (face normals), so normals are taken only where the file holds them
  (OBJ `vn` lines, PLY `nx ny nz` properties) and trimesh kept them from the file.
  `force='mesh'` drops an OBJ's normals, so it is not used.
- trimesh groups an OBJ's faces by `usemtl` material, which reorders them (and splits
  the mesh). The scene file assigns the material, so `usemtl`/`mtllib` lines are
  dropped before parsing and the faces stay in file order.

trimesh does split an OBJ vertex where faces use it with different normals or texture
coordinates (it has no other way to hold per-corner normals), so the vertex count may
exceed the file's `v` count; positions and faces are unchanged.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from .errors import SceneError
from .geometry import MeshData, vertex_normals

SUPPORTED = (".ply", ".obj")

_OBJ_MATERIAL_LINE = re.compile(rb"^[ \t]*(usemtl|mtllib)\b[^\n]*$", re.MULTILINE)
_OBJ_NORMAL_LINE = re.compile(rb"^[ \t]*vn[ \t]", re.MULTILINE)
_PLY_NORMAL_PROPERTY = re.compile(rb"^property\s+\S+\s+n([xyz])\s*$", re.MULTILINE)


def resolve(file: str, base_dir: str | Path | None) -> Path:
    """The mesh file's path: relative paths are relative to `base_dir` (the scene's folder)."""
    path = Path(file).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else ".") / path
    return path


def _file_has_normals(data: bytes, ext: str) -> bool:
    if ext == ".obj":
        return _OBJ_NORMAL_LINE.search(data) is not None
    header = data[: data.find(b"end_header")] if b"end_header" in data else b""
    return {m.group(1) for m in _PLY_NORMAL_PROPERTY.finditer(header)} == {b"x", b"y", b"z"}


def load_mesh_file(file: str, base_dir: str | Path | None = None, *, where: str = "file") -> MeshData:
    """Read a .ply or .obj mesh; every problem is a SceneError naming `where`.

    Returns the file's vertices and triangles (faces of more than 3 vertices
    triangulated by trimesh; each triangle is its own polygon in `triangle_polygon`)
    and its unit vertex normals, or None where the file has none.
    """
    import trimesh  # heavy; only scenes with mesh files need it

    path = resolve(file, base_dir)
    ext = path.suffix.lower()
    if ext not in SUPPORTED:
        raise SceneError(None, where, f"unsupported mesh file type {path.suffix!r} (use .ply or .obj)")
    if not path.is_file():
        raise SceneError(None, where, f"no such mesh file: {path}")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise SceneError(None, where, f"cannot read {path}: {err.strerror or err}") from None

    has_normals = _file_has_normals(data, ext)
    if ext == ".obj":
        data = _OBJ_MATERIAL_LINE.sub(b"", data)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=ext[1:], process=False)
    except Exception as err:  # trimesh raises anything from ValueError to KeyError on bad files
        raise SceneError(None, where, f"cannot read {path.name} as {ext[1:].upper()}: {err}") from None

    if isinstance(loaded, trimesh.Trimesh):
        parts = [loaded]
    elif isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.geometry.values() if isinstance(g, trimesh.Trimesh)]
    else:  # a point cloud or a path: no faces
        parts = []
    parts = [p for p in parts if len(p.faces)]
    if not parts:
        raise SceneError(None, where, f"{path.name} holds no triangles")

    vertices, triangles, normals = [], [], []
    offset = 0
    for part in parts:
        # Read before touching anything else: the cache holds the normals trimesh
        # was given by the file, and computing any property could refill it.
        kept = part._cache.cache.get("vertex_normals") if has_normals else None
        v = np.asarray(part.vertices, dtype=np.float64)
        vertices.append(v)
        triangles.append(np.asarray(part.faces, dtype=np.int64) + offset)
        normals.append(None if kept is None else np.asarray(kept, dtype=np.float64))
        offset += len(v)
    v = np.concatenate(vertices)
    t = np.concatenate(triangles)
    if not np.all(np.isfinite(v)):
        raise SceneError(None, where, f"{path.name} holds non-finite vertex coordinates")
    if t.min() < 0 or t.max() >= len(v):
        raise SceneError(None, where, f"{path.name} has a face index out of range")
    # Only where every part kept the file's normals (an OBJ with `vn` on some faces
    # only gives none): mixing vertex and face normals within one mesh is not a thing.
    n = None
    if all(part is not None for part in normals):
        try:
            n = vertex_normals(np.concatenate(normals), len(v), where=where)
        except SceneError as err:
            detail = err.field[len(where):].replace("[", "vertex ").rstrip("]")
            raise SceneError(None, where, f"{path.name}: {detail + ': ' if detail else ''}{err.problem}") from None
    return MeshData(v, t, np.arange(len(t), dtype=np.int64), n)
