"""What every report of a suite counts, computed once, so that the Markdown summary, the
JUnit file and the HTML page cannot disagree.

A *check* is one judged metric of one pairing of one scene (JUnit's test case), a
crashed or timed-out scene (one check, an error), or a regression against a baseline
(one check, a failure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

VERDICT_ORDER = {"error": 0, "fail": 1, "unjudged": 2, "pass": 3, "skipped": 4}


@dataclass
class Check:
    scene: str
    name: str
    status: str  # "pass", "fail", "error"
    message: str = ""


def scene_labels(suite) -> list[str]:
    """Each result's scene name, with its path where two scenes of the suite share the name."""
    names = [r.scene["name"] for r in suite.results]
    return [f"{name} ({r.scene.get('path')})" if names.count(name) > 1 else name
            for name, r in zip(names, suite.results)]


def checks(suite) -> list[Check]:
    out = []
    for result, scene in zip(suite.results, scene_labels(suite)):
        if result.verdict == "error":
            out.append(Check(scene, "scene", "error", result.error or "error"))
            continue
        # too little judged is a failed check of its own: it never passes by saying nothing
        for reason in getattr(result, "unjudged", None) or []:
            out.append(Check(scene, f"unjudged: {reason.split(':')[0]}", "fail", reason))
        for pairing in result.pairings:
            for metric in pairing.metrics:
                if metric.passed is None:
                    continue
                name = f"{pairing.method} vs {pairing.reference} {pairing.reference_mode}: {metric.name}"
                message = "" if metric.passed else failure_text(metric)
                out.append(Check(scene, name, "pass" if metric.passed else "fail", message))
    for regression in getattr(suite, "regressions", []) or []:
        out.append(Check(regression["scene"], f"regression: {regression['pairing']}: {regression['metric']}", "fail",
                         f"{regression['metric']} went from {regression['old']:.4g} to {regression['new']:.4g}"))
    return out


def failure_text(metric) -> str:
    return f"{metric.name} = {format_value(metric.value)} (must be {metric.passes_when} {metric.tolerance:g})"


def counts(suite) -> dict:
    cases = checks(suite)
    return {"checks": len(cases), "failed": sum(c.status == "fail" for c in cases),
            "errors": sum(c.status == "error" for c in cases),
            "scenes": len(suite.results), "scenes_passed": sum(r.verdict == "pass" for r in suite.results),
            "scenes_failed": sum(r.verdict == "fail" for r in suite.results),
            "scenes_unjudged": sum(r.verdict == "unjudged" for r in suite.results),
            "scenes_errors": sum(r.verdict == "error" for r in suite.results)}


def independence_counts(suite) -> dict:
    """Over every pairing of the suite: how many judged terms there were, and how many of
    them the reference computed with code not written here (comparisons/independence.py)."""
    judged = independent = 0
    for result in suite.results:
        for pairing in result.pairings:
            statement = pairing.independence or {}
            judged += len(statement.get("judged_terms", []))
            independent += len(statement.get("independent_judged_terms", []))
    return {"judged_terms": judged, "independent_judged_terms": independent}


def format_value(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def worst_metric(result):
    """The judged metric closest to (or furthest past) its tolerance: (pairing, metric, ratio),
    ratio > 1 failing. For "<=" metrics value/tolerance, for ">=" tolerance/value."""
    worst = None
    for pairing in result.pairings:
        for metric in pairing.metrics:
            if metric.passed is None or metric.value is None:
                continue
            ratio = _closeness(metric)
            if worst is None or ratio > worst[2]:
                worst = (pairing, metric, ratio)
    return worst


FRACTIONS = ("visibility_agreement", "visibility_strict", "ztest_fraction")


def _closeness(metric) -> float:
    """How near a judged metric is to its tolerance: 0 perfect, 1 at the limit, > 1 failing."""
    value, tolerance = metric.value, metric.tolerance
    if metric.passes_when == "<=":
        return value / tolerance if tolerance > 0 else (math.inf if value > 0 else 0.0)
    if metric.name in FRACTIONS:  # fractions of pixels: the shortfall from all of them
        if tolerance >= 1.0:
            return 0.0 if value >= tolerance else math.inf
        return (1.0 - value) / (1.0 - tolerance)
    return tolerance / value if value > 0 else math.inf


def min_agreement(result):
    values = [m.value for p in result.pairings for m in p.metrics
              if m.name == "visibility_agreement" and m.value is not None]
    return min(values) if values else None


def render_seconds(result) -> float:
    return sum(run.timings.get("total", 0.0) for run in result.runs)


def sorted_by_verdict(results):
    return sorted(results, key=lambda r: (VERDICT_ORDER.get(r.verdict, 9), r.scene["name"]))
