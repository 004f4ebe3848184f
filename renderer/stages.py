"""The stages every visible-surface method shares: the scene flattened to one
camera-relative triangle list (float64), back-face detection, near/far clipping,
projection to the screen (`prepare`), the surface data the shading reads
(`surface_data`), and the Frame (`assemble`). Each stage runs only if the scene calls
for its effect, and is timed on its own (`_Clock`). pipeline.py runs them around each
method's visibility stage."""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass, replace

import numba
import numpy as np
from crossrender.scenes.errors import BadInput
from crossrender.scenes.frame import Frame
from crossrender.scenes.frame import term_names as frame_term_names

from . import geometry, scanline
from .camera import View, camera_space, kept_view_of
from .fast import banded_depth_buffer
from .fast.mesh_into_soup import NO_NORMALS, mesh_into_soup
from .illumination import SPECULAR_BLINN, SPECULAR_PHONG, pack_materials
from .lights import pack_lights
from .records import ShadingFlags, SurfaceData
from .runtime import scratch
from .shading import (
    FLAT,
    GOURAUD,
    SHADING_MODES,
    interpolation_planes,
    polygon_channels,
    vertex_channels,
)
from .shadows import build_shadow_maps

# what each method leaves out of what a scene calls for (methods.METHODS)
NOT_SIMULATED = {
    "zbuffer": {
        "transparency": "the depth buffer treats every surface as opaque",
        "antialiasing": "the depth buffer takes one sample per pixel centre",
    },
    "scanline": {
        "transparency": "the scan-line method treats every surface as opaque",
        "antialiasing": "the scan-line method takes one sample per pixel centre",
    },
    "abuffer": {},
}


@dataclass
class TriangleSoup:
    """Every mesh of the scene in one indexed list, camera-relative, in scene order."""

    vertices: np.ndarray  # (V, 3) world space minus the eye, float64
    view_vertices: np.ndarray  # (V, 3) view space
    normals: np.ndarray  # (V, 3) unit vertex normals, world axes (zeros where a mesh has none)
    triangles: np.ndarray  # (T, 3) int64 into vertices
    has_vertex_normals: np.ndarray  # (T,) bool
    material: np.ndarray  # (T,) int64
    polygon: np.ndarray  # (T,) int64 global polygon index
    ids: np.ndarray  # (T,) int64 surface id (mesh << 32 | triangle)
    cullable: np.ndarray  # (T,) bool: closed mesh with an opaque material
    polygon_count: int
    # nearest and farthest eye depth of the vertices (NaN, NaN if any is NaN)
    depth_range: tuple[float, float] = (np.nan, np.nan)


