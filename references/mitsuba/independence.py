"""What a Mitsuba render computed with Mitsuba's own code and what it took from crossrender.

Derived from the scene Mitsuba actually loaded, term by term for the terms the scene
has: each shape's BSDF and each emitter, by its class (a built-in's C++ class name,
such as `SmoothDiffuse` or `PointLight`, or the Python class of one of crossrender's
plugins, `ClassicBSDF` or `ClassicPointEmitter`), never from a table of scene names.
What no class decides is said by what the render did: the rays are traced by Mitsuba's
`ray_intersect`, the camera rays and the sum over every light are crossrender's
(camera.py, estimator.py) unless Mitsuba's own `direct` integrator rendered the image.

Each term is `{"term", "by", "how", "classes"}`, `by` being "mitsuba" (Mitsuba's own
code computed it), "crossrender" (crossrender's code, run by Mitsuba) or "both" (part
each: named in `how`).
"""

from __future__ import annotations

import re

import numpy as np

MITSUBA, CROSSRENDER, BOTH = "mitsuba", "crossrender", "both"
_INNER = re.compile(r"brdf\[0\]\s*=\s*(\w+)\[")


def loaded_class(obj) -> tuple[str, str]:
    """(class name, whose code): a plugin of crossrender's by its Python class, a
    built-in by Mitsuba's C++ class name (a `twosided` wrapper by what it wraps)."""
    kind = type(obj)
    if not kind.__module__.startswith("mitsuba"):
        return kind.__name__, CROSSRENDER
    name = obj.class_name()
    inner = _INNER.search(str(obj)) if name.startswith("TwoSided") else None
    return (f"{name}({inner.group(1)})" if inner else name), MITSUBA


def _group(entries: list[tuple[str, str]], noun: str) -> tuple[str, list[str], str]:
    """Whose code computed a term over these objects, their classes, and a phrase."""
    owners = {owner for _, owner in entries}
    by = owners.pop() if len(owners) == 1 else BOTH
    classes = sorted({name for name, _ in entries})
    counted = {name: sum(1 for n, _ in entries if n == name) for name in classes}
    plural = noun.replace("mesh", "meshes", 1) if noun.startswith("mesh") else noun + "s"
    phrase = ", ".join(f"{name} on {count} {noun if count == 1 else plural}" for name, count in counted.items())
    return by, classes, phrase


def _positive(colour) -> bool:
    return bool(np.any(np.asarray(colour, dtype=np.float64) > 0.0))


def statement(scene, translation, effects, mode: str, integrator: str | None = None) -> list[dict]:
    """The terms of this render (module docstring) for the scene Mitsuba loaded."""
    effects = set(effects)
    builtin_integrator = integrator is not None and integrator.startswith("mi.render")
    terms = [{"term": "visibility", "by": MITSUBA, "classes": ["Scene.ray_intersect"],
              "how": "Mitsuba's ray_intersect over its own acceleration structure; the back faces of culled meshes "
                     "skipped by crossrender's estimator, by DESIGN.md's table"}]
    terms.append({"term": "camera", "by": CROSSRENDER if not builtin_integrator else MITSUBA,
                  "classes": ["scenes/camera_rays.py"] if not builtin_integrator else ["perspective sensor"],
                  "how": ("camera rays from crossrender's float64 convention, checked against Mitsuba's sensor"
                          if not builtin_integrator else "Mitsuba's own sensor samples the pixel")})
    materials = [scene.materials[m.material] for m in scene.meshes]
    bsdfs = [loaded_class(shape.bsdf()) for shape in translation.meshes]
    lit = [k for k, light in enumerate(scene.lights) if _positive(light.intensity)]
    if "ambient" in effects:
        terms.append({"term": "ambient", "by": CROSSRENDER, "classes": ["estimator.py"],
                      "how": "ka I_a added by crossrender's estimator (no Mitsuba emitter is ambient light)"})
    for term, attribute in (("diffuse", "kd"), ("specular", "ks")):
        chosen = [bsdfs[i] for i, m in enumerate(materials) if term in effects and _positive(getattr(m, attribute))]
        if chosen and lit:
            by, classes, phrase = _group(chosen, f"mesh with {attribute} > 0")
            terms.append({"term": term, "by": by, "classes": classes, "how": f"BSDF eval: {phrase}"})
    if lit and ("diffuse" in effects or "specular" in effects):
        emitters = [loaded_class(translation.emitters[k]) for k in lit]
        by, classes, phrase = _group(emitters, "light")
        terms.append({"term": "lights", "by": by, "classes": classes,
                      "how": f"emitter sample_direction (direction, distance, I_l and its falloff): {phrase}"})
        for term, kinds in (("attenuation", ("point", "spot")), ("spotlights", ("spot",))):
            chosen = [loaded_class(translation.emitters[k]) for k in lit if scene.lights[k].type in kinds]
            if term in effects and chosen:
                by, classes, phrase = _group(chosen, "light")
                terms.append({"term": term, "by": by, "classes": classes, "how": phrase})
        terms.append({"term": "sum over lights", "by": MITSUBA if builtin_integrator else CROSSRENDER,
                      "classes": ["direct integrator"] if builtin_integrator else ["estimator.py"],
                      "how": ("Mitsuba's direct integrator, sampling the lights" if builtin_integrator else
                              "every light summed by crossrender's estimator (Mitsuba's direct integrator samples "
                              "one light per sample)")})
    if "shadows" in effects and any(scene.lights[k].casts_shadows for k in lit):
        transparent = "transparency" in effects and any(not m.opaque for m in materials)
        terms.append({"term": "shadows", "by": BOTH if transparent else MITSUBA,
                      "classes": ["Scene.ray_intersect"],
                      "how": "Mitsuba's ray_intersect along shadow rays cast by scenes/shadow_rays.py's rule" + (", re-cast past transparent surfaces with kt multiplied by "
                                                        "crossrender's estimator" if transparent else "")})
    if "transparency" in effects and any(not m.opaque for m in materials):
        terms.append({"term": "transparency", "by": CROSSRENDER, "classes": ["estimator.py"],
                      "how": "camera rays continued through transparent surfaces and composited by the seed's rule, "
                             "by crossrender's estimator"})
    if mode == "subsample":
        terms.append({"term": "subsample average", "by": CROSSRENDER, "classes": ["subsamples.py"],
                      "how": "the box-filtered average at scenes.sampling's positions, and the fragment-rate slack"})
    return terms
