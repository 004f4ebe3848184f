"""The suite as Markdown: a summary table for CI logs (and a CI step summary), then a
section per failing scene with the numbers that failed, and the deltas against a baseline."""

from __future__ import annotations

from .summary import (
    checks,
    counts,
    failure_text,
    format_value,
    independence_counts,
    min_agreement,
    render_seconds,
    sorted_by_verdict,
    worst_metric,
)


def _cell(text) -> str:
    # a scene name is user text: keep it from breaking the table
    return str(text).replace("|", "\\|").replace("\n", " ")


def _deltas(rows: list[dict]) -> list[str]:
    lines = ["| scene | pairing | metric | old | new | change |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {_cell(r['scene'])} | {_cell(r['pairing'])} | {r['metric']} | "
                     f"{format_value(r['old'])} | {format_value(r['new'])} | {r['change']:+.3g} |")
    return lines


def suite_markdown(suite) -> str:
    n = counts(suite)
    verdict = {0: "PASS", 1: "FAIL", 3: "ERROR"}.get(suite.exit_code(), "FAIL")
    lines = [f"# crossrender suite: {_cell(suite.name)}", "",
             f"**{verdict}**: {n['scenes']} scenes, {n['scenes_passed']} passed, {n['scenes_failed']} failed, "
             + (f"{n['scenes_unjudged']} unjudged, " if n['scenes_unjudged'] else "")
             + f"{n['scenes_errors']} errors ({suite.counts.get('resumed', 0)} resumed); "
             f"{n['checks']} checks, {n['failed']} failed, {n['errors']} errors; "
             f"{suite.wall_seconds:.1f} s wall"
             + ("" if suite.counts.get("reference_cache_hits") is None else
                f"; reference renders: {suite.counts['reference_renders']} rendered, "
                f"{suite.counts['reference_cache_hits']} from the cache"), ""]
    independent = independence_counts(suite)
    lines += [f"Judged terms checked against code not written here: {independent['independent_judged_terms']} of "
              f"{independent['judged_terms']} (the rest against crossrender's own plugins and estimator, run on the "
              "references' ray tracing; per pairing below).", ""]
    lines += ["| scene | verdict | ids up to ties (min) | worst metric / tolerance | render time (s) |",
              "|---|---|---|---|---|"]
    for result in sorted_by_verdict(suite.results):
        worst = worst_metric(result)
        worst_text = "-" if worst is None else (
            f"{_cell(worst[0].method)} vs {worst[0].reference}: {worst[1].name} {format_value(worst[1].value, 3)} "
            f"{worst[1].passes_when} {worst[1].tolerance:g}")
        agreement = min_agreement(result)
        lines.append(f"| {_cell(result.scene['name'])} | {result.verdict} | "
                     f"{'-' if agreement is None else f'{agreement:.6f}'} | {worst_text} | "
                     f"{render_seconds(result):.2f} |")
    failing = [r for r in sorted_by_verdict(suite.results) if r.verdict in ("fail", "error", "unjudged")]
    for result in failing:
        lines += ["", f"## {result.verdict}: {_cell(result.scene['name'])}", ""]
        if result.verdict == "error":
            lines.append(f"- {_cell(result.error)}")
            continue
        for reason in result.unjudged:
            lines.append(f"- unjudged: {_cell(reason)}")
        lines.append(f"- effects the scene calls for: {', '.join(result.effects.get('enabled', [])) or 'none'}")
        for run in result.runs:
            skipped = (run.effects or {}).get("skipped") or {}
            if skipped:
                lines.append(f"- {_cell(run.name)} did not simulate: "
                             + "; ".join(f"{k} ({_cell(v)})" for k, v in skipped.items()))
        for pairing in result.pairings:
            for metric in pairing.failures():
                lines.append(f"- {_cell(pairing.method)} vs {pairing.reference} {pairing.reference_mode}: "
                             f"{failure_text(metric)}")
            if pairing.terms and pairing.terms.get("note") and pairing.failures():
                lines.append(f"  - {_cell(pairing.terms['note'])}")
    if suite.baseline:
        lines += ["", f"## Against the baseline {_cell(suite.baseline)}", ""]
        lines += _deltas(suite.regressions) if suite.regressions else ["No metric got worse beyond the margin."]
        if suite.improvements:
            lines += ["", "Better than the baseline:", ""] + _deltas(suite.improvements)
        if suite.slowdowns:
            lines += ["", "Slower (reported, not failing: machines differ):", "",
                      "| scene | run | old s | new s | ratio |", "|---|---|---|---|---|"]
            for s in suite.slowdowns:
                lines.append(f"| {_cell(s['scene'])} | {_cell(s['run'])} | {s['old']:.3f} | {s['new']:.3f} | "
                             f"{s['ratio']:.2f}x |")
    lines += _shadow_classes(suite)
    lines += _independence(suite)
    failed = [c for c in checks(suite) if c.status != "pass"]
    if not failed:
        lines += ["", "Every check passed."]
    return "\n".join(lines) + "\n"


def _shadow_classes(suite) -> list[str]:
    """Per scene and pairing whose shadows were compared factor by factor, the classes of
    its misclassified (pixel, light) pairs (comparisons/shadows.py)."""
    rows = [(result, pairing) for result in suite.results for pairing in result.pairings
            if pairing.shadows and pairing.shadows.get("lit_pairs")]
    if not rows:
        return []
    lines = ["", "## Shadow classes", "", "| scene | pairing | lit pairs | terminator | coplanar occluder | "
             "texel boundary | unexplained |", "|---|---|---|---|---|---|---|"]
    for result, pairing in rows:
        counts = pairing.shadows["counts"]
        lines.append(f"| {_cell(result.scene['name'])} | {_cell(pairing.method)} vs {pairing.reference} "
                     f"{pairing.reference_mode} | {pairing.shadows['lit_pairs']} | {counts['terminator']} | "
                     f"{counts['coplanar_occluder']} | {counts['texel_boundary']} | {counts['unexplained']} |")
    return lines


def _independence(suite) -> list[str]:
    """Per scene and pairing, what its reference computed with its own code and what it
    took from crossrender, folded (GitHub renders <details>)."""
    lines = ["", "## What each reference computed", "", "<details><summary>per pairing: the reference's own code, "
             "crossrender's, and the judged terms checked against code not written here</summary>", ""]
    for result in suite.results:
        for pairing in result.pairings:
            statement = pairing.independence or {}
            if statement.get("summary"):
                lines.append(f"- {_cell(result.scene['name'])}: {_cell(pairing.method)} vs {pairing.reference} "
                             f"{pairing.reference_mode} ({pairing.verdict}): {_cell(statement['summary'])}")
    return lines + ["", "</details>"]
