"""The classic estimator of opaque scenes on Dr.Jit arrays: both modes' fast path.

The same estimate as estimator.py (read its docstring): camera rays from camera.py,
Mitsuba's `ray_intersect`, back-face hits on closed meshes skipped by going on
along the ray, ka * I_a added, and every light summed with the emitter's
`sample_direction`, a shadow ray and the BSDF's `eval`. What differs is where it runs:
estimator.py brings every Mitsuba answer back to numpy and computes in float64, some
fifty passes over each batch; here the whole batch stays in Dr.Jit (llvm_ad_rgb), each
step is a fused kernel, and only radiance and alpha come back, which is faster
(docs/decisions/code-history.md).

What it leaves to estimator.py: transparency (layers composited front to back and
shadow rays re-cast past transparent surfaces, with kt multiplied), the per-term images
and the scalar variant. `applies` says whether a scene's effects are within its reach.

It rounds in float32 where estimator.py rounds in float64, so the two agree to about
1e-6 relative at the same film positions, except where a decision made on a rounded
value flips (N.L or a shadow ray grazing an edge): tests/references holds the two to
that. Ids and alpha are the same, and depth, computed from Mitsuba's hit point in
float64 as estimator.py does, is the same on every bundled scene; a ray continued past
a culled back face starts from an origin computed in float32 here, so its hit may
differ in the last bits.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.camera_rays import CLIP_ULPS, FLOAT32_ULP
from crossrender.scenes.shadow_rays import SHADOW_ULPS

from .backends import _flat, _soa, bsdf_contexts
from .camera import camera_rays
from .estimator import MAX_CULLED, MAX_SHADOW_LAYERS


def applies(effects) -> bool:
    """Whether this estimator computes the classic sum for these effects."""
    return "transparency" not in set(effects)


class WideEstimator:
    """The translated scene's tables as Dr.Jit arrays, and the tracing of film positions."""

    def __init__(self, scene, tr, mi, dr, effects):
        if not applies(effects):
            raise ValueError("the wide estimator renders opaque scenes only: transparency needs estimator.py")
        self.scene, self.tr, self.mi, self.dr = scene, tr, mi, dr
        self.effects = set(effects)
        self.mi_scene = tr.mi_scene
        self.context = bsdf_contexts(mi)["all"]
        materials = [scene.materials[m.material] for m in scene.meshes]
        # Mitsuba numbers shapes in its registry; this table maps that number to the mesh
        registry = [int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(m))[0]) for m in tr.meshes]
        mesh_of = np.full(max(registry, default=0) + 1, -1, dtype=np.int32)
        mesh_of[registry] = np.arange(len(registry), dtype=np.int32)
        self.mesh_of = mi.Int32(mesh_of)
        # per mesh, and a last entry that a miss (mesh -1, read as the last index) picks
        def table(values, kind):
            return kind(np.asarray(list(values) + [0], dtype=np.float32 if kind is mi.Float else np.uint32))

        self.cullable = table((int(m.closed) for m in scene.meshes), mi.UInt32)
        self.has_normals = table((int(m.normals is not None) for m in scene.meshes), mi.UInt32)
        self.two_sided = table((int(m.two_sided) for m in materials), mi.UInt32)
        ambient = np.asarray(scene.ambient, dtype=np.float64)
        ka_ia = [np.broadcast_to(np.asarray(m.ka, dtype=np.float64), 3) * ambient for m in materials]
        self.ka_ia = [table((float(c[channel]) for c in ka_ia), mi.Float) for channel in range(3)]
        self.background = mi.Color3f(*[float(c) for c in scene.render.background])
        forward = np.asarray(scene.camera.target, dtype=np.float64) - scene.camera.eye
        self.forward = forward / np.linalg.norm(forward)
        self.view = mi.Vector3f(*[float(c) for c in self.forward])

    def _mesh(self, si, hit):
        """Mesh index of each hit, -1 for a miss."""
        mi, dr = self.mi, self.dr
        registry = dr.reinterpret_array(mi.UInt32, si.shape)
        return dr.select(hit, dr.gather(mi.Int32, self.mesh_of, registry, hit), -1)

    def _per_mesh(self, table, mesh):
        mi, dr = self.mi, self.dr
        index = dr.select(mesh >= 0, mi.UInt32(mesh), dr.width(table) - 1)
        return dr.gather(type(table), table, index)

    def _slack(self, si):
        """camera.clip_slack of each hit: CLIP_ULPS float32 ulps of its distance."""
        return CLIP_ULPS * FLOAT32_ULP * self.dr.norm(si.p)

    def _first_counting_hit(self, ray):
        """The first hit that counts: past back faces of closed meshes and surfaces in
        front of the near plane, none beyond the far plane (estimator.py)."""
        mi, dr = self.mi, self.dr
        si = self.mi_scene.ray_intersect(ray)
        hit = si.is_valid()
        mesh = self._mesh(si, hit)
        near, far = float(self.scene.camera.near), float(self.scene.camera.far)
        for _ in range(MAX_CULLED):
            before = dr.dot(si.p, self.view) < near - self._slack(si)
            culled = hit & (((dr.dot(si.n, ray.d) >= 0.0) & (self._per_mesh(self.cullable, mesh) != 0)) | before)
            if not dr.any(culled):
                break
            # go on along the ray itself from just past the hit (backends.continue_past)
            t = dr.dot(si.p - ray.o, ray.d)
            magnitude = (dr.maximum(dr.maximum(dr.abs(si.p.x), dr.abs(si.p.y)), dr.abs(si.p.z)) + 1.0) * 2.0**-16
            ray = mi.Ray3f(dr.select(culled, si.p + ray.d * magnitude, ray.o), ray.d,
                           dr.select(culled, dr.maximum(ray.maxt - t - magnitude, 0.0), ray.maxt), ray.time,
                           ray.wavelengths)
            again = self.mi_scene.ray_intersect(ray, culled)
            si = dr.select(culled, again, si)
            hit = dr.select(culled, again.is_valid(), hit)
            mesh = dr.select(culled, self._mesh(again, hit), mesh)
        hit &= dr.dot(si.p, self.view) <= far + self._slack(si)
        mesh = dr.select(hit, mesh, -1)
        return si, hit, mesh

    def _occluded(self, si, ds, directional: bool, active):
        """Whether an opaque surface lies between each hit and the light, by
        scenes/shadow_rays.py's rule (estimator.py's `transmittance`, opaque)."""
        mi, dr = self.mi, self.dr
        slack_of = SHADOW_ULPS * FLOAT32_ULP
        up = dr.mulsign(si.n, dr.dot(si.n, ds.d))
        o = si.p + up * (slack_of * dr.norm(si.p))
        if directional:
            d, maxt = mi.Vector3f(ds.d), mi.Float(3.0e38)
        else:
            segment = ds.p - o
            maxt = dr.norm(segment)
            d = segment / dr.maximum(maxt, 1e-30)
        blocked = mi.Bool(False)
        for _ in range(MAX_SHADOW_LAYERS):
            shadow = self.mi_scene.ray_intersect(mi.Ray3f(o, d, maxt, 0.0, mi.Color0f()), active)
            met = active & shadow.is_valid()
            slack = slack_of * dr.maximum(dr.norm(si.p), dr.norm(shadow.p))
            between = met & (dr.dot(shadow.p - si.p, up) > slack)
            if not directional:
                between &= dr.norm(shadow.p - ds.p) > slack
            blocked |= between
            active = met & ~between
            if not dr.any(active):
                break
            # past a surface that is not between, on the same line (backends.continue_past)
            step = dr.dot(shadow.p - o, d) + (dr.maximum(dr.maximum(dr.abs(shadow.p.x), dr.abs(shadow.p.y)),
                                                          dr.abs(shadow.p.z)) + 1.0) * 2.0**-16
            o = dr.select(active, o + d * step, o)
            maxt = dr.select(active, dr.maximum(maxt - step, 0.0), maxt)
        return blocked

    def _shade(self, si, hit, mesh, ray):
        """I_refl of each hit, all lights summed, and the normal it used (estimator.py's
        `shade`, opaque)."""
        mi, dr, scene, effects = self.mi, self.dr, self.scene, self.effects
        from_back = dr.dot(si.n, ray.d) > 0.0
        normal = dr.select(self._per_mesh(self.has_normals, mesh) != 0, si.sh_frame.n, si.n)
        normal = dr.select(from_back, -normal, normal)
        black = hit & from_back & (self._per_mesh(self.two_sided, mesh) == 0)
        radiance = mi.Color3f(0.0)
        if "ambient" in effects:
            radiance += mi.Color3f(*[self._per_mesh(channel, mesh) for channel in self.ka_ia])
        if "diffuse" in effects or "specular" in effects:
            for k, light in enumerate(scene.lights):
                if not np.any(light.intensity > 0):
                    continue
                ds, value = self.tr.emitters[k].sample_direction(si, mi.Point2f(0.5, 0.5), hit)
                lit = (hit & (ds.dist > 0.0) & (dr.dot(normal, ds.d) > 0.0) & ~black
                       & ((value.x > 0.0) | (value.y > 0.0) | (value.z > 0.0)))
                if "shadows" in effects and light.casts_shadows:
                    lit &= ~self._occluded(si, ds, light.type == "directional", lit)
                reflected = si.bsdf().eval(self.context, si, si.to_local(ds.d), lit)
                radiance += dr.select(lit, value * reflected, 0.0)
        return dr.select(hit & ~black, radiance, 0.0), normal

    def _ray(self, film_xy):
        """camera.py's rays through the film positions, as one Dr.Jit ray."""
        mi = self.mi
        rays = camera_rays(self.scene.camera, film_xy)

        def vector(kind, array):
            array = np.ascontiguousarray(np.asarray(array, dtype=np.float32).T)
            return kind(array[0], array[1], array[2])

        maxt = np.minimum(rays.maxt, np.finfo(np.float32).max).astype(np.float32)
        return mi.Ray3f(vector(mi.Point3f, rays.o), vector(mi.Vector3f, rays.d), mi.Float(maxt), 0.0, mi.Color0f())

    def _traced(self, film_xy):
        dr = self.dr
        ray = self._ray(film_xy)
        si, hit, mesh = self._first_counting_hit(ray)
        shaded, normal = self._shade(si, hit, mesh, ray)
        radiance = dr.select(hit, shaded, self.background)
        alpha = dr.select(hit, 1.0, 0.0)
        return len(film_xy), si, hit, mesh, normal, radiance, alpha

    def trace(self, film_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Radiance (N, 3) float64 and alpha (N,) of camera rays through film positions
        (N, 2) in [0, 1]^2, as estimator.py's `trace` gives them for an opaque scene."""
        n, si, hit, mesh, normal, radiance, alpha = self._traced(film_xy)
        self.dr.eval(radiance, alpha)
        return _soa(radiance, n), _flat(alpha, n).astype(np.float64)

    def trace_first_hits(self, film_xy: np.ndarray) -> dict:
        """`trace` and what the pixel-centre mode reports besides: ids ((mesh << 32) |
        triangle, -1 for background), eye depth (+inf) and the normal as shaded (0), with
        the names estimator.py's centre pass uses."""
        dr = self.dr
        n, si, hit, mesh, normal, radiance, alpha = self._traced(film_xy)
        dr.eval(radiance, alpha, si.p, si.prim_index, mesh, normal)
        first_hit = _flat(hit, n).astype(bool)
        ids = (_flat(mesh, n).astype(np.int64) << 32) | _flat(si.prim_index, n).astype(np.int64)
        # depth along the view axis in float64 from Mitsuba's float32 hit point, as estimator.py
        depth = np.where(first_hit, _soa(si.p, n) @ self.forward, np.inf)
        return {"radiance": _soa(radiance, n), "alpha": _flat(alpha, n).astype(np.float64),
                "ids": np.where(first_hit, ids, -1), "depth": depth,
                "normal": np.where(first_hit[:, None], _soa(normal, n), 0.0), "terms": None, "layers": 1}

