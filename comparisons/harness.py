"""The comparison harness: the renderer's methods and the references on one scene, pixel by pixel.

Pairing (issue 8, DESIGN.md): a method without antialiasing (zbuffer, scanline, an
A-buffer with a 1-sample mask) is compared with Embree's ids and depth at pixel
centres and with Mitsuba's pixel-centre mode; the antialiased A-buffer with Embree's
subsample mode (the subsample the A-buffer reports ids for) and with Mitsuba's area
mode. Every reference simulates exactly the effects of the Frame it is compared with,
and renders the scene as that Frame's shading sees it: faceted shading means face
normals, so the reference gets the meshes without their vertex normals. Flat and
Gouraud shading differ from any reference by design: their radiance is reported, not
judged.

A reference given as an image (and optionally a variance image, such as Mitsuba's own
test references) is a third kind: radiance metrics and, with a variance, Mitsuba's
z-test.

References are rendered once per distinct (effects, mode, normals) and reused across
methods. Metrics and images are timed apart as the harness's own work.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import platform
import time
from typing import Callable

import numpy as np
from crossrender.references import embree, mitsuba
from crossrender.references.mitsuba.translate import builtins_differ
from crossrender.scenes.errors import BadInput
from crossrender.scenes.sampling import subsample_offsets

from crossrender import renderer

from . import metrics, terms, visibility
from .independence import image_terms, pairing_statement
from .machine import cpu_name, library_versions, plain
from .result import Metric, Pairing, Result, Run, pairing_verdict, result_verdict
from .tolerances import judge, resolve

DEFAULT_METHODS = ("zbuffer", "scanline", "abuffer")
DEFAULT_REFERENCES = ("embree", "mitsuba")
DEFAULT_AREA_SPP = 16
JUDGED_SHADING = ("phong", "faceted")
TRACE_TERMS = ("on-failure", "always", "never")
ZTEST_MIN_SAMPLES = 64
# "auto": FLIP only where a tolerance judges it. HDR-FLIP, a full LDR-FLIP per exposure,
# costs more than every other metric together and decides nothing without a tolerance
# (docs/decisions/code-history.md).
FLIP_POLICIES = ("auto", "primary", "all", "off")
FLIP_SKIPPED = {
    "auto": "FLIP not computed: --flip auto computes it only where a tolerance judges radiance_flip_mean "
            "(--flip primary or all computes it anyway)",
    "primary": "FLIP not computed for this pairing: --flip primary leaves out the pairings without shadows",
    "off": "FLIP not computed: --flip off",
}


def _with_flip(policy: str, tolerances, primary: bool = True) -> bool:
    """Whether a pairing gets HDR-FLIP under `policy`; companions without shadows are not primary."""
    if policy == "auto":
        return tolerances.get("radiance_flip_mean") is not None
    return policy == "all" or (policy == "primary" and primary)


class _Work:
    """The harness's own work, timed by stage, and the radiance metrics already computed.

    Metrics are pure functions of the two images and the mask, so a pairing whose
    images are bit-identical to an earlier pairing's (the depth buffer and the scan-line
    method usually produce the same image) reuses those numbers and files.
    """

    STAGES = ("visibility", "metrics", "flip", "images", "shadows")

    def __init__(self):
        self.seconds = dict.fromkeys(self.STAGES, 0.0)
        self.radiance = BitIdentical()
        self.visibility = BitIdentical()

    @contextlib.contextmanager
    def stage(self, name: str):
        clock = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - clock

    @property
    def total(self) -> float:
        return sum(self.seconds.values())


def _bits(array) -> np.ndarray:
    array = np.ascontiguousarray(array)
    return array.view(f"u{array.itemsize}") if array.dtype.kind in "fiub" and array.itemsize in (1, 2, 4, 8) \
        else array


def _identical(a, b) -> bool:
    """Equal to the bit (so -0.0 is not 0.0, and a NaN is itself), shape and dtype too."""
    if a is b:
        return True
    if a is None or b is None:
        return False
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and bool(np.array_equal(_bits(a), _bits(b)))


class BitIdentical:
    """Values computed from arrays, found again for arrays identical to the bit.

    One comparison holds a handful of entries, so a lookup is a few array comparisons,
    cheaper than hashing the arrays (docs/decisions/code-history.md). The
    arrays are kept, not copied: Frames are not written to after they are rendered.
    """

    def __init__(self):
        self._entries: list = []

    def get(self, arrays, tag=None):
        for stored, stored_tag, value in self._entries:
            if stored_tag == tag and len(stored) == len(arrays) and all(map(_identical, stored, arrays)):
                return value
        return None

    def put(self, arrays, value, tag=None):
        self._entries.append((tuple(arrays), tag, value))
        return value


@dataclasses.dataclass
class ImageReference:
    """A reference given as a linear radiance image, with an optional per-sample variance image."""

    radiance: np.ndarray  # (H, W, 3)
    variance: np.ndarray | None = None  # (H, W, 3), per sample, as Mitsuba's test references store it
    name: str = "image"


def _median_timings(frames) -> dict[str, float]:
    keys = [k for k in frames[0].timings if k != "warmup"]
    return {k: float(np.median([f.timings.get(k, 0.0) for f in frames])) for k in keys}


def _timed(name: str, render: Callable, repeats: int):
    """Render `repeats` times (after one warm-up run when repeats > 1); the last Frame and its Run."""
    warmup = None
    if repeats > 1:
        start = time.perf_counter()
        render()
        warmup = time.perf_counter() - start
    frames = [render() for _ in range(max(1, repeats))]
    frame = frames[-1]
    if warmup is None and "warmup" in frame.timings:
        warmup = frame.timings["warmup"]
    run = Run(name=name, timings=_median_timings(frames), warmup=warmup, repeats=len(frames),
              counters={k: int(v) for k, v in frame.counters.items() if isinstance(v, (int, np.integer))},
              source=plain(frame.source), effects=plain(frame.effects))
    return frame, run


def reference_scene(scene, shading: str):
    """The scene as a Frame of this shading mode sees it: faceted shading uses face normals.

    The face normals are handed over as float64-exact vertex normals of unshared
    vertices: a float32 reference computing them itself from camera-relative vertices
    of small triangles loses digits in the cross product (measured: p99.9 relative
    radiance error 1.6e-4 on spheres-kd, against 1e-5 this way).
    """
    if shading != "faceted":
        return scene
    meshes = []
    for mesh in scene.meshes:
        if mesh.normals is None or not len(mesh.triangles):
            meshes.append(dataclasses.replace(mesh, normals=None))
            continue
        corners = mesh.vertices[mesh.triangles]  # (T, 3, 3)
        normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
        meshes.append(dataclasses.replace(
            mesh, vertices=corners.reshape(-1, 3), triangles=np.arange(3 * len(corners)).reshape(-1, 3),
            normals=np.repeat(normal, 3, axis=0)))
    return dataclasses.replace(scene, meshes=meshes)


def provenance() -> dict:
    versions = library_versions()
    choice = mitsuba.select_variant()
    try:
        import numba

        numba_threads = int(numba.get_num_threads())
    except Exception:  # noqa: BLE001 - provenance must not fail a comparison
        numba_threads = None
    cpu = cpu_name()
    return {
        "versions": versions, "python": platform.python_version(), "platform": platform.platform(),
        "mitsuba_variant": choice.variant, "libllvm": choice.library, "variant_reason": choice.reason,
        "cpu": cpu, "cpus": os.cpu_count(), "numba_threads": numba_threads,
        "embree_threads": "all cores (embreex default)",
    }


def _scene_record(scene) -> dict:
    text = scene.text or ""
    return {
        "name": scene.name, "description": scene.description, "path": scene.path,
        "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest() if text else None,
        "triangles": scene.triangle_count, "width": scene.camera.width, "height": scene.camera.height,
    }


def _metric(name, value, tolerances, note="", judged=True) -> Metric:
    tolerance = tolerances.get(name) if judged else None
    return Metric(name=name, value=None if value is None else float(value),
                  tolerance=None if tolerance is None else tolerance.value,
                  passes_when=None if tolerance is None else tolerance.passes_when,
                  passed=judge(value, tolerance), note=note)


def _visibility(work, scene, pairing, ours, ref, tolerances, sample_offsets=None, subsamples=False):
    """Visibility metrics of a pairing; `subsamples` classifies every subsample
    (`source["subsample_ids"]` of both Frames, at `sample_offsets`), the depth error
    stays the one of the ids the Frames report."""
    with work.stage("visibility"):
        ours_ids = ours.source["subsample_ids"] if subsamples else ours.ids
        ref_ids = ref.source["subsample_ids"] if subsamples else ref.ids
        arrays = (ours_ids, ref_ids, ours.ids, ref.ids, ours.depth, ref.depth, sample_offsets)
        found = work.visibility.get(arrays, tag=id(scene))
        if found is None:
            result = visibility.classify(scene, ours_ids, ref_ids, sample_offsets=sample_offsets)
            agree = ours.ids == ref.ids
            covered_agree = agree & (ours.ids >= 0)
            found = work.visibility.put(arrays, (result, visibility.depth_error(ours.depth, ref.depth, covered_agree),
                                                 covered_agree), tag=id(scene))
        result, depth, covered_agree = found
        pairing.visibility = {
            "counts": dict(result.counts), "strict": result.strict_agreement, "up_to_ties": result.agreement_up_to_ties,
            "covered": result.covered, "tolerances": result.tolerances,
        }
        pairing.metrics.append(_metric("visibility_agreement", result.agreement_up_to_ties, tolerances))
        pairing.metrics.append(_metric("visibility_strict", result.strict_agreement, tolerances))
        pairing.depth = dict(depth)
        pairing.metrics.append(_metric("depth_rel_max", depth.get("max"), tolerances))
        return result, covered_agree


OUTLIER_REL = 1e-2


def _radiance(work, pairing, ours_radiance, ref_radiance, agreeing, tolerances, judged, note, shadowed=False,
              flip="primary", primary=True, classified_shadows=False):
    with_flip = _with_flip(flip, tolerances, primary)
    arrays = (ours_radiance, ref_radiance, agreeing)
    found = work.radiance.get(arrays, tag=with_flip)
    if found is None:
        flip_map = None
        if with_flip:
            with work.stage("flip"):
                _, flip_map = metrics.flip(ours_radiance, ref_radiance)  # once: the slowest metric
        with work.stage("metrics"):
            eps = metrics.radiance_floor(ref_radiance)
            on_agreeing, on_all = metrics.radiance_metrics_by_mask(
                ours_radiance, ref_radiance, [agreeing, None], eps=eps, flip_map=flip_map, with_flip=with_flip,
                outlier_rel=OUTLIER_REL)
            outliers = on_agreeing.pop("outlier_fraction")
            del on_all["outlier_fraction"]
        found = work.radiance.put(arrays, (eps, on_agreeing, on_all, outliers, flip_map), tag=with_flip)
    eps, on_agreeing, on_all, outliers, flip_map = found
    pairing.radiance = {"agreeing": on_agreeing, "all": on_all, "eps": eps, "relmse_epsilon": metrics.RELMSE_EPSILON,
                        "outlier_rel": OUTLIER_REL}
    for key in ("rel_p50", "rel_p99", "rel_p999", "rel_max", "abs_mean", "abs_max", "rmse", "relmse", "psnr",
                "ciede2000_mean", "ciede2000_max", "flip_mean"):
        source = on_agreeing if key.startswith("rel_") else on_all
        judged_here = judged and not (shadowed and key.startswith("rel_"))
        metric_note = note if judged_here or not shadowed else SHADOW_NOTE
        if key == "flip_mean" and not with_flip:
            metric_note = FLIP_SKIPPED[flip]
        pairing.metrics.append(_metric(f"radiance_{key}", source.get(key), tolerances, judged=judged_here,
                                       note=metric_note))
    pairing.metrics.append(_metric("radiance_outlier_fraction", outliers, tolerances, judged=False))
    if shadowed:
        # where the shadows are compared factor by factor (classified first), this share is reported
        pairing.metrics.append(_metric("shadow_outlier_fraction", outliers, tolerances,
                                       judged=judged and not classified_shadows,
                                       note=SHADOW_CLASSIFIED_NOTE if classified_shadows else SHADOW_NOTE))
    return flip_map


SHADOW_CLASSIFIED_NOTE = ("shadows from shadow maps: the factors are compared with Embree's exact shadow rays per "
                          "pixel and light, classified first, and the unexplained share judged "
                          "(shadow_unexplained_fraction), with the radiance where every factor is the exact one "
                          "(shadow_agreeing_rel_p999); the illumination alone is judged in the pairing without shadows")


def _classified_shadows(ctx, pairing, side, tolerances, ref_radiance, agreeing) -> None:
    """The shadow maps' factors against Embree's exact shadow rays, at the method's own
    pixel centres, every disagreement classified before the rest is judged (shadows.py);
    where every factor is the exact one, the radiance held to the strict tolerance."""
    from .shadows import classify_shadows

    with ctx.work.stage("shadows"):
        method, settings = side.method, ctx.render_settings
        shadowed = renderer.render(ctx.scene, method, terms=True, **settings)
        unshadowed = renderer.render(_unshadowed(ctx.scene), method, terms=True, **settings)
        found = classify_shadows(ctx.scene, shadowed, shadowed.terms, unshadowed.terms)
    exact = found.pop("exact_pixels") & agreeing
    pairing.shadows = found
    judged = side.judged
    note = (f"{found['lit_pairs']:,} lit (pixel, light) pairs; misclassified: "
            + ", ".join(f"{name.replace('_', ' ')} {count}" for name, count in found["counts"].items())
            + "; against " + found.get("exact", "Embree's shadow rays")) if found["lit_pairs"] else \
        "no pixel is lit by a shadow-casting light"
    pairing.metrics.append(_metric("shadow_unexplained_fraction", found["unexplained_fraction"], tolerances,
                                   judged=judged, note=note))
    # no default: judged only where a scene sets it
    pairing.metrics.append(_metric("shadow_misclassified_fraction", found["misclassified_fraction"], tolerances,
                                   judged=judged, note=note))
    with ctx.work.stage("metrics"):
        relative = metrics.relative_error(side.frame.radiance, ref_radiance, metrics.radiance_floor(ref_radiance))
        on_exact = relative[exact]
        p999 = float(np.percentile(on_exact, 99.9)) if on_exact.size else None
    pairing.shadows["exact_pixels"] = int(exact.sum())
    pairing.metrics.append(_metric("shadow_agreeing_rel_p999", p999, tolerances, judged=judged,
                                   note=f"{int(exact.sum()):,} agreeing pixels whose every shadow factor is the exact "
                                        "one: the radiance there at the pixel-centre tolerance"))


SHADOW_NOTE = ("shadows from shadow maps: relative errors reported, judged by the share of pixels off by more "
               "than 1e-2; the illumination is judged at 1e-4 in the pairing without shadows")
FRAGMENT_PLAIN_NOTE = ("the plain difference from the subsample average: reported; an A-buffer shading once per "
                       "fragment is judged by radiance_excess_p999 (docs/comparisons.md)")
FRAGMENT_NOTE = ("shading once per fragment: its error beyond the slack the reference derives from the shading's "
                 "variation over each fragment (references/mitsuba/subsamples.py), relative")
SHADOW_FRAGMENT_NOTE = ("shadows from shadow maps: the excess over the fragment slack is reported, judged by the "
                        "share of pixels off by more than 1e-2; the illumination is judged in the pairing without "
                        "shadows")


def _fragment_excess(work, pairing, ours_radiance, ref, agreeing, tolerances, judged, note, shadowed):
    """The fragment-rate A-buffer against the subsample mode's F and slack D: per pixel
    max(|ours - F| - D, 0) / max(|R|, eps), on agreeing pixels."""
    with work.stage("metrics"):
        value = ref.source["fragment_rate_value"]
        slack = ref.source["fragment_rate_slack"]
        excess = metrics.excess_error(ours_radiance, value, slack, ref.radiance, agreeing, OUTLIER_REL)
    pairing.radiance = {**(pairing.radiance or {}), "fragment_rate": excess}
    strict = judged and not shadowed
    pairing.metrics.append(_metric("radiance_excess_p999", excess["p999"], tolerances, judged=strict,
                                   note=note or (FRAGMENT_NOTE if strict else SHADOW_FRAGMENT_NOTE)))
    pairing.metrics.append(_metric("radiance_excess_max", excess["max"], tolerances, judged=False, note=FRAGMENT_NOTE))
    pairing.metrics.append(_metric("radiance_slack_mean", excess["slack_mean"], tolerances, judged=False,
                                   note="the slack's mean relative to the reference: how strict the judgement is"))
    if shadowed:
        pairing.metrics.append(_metric("shadow_outlier_fraction", excess["outlier_fraction"], tolerances,
                                       judged=judged, note=SHADOW_FRAGMENT_NOTE))


def _ztest(work, pairing, ours_radiance, ref_radiance, per_sample_variance, spp, tolerances, note, judged=True):
    with work.stage("metrics"):
        test = metrics.z_test(ours_radiance, ref_radiance, per_sample_variance, spp)
    pairing.ztest = {k: v for k, v in test.items() if k != "map"}
    pairing.ztest["note"] = note
    pairing.metrics.append(_metric("ztest_fraction", test["fraction_passing"], tolerances, note=note, judged=judged))
    return test


def compare(scene, methods=DEFAULT_METHODS, references=DEFAULT_REFERENCES, *, repeats: int = 1,
            mitsuba_spp: int = DEFAULT_AREA_SPP, reference_image: ImageReference | None = None, images=None,
            progress: Callable[[str], None] | None = None, render_settings: dict | None = None,
            trace_terms: str = "on-failure", flip: str = "auto", cache=None) -> Result:
    """Render `scene` with each method and each reference, and measure where they agree.

    `images` (reports.pairing_images.PairingImages(folder)) receives the images; None
    writes none: the harness itself writes no file. `progress` is called with a short description
    before each step. `render_settings` are passed to `renderer.render` (e.g. samples,
    shading). `trace_terms` ("on-failure", "always", "never"): when to render the
    per-term images of a pixel-centre pairing with Mitsuba and find the term and light
    its radiance error is in (terms.py). `flip` ("auto", "primary", "all", "off"): which
    pairings get HDR-FLIP, the costliest metric; "auto" those whose tolerances judge
    radiance_flip_mean (none by default), "primary" every pairing except the companions
    without shadows, whose purpose is the strict relative error. `cache` (a
    runs.cache.ReferenceCache, opened for use) reuses reference renders of identical content (cache.py);
    the Result's settings count its hits and misses. Raises ValueError for bad
    arguments (unknown method or reference, bad tolerances).
    """
    render_settings = dict(render_settings or {})
    if trace_terms not in TRACE_TERMS:
        raise BadInput(f"trace_terms must be one of {', '.join(TRACE_TERMS)}, got {trace_terms!r}")
    if flip not in FLIP_POLICIES:
        raise BadInput(f"flip must be one of {', '.join(FLIP_POLICIES)}, got {flip!r}")
    if not methods:
        raise BadInput("no methods to compare: a comparison judges at least one method")
    if not references and reference_image is None:
        raise BadInput("no references to compare with: a comparison judges against at least one")
    for method in methods:
        if method not in renderer.METHODS:
            raise BadInput(f"unknown method {method!r} (available: {', '.join(renderer.METHODS)})")
    for reference in references:
        if reference not in DEFAULT_REFERENCES:
            raise BadInput(f"unknown reference {reference!r} (available: {', '.join(DEFAULT_REFERENCES)})")
    tolerance_tables = {r: resolve(scene.tolerances, r) for r in ("embree", "mitsuba", "image")}
    say = progress or (lambda text: None)
    started = time.perf_counter()
    if cache is not None and not hasattr(cache, "get"):
        raise BadInput("cache: expected a reference cache opened for use (runs.cache.ReferenceCache(folder).open_for_use())")
    work = _Work()
    runs, pairings, rendered = [], [], {}
    with (images or NoImages()).bind(work) as images:
        all_effects = scene.effects()

        def trace(pairing, method, our_scene, ref_scene, effects, agreeing):
            failed = any(m.name.startswith(("radiance_", "shadow_")) for m in pairing.failures())
            if trace_terms == "never" or (trace_terms == "on-failure" and not failed):
                return
            say(f"tracing the terms of {pairing.method}")
            ours, our_run = _timed(f"{pairing.method} terms",
                                   lambda: renderer.render(our_scene, method, terms=True, **render_settings), 1)
            ref, ref_run = _timed(f"mitsuba center terms ({pairing.method})", lambda: mitsuba.render(
                ref_scene, mode="center", effects=effects, terms=True), 1)
            runs.extend([our_run, ref_run])
            pairing.terms = terms.trace(ours.terms or {}, ref.terms, ref.radiance, agreeing)
            pairing.terms["note"] = terms.summary(pairing.terms)

        def reference_frame(key, name, render, content=None):
            """A reference render, once per key in this comparison; with a disk cache, once per
            content: `content` is (the scene the reference sees, its name, its settings)."""
            if key not in rendered:
                stored = None
                if cache is not None and content is not None:
                    disk_key = cache.key(*content)
                    stored = cache.get(disk_key)
                    if cache.corrupt and cache.corrupt[-1]["key"] == disk_key:
                        say(f"{name}: the cache entry is unreadable ({cache.corrupt[-1]['why']}): rendered again")
                if stored is not None:
                    say(f"{name}: from the cache")
                    frame = stored
                    runs.append(Run(name=name, timings={k: v for k, v in frame.timings.items() if k != "warmup"},
                                    warmup=None, repeats=0, counters={k: int(v) for k, v in frame.counters.items()
                                                                       if isinstance(v, (int, np.integer))},
                                    source=plain({**frame.source, "cached": True}), effects=plain(frame.effects)))
                else:
                    say(f"rendering {name}")
                    frame, run = _timed(name, render, repeats)
                    runs.append(run)
                    if cache is not None and content is not None and not cache.put(disk_key, frame):
                        say(f"{name}: not cached ({cache.put_failures[-1]['why']})")
                rendered[key] = frame
                images.frame(frame, name)
            return rendered[key]

        def link(pairing, ours_name, ref_name):
            """The pairing's own images: both sides' radiance (PNG, EXR), ids and depth."""
            for side, name in (("ours", ours_name), ("reference", ref_name)):
                for kind, file in images.files.get(name, {}).items():
                    pairing.images[side if kind == "png" else f"{side} {kind}"] = file

        ctx = _Context(scene, work, images, runs, repeats, flip, render_settings, mitsuba_spp, reference_frame, link,
                       trace)
        for method in methods:
            say(f"rendering {method}")
            # a method of subsamples also reports the front surface of every one, outside its timings
            subsamples = renderer.METHODS[method].subsamples
            frame, run = _timed(method, lambda: renderer.render(scene, method, subsample_ids=subsamples,
                                                                **render_settings), repeats)
            settings = frame.source.get("settings", {})
            samples = int(frame.counters.get("samples", 1) or 1)
            antialiased = subsamples and samples > 1
            label = f"{method} {samples} samples" if subsamples else method
            run.name = label
            runs.append(run)
            images.frame(frame, label)
            shading = settings.get("shading", scene.render.shading)
            side = _Side(method, label, frame, shading, reference_scene(scene, shading), samples, antialiased,
                         settings.get("shading_rate", "fragment"),
                         simulated=list(frame.effects["simulated"]),
                         not_simulated={e: frame.effects["skipped"].get(e, f"not simulated by {method}")
                                        for e in all_effects.enabled if e not in frame.effects["simulated"]})
            if "embree" in references:
                pairings.append(_embree_pairing(ctx, side, tolerance_tables["embree"]))
            if "mitsuba" in references:
                tolerances = tolerance_tables["mitsuba"]
                if antialiased:
                    pairings += _mitsuba_subsample_pairings(ctx, side, tolerances)
                    pairings.append(_mitsuba_area_pairing(ctx, side, tolerances))
                else:
                    pairings += _mitsuba_centre_pairings(ctx, side, tolerances)
            if reference_image is not None:
                pairings.append(_image_pairing(ctx, side, reference_image, tolerance_tables["image"]))
    verdict, unjudged = result_verdict(pairings, list(methods))
    return Result(
        scene=_scene_record(scene), effects=all_effects.as_dict(), pairings=pairings, runs=runs,
        provenance=provenance(),
        settings={"methods": list(methods), "references": list(references), "repeats": repeats,
                  "mitsuba_area_spp": mitsuba_spp, "render": {k: str(v) for k, v in render_settings.items()},
                  "tolerances": {r: {k: dataclasses.asdict(t) for k, t in table.items()}
                                 for r, table in tolerance_tables.items()},
                  "visibility_tolerances": dataclasses.asdict(visibility.VISIBILITY_TOLERANCES),
                  "trace_terms": trace_terms, "flip": flip,
                  "cache": None if cache is None else {"root": str(cache.root), "hits": cache.hits,
                                                       "misses": cache.misses, "corrupt": cache.corrupt,
                                                       "put_failures": cache.put_failures}},
        harness_seconds=work.total, harness_stages=dict(work.seconds),
        harness_background={"images": images.background_seconds}, verdict=verdict, unjudged=unjudged,
        wall_seconds=time.perf_counter() - started,
    )


@dataclasses.dataclass
class _Context:
    """What every pairing of one comparison shares: the scene, the harness's own work and
    images, the runs so far, the settings, and the comparison's helpers (reference renders
    once per key, a pairing's image links, term tracing)."""

    scene: object
    work: _Work
    images: "NoImages"
    runs: list
    repeats: int
    flip: str
    render_settings: dict
    mitsuba_spp: int
    reference_frame: Callable
    link: Callable
    trace: Callable


