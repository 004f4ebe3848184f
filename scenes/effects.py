"""Effect analysis: which effects a scene calls for (DESIGN.md, "Effects").

"Simulate only the effects a scene calls for": every renderer stage runs only if its
effect is in the set returned here, and a reference compared with a Frame simulates
exactly that Frame's effects. An effect is called for when some part of the scene can
make it visible:

- ambient: I_a > 0 and some mesh's material has ka > 0;
- diffuse: a light with I_l > 0 and some mesh's material with kd > 0;
- specular: a light with I_l > 0 and some mesh's material with ks > 0;
- attenuation: a point or spot light whose f(d) is not identically 1, i.e. a1 > 0,
  a2 > 0 or a0 > 1 (f = min(1, 1/a0) = 1 for a0 <= 1 when a1 = a2 = 0);
- spotlights: a spot light with I_l > 0;
- shadows: a shadow-casting light with I_l > 0 and at least two triangles (a single
  triangle cannot shadow itself);
- transparency: some mesh's material has kt > 0;
- antialiasing: the render settings ask for more than one sample per pixel.

`[effects]` then removes shadows, transparency, specular, attenuation and
antialiasing where it sets them false.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ALL_EFFECTS = (
    "ambient",
    "diffuse",
    "specular",
    "attenuation",
    "spotlights",
    "shadows",
    "transparency",
    "antialiasing",
)
SWITCHABLE = ("shadows", "transparency", "specular", "attenuation", "antialiasing")


@dataclass(frozen=True)
class EffectSet:
    """What a scene calls for (`enabled`), and why each other effect is absent."""

    enabled: frozenset[str]
    absent: dict[str, str] = field(default_factory=dict)  # effect -> reason

    def __contains__(self, effect: str) -> bool:
        return effect in self.enabled

    def without(self, effect: str, reason: str) -> "EffectSet":
        if effect not in self.enabled:
            return self
        absent = dict(self.absent)
        absent[effect] = reason
        return EffectSet(self.enabled - {effect}, absent)

    def as_dict(self) -> dict:
        return {
            "enabled": [e for e in ALL_EFFECTS if e in self.enabled],
            "absent": {e: self.absent[e] for e in ALL_EFFECTS if e in self.absent},
        }


def _attenuates(light) -> bool:
    if light.type == "directional":
        return False
    a0, a1, a2 = light.attenuation
    return a1 > 0.0 or a2 > 0.0 or a0 > 1.0


def analyse(scene) -> EffectSet:
    used = [scene.materials[m.material] for m in scene.meshes if len(m.triangles)]
    lit = [light for light in scene.lights if (light.intensity > 0.0).any()]
    called: dict[str, str | None] = {}

    def need(effect: str, condition: bool, reason_absent: str) -> None:
        called[effect] = None if condition else reason_absent

    need(
        "ambient",
        bool((scene.ambient > 0.0).any()) and any((m.ka > 0.0).any() for m in used),
        "no ambient light, or ka = 0 on every mesh",
    )
    need("diffuse", bool(lit) and any((m.kd > 0.0).any() for m in used), "no lit light, or kd = 0 on every mesh")
    need("specular", bool(lit) and any((m.ks > 0.0).any() for m in used), "no lit light, or ks = 0 on every mesh")
    need("attenuation", any(_attenuates(light) for light in lit), "no point or spot light attenuates")
    need("spotlights", any(light.type == "spot" for light in lit), "no spot light")
    need(
        "shadows",
        any(light.casts_shadows for light in lit) and scene.triangle_count >= 2,
        "no shadow-casting light, or nothing that could cast a shadow",
    )
    need("transparency", any(not m.opaque for m in used), "every material is opaque (kt = 0)")
    need("antialiasing", scene.render.resolved_samples > 1, "one sample per pixel")

    enabled = {e for e, reason in called.items() if reason is None}
    absent = {e: reason for e, reason in called.items() if reason is not None}
    for effect in SWITCHABLE:
        if effect in enabled and not getattr(scene.effect_switches, effect):
            enabled.discard(effect)
            absent[effect] = "switched off in [effects]"
    return EffectSet(frozenset(enabled), absent)