def triangle_soup(scene, view: View, reuse: str | None = None) -> TriangleSoup:
    """The scene's meshes in one list. With `reuse`, the arrays the soup makes are this
    thread's kept under that name (scratch.py), valid until its next call with it.
    Where there is one mesh, its triangles, normals and polygons are used as they are,
    and its per-triangle constants are kept ones, written again only when they change.
    Several meshes are written in one kernel call each (mesh_into_soup.py;
    docs/decisions/code-history.md)."""
    meshes = scene.meshes
    vertex_count = sum(len(mesh.vertices) for mesh in meshes)
    count = sum(len(mesh.triangles) for mesh in meshes)
    arrays = scratch.Arrays(reuse)
    array, constant = arrays.empty, arrays.constant
    vertices, view_vertices = array("vertices", (vertex_count, 3)), array("view vertices", (vertex_count, 3))
    if len(meshes) == 1:
        mesh = meshes[0]
        depth_range = _depth_range([camera_space(np.ascontiguousarray(mesh.vertices, dtype=np.float64), view.eye,
                                                 view.rotation, vertices, view_vertices)])
        opaque_closed = bool(mesh.closed and scene.materials[mesh.material].opaque)
        polygon = np.ascontiguousarray(mesh.triangle_polygon, dtype=np.int64)
        return TriangleSoup(
            vertices=vertices, view_vertices=view_vertices,
            normals=(np.ascontiguousarray(mesh.normals, dtype=np.float64) if mesh.normals is not None
                     else constant("normals", (vertex_count, 3), 0.0, np.float64)),
            triangles=np.ascontiguousarray(mesh.triangles, dtype=np.int64),
            has_vertex_normals=constant("has normals", count, mesh.normals is not None, bool),
            material=constant("material", count, mesh.material_index, np.int64),
            polygon=polygon, ids=arrays.counting("ids", count),
            cullable=constant("cullable", count, opaque_closed, bool),
            polygon_count=int(polygon.max()) + 1 if count else 0, depth_range=depth_range,
        )
    triangles, normals = array("triangles", (count, 3), np.int64), array("normals", (vertex_count, 3))
    has_normals, cullable = array("has normals", count, bool), array("cullable", count, bool)
    material, polygon, ids = (array(part, count, np.int64) for part in ("material", "polygon", "ids"))
    vertex_offset = 0
    polygon_offset = 0
    first = 0
    ranges = []
    for mesh_index, mesh in enumerate(meshes):
        mesh_normals = NO_NORMALS if mesh.normals is None else np.ascontiguousarray(mesh.normals, dtype=np.float64)
        nearest, farthest, polygons = mesh_into_soup(
            np.ascontiguousarray(mesh.vertices, dtype=np.float64), np.ascontiguousarray(mesh.triangles, dtype=np.int64),
            np.ascontiguousarray(mesh.triangle_polygon, dtype=np.int64), mesh_normals, mesh.normals is not None,
            view.eye, view.rotation, vertex_offset, first, polygon_offset, mesh_index, int(mesh.material_index),
            bool(mesh.closed and scene.materials[mesh.material].opaque),
            vertices, view_vertices, triangles, normals, has_normals, material, polygon, ids, cullable,
        )
        ranges.append((nearest, farthest))
        polygon_offset += polygons
        first, vertex_offset = first + len(mesh.triangles), vertex_offset + len(mesh.vertices)
    return TriangleSoup(
        vertices=vertices, view_vertices=view_vertices, normals=normals, triangles=triangles,
        has_vertex_normals=has_normals, material=material, polygon=polygon, ids=ids, cullable=cullable,
        polygon_count=polygon_offset, depth_range=_depth_range(ranges),
    )


def _depth_range(ranges) -> tuple[float, float]:
    """The soup's nearest and farthest eye depth from its meshes' (camera_space's)."""
    if any(low != low for low, _ in ranges):
        return np.nan, np.nan
    return min((low for low, _ in ranges), default=np.inf), max((high for _, high in ranges), default=-np.inf)


def frame_effects(scene, method: str, samples: int = 1) -> dict:
    """What this method simulates of what the scene calls for, and why the rest is skipped."""
    effects = scene.effects()
    skipped = {e: r for e, r in effects.absent.items() if r == "switched off in [effects]"}
    not_called_for = {e: r for e, r in effects.absent.items() if e not in skipped}
    simulated = set(effects.enabled)
    if not NOT_SIMULATED[method].get("antialiasing"):
        # a method of subsamples: its own mask decides, more than one subsample antialiases
        switched_off = not scene.effect_switches.antialiasing
        if samples > 1 and not switched_off:
            simulated.add("antialiasing")
            not_called_for.pop("antialiasing", None)
        elif samples == 1 and not switched_off:
            simulated.discard("antialiasing")
            skipped["antialiasing"] = "a 1-sample mask takes only the pixel centre"
            not_called_for.pop("antialiasing", None)
    for effect, reason in NOT_SIMULATED[method].items():
        if effect in simulated:
            simulated.discard(effect)
            skipped[effect] = reason
    order = ("ambient", "diffuse", "specular", "attenuation", "spotlights", "shadows", "transparency", "antialiasing")
    return {
        "simulated": [e for e in order if e in simulated],
        "skipped": skipped,
        "not_called_for": not_called_for,
    }


def _depth_buffer_workspace(height: int, width: int, count: int, threads: int) -> tuple:
    """banded_depth_buffer.depth_buffer_into's buffers, this thread's kept ones (scratch.py): none
    outlives the frame (the winner is read by the shading and dropped).

    The depth buffer is a band's rows for each thread, not the frame's: nothing reads
    the keys once a band is drawn (the shading takes its depth from the surfaces), and
    a band's buffer, drawn into again by the next band, stays in cache where the
    frame's went out to memory every frame and was read back (docs/decisions/code-history.md)."""
    band_rows = min(height, 1 << banded_depth_buffer.BAND_SHIFT)
    return (scratch.reused("depth buffer bands", (threads * band_rows, width)),
            scratch.reused("winner", (height, width), np.int32),
            scratch.reused("depth buffer band ranges", (count, 2), np.int32),
            # a mesh's triangles touch one band or two; bigger ones get a longer list
            scratch.reused("depth buffer bins", 2 * count, np.int64))