@dataclasses.dataclass
class _Side:
    """One method's Frame and how the references must see the scene to be compared with it."""

    method: str
    label: str
    frame: object
    shading: str
    ref_scene: object
    samples: int
    antialiased: bool
    shading_rate: str
    simulated: list
    not_simulated: dict

    @property
    def judged(self) -> bool:
        return self.shading in JUDGED_SHADING

    @property
    def shading_note(self) -> str:
        return "" if self.judged else f"{self.shading} shading differs from the reference by design: reported, not judged"

    @property
    def faceted(self) -> bool:
        return self.shading == "faceted"


def _unshadowed(scene):
    return dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=False))


def _embree_pairing(ctx: _Context, side: _Side, tolerances) -> Pairing:
    """Ids and depth against Embree: at pixel centres, or at every subsample of an
    antialiased A-buffer (both report the front surface of each)."""
    samples = side.samples if side.antialiased else 1
    name = "embree" + (f" {samples}-sample grid" if side.antialiased else "")
    ref = ctx.reference_frame(("embree", samples, side.faceted), name,
                              lambda: embree.render(side.ref_scene, samples=samples),
                              (side.ref_scene, "embree", {"samples": samples, "centre_only": False}))
    pairing = Pairing(side.label, "embree", "subsample" if side.antialiased else "center", side.simulated,
                      side.not_simulated, primary=True)
    ctx.link(pairing, side.label, name)
    offsets = subsample_offsets(samples) if side.antialiased else None
    result, _ = _visibility(ctx.work, ctx.scene, pairing, side.frame, ref, tolerances, offsets,
                            subsamples=side.antialiased)
    pairing.images.update(ctx.images.classes(result, f"{side.label} vs embree"))
    return _verdict(pairing, ref)


