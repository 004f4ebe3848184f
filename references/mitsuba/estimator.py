"""The classic estimator: deterministic direct lighting along given camera rays, by Mitsuba.

For each camera ray (camera.py's, checked against Mitsuba's sensor), Mitsuba's `ray_intersect`, and for
*every* light (summed: Mitsuba's built-in `direct` integrator samples one light per
sample, which is not the classic sum) the emitter's `sample_direction`, a shadow ray,
and the BSDF's `eval`. The emitters and BSDFs are Mitsuba's built-ins where they are
exact and the Python plugins of plugins.py elsewhere (translate.py decides), so the
light's value over pi is I_l f(d) sp and pi times the BSDF is kd (N.L) + ks W spec.

What the estimator adds itself, because no emitter or BSDF can express it: ka * I_a;
the skipping of back-face hits on culled meshes (closed, opaque), per DESIGN.md's
table, the ray going on; transparency, by continuing the camera ray through
transparent surfaces and compositing the layers front to back with the seed's rule
I = (1 - kt) I_refl + kt I_trans; shadow rays from the receiver toward the light by
scenes/shadow_rays.py's rule (neither the receiver nor a surface coplanar with it is
between), re-cast past transparent surfaces, multiplying their kt. No sampler, no
randomness: the same rays give the same answer.

With `with_terms`, the estimator also returns each term of the sum apart (ambient, and
the diffuse and the specular term of every light, named as `scenes.frame.term_names`),
composited through transparent layers with the same weights as the total: the BSDF is
asked once per lobe (a BSDF context holding only its diffuse or only its glossy lobe),
so each term is Mitsuba's own, not the total split by the estimator.

Used by the pixel-centre mode (one ray through each pixel centre) and by the area mode
(jittered stratified rays averaged per pixel), in either variant (backends.py); the
pixel-centre and area modes of an opaque scene in the llvm variant (without term
images) use wide_estimator.py, the same estimate on Dr.Jit arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crossrender.scenes.camera_rays import clip_slack
from crossrender.scenes.shadow_rays import counts_as_occluder, plane_slack, toward

from .backends import Hits, Rays, continue_past

MAX_LAYERS = 4096
MAX_CULLED = 64
MAX_SHADOW_LAYERS = 256


@dataclass
class Layers:
    """Every layer a batch of camera rays composited, one row each, in layer order per
    ray: the ray, the surface id, its compositing weight T (1 - kt) and its reflected
    radiance I_refl (what the subsample mode's shading-variation bound is made of)."""

    ray: np.ndarray  # (R,) int64 index into the batch
    surface: np.ndarray  # (R,) int64 surface id
    weight: np.ndarray  # (R, 3)
    shading: np.ndarray  # (R, 3)
    layer: np.ndarray  # (R,) int64, 0 for the first surface along the ray


@dataclass
class Traced:
    radiance: np.ndarray  # (N, 3) float64
    alpha: np.ndarray  # (N,)
    ids: np.ndarray  # (N,) int64, -1 for background
    depth: np.ndarray  # (N,) eye depth, +inf for background
    normal: np.ndarray  # (N, 3) shading normal as used, 0 for background
    layers: int
    terms: np.ndarray | None = None  # (N, 1 + 2L, 3) when asked for
    composited: Layers | None = None  # with record_layers
    departures: np.ndarray | None = None  # (N,) uint8 DEPARTURES bits, where a preferred built-in departs


# where a built-in, preferred over a plugin, departs from the classic model (translate.py)
DEPARTURES = {"shading_horizon": 1, "inside_unit_distance": 2}


def departures(rules: dict, hits: Hits, d: np.ndarray) -> np.ndarray:
    """Per first hit, the DEPARTURES bits: V on the other side of the shading normal than
    of the geometric one, on a mesh whose diffuse term is the built-in's (it decides the
    side by the shading normal, the classic model by the geometric one); the hit within
    distance 1 of a built-in point light (the classic attenuation clamps there)."""
    codes = np.zeros(len(hits.mesh), dtype=np.uint8)
    hit = hits.mesh >= 0
    shading_side = np.einsum("ij,ij->i", hits.shading_n, d)
    geometric_side = np.einsum("ij,ij->i", hits.n, d)
    crossed = (shading_side == 0.0) | ((shading_side > 0.0) != (geometric_side > 0.0))
    codes[hit & rules["shading_horizon"][hits.mesh] & crossed] |= DEPARTURES["shading_horizon"]
    for position in rules["inside_unit_distance"]:
        near = np.linalg.norm(hits.p - position, axis=1) < 1.0
        codes[hit & near] |= DEPARTURES["inside_unit_distance"]
    return codes


def _joined(parts: list[tuple]) -> Layers:
    if not parts:
        return Layers(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                      np.zeros(0, np.int64))
    return Layers(*(np.concatenate([part[k] for part in parts]) for k in range(5)))


class Estimator:
    """The translated scene and what tracing a batch of camera rays needs."""

    def __init__(self, scene, tr, backend, effects, with_terms: bool = False):
        self.scene, self.tr, self.backend, self.effects = scene, tr, backend, set(effects)
        self.with_terms = with_terms
        self.materials = [scene.materials[m.material] for m in scene.meshes]
        transparency = "transparency" in self.effects
        self.cullable = np.array([bool(m.closed and (scene.materials[m.material].opaque or not transparency))
                                  for m in scene.meshes] + [False])
        self.transparent = np.array([transparency and not m.opaque for m in self.materials] + [False])
        self.has_normals = np.array([m.normals is not None for m in scene.meshes] + [False])
        self.two_sided = np.array([m.two_sided for m in self.materials] + [True])
        forward = np.asarray(scene.camera.target, dtype=np.float64) - scene.camera.eye
        self.forward = forward / np.linalg.norm(forward)
        # per mesh, and a last row of zeros that mesh index -1 (no hit) picks
        self.tables = {attribute: np.array([np.broadcast_to(np.asarray(getattr(m, attribute), dtype=np.float64), 3)
                                            for m in self.materials] + [np.zeros(3)], dtype=np.float64)
                       for attribute in ("ka", "kt")}

    def per_hit(self, attribute: str, mesh: np.ndarray) -> np.ndarray:
        return np.take(self.tables[attribute], mesh, axis=0)

    def first_counting_hit(self, rays: Rays, active: np.ndarray) -> Hits:
        """The first hit that counts: past back faces of closed opaque meshes and past
        surfaces in front of the near plane; none beyond the far plane (both planes
        inclusive, to camera.clip_slack)."""
        backend = self.backend
        hits = backend.intersect(rays, active)
        for _ in range(MAX_CULLED):
            back = np.einsum("ij,ij->i", hits.n, rays.d) >= 0.0
            before = self.depth_of(hits) < self.scene.camera.near - clip_slack(hits.p)
            culled = (back & self.cullable[hits.mesh] | before) & (hits.mesh >= 0)
            if not culled.any():
                break
            rays = _where(culled, continue_past(hits, rays.d, rays.maxt - _t(hits, rays)), rays)
            hits = backend.merge(culled, backend.intersect(rays, culled), hits)
        beyond = (hits.mesh >= 0) & (self.depth_of(hits) > self.scene.camera.far + clip_slack(hits.p))
        if beyond.any():
            hits = Hits(np.where(beyond, -1, hits.mesh), hits.prim, hits.p, hits.n, hits.shading_n, hits.raw)
        return hits

    def depth_of(self, hits: Hits) -> np.ndarray:
        """Eye depth of camera-relative hit points (0 for misses)."""
        return hits.p @ self.forward

    def trace(self, rays: Rays, record_layers: bool = False) -> Traced:
        """Radiance, alpha, ids, depth and normal of each camera ray; `record_layers` also
        returns every layer composited (`Traced.composited`)."""
        n = len(rays.d)
        effects, background = self.effects, np.asarray(self.scene.render.background, dtype=np.float64)
        hits = self.first_counting_hit(rays, np.ones(n, dtype=bool))
        first, rays_first = hits, rays
        first_hit = hits.mesh >= 0
        ids = np.where(first_hit, (hits.mesh << 32) | hits.prim, -1)
        depth = np.where(first_hit, hits.p @ self.forward, np.inf)
        layer_radiance, first_normal, layer_terms = self.shade(hits, rays)
        kt = self.per_hit("kt", hits.mesh) if "transparency" in effects else np.zeros((n, 3))
        total = np.zeros((n, 3))
        terms = np.zeros((n, 1 + 2 * len(self.scene.lights), 3)) if self.with_terms else None
        through = np.ones((n, 3))
        alive = first_hit.copy()
        layers = 0
        recorded = []
        while alive.any():
            layers += 1
            weight = np.where(alive[:, None], through * (1.0 - kt), 0.0)
            total += weight * layer_radiance
            if record_layers:
                rows = np.flatnonzero(alive)
                recorded.append((rows, (hits.mesh[rows] << 32) | hits.prim[rows], weight[rows], layer_radiance[rows],
                                 np.full(len(rows), layers - 1, dtype=np.int64)))
            if terms is not None:
                terms += weight[:, None, :] * layer_terms
            through = np.where(alive[:, None], through * kt, through)
            alive &= _any_positive(kt)
            if not alive.any() or layers >= MAX_LAYERS:
                break
            rays = _where(alive, continue_past(hits, rays.d, rays.maxt - _t(hits, rays)), rays)
            hits = self.backend.merge(alive, self.first_counting_hit(rays, alive), hits)
            ended = alive & (np.where(alive, hits.mesh, -1) < 0)
            # a ray that left the last layer sees the background through what it passed
            total += np.where(ended[:, None], through * background, 0.0)
            through = np.where(ended[:, None], 0.0, through)
            alive &= ~ended
            mesh = np.where(alive, hits.mesh, -1)
            layer_radiance, _, layer_terms = self.shade(Hits(mesh, hits.prim, hits.p, hits.n, hits.shading_n, hits.raw),
                                                        rays)
            kt = self.per_hit("kt", mesh) if "transparency" in effects else np.zeros((n, 3))
        # rays cut off after the last layer allowed see the background through what they passed
        total += np.where((first_hit & _any_positive(through))[:, None], through * background, 0.0)
        total = np.where(first_hit[:, None], total, background)
        alpha = np.where(first_hit, 1.0 - (through[:, 0] + through[:, 1] + through[:, 2]) / 3.0, 0.0)
        normal = np.where(first_hit[:, None], first_normal, 0.0)
        codes = departures(self.tr.departures, first, rays_first.d) if self.tr.departures is not None else None
        return Traced(total, alpha, ids, depth, normal, layers, terms, _joined(recorded) if record_layers else None,
                      codes)

    def every_hit(self, rays: Rays, limit: int = MAX_LAYERS) -> tuple[Layers, int]:
        """Every surface each ray passes through, opaque ones included (back faces of
        culled meshes still skipped), with its reflected radiance there: the surfaces an
        A-buffer's fragments cover along the ray, hidden or not (`weight` is zero).
        Returns the rows and how many rays were cut off after `limit` surfaces."""
        n = len(rays.d)
        alive = np.ones(n, dtype=bool)
        hits = self.first_counting_hit(rays, alive)
        recorded = []
        for layer in range(limit):
            alive &= hits.mesh >= 0
            if not alive.any():
                return _joined(recorded), 0
            mesh = np.where(alive, hits.mesh, -1)
            shading, _, _ = self.shade(Hits(mesh, hits.prim, hits.p, hits.n, hits.shading_n, hits.raw), rays)
            rows = np.flatnonzero(alive)
            recorded.append((rows, (hits.mesh[rows] << 32) | hits.prim[rows], np.zeros((len(rows), 3)),
                             shading[rows], np.full(len(rows), layer, dtype=np.int64)))
            rays = _where(alive, continue_past(hits, rays.d, rays.maxt - _t(hits, rays)), rays)
            hits = self.backend.merge(alive, self.first_counting_hit(rays, alive), hits)
        return _joined(recorded), int((alive & (hits.mesh >= 0)).sum())

    def transmittance(self, hits: Hits, k: int, to_light: np.ndarray, distance: np.ndarray,
                      lit: np.ndarray) -> np.ndarray:
        """S_i along the shadow ray: 0 behind anything opaque, the product of kt otherwise,
        by scenes/shadow_rays.py's rule (neither the receiver nor a surface coplanar with
        it is between it and the light), the same as Embree's shadow rays."""
        light = self.scene.lights[k]
        directional = light.type == "directional"
        s = np.ones((len(lit), 3))
        up = toward(hits.n, to_light)
        origin = hits.p + up * plane_slack(hits.p)[:, None]
        target = None if directional else hits.p + to_light * distance[:, None]
        maxt = np.full(len(lit), np.inf) if directional else np.linalg.norm(target - origin, axis=1)
        rays = Rays(origin, to_light, maxt)
        alive = lit.copy()
        for _ in range(MAX_SHADOW_LAYERS):
            if not alive.any():
                break
            blocker = self.backend.intersect(rays, alive)
            mesh = np.where(alive, blocker.mesh, -1)
            blocked = mesh >= 0
            between = blocked & counts_as_occluder(hits.p, up, blocker.p, target)
            clear = between & self.transparent[mesh]
            s[between & ~clear] = 0.0
            s[clear] *= self.per_hit("kt", mesh)[clear]
            # past a transparent surface, or one that is not between, toward the light
            alive = blocked & (clear | ~between) & _any_positive(s)
            if not alive.any():
                break
            remaining = None if directional else np.linalg.norm(target - blocker.p, axis=1)
            rays = _where(alive, continue_past(blocker, rays.d, remaining), rays)
        return s

    def shade(self, hits: Hits, rays: Rays):
        """Reflected radiance I_refl of each hit (all lights summed), the normal used, and
        (with_terms) the terms of that sum apart, (N, 1 + 2L, 3), else None."""
        scene, effects, mesh = self.scene, self.effects, hits.mesh
        hit = mesh >= 0
        normal = np.where(self.has_normals[mesh][:, None], hits.shading_n, hits.n)
        # N.V < 0 for the unit view vector V = -d / |d|, without normalising d
        from_back = np.einsum("ij,ij->i", hits.n, rays.d) > 0.0
        normal = np.where(from_back[:, None], -normal, normal)
        black = hit & from_back & ~self.two_sided[mesh]
        radiance = np.zeros((len(mesh), 3))
        terms = np.zeros((len(mesh), 1 + 2 * len(scene.lights), 3)) if self.with_terms else None
        if "ambient" in effects:
            radiance += self.per_hit("ka", mesh) * np.asarray(scene.ambient)
            if terms is not None:
                terms[:, 0] = radiance
        reflects = ("diffuse" in effects) or ("specular" in effects)
        for k, light in enumerate(scene.lights):
            if not reflects or not np.any(light.intensity > 0):
                continue
            to_light, distance, intensity = self.backend.emitter(k, hits, hit)
            n_dot_l = np.einsum("ij,ij->i", normal, to_light)
            lit = hit & (distance > 0) & (n_dot_l > 0.0) & ~black & _any_positive(intensity)
            if not lit.any():
                continue
            if "shadows" in effects and light.casts_shadows:
                intensity = intensity * self.transmittance(hits, k, to_light, distance, lit)
            reflected = self.backend.bsdf(hits, to_light, lit)
            radiance += np.where(lit[:, None], intensity * reflected, 0.0)
            if terms is not None:
                for j, part in enumerate(("diffuse", "specular")):
                    alone = self.backend.bsdf(hits, to_light, lit, part)
                    terms[:, 1 + 2 * k + j] = np.where(lit[:, None], intensity * alone, 0.0)
        radiance[black | ~hit] = 0.0
        if terms is not None:
            terms[black | ~hit] = 0.0
        return radiance, normal, terms


def _any_positive(rgb: np.ndarray) -> np.ndarray:
    """Per row of an (N, 3) array, whether any channel is > 0 (numpy's reductions over
    a 3-long axis cost several times the three comparisons)."""
    return (rgb[:, 0] > 0.0) | (rgb[:, 1] > 0.0) | (rgb[:, 2] > 0.0)


def _t(hits: Hits, rays: Rays) -> np.ndarray:
    """Distance along each ray to its hit (0 for misses)."""
    return np.where(hits.mesh >= 0, np.einsum("ij,ij->i", hits.p - rays.o, rays.d), 0.0)


def _where(mask: np.ndarray, new: Rays, old: Rays) -> Rays:
    return Rays(np.where(mask[:, None], new.o, old.o), np.where(mask[:, None], new.d, old.d),
                np.where(mask, new.maxt, old.maxt))
