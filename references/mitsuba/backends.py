"""What the estimator asks of Mitsuba, for a batch of rays, in either variant.

The estimator (estimator.py) is numpy over batches of rays and hits; every question it
puts to Mitsuba goes through one of these two backends, so one estimator serves both:

- `WideBackend` (llvm_ad_rgb): each call is one vectorised Mitsuba call over the batch;
- `ScalarBackend` (scalar_rgb): the same calls, one ray at a time, in a Python loop
  (slow, about 20 us per call; for machines without a working libLLVM, and for the
  cross-check of the two variants).

Rays are numpy float64 (origins, directions, maxt), camera-relative like every float32
consumer; Mitsuba sees them as float32. Camera rays come from camera.py; the sensor's
own (`sensor_rays`) only check them. Hits carry numpy arrays plus the backend's own
handle on Mitsuba's surface interactions, which BSDF and emitter queries need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Rays:
    o: np.ndarray  # (N, 3)
    d: np.ndarray  # (N, 3)
    maxt: np.ndarray  # (N,)


@dataclass
class Hits:
    mesh: np.ndarray  # (N,) scene mesh index, -1 for a miss or an inactive ray
    prim: np.ndarray  # (N,) triangle index
    p: np.ndarray  # (N, 3) hit point
    n: np.ndarray  # (N, 3) geometric normal
    shading_n: np.ndarray  # (N, 3) Mitsuba's shading normal (interpolated vertex normals)
    raw: object  # the backend's surface interactions


def continue_past(hits: Hits, d: np.ndarray, maxt: np.ndarray | None = None) -> Rays:
    """A ray that goes on along d from just past each hit.

    Mitsuba's `spawn_ray` offsets the origin along the surface normal (by about 1e-4 of
    the coordinates' magnitude): at oblique incidence that moves the ray's *line* sideways
    on every layer it passes, enough for a ray through 100 panes to gain or lose one. Here
    the offset is along the ray itself, so the line stays the line.
    """
    magnitude = (np.abs(hits.p).max(axis=1) + 1.0) * 2.0**-16
    origin = hits.p + d * magnitude[:, None]
    if maxt is None:
        maxt = np.full(len(d), np.inf)
    else:
        maxt = np.maximum(maxt - magnitude, 0.0)
    return Rays(origin, d, maxt)


def _soa(value, n: int) -> np.ndarray:
    """A Dr.Jit 3-vector array as numpy (n, 3); Dr.Jit keeps a value that is the same
    for every lane (an orthographic ray's direction, a directional light's) as one."""
    array = np.asarray(value.numpy() if hasattr(value, "numpy") else value)
    array = array.T if array.ndim == 2 and array.shape[0] == 3 else array.reshape(-1, 3)
    out = np.empty((n, 3))
    out[...] = array  # the float64 cast, the transpose and the broadcast in one pass
    return out


def _flat(value, n: int) -> np.ndarray:
    array = np.asarray(value.numpy() if hasattr(value, "numpy") else value).reshape(-1)
    return np.ascontiguousarray(np.broadcast_to(array, (n,)))


def bsdf_contexts(mi) -> dict:
    """BSDF contexts for the whole value and for each classic term alone: the diffuse
    term is every BSDF's diffuse lobe (the built-in `diffuse`'s only one), the specular
    term the `classic` plugin's glossy lobe."""
    radiance = mi.TransportMode.Radiance
    return {"all": mi.BSDFContext(),
            "diffuse": mi.BSDFContext(radiance, mi.BSDFFlags.DiffuseReflection),
            "specular": mi.BSDFContext(radiance, mi.BSDFFlags.GlossyReflection)}


class WideBackend:
    def __init__(self, mi, dr, tr):
        self.mi, self.dr, self.tr = mi, dr, tr
        self.scene = tr.mi_scene
        self.pointers = [mi.ShapePtr(m) for m in tr.meshes]
        self.contexts = bsdf_contexts(mi)

    def _vector(self, kind, array):
        array = np.ascontiguousarray(np.asarray(array, dtype=np.float32).T)
        return kind(array[0], array[1], array[2])

    def _ray(self, rays: Rays):
        mi = self.mi
        maxt = np.where(np.isfinite(rays.maxt), rays.maxt, np.finfo(np.float32).max).astype(np.float32)
        return mi.Ray3f(self._vector(mi.Point3f, rays.o), self._vector(mi.Vector3f, rays.d), mi.Float(maxt), 0.0,
                        mi.Color0f())

    def sensor_rays(self, film_xy: np.ndarray) -> Rays:
        """Mitsuba's own camera rays through film positions (camera.py checks them)."""
        mi = self.mi
        sensor = self.scene.sensors()[0]
        xy = np.asarray(film_xy, dtype=np.float32)
        ray, _ = sensor.sample_ray(0.0, 0.0, mi.Point2f(xy[:, 0], xy[:, 1]), mi.Point2f(0.5, 0.5))
        return self._rays(ray, len(xy))

    def _rays(self, ray, n) -> Rays:
        maxt = _flat(ray.maxt, n).astype(np.float64)
        return Rays(_soa(ray.o, n), _soa(ray.d, n), np.where(maxt >= np.finfo(np.float32).max, np.inf, maxt))

    def intersect(self, rays: Rays, active: np.ndarray) -> Hits:
        mi, dr = self.mi, self.dr
        si = self.scene.ray_intersect(self._ray(rays), mi.Bool(np.asarray(active, dtype=bool)))
        dr.eval(si)
        n = len(active)
        # SurfaceInteraction.is_valid() is t != inf; read from t, evaluated already, it costs
        # no kernel launch
        valid = (_flat(si.t, n) != np.inf) & active
        mesh = np.full(n, -1, dtype=np.int64)
        for k, pointer in enumerate(self.pointers):
            mesh[_flat(si.shape == pointer, n).astype(bool) & valid] = k
        return Hits(mesh, _flat(si.prim_index, n).astype(np.int64), _soa(si.p, n), _soa(si.n, n),
                    _soa(si.sh_frame.n, n), si)

    def merge(self, mask: np.ndarray, new: Hits, old: Hits) -> Hits:
        m = mask[:, None]
        raw = self.dr.select(self.mi.Bool(mask), new.raw, old.raw)
        self.dr.eval(raw)
        return Hits(np.where(mask, new.mesh, old.mesh), np.where(mask, new.prim, old.prim),
                    np.where(m, new.p, old.p), np.where(m, new.n, old.n), np.where(m, new.shading_n, old.shading_n),
                    raw)

    def bsdf(self, hits: Hits, wo: np.ndarray, active: np.ndarray, part: str = "all") -> np.ndarray:
        """pi times the BSDF value for light arriving from wo: kd (N.L) + ks W spec, or
        one of the two terms (`part` "diffuse" or "specular")."""
        mi = self.mi
        si = hits.raw
        value = si.bsdf().eval(self.contexts[part], si, si.to_local(self._vector(mi.Vector3f, wo)), mi.Bool(active))
        return _soa(value, len(wo)) * np.pi

    def emitter(self, k: int, hits: Hits, active: np.ndarray):
        """Direction to light k, its distance, and I_l f sp (the emitter's value over pi)."""
        mi = self.mi
        n = len(active)
        ds, value = self.tr.emitters[k].sample_direction(hits.raw, mi.Point2f(0.5, 0.5), mi.Bool(active))
        return _soa(ds.d, n), _flat(ds.dist, n).astype(np.float64), _soa(value, n) / np.pi

