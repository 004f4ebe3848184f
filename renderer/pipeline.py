"""The renderer's pipeline: geometry set-up, back faces, clipping, visibility, shading.

Every visible-surface method shares the stages around it: the scene flattened to one
camera-relative triangle list (float64), back-face detection, near/far clipping,
projection to the screen, and the deferred shading of each visible pixel. Only the
visibility stage differs (zbuffer.py here; scanline and A-buffer later). Each stage
runs only if the scene calls for its effect, and is timed on its own.
"""

from __future__ import annotations

import os
import platform
import threading
import time
from dataclasses import dataclass, replace

import numba
import numpy as np

from scenes.frame import Frame, term_names as frame_term_names

from . import geometry, scanline, zbuffer
from .camera import View, view_of
from .illumination import SPECULAR_BLINN, SPECULAR_PHONG, pack_materials
from .lights import pack_lights
from .shadows import build_shadow_maps
from .shading import FLAT, GOURAUD, SHADING_MODES, interpolation_planes, polygon_channels, shade_pixels, vertex_channels

METHODS = ("zbuffer", "scanline", "abuffer")
_NOT_SIMULATED = {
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


def triangle_soup(scene, view: View) -> TriangleSoup:
    verts, normals, tris, has_n, mats, polys, ids, cull = [], [], [], [], [], [], [], []
    vertex_offset = 0
    polygon_offset = 0
    for mesh_index, mesh in enumerate(scene.meshes):
        n = len(mesh.triangles)
        verts.append(mesh.vertices)
        normals.append(mesh.normals if mesh.normals is not None else np.zeros_like(mesh.vertices))
        tris.append(mesh.triangles + vertex_offset if vertex_offset else mesh.triangles)
        vertex_offset += len(mesh.vertices)
        has_n.append(np.full(n, mesh.normals is not None))
        mats.append(np.full(n, mesh.material_index, dtype=np.int64))
        polys.append(mesh.triangle_polygon.astype(np.int64) + polygon_offset)
        polygon_offset += int(mesh.triangle_polygon.max()) + 1 if n else 0
        ids.append((np.int64(mesh_index) << np.int64(32)) | np.arange(n, dtype=np.int64))
        material = scene.materials[mesh.material]
        cull.append(np.full(n, bool(mesh.closed and material.opaque)))

    def cat(parts, shape, dtype):
        if not parts:
            return np.zeros(shape, dtype)
        # one mesh (the common case of a big model): no copy
        joined = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return np.ascontiguousarray(joined, dtype=dtype)

    vertices = cat(verts, (0, 3), np.float64) - view.eye
    triangles = cat(tris, (0, 3), np.int64)
    return TriangleSoup(
        vertices=vertices,
        view_vertices=np.ascontiguousarray(vertices @ view.rotation.T),
        normals=cat(normals, (0, 3), np.float64),
        triangles=triangles,
        has_vertex_normals=cat(has_n, (0,), bool),
        material=cat(mats, (0,), np.int64),
        polygon=cat(polys, (0,), np.int64),
        ids=cat(ids, (0,), np.int64),
        cullable=cat(cull, (0,), bool),
        polygon_count=polygon_offset,
    )


def frame_effects(scene, method: str, samples: int = 1) -> dict:
    """What this method simulates of what the scene calls for, and why the rest is skipped."""
    effects = scene.effects()
    skipped = {e: r for e, r in effects.absent.items() if r == "switched off in [effects]"}
    not_called_for = {e: r for e, r in effects.absent.items() if e not in skipped}
    simulated = set(effects.enabled)
    if method == "abuffer":
        # the A-buffer's own mask decides: more than one subsample antialiases
        switched_off = not scene.effect_switches.antialiasing
        if samples > 1 and not switched_off:
            simulated.add("antialiasing")
            not_called_for.pop("antialiasing", None)
        elif samples == 1 and not switched_off:
            simulated.discard("antialiasing")
            skipped["antialiasing"] = "a 1-sample mask takes only the pixel centre"
            not_called_for.pop("antialiasing", None)
    for effect, reason in _NOT_SIMULATED[method].items():
        if effect in simulated:
            simulated.discard(effect)
            skipped[effect] = reason
    order = ("ambient", "diffuse", "specular", "attenuation", "spotlights", "shadows", "transparency", "antialiasing")
    return {
        "simulated": [e for e in order if e in simulated],
        "skipped": skipped,
        "not_called_for": not_called_for,
    }


_scratch = threading.local()
# frames up to this size keep their depth buffer pair for the next frame of that size
_REUSED_PIXELS = 2048 * 2048


def _depth_buffers(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The depth buffer's two buffers, reused by this thread's next frame of the same
    size: neither outlives the frame (the winner is read by the shading and dropped),
    and fresh ones cost a page fault every 4 KiB on first touch: 3000 faults and
    about 2.5 ms a frame at 1024x1024 on this machine. Measured in a render loop,
    before and after: cornell-box's visibility 6.6-7.1 to 4.1-4.2 ms, the 99k height
    field's 32.5-33.1 to 29.6-29.8 ms, the overlapping triangles' 20.7 to 18.1-18.4.
    (Keeping all freed memory in the allocator instead, by mallopt, made a whole render
    of the height field 25% slower: calloc then clears what fresh pages gave zeroed.)"""
    kept = getattr(_scratch, "depth_buffers", None)
    if kept is not None and kept[0].shape == (height, width):
        return kept
    buffers = (np.empty((height, width)), np.empty((height, width), dtype=np.int32))
    _scratch.depth_buffers = buffers if height * width <= _REUSED_PIXELS else None
    return buffers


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
    view = view_of(scene.camera)
    soup = triangle_soup(scene, view)
    materials = pack_materials(scene.material_list)
    lights = pack_lights(scene.lights, view.eye)
    effects = frame_effects(scene, settings.method, settings.resolved_samples)
    clock.lap("setup")
    raster = geometry.geometry_stage(
        soup.view_vertices, soup.triangles, soup.cullable, view.perspective, view.sx, view.sy,
        view.width, view.height, view.near, view.far,
    )
    screen, q, source, clip_slot, clip_weights, v_dot_n, culled, clipped, clipped_away = raster
    clock.lap("geometry")
    counters = dict(
        triangles=int(len(soup.triangles)), culled=int(culled), clipped=int(clipped),
        clipped_away=int(clipped_away), raster_triangles=int(len(source)),
    )
    return Prepared(view, soup, materials, lights, effects, set(effects["simulated"]), screen, q, source,
                    clip_slot, clip_weights, v_dot_n > 0.0, counters)


def render_frame(scene, settings, with_terms: bool = False) -> Frame:
    """One frame by the visible-surface method `settings.method`."""
    if settings.method == "abuffer":
        from .abuffer import render_abuffer

        return render_abuffer(scene, settings, with_terms)
    clock = _Clock()
    prep = prepare(scene, settings, clock)
    view = prep.view
    mode = zbuffer.DEPTH_MODES[settings.depth]
    if settings.method == "scanline":
        winner, spans, coherent, depth_calculations, splits, degenerate = scanline.scan_lines(
            prep.screen, prep.q, view.width, view.height, view.perspective, view.near, view.far, mode,
        )
        visibility_counters = dict(
            spans=int(spans), pixels_without_depth=int(coherent), depth_calculations=int(depth_calculations),
            span_splits=int(splits),
        )
    else:
        _, winner, fragments, writes, degenerate, bounded = zbuffer.depth_buffer_into(
            *_depth_buffers(view.height, view.width),
            prep.screen, prep.q, view.width, view.height, view.perspective, view.near, view.far, mode,
        )
        visibility_counters = dict(fragments=int(fragments), depth_writes=int(writes), fragments_bounded=int(bounded))
    clock.lap("visibility")

    visible = geometry.visible_sources(winner, prep.source, len(prep.soup.triangles))
    surfaces = surface_data(scene, settings, prep, visible, with_terms, clock)
    height, width = winner.shape
    radiance = np.empty((height, width, 3), dtype=np.float32)
    depth = np.empty((height, width))
    normal_image = np.zeros((height, width, 3), dtype=np.float32)
    ids = np.empty((height, width), dtype=np.int64)
    alpha = np.empty((height, width), dtype=np.float32)
    terms_image = np.zeros((term_count(scene) if with_terms else 0, height, width, 3), dtype=np.float32)
    background = np.asarray(settings.background, dtype=np.float64)
    shaded = shade_pixels(winner, surfaces, prep.soup.ids, background, radiance, depth, normal_image, ids, alpha,
                          terms_image)
    clock.lap("shading")
    return assemble(
        scene, settings, prep, clock,
        ids=ids, depth=depth, radiance=radiance, normal=normal_image, alpha=alpha,
        terms=terms_image if with_terms else None,
        counters={**prep.counters, "degenerate": int(degenerate), **visibility_counters,
                  "pixels_covered": int(np.count_nonzero(alpha)), "shaded": int(shaded)},
    )


def term_count(scene) -> int:
    return 1 + 2 * len(scene.lights)


def term_names(scene) -> list[str]:
    return frame_term_names(len(scene.lights))


def assemble(scene, settings, prep, clock, *, ids, depth, radiance, normal, alpha, terms, counters) -> Frame:
    counters = {**counters, **(prep.shadow_counters or {})}
    if prep.shadow_maps is not None and prep.shadow_counters.get("shadow_maps"):
        counters["shadow_lookups"] = int(prep.shadow_maps.lookups[0])
    timings = dict(clock.timings)
    timings["total"] = sum(timings.values())
    return Frame(
        ids=ids, depth=depth, radiance=radiance, normal=normal, alpha=alpha,
        terms=None if terms is None else {name: terms[k] for k, name in enumerate(term_names(scene))},
        timings=timings, counters=counters, effects=prep.effects, source=_source(settings),
    )


def surface_data(scene, settings, prep: Prepared, visible_triangle, with_terms, clock) -> tuple:
    """Everything `shading.shade_samples` needs, as the one tuple the kernels pass along.

    Gouraud and flat shading evaluate the model here, at the vertices or polygons of
    the visible triangles only ("lighting" stage).
    """
    view, soup, materials, lights, simulated = prep.view, prep.soup, prep.materials, prep.lights, prep.simulated
    # unit Ng per triangle, world axes (zero where degenerate or hidden): only shading
    # reads it, so it is built here, for the visible triangles, not before visibility
    face_normal = geometry.face_normals(soup.vertices, soup.triangles, visible_triangle)
    maps = build_shadow_maps(scene, soup, lights, materials, simulated, view.eye)
    if maps.counters["shadow_maps"]:
        clock.lap("shadows")
    prep.shadow_counters = maps.counters
    prep.shadow_maps = maps
    shadowing = maps.as_tuple()
    mode = SHADING_MODES[settings.shading]
    ambient = np.asarray(scene.ambient, dtype=np.float64) if "ambient" in simulated else np.zeros(3)
    flags = (
        bool("diffuse" in simulated),
        bool("specular" in simulated),
        bool("attenuation" in simulated),
        bool("spotlights" in simulated),
        int(SPECULAR_PHONG if settings.specular == "phong" else SPECULAR_BLINN),
        bool(maps.counters["shadow_maps"] > 0),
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
    return (
        interpolation_planes(prep.screen, prep.q, view.perspective), prep.source, prep.clip_slot, prep.clip_weights,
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
        raise TypeError(f"unknown render settings: {', '.join(sorted(unknown))}")
    if overrides:
        settings = replace(settings, **overrides)
    return settings