def _mitsuba_centre_pairings(ctx: _Context, side: _Side, tolerances) -> list[Pairing]:
    """Against Mitsuba's pixel-centre mode; with shadow maps, also the pairing without shadows."""
    effects = set(side.simulated)
    name = "mitsuba center"
    ref = ctx.reference_frame(("mitsuba", "center", tuple(sorted(effects)), side.faceted, None), name,
                              lambda: mitsuba.render(side.ref_scene, mode="center", effects=effects),
                              (side.ref_scene, "mitsuba", {"mode": "center", "spp": None, "effects": sorted(effects),
                                                           "seed": 0}))
    pairing = Pairing(side.label, "mitsuba", "center", side.simulated, side.not_simulated, primary=True)
    ctx.link(pairing, side.label, name)
    result, agreeing = _visibility(ctx.work, ctx.scene, pairing, side.frame, ref, tolerances)
    pairing.images.update(ctx.images.classes(result, f"{side.label} vs mitsuba"))
    shadowed = "shadows" in effects
    flip_map = _radiance(ctx.work, pairing, side.frame.radiance, ref.radiance, agreeing, tolerances, side.judged,
                         side.shading_note, shadowed=shadowed, flip=ctx.flip, classified_shadows=shadowed)
    if shadowed:
        _classified_shadows(ctx, pairing, side, tolerances, ref.radiance, agreeing)
    pairing.images.update(ctx.images.errors(side.frame.radiance, ref.radiance, f"{side.label} vs {name}", flip_map))
    out = [_verdict(pairing, ref)]
    ctx.trace(pairing, side.method, ctx.scene, side.ref_scene, effects, agreeing)
    if "shadows" in effects:
        out += _without_shadows(ctx, side, tolerances, "center")
    else:
        out += _builtin_pairing(ctx, side, side.frame, side.label, side.ref_scene, effects, side.not_simulated,
                                tolerances)
    return out


