"""The named records the kernels pass along, each with its one layout. They are
NamedTuples, which Numba compiles as tuples whose fields are read by name (and which
still unpack in field order).

- `SurfaceData` (stages.surface_data): everything the shading of a visible sample
  reads, built once a frame after visibility.
- `ShadingFlags`: which terms of the illumination model the scene calls for.
- `ShadowTables` (shadows.ShadowMaps.as_tuple): the shadow maps' faces and their
  lookup tables; `lookups` counts the lookups, per thread (pipeline.shade_on_threads
  gives each thread its own).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ShadingFlags(NamedTuple):
    diffuse: bool
    specular: bool
    attenuation: bool
    spotlights: bool
    specular_model: int  # illumination.SPECULAR_PHONG or SPECULAR_BLINN
    shadows: bool  # any light has shadow maps


class ShadowTables(NamedTuple):
    """The arrays of shadows.ShadowMaps, of the same names (documented there)."""

    faces: np.ndarray
    light_faces: np.ndarray
    opaque_depth: np.ndarray
    nearest: np.ndarray
    planes: np.ndarray
    sources: np.ndarray
    candidates: np.ndarray
    nearness: np.ndarray
    head: np.ndarray
    link: np.ndarray
    depth: np.ndarray
    kt: np.ndarray
    lookups: np.ndarray  # (3,) int64, counted as shading runs (one per thread)


class SurfaceData(NamedTuple):
    planes: np.ndarray  # (R, 3, 3) per raster triangle, its barycentric interpolation planes
    raster_source: np.ndarray  # (R,) the soup triangle each raster triangle came from
    clip_slot: np.ndarray  # (R,) its row of clip_weights, or -1 when unclipped
    clip_weights: np.ndarray  # (C, 3, 3) clipped vertices as weights of the source's
    perspective: bool
    ortho_v: np.ndarray  # (3,) toward the viewer, orthographic projection
    mode: int  # shading.SHADING_MODES
    vertices: np.ndarray  # (V, 3) camera-relative world positions
    triangles: np.ndarray  # (T, 3) into vertices
    vertex_depth: np.ndarray  # (V,) eye depth
    face_normal: np.ndarray  # (T, 3) unit geometric normal (visible triangles only)
    normals: np.ndarray  # (V, 3) unit vertex normals
    has_vertex_normals: np.ndarray  # (T,) bool
    material: np.ndarray  # (T,) index into materials
    back: np.ndarray  # (T,) bool: a back face, shaded two-sided
    triangle_polygon: np.ndarray  # (T,) polygon index
    vertex_ch: np.ndarray  # Gouraud: (T, 3, channels, 3) the model at the vertices
    polygon_ch: np.ndarray  # flat: (P, channels, 3) the model at the polygons
    materials: np.ndarray  # illumination.pack_materials
    ambient: np.ndarray  # (3,) I_a, zero when ambient is not simulated
    lights: np.ndarray  # lights.pack_lights
    shadowing: ShadowTables
    flags: ShadingFlags
