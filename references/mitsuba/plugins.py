"""Python plugins for what Mitsuba's built-ins cannot express of the classic model.

Sources: the seed's illumination model (Phong and Blinn-Phong specular, the
angle-dependent coefficient W(theta), the attenuation f(d) = min(1, 1/(a0 + a1 d +
a2 d^2)), Warn's spotlight with cone and flaps) and DESIGN.md's Mitsuba mapping: an
emitter carries pi * I_l (times f and the spot factor), a BSDF returns
(kd (N.L) + ks W spec)/pi, so the estimator's product of the two is the classic
term kd I_l (N.L) f sp + ks I_l W spec f sp.

- `classic` (BSDF): the classic reflection with the shading normal flipped toward the
  viewer on two-sided surfaces seen from the back (black on one-sided ones), and no
  V.N test (the built-in `diffuse` has one: DESIGN.md).
- `classic_point` (emitter): a point light with the classic attenuation and its clamp,
  and, when `spot` is set, Warn's factor cos(gamma)^p with the cone and the flaps, in
  SCENE_FORMAT.md's light frame (not Mitsuba's Frame3f, which picks other axes).

Plugins are registered per variant: `register(mi)` registers them for the active one.
Every method works on scalars (scalar_rgb) and on wide arrays (llvm_ad_rgb) alike,
since it is written with Dr.Jit operations only.
"""

from __future__ import annotations

import math

import numpy as np

BSDF_NAME = "classic"
EMITTER_NAME = "classic_point"

_REGISTERED: set[str] = set()


def light_frame(direction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SCENE_FORMAT.md's spot frame: z' = the axis, x' = normalize(u x z') with u = +y
    (or +x where the axis is within 0.999 of +-y), y' = z' x x'."""
    a = np.asarray(direction, dtype=np.float64)
    a = a / np.linalg.norm(a)
    u = np.array([0.0, 1.0, 0.0]) if abs(a[1]) <= 0.999 else np.array([1.0, 0.0, 0.0])
    x = np.cross(u, a)
    x /= np.linalg.norm(x)
    return x, np.cross(a, x), a


def register(mi) -> None:
    """Register the plugins for Mitsuba's active variant (once per variant)."""
    variant = mi.variant()
    if variant in _REGISTERED:
        return
    import drjit as dr

    mi.register_bsdf(BSDF_NAME, _bsdf_class(mi, dr))
    mi.register_emitter(EMITTER_NAME, _emitter_class(mi, dr))
    _REGISTERED.add(variant)


def _rgb(props, name, default):
    if name in props:
        value = props[name]
        try:
            return [float(value[0]), float(value[1]), float(value[2])]
        except TypeError:
            return [float(value)] * 3
    return list(default)