def polygon_table_in_scratch(screen, q, width, height) -> tuple:
    """scanline.polygon_table into this thread's kept arrays (scratch.py), for the scan-line
    method and the A-buffer: a 1M-triangle table is 104 MB, which fresh pages made fault
    in every frame. None outlives the frame."""
    count = len(screen)
    return scanline.polygon_table_into(screen, q, width, height, scratch.reused("polygon table planes", (count, 3)),
                                       scratch.reused("polygon table bounds", (count, 4), np.int64),
                                       scratch.reused("polygon table vertices", (count, 3, 2)))


class _Clock:
    def __init__(self):
        self.timings: dict[str, float] = {}
        self._last = time.perf_counter_ns()

    def lap(self, stage: str) -> None:
        now = time.perf_counter_ns()
        self.timings[stage] = self.timings.get(stage, 0.0) + (now - self._last) * 1e-9
        self._last = now


@dataclass
class Prepared:
    """A scene after set-up and the geometry stage: what every visibility method starts from."""

    view: View
    soup: TriangleSoup
    materials: np.ndarray
    lights: np.ndarray
    effects: dict
    simulated: set
    screen: np.ndarray  # raster triangles: (R, 3, 2)
    q: np.ndarray  # (R, 3) affine depth
    source: np.ndarray  # (R,) source triangle
    clip_slot: np.ndarray
    clip_weights: np.ndarray
    back: np.ndarray  # (T,) seen from its back
    counters: dict
    shadow_counters: dict | None = None
    shadow_maps: object = None


def prepare(scene, settings, clock) -> Prepared:
    view = kept_view_of(scene.camera)
    soup = triangle_soup(scene, view, reuse="frame soup")
    materials = pack_materials(scene.material_list)
    lights = pack_lights(scene.lights, view.eye)
    effects = frame_effects(scene, settings.method, settings.resolved_samples)
    clock.lap("setup")
    raster = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far, reuse="frame raster", depth_range=soup.depth_range,
    )
    screen, q, source, clip_slot, clip_weights, back, culled, clipped, clipped_away = raster
    clock.lap("geometry")
    counters = dict(
        triangles=int(len(soup.triangles)), culled=int(culled), clipped=int(clipped),
        clipped_away=int(clipped_away), raster_triangles=int(len(source)),
    )
    return Prepared(view, soup, materials, lights, effects, set(effects["simulated"]), screen, q, source,
                    clip_slot, clip_weights, back, counters)


# what a lookup cannot decide, by its rule (shadow_lookup.py): depth rules (True), triangles (False)
UNDECIDED = {True: "receivers the light meets within one texel's angle of edge-on",
             False: "receivers whose plane the light lies within float32's slack of"}


def term_count(scene) -> int:
    return 1 + 2 * len(scene.lights)


def term_names(scene) -> list[str]:
    return frame_term_names(len(scene.lights))


def assemble(scene, settings, prep, clock, *, ids, depth, radiance, normal, alpha, terms, counters) -> Frame:
    counters = {**counters, **(prep.shadow_counters or {})}
    effects = prep.effects
    source = _source(settings)
    if prep.shadow_maps is not None and prep.shadow_counters.get("shadow_maps"):
        lookups, undecided, by_planes = (int(v) for v in prep.shadow_maps.lookups[:3])
        counters["shadow_lookups"] = lookups
        counters["shadow_lookups_undecided"] = undecided
        counters["shadow_lookups_by_planes"] = by_planes
        source["shadow_maps"] = prep.shadow_maps.maps
        if undecided:
            # where precision runs out, the Frame says so (as the A-buffer counts what it discards)
            effects = {**effects, "limits": {**effects.get("limits", {}), "shadows": (
                f"{undecided:,} of {lookups:,} shadow lookups undecided at the maps' precision: "
                + "; ".join(UNDECIDED[rule] for rule in sorted({m["rule"] != "triangles" for m in prep.shadow_maps.maps})))}}
    timings = dict(clock.timings)
    timings["total"] = sum(timings.values())
    return Frame(
        ids=ids, depth=depth, radiance=radiance, normal=normal, alpha=alpha,
        terms=None if terms is None else {name: terms[k] for k, name in enumerate(term_names(scene))},
        timings=timings, counters=counters, effects=effects, source=source,
    )