def _builtin_pairing(ctx: _Context, side: _Side, frame, label, ref_scene, effects, not_simulated,
                     tolerances) -> list[Pairing]:
    """The same pixel-centre comparison with Mitsuba's built-ins wherever they are exact
    but on pixels that can be named (translate.py's `prefer_builtins`), those pixels
    classified and left out: more of the model checked against code not written here.
    None where the built-ins change nothing, or the shading is not judged."""
    if not side.judged or not builtins_differ(ref_scene, effects):
        return []
    name = "mitsuba center built-ins" + (" without shadows" if "shadows" in side.simulated else "")
    ref = ctx.reference_frame(("mitsuba", "center built-ins", tuple(sorted(effects)), side.faceted), name,
                              lambda: mitsuba.render(ref_scene, mode="center", effects=effects, builtins=True),
                              (ref_scene, "mitsuba", {"mode": "center", "builtins": True, "effects": sorted(effects)}))
    pairing = Pairing(label, "mitsuba", "center built-ins", sorted(effects), not_simulated, primary=False)
    ctx.link(pairing, label, name)
    result, agreeing = _visibility(ctx.work, ctx.scene, pairing, frame, ref, tolerances)
    departed = ref.source["builtin_departures"] != 0
    counts = dict(ref.source["builtin_departure_counts"])
    note = ("against Mitsuba's built-ins, on the pixels where they are exact: "
            + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in counts.items()) + " pixels classified and left out")
    flip_map = _radiance(ctx.work, pairing, frame.radiance, ref.radiance, agreeing & ~departed, tolerances, True,
                         note, flip=ctx.flip, primary=False)
    pairing.radiance["builtin_departures"] = counts
    pairing.metrics.append(Metric("builtin_departure_pixels", float(departed.sum()), note=note))
    pairing.images.update(ctx.images.errors(frame.radiance, ref.radiance, f"{label} vs {name}", flip_map))
    return [_verdict(pairing, ref)]


