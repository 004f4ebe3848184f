"""The visibility reference: Intel Embree ray casting through the same pixel centres.

Source: Intel Embree (robust mode) through the `embreex` binding; Embree answers "which surface is visible at this pixel centre, at what eye
depth" with its own watertight intersector, independently of the renderer under test
(which this module never imports). Shadow rays compute S_i of DESIGN.md exactly.

Conventions, the same as the renderer's (DESIGN.md), implemented here on their own:

- the scene's float64 vertices are made camera-relative (the eye subtracted in float64)
  before the float32 cast, so a scene far from the origin keeps its precision;
- one Embree geometry per scene mesh, in scene order: geomID is the mesh index and
  primID the triangle index, so ids are (mesh << 32) | triangle;
- rays through pixel centres (i + 0.5, j + 0.5), row 0 at the top, built in float64 by
  the camera convention of scenes/camera_rays.py and cast to float32; directions scaled
  so that the ray parameter is eye depth;
- near <= depth <= far, both inclusive: rays start just before the near plane
  (embreex's tnear is fixed at 0) and end just past the far plane, and a hit counts
  where its depth lies in [near, far] to within float32's uncertainty of its hit point
  (scenes/camera_rays.py: a surface lying on the near plane is met at t > 0);
- back faces: a hit on the back of a closed opaque mesh (V.N >= 0, V from the eye to
  the triangle, as the renderer's back-face detection decides) does not count: the ray
  goes on past it.

embreex's sharp edges, wrapped here: float32 C-contiguous inputs only and no shape
checks (checked before every call), `dists` overwritten in place (always a fresh
array), tnear fixed at 0 (rays re-started past a hit instead), meshes added after the
first `run()` ignored (the scene is built once, then committed by one warm-up ray), and
a serial `run()` that releases the GIL (traced in threads over row bands).
"""

from __future__ import annotations

import os
import platform
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from crossrender.scenes.camera_rays import (  # noqa: F401
    CLIP_MARGIN,
    camera_basis,
    camera_rays,
    clip_slack,
    surface_points,
)
from crossrender.scenes.frame import Frame
from crossrender.scenes.frame_memory import check_frame_memory
from crossrender.scenes.sampling import centre_subsample
from crossrender.scenes.shadow_rays import counts_as_occluder, plane_slack, toward

_MISS = -1


