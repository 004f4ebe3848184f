"""Error tracing: which term of the illumination sum, and which light, a radiance error is in.

The renderer and Mitsuba's estimator both return the sum's terms apart (ambient, and
the diffuse and the specular term of each light, `scenes.frame.term_names`). On the
pixels where both see the same surface, the absolute error of each term is summed
over pixels and channels; a term's share is its part of the sum of all terms' errors.
The total's error is at most that sum (terms can cancel), so a share of 0.97 on
`light3.diffuse` says the error is almost all in one light's diffuse term.

A term one side lacks counts as zero there: a renderer that dropped the last light has
no `light3.*` images, and its error lands on exactly those terms.
"""

from __future__ import annotations

import numpy as np

from . import metrics


def trace(ours_terms: dict, ref_terms: dict, ref_radiance: np.ndarray, agreeing: np.ndarray) -> dict:
    """Per-term errors on agreeing pixels, the worst term and its share of the error."""
    names = list(ref_terms) + [name for name in ours_terms if name not in ref_terms]
    eps = metrics.radiance_floor(ref_radiance)
    zero = np.zeros(agreeing.shape + (3,))
    per_term, sums = {}, {}
    for name in names:
        a = np.asarray(ours_terms.get(name, zero), dtype=np.float64)[agreeing]
        b = np.asarray(ref_terms.get(name, zero), dtype=np.float64)[agreeing]
        error = np.abs(a - b)
        sums[name] = float(error.sum())
        rel = error / np.maximum(np.abs(b), eps)
        per_term[name] = {
            "abs_max": float(error.max()) if error.size else 0.0,
            "rel_p999": float(np.quantile(rel.max(axis=1), 0.999)) if error.size else 0.0,
            "ours_mean": float(a.mean()) if a.size else 0.0,
            "reference_mean": float(b.mean()) if b.size else 0.0,
            "missing_in": "ours" if name not in ours_terms else ("reference" if name not in ref_terms else None),
        }
    total = sum(sums.values())
    for name in names:
        per_term[name]["share"] = sums[name] / total if total > 0 else 0.0
    worst = max(names, key=lambda n: sums[n]) if total > 0 else None
    return {"worst": worst, "worst_share": per_term[worst]["share"] if worst else 0.0, "terms": per_term,
            "pixels": int(agreeing.sum())}


def summary(traced: dict) -> str:
    """One line for a report: where the error is."""
    if traced.get("worst") is None:
        return "term tracing: the terms agree exactly"
    worst = traced["worst"]
    term = traced["terms"][worst]
    missing = f"; ours has no {worst} image" if term["missing_in"] == "ours" else ""
    return (f"term tracing: {traced['worst_share']:.0%} of the absolute error is in {worst} "
            f"(mean {term['ours_mean']:.4g} ours, {term['reference_mean']:.4g} reference{missing})")