def _mitsuba_subsample_pairings(ctx: _Context, side: _Side, tolerances) -> list[Pairing]:
    """An antialiased A-buffer against Mitsuba's subsample mode (the deterministic
    estimator at its own subsample positions); with shadow maps, also without shadows."""
    effects = set(side.simulated)
    out = [_subsample_pairing(ctx, side, tolerances, side.frame, side.label, side.ref_scene, effects,
                              side.not_simulated, f"mitsuba {side.samples} subsamples")]
    if "shadows" in effects:
        out += _without_shadows(ctx, side, tolerances, "subsample")
    return out


def _subsample_pairing(ctx, side, tolerances, frame, label, ref_scene, effects, not_simulated, name,
                       primary_flip: bool = True) -> Pairing:
    ref = ctx.reference_frame(("mitsuba", "subsample", tuple(sorted(effects)), side.faceted, side.samples), name,
                              lambda: mitsuba.render(ref_scene, mode="subsample", samples=side.samples,
                                                     effects=effects),
                              (ref_scene, "mitsuba", {"mode": "subsample", "samples": side.samples,
                                                      "effects": sorted(effects)}))
    pairing = Pairing(label, "mitsuba", "subsample", sorted(effects), not_simulated, primary=True)
    ctx.link(pairing, label, name)
    result, _ = _visibility(ctx.work, ctx.scene, pairing, frame, ref, tolerances, subsample_offsets(side.samples),
                            subsamples=True)
    pairing.images.update(ctx.images.classes(result, f"{label} vs {name}"))
    ours_ids, ref_ids = frame.source["subsample_ids"], ref.source["subsample_ids"]
    # radiance is judged where every subsample sees the same front surface on both sides
    agreeing = np.all(ours_ids == ref_ids, axis=2) & np.any(ours_ids >= 0, axis=2)
    shadowed = "shadows" in effects
    if side.shading_rate == "sample":
        flip_map = _radiance(ctx.work, pairing, frame.radiance, ref.radiance, agreeing, tolerances, side.judged,
                             side.shading_note, shadowed=shadowed, flip=ctx.flip, primary=primary_flip)
    else:
        flip_map = _radiance(ctx.work, pairing, frame.radiance, ref.radiance, agreeing, tolerances, False,
                             side.shading_note or FRAGMENT_PLAIN_NOTE, flip=ctx.flip, primary=primary_flip)
        _fragment_excess(ctx.work, pairing, frame.radiance, ref, agreeing, tolerances, side.judged, side.shading_note,
                         shadowed)
    pairing.images.update(ctx.images.errors(frame.radiance, ref.radiance, f"{label} vs {name}", flip_map))
    return _verdict(pairing, ref)