def surface_data(scene, settings, prep: Prepared, visible_triangle, with_terms, clock,
                 threads: int = 1) -> SurfaceData:
    """Everything `shading.shade_samples` needs, as the one record the kernels pass along
    (records.SurfaceData).

    Gouraud and flat shading evaluate the model here, at the vertices or polygons of
    the visible triangles only ("lighting" stage).
    """
    view, soup, materials, lights, simulated = prep.view, prep.soup, prep.materials, prep.lights, prep.simulated
    # unit Ng per triangle, world axes (zero where degenerate or hidden): only shading
    # reads it, so it is built here, for the visible triangles, not before visibility
    face_normal = scratch.reused("frame face normals", (len(soup.triangles), 3))
    geometry.face_normals(soup.vertices, soup.triangles, visible_triangle, face_normal)
    maps = build_shadow_maps(scene, soup, lights, materials, simulated, view.eye, threads)
    if maps.counters["shadow_maps"]:
        clock.lap("shadows")
    prep.shadow_counters = maps.counters
    prep.shadow_maps = maps
    shadowing = maps.as_tuple()
    mode = SHADING_MODES[settings.shading]
    ambient = np.asarray(scene.ambient, dtype=np.float64) if "ambient" in simulated else np.zeros(3)
    flags = ShadingFlags(
        diffuse=bool("diffuse" in simulated),
        specular=bool("specular" in simulated),
        attenuation=bool("attenuation" in simulated),
        spotlights=bool("spotlights" in simulated),
        specular_model=int(SPECULAR_PHONG if settings.specular == "phong" else SPECULAR_BLINN),
        shadows=bool(maps.counters["shadow_maps"] > 0),
    )
    n_channels = 1 + (term_count(scene) if with_terms else 0)
    ortho_v = np.ascontiguousarray(view.rotation[2])  # toward the viewer
    vertex_ch = np.zeros((1, 3, n_channels, 3))
    polygon_ch = np.zeros((1, n_channels, 3))
    if mode == GOURAUD:
        vertex_ch = np.zeros((len(soup.triangles), 3, n_channels, 3))
        vertex_channels(
            visible_triangle, soup.vertices, soup.triangles, face_normal, soup.normals,
            soup.has_vertex_normals, soup.material, prep.back, view.perspective, ortho_v,
            materials, ambient, lights, shadowing, flags, vertex_ch,
        )
    elif mode == FLAT:
        centroid, normal, material, visible_polygon = geometry.polygons(
            soup.vertices, soup.triangles, soup.material, soup.polygon, soup.polygon_count, visible_triangle
        )
        if view.perspective:
            poly_back = np.einsum("ij,ij->i", centroid, normal) > 0.0
        else:
            poly_back = normal @ view.forward > 0.0
        polygon_ch = np.zeros((soup.polygon_count, n_channels, 3))
        polygon_channels(
            visible_polygon, centroid, normal, material, poly_back, view.perspective,
            ortho_v, materials, ambient, lights, shadowing, flags, polygon_ch,
        )
    if mode in (GOURAUD, FLAT):
        clock.lap("lighting")
    planes = scratch.reused("frame interpolation planes", (len(prep.screen), 3, 3))
    interpolation_planes(prep.screen, prep.q, view.perspective, planes)
    return SurfaceData(
        planes, prep.source, prep.clip_slot, prep.clip_weights,
        view.perspective, ortho_v, mode,
        soup.vertices, soup.triangles, np.ascontiguousarray(-soup.view_vertices[:, 2]), face_normal,
        soup.normals, soup.has_vertex_normals, soup.material, prep.back, soup.polygon, vertex_ch, polygon_ch,
        materials, ambient, lights, shadowing, flags,
    )


def _source(settings) -> dict:
    return {
        "renderer": "crossrender",
        "method": settings.method,
        "settings": {
            "shading": settings.shading,
            "specular": settings.specular,
            "depth": settings.depth,
            "samples": settings.resolved_samples,
            "kernel": settings.kernel,
        },
        "versions": {"numpy": np.__version__, "numba": numba.__version__},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }


def resolve_settings(scene, method=None, **overrides):
    """The scene's [render] table with a method and any `[render]` keys overridden."""
    settings = scene.render
    if method is not None:
        overrides["method"] = method
    unknown = set(overrides) - set(settings.__dataclass_fields__)
    if unknown:
        raise BadInput(f"unknown render settings: {', '.join(sorted(unknown))}")
    if overrides:
        settings = replace(settings, **overrides)
    return settings
