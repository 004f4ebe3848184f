"""What a pairing's agreement proves: which of the terms it judged the reference computed
with code not written here.

A reference Frame's `source["independence"]` lists its terms, each computed by the
reference's own code ("mitsuba", "embree"), by crossrender's ("crossrender": a plugin,
the estimator's sum, the camera convention), or by both. A pairing judges visibility
where a visibility metric was judged and every radiance term where a radiance metric
was; of those judged terms, the ones the reference computed with its own code were
checked against code not written here. Agreement on a term computed by crossrender's
plugin checks the renderer against a second implementation of the same reading of the
seed, run on Mitsuba's ray tracing: it proves the two agree, not that the reading is
right.
"""

from __future__ import annotations

OWN = ("mitsuba", "embree", "image")
VISIBILITY_TERMS = ("visibility", "camera", "back faces")
VISIBILITY_METRICS = ("visibility_agreement", "visibility_strict", "depth_rel_max", "depth_rel_p99")


def image_terms(name: str) -> list[dict]:
    return [{"term": "radiance", "by": "image", "classes": [name],
             "how": "an image given by the user, made by whatever made it"}]


def pairing_statement(pairing, ref_terms: list[dict]) -> dict:
    """The pairing's `independence`: the reference's terms, the ones it judged, and how
    many of those were computed by code not written here."""
    judged = {m.name for m in pairing.metrics if m.passed is not None}
    visibility_judged = bool(judged & set(VISIBILITY_METRICS))
    radiance_judged = any(name.startswith(("radiance_", "shadow_", "ztest_")) for name in judged)
    # radiance is judged on the pixels whose visibility agrees: it rests on every term
    judged_terms = [t["term"] for t in ref_terms
                    if radiance_judged or (visibility_judged and t["term"] in VISIBILITY_TERMS)]
    independent = [t["term"] for t in ref_terms if t["term"] in judged_terms and t["by"] in OWN]
    own = [t for t in ref_terms if t["by"] in OWN]
    ours = [t for t in ref_terms if t["by"] == "crossrender"]
    both = [t for t in ref_terms if t["by"] == "both"]
    return {"reference": pairing.reference, "terms": ref_terms, "judged_terms": judged_terms,
            "independent_judged_terms": independent,
            "summary": summary(own, ours, both, len(independent), len(judged_terms))}


def summary(own, ours, both, independent: int, judged: int) -> str:
    def names(terms):
        return ", ".join(f"{t['term']} ({'/'.join(t['classes'])})" for t in terms) or "nothing"

    text = f"its own code: {names(own)}; crossrender's: {names(ours)}"
    if both:
        text += f"; both: {names(both)}"
    return text + f"; {independent} of {judged} judged terms checked against code not written here"