def _mitsuba_area_pairing(ctx: _Context, side: _Side, tolerances) -> Pairing:
    """The statistical check against the true pixel integral: Mitsuba's area mode,
    judged by its z-test from 8 x 8 subsamples up, reported below."""
    effects = set(side.simulated)
    spp = ctx.mitsuba_spp
    name = f"mitsuba area {spp} spp"
    ref = ctx.reference_frame(("mitsuba", "area", tuple(sorted(effects)), side.faceted, spp), name,
                              lambda: mitsuba.render(side.ref_scene, mode="area", spp=spp, effects=effects),
                              (side.ref_scene, "mitsuba", {"mode": "area", "spp": spp, "effects": sorted(effects),
                                                           "seed": 0}))
    pairing = Pairing(side.label, "mitsuba", "area", side.simulated, side.not_simulated, primary=False)
    ctx.link(pairing, side.label, name)
    agreeing = (side.frame.ids == ref.ids) & (side.frame.ids >= 0)
    # noise in the reference makes its relative errors no verdict: reported beside the z-test
    flip_map = _radiance(ctx.work, pairing, side.frame.radiance, ref.radiance, agreeing, tolerances, False,
                         f"against a {spp}-spp area average: reported, judged by the z-test", flip=ctx.flip)
    deterministic = metrics.deterministic_spp(side.frame.ids.size)
    per_sample = ref.variance.astype(np.float64) * spp
    # Mitsuba's criterion asks for the area average; a mask quantises coverage to
    # 1/samples, and only from 8 x 8 does a regular grid pass it (Mitsuba itself:
    # 100% of pixels at 8 x 8, 98% at 4 x 4 on test_directional_direct)
    fine = side.samples >= ZTEST_MIN_SAMPLES or tolerances["ztest_fraction"].why == "set by the scene"
    _ztest(ctx.work, pairing, side.frame.radiance, ref.radiance, per_sample, deterministic, tolerances,
           f"a deterministic render judged as if it had {deterministic} spp (2e6 // pixels, as Mitsuba's suite); "
           f"per-sample variance from the reference's {spp}-spp repeats"
           + ("" if fine else f"; reported, not judged: a {side.samples}-sample mask is coarser than the "
                              f"{ZTEST_MIN_SAMPLES} samples from which a grid passes this criterion "
                              "(a scene's [tolerances] ztest_fraction judges it anyway)"),
           judged=fine)
    pairing.images.update(ctx.images.errors(side.frame.radiance, ref.radiance, f"{side.label} vs {name}", flip_map))
    return _verdict(pairing, ref)


