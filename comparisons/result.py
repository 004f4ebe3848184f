"""The Result of a comparison: a dataclass tree with a stable, schema-versioned JSON form.

Reports and later runs read these files, so field names are API. Numbers are plain
floats or None; +inf and -inf (a PSNR of identical images) are written as the object
{"$float": "inf"} (or "-inf"), which no string a user writes (a scene named "inf") can
be taken for. Results written before that held the bare string "inf": it is read back
as a number only where a number belongs (a metric's value, the radiance figures).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

SCHEMA_VERSION = 1


@dataclass
class Metric:
    name: str
    value: float | None
    tolerance: float | None = None
    passes_when: str | None = None  # "<=" or ">="
    passed: bool | None = None  # None: reported, not judged
    note: str = ""


@dataclass
class Pairing:
    method: str  # the renderer's method and mode, e.g. "zbuffer", "abuffer 4x4"
    reference: str  # "embree", "mitsuba" or "image"
    reference_mode: str  # "center", "area", "subsample", "image"
    simulated: list[str]  # effects both sides simulated
    not_simulated: dict[str, str]  # effect the scene calls for -> why this pairing left it out
    metrics: list[Metric] = field(default_factory=list)
    visibility: dict | None = None  # class counts, strict and up-to-ties agreement, tolerances
    depth: dict | None = None
    radiance: dict | None = None  # {"agreeing": {...}, "all": {...}}
    ztest: dict | None = None
    terms: dict | None = None  # term tracing (terms.py): the worst term, its share, per-term errors
    shadows: dict | None = None  # shadow factors against exact shadow rays, classified (shadows.py)
    images: dict[str, str] = field(default_factory=dict)  # name -> path, relative to the out folder
    # "pass" or "fail": at least one metric judged; "reported": metrics shown, none judged,
    # and none meant to be; "unjudged": meant to judge (primary), judged nothing;
    # "skipped": the reference could not render the scene
    verdict: str = "pass"
    primary: bool = False  # one of the pairings meant to judge its method (docs/comparisons.md)
    independence: dict | None = None  # what the reference computed with its own code, and what it took from ours

    def failures(self) -> list[Metric]:
        return [m for m in self.metrics if m.passed is False]

    def judged(self) -> list[Metric]:
        return [m for m in self.metrics if m.passed is not None]


VERDICTS = ("pass", "fail", "reported", "unjudged", "skipped")


def pairing_verdict(pairing: Pairing) -> str:
    """fail where a judged metric failed, pass where one was judged and every judged one
    passed, else unjudged for a primary pairing and reported for any other."""
    if pairing.verdict == "skipped":
        return "skipped"
    if pairing.failures():
        return "fail"
    if pairing.judged():
        return "pass"
    return "unjudged" if pairing.primary else "reported"


def unjudged_reasons(pairings: list[Pairing], methods: list[str]) -> list[str]:
    """Why a comparison judged too little to pass: no pairing at all, a primary pairing
    that judged nothing, or a method with no judged primary pairing (one line each)."""
    if not pairings:
        return ["no pairing was compared: nothing was judged"]
    reasons = [f"{p.method} vs {p.reference} {p.reference_mode}: {p.verdict}, no metric judged"
               for p in pairings if p.primary and p.verdict in ("unjudged", "skipped")]
    for method in methods:
        mine = [p for p in pairings if p.method == method or p.method.startswith(f"{method} ")]
        if not any(p.primary and p.verdict in ("pass", "fail") for p in mine):
            reasons.append(f"{method}: no judged primary pairing (the pairings meant to judge it judged nothing)")
    return reasons


def result_verdict(pairings: list[Pairing], methods: list[str]) -> tuple[str, list[str]]:
    """fail where a pairing failed; else unjudged where `unjudged_reasons` names
    anything; else pass."""
    if any(p.verdict == "fail" for p in pairings):
        return "fail", unjudged_reasons(pairings, methods) if pairings else []
    reasons = unjudged_reasons(pairings, methods)
    return ("unjudged" if reasons else "pass"), reasons


@dataclass
class Run:
    name: str  # "zbuffer", "embree", "mitsuba area", ...
    timings: dict[str, float]  # stage -> median seconds over the repeats, warm-up apart
    warmup: float | None
    repeats: int
    counters: dict[str, int]
    source: dict
    effects: dict = field(default_factory=dict)  # the Frame's: simulated, skipped (and why)


@dataclass
class Result:
    scene: dict  # name, path, description, sha256 of its text, triangles, resolution
    effects: dict  # what the scene calls for, and why the rest is absent
    pairings: list[Pairing]
    runs: list[Run]
    provenance: dict
    settings: dict
    harness_seconds: float = 0.0
    harness_stages: dict[str, float] = field(default_factory=dict)  # visibility, metrics, flip, images
    # work done beside the comparison, not on its critical path: {"images": the image writer's seconds}
    harness_background: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0  # the whole comparison, renders, warm-ups and harness
    verdict: str = "pass"  # "pass", "fail", "unjudged" (nothing failed, too little judged), "error"
    error: str | None = None
    unjudged: list[str] = field(default_factory=list)  # why too little was judged (result_verdict)
    schema_version: int = SCHEMA_VERSION

    def to_json(self) -> str:
        return json.dumps(_finite(asdict(self)), indent=2, sort_keys=False)

    @classmethod
    def from_json(cls, text: str) -> "Result":
        data = _restore(json.loads(text))
        if data.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(f"result schema version {data.get('schema_version')}, this crossrender reads {SCHEMA_VERSION}")
        pairings = [Pairing(**{**p, "radiance": _legacy_infinity(p.get("radiance")),
                               "metrics": [Metric(**{**m, "value": _legacy_infinity(m.get("value"))})
                                           for m in p["metrics"]]}) for p in data["pairings"]]
        runs = [Run(**r) for r in data["runs"]]
        return cls(**{**data, "pairings": pairings, "runs": runs})


INFINITY_KEY = "$float"


def _finite(value):
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("a NaN reached a Result")
        return value if math.isfinite(value) else {INFINITY_KEY: "inf" if value > 0 else "-inf"}
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _finite(value.item())
    return value


def _restore(value):
    if isinstance(value, dict):
        if len(value) == 1 and value.get(INFINITY_KEY) in ("inf", "-inf"):
            return math.inf if value[INFINITY_KEY] == "inf" else -math.inf
        return {k: _restore(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_restore(v) for v in value]
    return value


def _legacy_infinity(value):
    """The bare strings "inf" and "-inf" of older results, where a number belongs."""
    if value in ("inf", "-inf"):
        return math.inf if value == "inf" else -math.inf
    if isinstance(value, dict):
        return {k: _legacy_infinity(v) for k, v in value.items()}
    return value
