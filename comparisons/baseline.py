"""Regressions against a stored earlier suite run.

Every metric with a value in both runs (matched by scene name, pairing method,
reference and mode, and metric name) is compared in its direction (tolerances.py's
`better_when`): accuracy got worse where the new value is worse than the old by more
than the margin, `margin` relative to the old value plus `floor` absolute (so that a
metric that was exactly 0 may move by float noise). A regression fails the suite
(exit 1) even while the metric is inside its absolute tolerance. Renderer times that
got slower by more than `time_margin` are listed beside it and never fail: the two
runs may come from different machines.
"""

from __future__ import annotations

import math

from .tolerances import better_when

DEFAULT_MARGIN = 0.10
DEFAULT_FLOOR = 1e-9
DEFAULT_TIME_MARGIN = 0.25


def _metrics(suite) -> dict:
    table = {}
    for result in suite.results:
        for pairing in result.pairings:
            for metric in pairing.metrics:
                if metric.value is not None and math.isfinite(metric.value):
                    key = (result.scene["name"], pairing.method, pairing.reference, pairing.reference_mode, metric.name)
                    table[key] = metric.value
    return table


def _times(suite) -> dict:
    return {(r.scene["name"], run.name): run.timings.get("total") for r in suite.results for run in r.runs
            if run.timings.get("total")}


def compare_to_baseline(new, old, margin: float = DEFAULT_MARGIN, floor: float = DEFAULT_FLOOR,
                        time_margin: float = DEFAULT_TIME_MARGIN) -> tuple[list[dict], list[dict], list[dict]]:
    """(regressions, deltas, slowdowns). Each delta: scene, pairing, metric, old, new,
    change (new - old), worse and better (beyond the margin, each way); regressions are
    the deltas worse beyond the margin."""
    before, after = _metrics(old), _metrics(new)
    deltas, regressions = [], []
    for key, value in after.items():
        if key not in before:
            continue
        scene, method, reference, mode, name = key
        previous = before[key]
        allowed = margin * abs(previous) + floor
        direction = better_when(name)
        worse_by = (value - previous) if direction == "<=" else (previous - value)
        delta = {"scene": scene, "pairing": f"{method} vs {reference} {mode}", "metric": name, "old": previous,
                 "new": value, "change": value - previous, "worse": worse_by > allowed,
                 "better": worse_by < -allowed}
        deltas.append(delta)
        if delta["worse"]:
            regressions.append(delta)
    old_times, new_times = _times(old), _times(new)
    slowdowns = []
    for key, seconds in new_times.items():
        previous = old_times.get(key)
        if previous and seconds > previous * (1.0 + time_margin):
            slowdowns.append({"scene": key[0], "run": key[1], "old": previous, "new": seconds,
                              "ratio": seconds / previous})
    return regressions, deltas, slowdowns