def _image_pairing(ctx: _Context, side: _Side, reference_image, tolerances) -> Pairing:
    frame = side.frame
    ref_radiance = np.asarray(reference_image.radiance, dtype=np.float64)
    if ref_radiance.shape != frame.radiance.shape:
        raise BadInput(f"reference image is {ref_radiance.shape[1]}x{ref_radiance.shape[0]}, "
                         f"the scene renders {frame.radiance.shape[1]}x{frame.radiance.shape[0]}")
    pairing = Pairing(side.label, reference_image.name, "image", side.simulated, side.not_simulated, primary=True)
    ctx.images.array(ref_radiance, f"reference image {reference_image.name}")
    ctx.link(pairing, side.label, f"reference image {reference_image.name}")
    flip_map = _radiance(ctx.work, pairing, frame.radiance, ref_radiance, frame.ids >= 0, tolerances,
                         reference_image.variance is None and side.judged, side.shading_note, flip=ctx.flip)
    if reference_image.variance is not None:
        spp = metrics.deterministic_spp(frame.ids.size)
        _ztest(ctx.work, pairing, frame.radiance, ref_radiance, reference_image.variance, spp, tolerances,
               f"a deterministic render judged as if it had {spp} spp (2e6 // pixels, as Mitsuba's suite)")
    pairing.images.update(ctx.images.errors(frame.radiance, ref_radiance, f"{side.label} vs {reference_image.name}",
                                            flip_map))
    return _verdict(pairing, terms=image_terms(reference_image.name))


