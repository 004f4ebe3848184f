"""The independence statement is measured: derived from the objects Mitsuba loaded, term
by term for the terms the scene has, and checked here against those objects."""

from __future__ import annotations

import re

import numpy as np
import pytest
from crossrender.comparisons.harness import compare
from crossrender.references import mitsuba
from crossrender.references.mitsuba import select_variant
from crossrender.references.mitsuba.independence import statement
from crossrender.references.mitsuba.modes import _mitsuba
from crossrender.references.mitsuba.translate import builtins_differ, translate

from crossrender import scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm


def described(obj) -> str:
    """What the loaded object is, read from its own description (not from its class
    attribute, which the statement uses): 'SmoothDiffuse[...]', 'ClassicBSDF[...]'."""
    text = str(obj)
    inner = re.search(r"brdf\[0\]\s*=\s*(\w+)\[", text)
    return inner.group(1) if inner else text.split("[")[0]


def terms_of(scene, effects=None, prefer_builtins=False):
    mi, dr = _mitsuba(select_variant())
    effects = set(scene.effects().enabled) if effects is None else set(effects)
    tr = translate(scene, mi, dr, effects, prefer_builtins=prefer_builtins)
    return tr, {t["term"]: t for t in statement(scene, tr, effects, "center")}


@pytest.mark.parametrize("name", ["warn-studio", "spheres-kd", "abuffer-panes", "cornell-box", "coloured-lights"])
def test_each_term_names_the_classes_mitsuba_loaded_for_it(name):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    tr, terms = terms_of(scene)
    effects = scene.effects().enabled
    materials = [scene.materials[m.material] for m in scene.meshes]
    for term, attribute in (("diffuse", "kd"), ("specular", "ks")):
        loaded = {described(tr.meshes[i].bsdf()) for i, m in enumerate(materials)
                  if np.any(np.asarray(getattr(m, attribute)) > 0)}
        if term not in effects or not loaded:
            assert term not in terms, f"{name}: {term} stated though the scene has none"
            continue
        stated = {c.split("(")[-1].rstrip(")") for c in terms[term]["classes"]}
        assert stated == loaded, (name, term)
        ours = {"ClassicBSDF"}
        expected = "crossrender" if loaded <= ours else ("mitsuba" if not loaded & ours else "both")
        assert terms[term]["by"] == expected, (name, term)
    lit = [k for k, light in enumerate(scene.lights) if np.any(light.intensity > 0)]
    emitters = {described(tr.emitters[k]) for k in lit}
    assert set(terms["lights"]["classes"]) == emitters
    assert terms["lights"]["by"] == ("crossrender" if emitters == {"ClassicPointEmitter"} else
                                     "mitsuba" if "ClassicPointEmitter" not in emitters else "both")
    assert ("ambient" in terms) == ("ambient" in effects)
    assert terms["sum over lights"]["by"] == "crossrender" and terms["visibility"]["by"] == "mitsuba"


def test_no_specular_plugin_is_named_where_no_material_has_ks():
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    assert all(not np.any(m.ks > 0) for m in scene.materials.values())
    _, terms = terms_of(scene)
    assert "specular" not in terms and "spotlights" not in terms


def test_preferring_built_ins_moves_the_diffuse_term_to_mitsubas_own_code():
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    effects = set(scene.effects().enabled)
    assert builtins_differ(scene, effects)
    _, exact = terms_of(scene)
    tr, preferred = terms_of(scene, prefer_builtins=True)
    assert exact["diffuse"]["by"] == "crossrender" and preferred["diffuse"]["by"] == "mitsuba"
    assert {described(m.bsdf()) for m in tr.meshes} == {"SmoothDiffuse"}


def test_the_built_ins_depart_only_on_the_pixels_they_name():
    scene = scenes.load(scenes.library_dir() / "spheres-ka-kd.toml")
    exact = mitsuba.render(scene)
    builtin = mitsuba.render(scene, builtins=True)
    departed = builtin.source["builtin_departures"] != 0
    assert 0 < departed.sum() < 0.01 * departed.size
    relative = np.abs(builtin.radiance - exact.radiance).max(axis=2) / np.maximum(exact.radiance.max(axis=2), 1e-3)
    assert relative[~departed].max() < 1e-5  # float32 rounding of the same terms
    assert relative[departed].max() > 1e-2  # where the built-in's V.N test cuts in


def test_every_pairing_of_a_comparison_carries_its_statement_and_the_counts_add_up():
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    result = compare(scene, methods=("zbuffer", "abuffer"))
    assert {p.reference_mode for p in result.pairings} >= {"center", "center built-ins", "subsample", "area"}
    for pairing in result.pairings:
        statement_ = pairing.independence
        assert statement_["summary"] and set(statement_["independent_judged_terms"]) <= set(statement_["judged_terms"])
        if pairing.verdict == "reported":
            assert statement_["judged_terms"] == []
    builtin = next(p for p in result.pairings if p.reference_mode == "center built-ins")
    exact = next(p for p in result.pairings if p.reference == "mitsuba" and p.reference_mode == "center")
    assert "diffuse" in builtin.independence["independent_judged_terms"]
    assert "diffuse" not in exact.independence["independent_judged_terms"]
    assert builtin.verdict == "pass" and builtin.radiance["builtin_departures"]["shading_horizon"] > 0