class EmbreeScene:
    """A scene's meshes in one committed Embree BVH, camera-relative."""

    def __init__(self, scene, origin: np.ndarray):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        clock = time.perf_counter_ns()
        self.origin = np.asarray(origin, dtype=np.float64)
        self.embree = rtcore_scene.EmbreeScene(robust=True)
        self.meshes = []
        for mesh in scene.meshes:
            vertices = np.ascontiguousarray(mesh.vertices - self.origin, dtype=np.float32)
            triangles = np.ascontiguousarray(mesh.triangles, dtype=np.int32)
            if vertices.ndim != 2 or vertices.shape[1] != 3 or triangles.ndim != 2 or triangles.shape[1] != 3:
                raise ValueError(f"mesh {mesh.name!r}: vertices must be (V, 3) and triangles (T, 3)")
            if len(triangles) and (triangles.min() < 0 or triangles.max() >= len(vertices)):
                raise ValueError(f"mesh {mesh.name!r}: triangle indices past the vertex list")
            # an empty mesh still takes its geomID, so later meshes keep theirs
            if len(triangles) == 0:
                vertices = np.zeros((3, 3), dtype=np.float32)
                triangles = np.zeros((1, 3), dtype=np.int32)  # degenerate: never hit
            TriangleMesh(self.embree, vertices, triangles)
            self.meshes.append(mesh)
        self.copy_seconds = (time.perf_counter_ns() - clock) * 1e-9
        clock = time.perf_counter_ns()
        self._run(np.zeros((1, 3), np.float32), np.array([[0.0, 0.0, 1.0]], np.float32), np.ones(1, np.float32))
        self.build_seconds = (time.perf_counter_ns() - clock) * 1e-9

        self.kt = [scene.materials[m.material].kt for m in scene.meshes]
        # per mesh and triangle: float64 camera-relative vertices and the cull rule
        self.triangle_vertices = [m.vertices[m.triangles] - self.origin for m in scene.meshes]
        self.cullable = [bool(m.closed and scene.materials[m.material].opaque) for m in scene.meshes]

    def _run(self, origins, directions, dists, output=True):
        for name, a in (("origins", origins), ("directions", directions)):
            if a.dtype != np.float32 or a.ndim != 2 or a.shape[1] != 3 or not a.flags.c_contiguous:
                raise ValueError(f"embree {name}: need C-contiguous float32 (N, 3), got {a.dtype} {a.shape}")
        if dists.dtype != np.float32 or dists.shape != (len(origins),) or not dists.flags.c_contiguous:
            raise ValueError("embree dists: need C-contiguous float32 (N,)")
        return self.embree.run(origins, directions, dists=dists.copy(), output=1 if output else 0)

    def intersect(self, origins, directions, tfar, threads: int | None = None):
        """Closest hits: (geomID, primID, t, Ng) per ray, traced in threads over bands."""
        n = len(origins)
        geom = np.full(n, _MISS, dtype=np.int64)
        prim = np.full(n, _MISS, dtype=np.int64)
        t = np.full(n, np.inf)
        ng = np.zeros((n, 3), dtype=np.float32)
        threads = threads or os.cpu_count() or 1
        # one float32 cast for all rays; contiguous row bands of it need no copies
        origins32 = np.ascontiguousarray(origins, dtype=np.float32)
        directions32 = np.ascontiguousarray(directions, dtype=np.float32)
        tfar32 = np.ascontiguousarray(tfar, dtype=np.float32)
        edges = np.linspace(0, n, max(1, min(threads * 4, n)) + 1).astype(int)

        def trace(k):
            lo, hi = edges[k], edges[k + 1]
            if hi <= lo:
                return
            out = self._run(origins32[lo:hi], directions32[lo:hi], tfar32[lo:hi])
            hit = out["geomID"] >= 0
            geom[lo:hi] = np.where(hit, out["geomID"], _MISS)
            prim[lo:hi] = np.where(hit, out["primID"], _MISS)
            t[lo:hi] = np.where(hit, out["tfar"], np.inf)
            ng[lo:hi] = out["Ng"]

        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(trace, range(len(edges) - 1)))
        return geom, prim, t, ng

    def back_facing(self, geom, prim, view_direction=None):
        """Whether each hit is on the back of a closed opaque mesh (the renderer's rule).

        V.N >= 0 with V from the eye (the origin) to the triangle's first vertex, or
        along `view_direction` under orthographic projection; N = (v1 - v0) x (v2 - v0).
        """
        culled = np.zeros(len(geom), dtype=bool)
        for mesh_index, cullable in enumerate(self.cullable):
            if not cullable:
                continue
            rows = np.flatnonzero(geom == mesh_index)
            if len(rows) == 0:
                continue
            tri = self.triangle_vertices[mesh_index][prim[rows]]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            v = tri[:, 0] if view_direction is None else np.broadcast_to(view_direction, tri[:, 0].shape)
            culled[rows] = np.einsum("ij,ij->i", v, normal) >= 0.0
        return culled


# peak memory a ray, with a margin (scenes/frame_memory.py)
BYTES_PER_RAY = 256