def _bsdf_class(mi, dr):
    class ClassicBSDF(mi.BSDF):
        """(kd (N.L) + ks W(theta) spec)/pi with the classic model's normal and tests."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.kd = mi.Color3f(*_rgb(props, "kd", (0.0, 0.0, 0.0)))
            self.ks = mi.Color3f(*_rgb(props, "ks", (0.0, 0.0, 0.0)))
            self.shininess = float(props.get("shininess", 1.0))
            self.fresnel = float(props.get("fresnel", -1.0))  # < 0: constant ks
            self.blinn = str(props.get("specular", "blinn")) == "blinn"
            self.two_sided = bool(props.get("two_sided", False))
            # two components, so that a context can ask for the diffuse or the specular
            # term alone (the per-term images), as it can of the built-in `diffuse`
            sides = mi.BSDFFlags.FrontSide | (mi.BSDFFlags.BackSide if self.two_sided else mi.BSDFFlags.Empty)
            diffuse, glossy = mi.BSDFFlags.DiffuseReflection | sides, mi.BSDFFlags.GlossyReflection | sides
            self.m_components = [diffuse, glossy]
            self.m_flags = diffuse | glossy

        def classic(self, si, wo, active, ctx=None):
            # the viewer's side decides, by the geometric normal (DESIGN.md's back-face table)
            from_back = dr.dot(si.n, si.to_world(si.wi)) < 0.0
            sign = dr.select(from_back, -1.0, 1.0)
            n = mi.Vector3f(0.0, 0.0, sign)  # the shading normal, in its own frame
            n_dot_l = dr.dot(n, wo)
            lit = active & (n_dot_l > 0.0)
            if not self.two_sided:
                lit &= ~from_back
            if self.blinn:
                half = wo + si.wi
                length = dr.norm(half)
                cos_phi = dr.select(length > 0.0, dr.dot(n, half) / dr.maximum(length, 1e-30), 0.0)
            else:
                reflected = 2.0 * n_dot_l * n - wo
                cos_phi = dr.dot(si.wi, reflected)
            spec = dr.select(cos_phi > 0.0, dr.power(dr.maximum(cos_phi, 1e-38), self.shininess), 0.0)
            if self.fresnel >= 0.0:
                w = self.fresnel + (1.0 - self.fresnel) * dr.power(1.0 - dr.clip(n_dot_l, 0.0, 1.0), 5.0)
            else:
                w = 1.0
            diffuse_on = ctx is None or ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0)
            specular_on = ctx is None or ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
            value = mi.Color3f(0.0)
            if diffuse_on:
                value += self.kd * n_dot_l
            if specular_on:
                value += self.ks * (w * spec)
            return dr.select(lit, value * (1.0 / math.pi), 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self.classic(si, wo, active, ctx)

        def pdf(self, ctx, si, wo, active=True):
            return dr.select(active & (mi.Frame3f.cos_theta(wo) * dr.sign(mi.Frame3f.cos_theta(si.wi)) > 0.0),
                             mi.warp.square_to_cosine_hemisphere_pdf(dr.abs(wo)), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            # cosine-weighted on the viewer's side: only an integrator that samples the
            # BSDF uses it, and with point and directional lights it never finds one
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            wo = mi.Vector3f(wo.x, wo.y, dr.mulsign(wo.z, mi.Frame3f.cos_theta(si.wi)))
            bs = mi.BSDFSample3f()
            bs.wo = wo
            bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(mi.Vector3f(wo.x, wo.y, dr.abs(wo.z)))
            bs.eta = 1.0
            bs.sampled_type = +mi.BSDFFlags.DiffuseReflection
            bs.sampled_component = 0
            value = self.classic(si, wo, active)
            return bs, dr.select(bs.pdf > 0.0, value / dr.maximum(bs.pdf, 1e-30), 0.0)

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return f"ClassicBSDF[kd={self.kd}, ks={self.ks}, ns={self.shininess}]"

    return ClassicBSDF


def _emitter_class(mi, dr):
    class ClassicPointEmitter(mi.Emitter):
        """pi I_l f(d) sp: a point light with the classic attenuation, optionally Warn's spot."""

        def __init__(self, props):
            mi.Emitter.__init__(self, props)
            self.scalar_position = _rgb(props, "position", (0.0, 0.0, 0.0))
            self.position = mi.Point3f(*self.scalar_position)
            self.intensity = mi.Color3f(*_rgb(props, "intensity", (1.0, 1.0, 1.0)))
            self.a = _rgb(props, "attenuation", (0.0, 0.0, 1.0))
            self.spot = bool(props.get("spot", False))
            self.exponent = float(props.get("exponent", 0.0))
            cutoff = float(props.get("cutoff", 90.0))
            self.cos_cutoff = math.cos(math.radians(cutoff)) if cutoff < 90.0 else None
            self.flaps = [None, None, None]
            for k, axis in enumerate("xyz"):
                if f"flap_{axis}" in props:
                    lo_hi = _rgb(props, f"flap_{axis}", (0.0, 0.0, 0.0))
                    self.flaps[k] = (lo_hi[0], lo_hi[1])
            frame = light_frame(_rgb(props, "direction", (0.0, 0.0, -1.0)))
            # plain floats: a Dr.Jit Vector3f constant such as (0, 1, 0) was widened in place
            # to the first batch it met in dr.dot, and the next batch of another size failed
            self.frame = [tuple(float(c) for c in axis) for axis in frame]
            self.m_flags = +mi.EmitterFlags.DeltaPosition
            self.m_needs_sample_2 = False
            self.m_needs_sample_3 = False

        def falloff(self, to_point, distance):
            """f(d) times the spot factor for vectors from the light to the points."""
            a0, a1, a2 = self.a
            denominator = a0 + a1 * distance + a2 * distance * distance
            f = dr.select(denominator > 0.0, dr.minimum(1.0, 1.0 / dr.maximum(denominator, 1e-38)), 1.0)
            if not self.spot:
                return f
            x, y, z = (to_point.x * a[0] + to_point.y * a[1] + to_point.z * a[2] for a in self.frame)
            cos_gamma = dr.select(distance > 0.0, z / dr.maximum(distance, 1e-38), 0.0)
            factor = dr.select(z > 0.0, dr.power(dr.maximum(cos_gamma, 0.0), self.exponent), 0.0)
            if self.exponent == 0.0:
                factor = dr.select(z > 0.0, 1.0, 0.0)
            if self.cos_cutoff is not None:
                factor = dr.select(cos_gamma >= self.cos_cutoff, factor, 0.0)
            for coordinate, slab in zip((x, y, z), self.flaps):
                if slab is not None:
                    factor = dr.select((coordinate >= slab[0]) & (coordinate <= slab[1]), factor, 0.0)
            return f * factor

        def sample_direction(self, it, sample, active=True):
            d = self.position - it.p
            distance = dr.norm(d)
            inverse = dr.select(distance > 0.0, 1.0 / dr.maximum(distance, 1e-38), 0.0)
            ds = mi.DirectionSample3f()
            ds.p = self.position
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.d = d * inverse
            ds.dist = distance
            # a light at distance 0 contributes nothing there (DESIGN.md)
            value = self.intensity * self.falloff(-d, distance)
            value = dr.select(active & (distance > 0.0), value, 0.0)
            return ds, mi.Color3f(value)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            d = ds.p - it.p
            return mi.Color3f(self.intensity * self.falloff(-d, dr.norm(d)))

        def eval(self, si, active=True):
            return mi.Color3f(0.0)

        def sample_position(self, time, sample, active=True):
            ps = mi.PositionSample3f()
            ps.p = self.position
            ps.n = mi.Normal3f(0.0)
            ps.uv = mi.Point2f(0.0)
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, mi.Float(1.0)

        def sample_wavelengths(self, si, sample, active=True):
            return mi.Color0f(), mi.Color3f(1.0)

        def bbox(self):
            return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(*self.scalar_position))

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return f"ClassicPointEmitter[spot={self.spot}]"

    return ClassicPointEmitter