class ScalarBackend:
    """The same questions, one ray at a time (scalar_rgb)."""

    def __init__(self, mi, dr, tr):
        self.mi, self.dr, self.tr = mi, dr, tr
        self.scene = tr.mi_scene
        self.mesh_of_id = {m.id(): k for k, m in enumerate(tr.meshes)}
        self.contexts = bsdf_contexts(mi)

    def _ray(self, o, d, maxt):
        mi = self.mi
        maxt = float(maxt) if np.isfinite(maxt) else float(np.finfo(np.float32).max)
        return mi.Ray3f(mi.Point3f(*map(float, o)), mi.Vector3f(*map(float, d)), maxt, 0.0, mi.Color0f())

    @staticmethod
    def _rays(rays_list) -> Rays:
        o = np.array([[r.o[0], r.o[1], r.o[2]] for r in rays_list], dtype=np.float64).reshape(-1, 3)
        d = np.array([[r.d[0], r.d[1], r.d[2]] for r in rays_list], dtype=np.float64).reshape(-1, 3)
        maxt = np.array([r.maxt for r in rays_list], dtype=np.float64)
        return Rays(o, d, np.where(maxt >= np.finfo(np.float32).max, np.inf, maxt))

    def sensor_rays(self, film_xy: np.ndarray) -> Rays:
        mi = self.mi
        sensor = self.scene.sensors()[0]
        rays = [sensor.sample_ray(0.0, 0.0, mi.Point2f(float(x), float(y)), mi.Point2f(0.5, 0.5))[0]
                for x, y in np.asarray(film_xy, dtype=np.float32)]
        return self._rays(rays)

    def intersect(self, rays: Rays, active: np.ndarray) -> Hits:
        n = len(rays.d)
        mesh = np.full(n, -1, dtype=np.int64)
        prim = np.zeros(n, dtype=np.int64)
        p, normal, shading = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        raw = [None] * n
        for i in np.flatnonzero(active):
            si = self.scene.ray_intersect(self._ray(rays.o[i], rays.d[i], rays.maxt[i]))
            if not si.is_valid():
                continue
            raw[i] = si
            mesh[i] = self.mesh_of_id[si.shape.id()]
            prim[i] = si.prim_index
            p[i], normal[i], shading[i] = list(si.p), list(si.n), list(si.sh_frame.n)
        return Hits(mesh, prim, p, normal, shading, raw)

    def merge(self, mask: np.ndarray, new: Hits, old: Hits) -> Hits:
        m = mask[:, None]
        raw = [a if k else b for a, b, k in zip(new.raw, old.raw, mask)]
        return Hits(np.where(mask, new.mesh, old.mesh), np.where(mask, new.prim, old.prim),
                    np.where(m, new.p, old.p), np.where(m, new.n, old.n), np.where(m, new.shading_n, old.shading_n),
                    raw)

    def bsdf(self, hits: Hits, wo: np.ndarray, active: np.ndarray, part: str = "all") -> np.ndarray:
        mi = self.mi
        out = np.zeros((len(wo), 3))
        context = self.contexts[part]
        for i in np.flatnonzero(active):
            si = hits.raw[i]
            if si is None:
                continue
            value = si.bsdf().eval(context, si, si.to_local(mi.Vector3f(*map(float, wo[i]))), True)
            out[i] = list(value)
        return out * np.pi

    def emitter(self, k: int, hits: Hits, active: np.ndarray):
        mi = self.mi
        n = len(hits.mesh)
        d, dist, value = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
        emitter = self.tr.emitters[k]
        for i in np.flatnonzero(active):
            si = hits.raw[i]
            if si is None:
                continue
            ds, v = emitter.sample_direction(si, mi.Point2f(0.5, 0.5), True)
            d[i], dist[i], value[i] = list(ds.d), ds.dist, list(v)
        return d, dist, value / np.pi