def render(scene, effects=None, samples: int = 1, threads: int | None = None, centre_only: bool = False) -> Frame:
    """Visible surface, eye depth and geometric normal at every pixel centre.

    `samples` > 1 is the subsample mode: rays at the A-buffer's subsample positions
    (scenes.sampling); their ids and depths are `Frame.source["subsample_ids"]` and
    `["subsample_depth"]` (H, W, S), and the Frame's own ids and depth are those of the
    subsample nearest the pixel centre, as the A-buffer reports them. `centre_only`
    traces that one subsample alone (what a comparison with an A-buffer Frame uses, S
    times fewer rays); the source then holds no per-subsample arrays.
    `effects` is accepted for the common reference interface; Embree simulates none
    (visibility only).
    """
    check_frame_memory(scene, "Embree", BYTES_PER_RAY * (1 if centre_only else samples))
    timings = {}
    clock = time.perf_counter_ns()
    camera = scene.camera
    embree = EmbreeScene(scene, camera.eye)
    timings["geometry copy"] = embree.copy_seconds
    timings["bvh build"] = embree.build_seconds
    clock = time.perf_counter_ns()
    centre = centre_subsample(samples)
    origins, directions = camera_rays(camera, samples, [centre] if centre_only else None)
    if centre_only:
        centre = 0
    shape = origins.shape[:-1]
    d = directions.reshape(-1, 3)
    # from just before the near plane to just past the far plane (scenes/camera_rays.py)
    o = origins.reshape(-1, 3) - (CLIP_MARGIN * camera.near) * d
    start_depth = camera.near * (1.0 - CLIP_MARGIN)
    tfar = np.full(len(o), camera.far * (1.0 + CLIP_MARGIN) - start_depth)
    timings["ray generation"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()
    geom, prim, t, ng, recasts = _first_visible(embree, o, d, tfar, camera, threads, start_depth)
    timings["tracing"] = (time.perf_counter_ns() - clock) * 1e-9
    clock = time.perf_counter_ns()
    hit = geom >= 0
    ids = np.where(hit, (geom << 32) | prim, -1).reshape(shape)
    depth = np.where(hit, t + start_depth, np.inf).reshape(shape)
    culled = [m.name for m in scene.meshes if m.closed and scene.materials[m.material].opaque]
    independence = [
        {"term": "visibility", "by": "embree", "classes": ["rtcIntersect (robust)"],
         "how": "Embree's own watertight intersector and BVH, through embreex"},
        {"term": "camera", "by": "crossrender", "classes": ["scenes/camera_rays.py"],
         "how": "camera rays from crossrender's float64 convention"}]
    if culled:
        independence.append({"term": "back faces", "by": "crossrender", "classes": ["embree.py"],
                             "how": f"hits on the back of closed opaque meshes ({len(culled)}) passed over by this "
                                    "adapter's V.N test, DESIGN.md's table"})
    source = {
        "renderer": "embree",
        "method": "ray casting",
        "independence": independence,
        "settings": {"samples": samples, "robust": True, "centre_only": centre_only},
        "versions": {"embreex": _embreex_version(), "numpy": np.__version__},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }
    if samples > 1 and not centre_only:
        source["subsample_ids"] = ids
        source["subsample_depth"] = depth
    ids, depth = ids[..., centre], depth[..., centre]
    # normals only for the rays the Frame reports (the centre subsample)
    rows = np.arange(len(o)).reshape(shape)[..., centre].reshape(-1)
    normal = ng[rows].astype(np.float64)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    # the normal as a renderer would use it: flipped toward the viewer
    toward = np.einsum("ij,ij->i", normal, d[rows]) > 0
    normal[toward] *= -1.0
    normal = normal.reshape(ids.shape + (3,)).astype(np.float32)
    timings["assembly"] = (time.perf_counter_ns() - clock) * 1e-9
    timings["total"] = sum(timings.values())
    frame = Frame(
        ids=np.ascontiguousarray(ids, dtype=np.int64), depth=np.ascontiguousarray(depth), normal=np.ascontiguousarray(normal),
        timings=timings, counters={"rays": int(len(o)), "recast_past_culled_back_faces": int(recasts),
                                   "hits": int(hit.sum())},
        effects={"simulated": [], "skipped": {}, "visibility_only": True}, source=source,
    )
    return frame.check()


def _first_visible(embree, origins, directions, tfar, camera, threads, start_depth):
    """Closest hits that count: past back faces of closed opaque meshes and past surfaces
    in front of the near plane, none beyond the far plane (to scenes.camera_rays'
    clip_slack). Directions are scaled to eye depth, which is start_depth + t."""
    view_direction = None if camera.projection == "perspective" else -camera_basis(camera)[2]
    first_origins = origins
    geom, prim, t, ng = embree.intersect(origins, directions, tfar, threads)
    total = np.zeros(len(origins))
    recasts = 0

    def slack(rows_t):
        return clip_slack(first_origins + rows_t[:, None] * directions)

    for _ in range(64):
        reached = np.where(geom >= 0, total + t, 0.0)
        before = (geom >= 0) & (start_depth + reached < camera.near - slack(reached))
        culled = ((geom >= 0) & embree.back_facing(geom, prim, view_direction)) | before
        if not culled.any():
            break
        rows = np.flatnonzero(culled)
        recasts += len(rows)
        # tnear is fixed at 0: restart just past the culled hit, by an offset scaled to the
        # coordinates' magnitude so that the float32 origin lies beyond the surface
        hit_point = origins[rows] + t[rows][:, None] * directions[rows]
        length = np.linalg.norm(directions[rows], axis=1)
        step = t[rows] + np.maximum(np.abs(hit_point).max(axis=1), 1.0) * 2.0**-16 / length
        total[rows] += step
        o = origins[rows] + step[:, None] * directions[rows]
        origins = origins.copy()
        origins[rows] = o
        remaining = tfar[rows] - total[rows]
        g, p, tt, n = embree.intersect(o, directions[rows], np.maximum(remaining, 0.0), threads)
        geom[rows], prim[rows], ng[rows] = g, p, n
        t[rows] = tt
    t = t + total
    beyond = (geom >= 0) & (start_depth + t > camera.far + slack(np.where(geom >= 0, t, 0.0)))
    geom = np.where(beyond, _MISS, geom)
    return geom, prim, t, ng, recasts


def shadow_factor(scene, points, light, normals=None, embree=None, origin=None,
                  threads: int | None = None, min_height=None, transparency: bool = True) -> np.ndarray:
    """S_i of DESIGN.md at world points (N, 3): RGB, the product of kt of the transparent
    surfaces strictly between each point and the light, 0 behind anything opaque.

    Rays from each point toward the light (to the light's position for point lights and
    spots, along -direction for directional ones), by scenes/shadow_rays.py's rule: the
    origin offset by the float32 slack along the receiver's geometric normal (`normals`,
    required) toward the light, and a hit counting only where it lies more than the
    slack above the receiver's plane and away from the light, so that neither the
    receiver nor a surface coplanar with it ever shadows it. Hits that do not count, and
    transparent ones (their kt multiplied), are passed by re-casting past them.
    `threads`: as `EmbreeScene.intersect` (default all cores). `min_height` (scalar or
    (N,)) passes occluders lower than that above the receiver's plane too
    (shadow_rays.counts_as_occluder). `transparency=False`: every surface is opaque (a
    method that does not simulate transparency is compared with that).
    """
    points = np.asarray(points, dtype=np.float64)
    if normals is None:
        raise ValueError("shadow rays need the receivers' geometric normals")
    if origin is None:
        origin = scene.camera.eye
    if embree is None:
        embree = EmbreeScene(scene, origin)
    rel = points - embree.origin
    n = len(rel)
    if light.type == "directional":
        to_light = -np.asarray(light.direction, dtype=np.float64)
        to_light = np.broadcast_to(to_light / np.linalg.norm(to_light), rel.shape)
        target = None
        limit = np.full(n, 1e30)
    else:
        target = np.asarray(light.position, dtype=np.float64) - embree.origin
        segment = target - rel
        limit = np.linalg.norm(segment, axis=1)
        to_light = segment / np.maximum(limit, 1e-300)[:, None]
    up = toward(normals, to_light)
    start = rel + up * plane_slack(rel)[:, None]
    if target is not None:
        limit = np.linalg.norm(target - start, axis=1)
    directions = np.ascontiguousarray(to_light)
    s = np.ones((n, 3))
    s[limit <= 0.0] = 1.0
    active = np.flatnonzero(limit > 0.0)
    travelled = np.zeros(n)
    for _ in range(256):
        if len(active) == 0:
            break
        g, p, t, _ = embree.intersect(start[active], directions[active], limit[active] - travelled[active],
                                      threads)
        hit = g >= 0
        active, g, t = active[hit], g[hit], t[hit]
        if len(active) == 0:
            break
        hit_point = start[active] + t[:, None] * directions[active]
        height = None if min_height is None else np.broadcast_to(min_height, (n,))[active]
        counts = counts_as_occluder(rel[active], up[active], hit_point, target, height)
        kt = np.array([embree.kt[k] for k in g]).reshape(-1, 3) if transparency else np.zeros((len(g), 3))
        opaque = counts & ~np.any(kt > 0.0, axis=1)
        s[active[opaque]] = 0.0
        filtering = counts & ~opaque
        s[active[filtering]] *= kt[filtering]
        # go on past every hit that left light through (a transparent one, or one that is
        # not between): tnear is 0, so restart just past it, by an offset scaled to the
        # coordinates' magnitude so that the float32 origin really lies beyond the surface
        keep = ~opaque & np.any(s[active] > 0, axis=1)
        rows = active[keep]
        offset = np.maximum(np.abs(hit_point[keep]).max(axis=1), 1.0) * 2.0**-16
        step = t[keep] + offset
        travelled[rows] += step
        start[rows] += step[:, None] * directions[rows]
        active = rows
    return s


def _embreex_version() -> str:
    try:
        from importlib.metadata import version

        return version("embreex")
    except Exception:  # noqa: BLE001 - a version string is informational
        return "unknown"