def _without_shadows(ctx: _Context, side: _Side, tolerances, mode: str) -> list[Pairing]:
    """The same method and reference with shadows switched off on both sides: the
    illumination without the shadow maps' approximation, judged at the strict tolerance
    (and at pixel centres, its built-ins' companion)."""
    name = f"{side.label} without shadows"
    frame, run = _timed(name, lambda: renderer.render(_unshadowed(ctx.scene), side.method,
                                                      subsample_ids=renderer.METHODS[side.method].subsamples,
                                                      **ctx.render_settings),
                        ctx.repeats)
    ctx.runs.append(run)
    ctx.images.frame(frame, name)
    lit = set(side.simulated) - {"shadows"}
    not_simulated = {**side.not_simulated, "shadows": "switched off in this pairing on both sides"}
    ref_scene = _unshadowed(side.ref_scene)
    if mode == "subsample":
        return [_subsample_pairing(ctx, side, tolerances, frame, name, ref_scene, lit, not_simulated,
                                   f"mitsuba {side.samples} subsamples without shadows", primary_flip=False)]
    ref = ctx.reference_frame(("mitsuba", "center", tuple(sorted(lit)), side.ref_scene is not ctx.scene, None),
                              "mitsuba center without shadows",
                              lambda: mitsuba.render(ref_scene, mode="center", effects=lit),
                              (ref_scene, "mitsuba", {"mode": "center", "effects": sorted(lit)}))
    pairing = Pairing(name, "mitsuba", "center", sorted(lit), not_simulated, primary=True)
    ctx.link(pairing, name, "mitsuba center without shadows")
    _, agreeing = _visibility(ctx.work, ctx.scene, pairing, frame, ref, tolerances)
    _radiance(ctx.work, pairing, frame.radiance, ref.radiance, agreeing, tolerances, side.judged, side.shading_note,
              flip=ctx.flip, primary=False)
    _verdict(pairing, ref)
    ctx.trace(pairing, side.method, _unshadowed(ctx.scene), ref_scene, lit, agreeing)
    return [pairing] + _builtin_pairing(ctx, side, frame, name, ref_scene, lit, not_simulated, tolerances)


def _verdict(pairing: Pairing, ref=None, terms: list | None = None) -> Pairing:
    """The pairing's verdict, and what of it the reference computed with its own code."""
    pairing.verdict = pairing_verdict(pairing)
    if terms is None and ref is not None:
        terms = ref.source.get("independence") or []
    pairing.independence = pairing_statement(pairing, terms or [])
    return pairing


class NoImages:
    """The image sink of a comparison that writes none (`compare(..., images=None)`);
    reports.pairing_images.PairingImages writes them. The harness itself writes no file."""

    files: dict = {}
    background_seconds = 0.0

    def bind(self, work) -> "NoImages":
        return self

    def __enter__(self) -> "NoImages":
        return self

    def __exit__(self, *exc) -> None:
        return None

    def frame(self, frame, name: str) -> None:
        return None

    def array(self, radiance, name: str) -> None:
        return None

    def classes(self, result, name: str) -> dict[str, str]:
        return {}

    def errors(self, ours, ref, name: str, flip_map) -> dict[str, str]:
        return {}


