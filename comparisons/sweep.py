"""What accuracy costs in time: the renderer over a grid of settings, each point timed and
measured against one reference.

`sweep(scene_path, vary={"render.samples": [1, 4, 16, 64]}, against="mitsuba")`: the
cross product of the varied settings (the scene's own dotted names, scenes.loader's
`set_dotted`; `mitsuba.spp`, `mitsuba.mode`, `embree.samples` for a reference's own), a
render per point timed as the median of `repeats` after one warm-up render apart, and
its error against a reference rendered once per distinct reference setting, from the
scene *without* the varied scene settings (so every point is measured against the same
truth). Where only reference settings vary, the sweep measures the reference's own
cost: each point is a Mitsuba area render at that spp, against one at `reference_spp`
(a different seed).

Metrics, all pixels unless said:

- against Mitsuba: `radiance_rmse`, `radiance_relmse`, `radiance_abs_mean`,
  `radiance_rel_p999`, `radiance_psnr` (comparisons.metrics), and with an area
  reference `ztest_fraction`;
- against Embree: `visibility_mismatch` (1 - strict id agreement over covered pixels),
  `visibility_agreement` (up to ties), `depth_rel_max` on agreeing pixels and, where
  the scene has shadows, `shadow_misclassified`: over every (pixel, shadow-casting light)
  that the light reaches unshadowed, the share where the renderer's shadow factor
  (its light term with shadows over the term without) and Embree's exact shadow ray
  from the same surface point differ by more than 0.5.

Errors are deterministic (a fixed Mitsuba seed), so a sweep run twice gives identical
error values; times are medians with their min and max, measured in one run.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Callable

import numpy as np
from crossrender.scenes.errors import BadInput

REFERENCES = ("mitsuba", "embree")
REFERENCE_KEYS = {"mitsuba": ("spp", "mode"), "embree": ("samples",)}
DEFAULT_SPP = 256
DEFAULT_METRIC = {"mitsuba": "radiance_rmse", "embree": "visibility_mismatch"}
LOWER_IS_BETTER = {"radiance_rmse", "radiance_relmse", "radiance_abs_mean", "radiance_rel_p999", "visibility_mismatch",
                   "depth_rel_max", "shadow_misclassified", "shadow_abs_error", "shadow_acne", "shadow_leak",
                   "shadow_displacement_p99"}


class SweepError(BadInput):
    """A sweep that cannot run: an unknown key, a value the scene refuses."""


@dataclasses.dataclass
class Point:
    settings: dict
    seconds: float | None  # median of the repeats
    seconds_min: float | None
    seconds_max: float | None
    metrics: dict
    error: str | None = None


@dataclasses.dataclass
class SweepResult:
    scene: str
    scene_path: str
    vary: dict
    fixed: dict
    against: str
    metric: str
    points: list[Point]
    references: list[dict]  # each reference render: its settings and seconds
    machine: dict
    repeats: int
    jobs: int
    subject: str  # "renderer" or "reference"
    notes: list[str] = dataclasses.field(default_factory=list)
    schema_version: int = 1

    def to_json(self) -> str:
        from .result import _finite

        return json.dumps(_finite(dataclasses.asdict(self)), indent=2)

    @classmethod
    def from_json(cls, text: str) -> "SweepResult":
        from .result import _restore

        data = _restore(json.loads(text))
        data["points"] = [Point(**p) for p in data["points"]]
        return cls(**data)


def parse_vary(items: list[str], option: str = "--vary", form: str = "KEY=V1,V2,...") -> dict[str, list]:
    """`KEY=V1,V2,...` items to {key: [values]}; values are TOML scalars where they parse
    (1, 1e-3, true, "x"), else strings. `option` and `form` name the items in errors."""
    import tomllib

    vary: dict[str, list] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise SweepError(f"{option} {item!r}: expected {form}")
        parsed = []
        for text in values.split(","):
            text = text.strip()
            try:
                parsed.append(tomllib.loads(f"v = {text}")["v"])
            except tomllib.TOMLDecodeError:
                parsed.append(text)
        vary[key.strip()] = parsed
    return vary


def _split(settings: dict, against: str) -> tuple[dict, dict]:
    scene, reference = {}, {}
    for key, value in settings.items():
        head, _, rest = key.partition(".")
        if head in REFERENCES:
            if head != against:
                raise SweepError(f"{key}: a setting of {head}, but the sweep is against {against}")
            if rest not in REFERENCE_KEYS[head]:
                raise SweepError(f"{key}: {head} has no setting {rest!r} (known: {', '.join(REFERENCE_KEYS[head])})")
            reference[rest] = value
        else:
            scene[key] = value
    return scene, reference


def _load(path: str, overrides: dict, text: str | None = None, base_dir=None):
    from crossrender.scenes.loader import loads

    from crossrender import scenes

    text = Path(path).read_text(encoding="utf-8") if text is None else text
    try:
        return loads(text, base_dir=Path(base_dir) if base_dir is not None else Path(path).parent, path=path,
                     overrides=overrides)
    except scenes.SceneError as err:
        raise SweepError(str(err)) from None


def _antialiased(scene) -> bool:
    return scene.render.method == "abuffer" and int(scene.render.samples or 16) > 1


def _render_point(job: dict) -> dict:
    """In a worker (or in process): the point's renders, timed after a warm-up."""
    from crossrender import renderer

    if "files" in job:  # on a Dask worker: the scene and its mesh files travel as content
        from crossrender.scenes.job_files import job_folder

        with job_folder(job["files"]) as folder:
            scene = _load(job["path"], job["overrides"], job["files"][Path(job["path"]).name].decode("utf-8"),
                          base_dir=folder)
    else:
        scene = _load(job["path"], job["overrides"])
    if job["subject"] == "reference":
        from crossrender.references import mitsuba

        def render():
            return mitsuba.render(scene, mode="area", spp=job["reference"]["spp"], seed=1)
    else:
        def render():
            return renderer.render(scene)
    render()  # warm-up: JIT compilation and caches, never timed
    frames = [render() for _ in range(job["repeats"])]
    seconds = [f.timings["total"] for f in frames]
    out = {"frame": frames[-1], "seconds": seconds, "terms": None}
    if job["shadow_terms"]:
        unshadowed = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches,
                                                                                      shadows=False))
        out["terms"] = (renderer.render(scene, terms=True).terms, renderer.render(unshadowed, terms=True).terms)
    return out


SHADOW_METRICS = ("shadow_misclassified", "shadow_abs_error", "shadow_acne", "shadow_leak",
                  "shadow_displacement_p99")


def shadow_errors(scene, ours_shadowed: dict, ours_unshadowed: dict, reference_frame) -> dict:
    """Over lit (pixel, light) pairs: the share whose shadow factor differs from Embree's
    exact shadow ray by more than 0.5 (`shadow_misclassified`), split into acne (ours in
    shadow where the exact ray is lit, `shadow_acne`) and leaks (ours lit where it is not,
    `shadow_leak`); the mean absolute difference (`shadow_abs_error`, which also sees a
    filter's soft edge); and how far the misclassified pairs lie from the exact shadow
    boundary, in pixels (`shadow_displacement_p99`: the 99th percentile of each one's
    distance to the nearest lit pixel of the other exact class: a boundary moved by k
    pixels gives k, scattered acne 1). None where no pixel is lit by a shadowing light."""
    from crossrender.references import embree
    from scipy.ndimage import distance_transform_edt

    from .shadows import geometric_normals

    hit = reference_frame.ids >= 0
    points = embree.surface_points(scene.camera, reference_frame.depth)
    normals = geometric_normals(scene, reference_frame.ids)
    wrong = acne = leak = lit_total = 0
    difference = 0.0
    distances = []
    for k, light in enumerate(scene.lights):
        if not light.casts_shadows or not np.any(light.intensity > 0):
            continue
        unshadowed = sum(np.asarray(ours_unshadowed[f"light{k}.{part}"], np.float64) for part in ("diffuse", "specular"))
        shadowed = sum(np.asarray(ours_shadowed[f"light{k}.{part}"], np.float64) for part in ("diffuse", "specular"))
        level = unshadowed.mean(axis=2)
        lit = hit & (level > 1e-12 * max(float(level.max()), 1e-30))
        if not lit.any():
            continue
        ours = np.zeros(lit.shape)
        exact = np.zeros(lit.shape)
        ours[lit] = shadowed.mean(axis=2)[lit] / level[lit]
        exact[lit] = embree.shadow_factor(scene, points[lit], light, normals=normals[lit]).mean(axis=1)
        dark_acne = lit & (exact - ours > 0.5)
        bright_leak = lit & (ours - exact > 0.5)
        acne += int(dark_acne.sum())
        leak += int(bright_leak.sum())
        wrong += int((dark_acne | bright_leak).sum())
        difference += float(np.abs(ours - exact)[lit].sum())
        lit_total += int(lit.sum())
        # distance of each misclassified pixel to the nearest lit pixel the exact rays put
        # in the class the method chose (the image's diagonal where there is none)
        diagonal = float(np.hypot(*lit.shape))
        for wrong_pixels, other in ((dark_acne, lit & (exact < 0.5)), (bright_leak, lit & (exact >= 0.5))):
            if not wrong_pixels.any():
                continue
            if other.any():
                distances.append(distance_transform_edt(~other)[wrong_pixels])
            else:
                distances.append(np.full(int(wrong_pixels.sum()), diagonal))
    if not lit_total:
        return dict.fromkeys(SHADOW_METRICS)
    return {"shadow_misclassified": wrong / lit_total, "shadow_abs_error": difference / lit_total,
            "shadow_acne": acne / lit_total, "shadow_leak": leak / lit_total,
            "shadow_displacement_p99": float(np.percentile(np.concatenate(distances), 99)) if distances else 0.0}


def _metrics(scene, against: str, frame, reference, terms) -> dict:
    from . import metrics, visibility

    if against == "mitsuba":
        values = metrics.radiance_metrics(frame.radiance, reference.radiance, with_flip=False)
        out = {f"radiance_{k}": values[k] for k in ("rmse", "relmse", "abs_mean", "rel_p999", "psnr")}
        if reference.variance is not None:
            spp = reference.source["settings"]["spp"]
            test = metrics.z_test(frame.radiance, reference.radiance, reference.variance.astype(np.float64) * spp,
                                  metrics.deterministic_spp(frame.ids.size))
            out["ztest_fraction"] = test["fraction_passing"]
        return out
    result = visibility.classify(scene, frame.ids, reference.ids, frame.depth, reference.depth)
    agree = (frame.ids == reference.ids) & (frame.ids >= 0)
    out = {"visibility_mismatch": 1.0 - result.strict_agreement, "visibility_agreement": result.agreement_up_to_ties,
           "depth_rel_max": visibility.depth_error(frame.depth, reference.depth, agree).get("max")}
    if "shadows" in scene.effects().enabled:
        out.update(dict.fromkeys(SHADOW_METRICS) if terms is None
                   else shadow_errors(scene, terms[0], terms[1], reference))
    return out


def sweep(scene_path, vary: dict[str, list], against: str, *, fixed: dict | None = None, repeats: int = 3,
          jobs: int = 1, metric: str | None = None, reference_spp: int | None = None,
          progress: Callable[[str], None] | None = None, dask: str | None = None) -> SweepResult:
    from crossrender.references import embree, mitsuba

    from .machine import cpu_name

    if against not in REFERENCES:
        raise SweepError(f"--against: choose one of {', '.join(REFERENCES)}, got {against!r}")
    if not vary:
        raise SweepError("nothing to vary: give at least one --vary KEY=V1,V2")
    if repeats < 1 or jobs < 1:
        raise SweepError("repeats and jobs must be at least 1")
    say = progress or (lambda text: None)
    path = str(scene_path)
    fixed = dict(fixed or {})
    fixed_scene, fixed_reference = _split(fixed, against)
    _split(dict.fromkeys(vary), against)  # every varied key names a setting of the scene or of this reference
    varied_scene = {k for k in vary if k.partition(".")[0] not in REFERENCES}
    subject = "renderer" if varied_scene else "reference"
    if subject == "reference" and (against != "mitsuba" or set(vary) != {"mitsuba.spp"}):
        raise SweepError("a sweep of only reference settings measures Mitsuba's own cost: vary mitsuba.spp")
    base = _load(path, fixed_scene)
    metric = metric or DEFAULT_METRIC[against]
    points_settings = [dict(zip(vary, values)) for values in itertools.product(*vary.values())]
    # every point's scene must load before anything renders
    point_scenes = [_load(path, {**fixed_scene, **_split(settings, against)[0]}) for settings in points_settings]
    shadowed = "shadows" in base.effects().enabled
    if against == "embree" and metric == DEFAULT_METRIC["embree"] and shadowed and \
            any("shadow" in k for k in vary):
        metric = "shadow_misclassified"
    analytic = _analytic_spheres(path, base, vary, fixed_scene) if against == "mitsuba" else {}
    any_antialiased = any(_antialiased(scene) for scene in point_scenes)
    notes = []
    reference_cache: dict = {}
    references_made: list[dict] = []

    def reference_for(settings: dict):
        _, point_reference = _split(settings, against)
        wanted = {**fixed_reference, **point_reference}
        if subject == "reference":
            wanted = {"spp": reference_spp or 16 * max(vary["mitsuba.spp"]), "mode": "area"}
        elif against == "mitsuba":
            wanted.setdefault("mode", "area" if any_antialiased else "center")
            if wanted["mode"] == "area":
                wanted.setdefault("spp", reference_spp or DEFAULT_SPP)
        else:
            wanted.setdefault("samples", 1)
        key = json.dumps(wanted, sort_keys=True)
        if key not in reference_cache:
            say(f"reference {against} {wanted}")
            clock = time.perf_counter()
            if against == "mitsuba":
                frame = mitsuba.render(base, mode=wanted["mode"], spp=wanted.get("spp"), seed=0,
                                       analytic_spheres=analytic or None)
            else:
                frame = embree.render(base, samples=int(wanted["samples"]))
            references_made.append({"settings": wanted, "seconds": time.perf_counter() - clock})
            reference_cache[key] = frame
        return reference_cache[key], wanted

    jobs_list = []
    for settings in points_settings:
        scene_settings, point_reference = _split(settings, against)
        jobs_list.append({"path": path, "overrides": {**fixed_scene, **scene_settings}, "repeats": repeats,
                          "subject": subject, "reference": {"spp": point_reference.get("spp")},
                          "shadow_terms": against == "embree" and shadowed and subject == "renderer"})
    if dask is not None:
        from distributed import Client, LocalCluster

        notes.append("points ran on Dask workers: their times are the workers' machines', with contention")
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1") \
            if dask == "local" else None
        client = Client(cluster or dask)
        try:
            # a point's inputs are content: the scene and its mesh files travel, not paths the
            # worker may not have
            from crossrender.scenes.job_files import JobInputError, job_inputs

            try:
                files = job_inputs(Path(path), base)
            except JobInputError as err:
                raise SweepError(str(err)) from None
            except OSError as err:
                raise SweepError(f"{path}: cannot read: {err}") from None
            futures = client.map(_render_point, [{**job, "files": files} for job in jobs_list], pure=False, retries=2)
            rendered = client.gather(futures)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif jobs > 1:
        notes.append(f"points ran {jobs} at a time in worker processes: their times include contention "
                     f"for the {os.cpu_count()} CPUs")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            rendered = list(pool.map(_render_point, jobs_list))
    else:
        rendered = []
        for k, job in enumerate(jobs_list):
            say(f"point {k + 1}/{len(jobs_list)}: {points_settings[k]}")
            rendered.append(_render_point(job))
    points = []
    for settings, scene, out in zip(points_settings, point_scenes, rendered):
        reference, wanted = reference_for(settings)
        values = _metrics(base if subject == "reference" else scene, against, out["frame"], reference, out["terms"])
        seconds = out["seconds"]
        points.append(Point(settings=settings, seconds=float(np.median(seconds)), seconds_min=float(min(seconds)),
                            seconds_max=float(max(seconds)), metrics={**values, "reference": wanted}))
    if analytic:
        names = ", ".join(base.meshes[k].name for k in analytic)
        notes.append(f"the reference renders {names} as Mitsuba's analytic sphere: deliberately not the identical "
                     "mesh, so the error is the tessellation's")
    try:
        import numba

        threads = int(numba.get_num_threads())
    except Exception:  # noqa: BLE001 - the machine record must not fail a sweep
        threads = None
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "numba_threads": threads,
               "cpu": cpu_name()}
    return SweepResult(scene=base.name, scene_path=path, vary=vary, fixed=fixed, against=against, metric=metric,
                       points=points, references=references_made, machine=machine, repeats=repeats, jobs=jobs,
                       subject=subject, notes=notes)


def _analytic_spheres(path: str, base, vary: dict, fixed_scene: dict) -> dict:
    """{mesh index: (centre, radius)} for every sphere whose subdivisions the sweep varies."""
    import tomllib

    from crossrender.scenes.loader import set_dotted

    suffix = ".sphere.subdivisions"
    wanted = [k[len("meshes."):-len(suffix)] for k in vary if k.startswith("meshes.") and k.endswith(suffix)]
    if not wanted:
        return {}
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    for key, value in fixed_scene.items():
        set_dotted(data, key, value, path)
    out = {}
    for name in wanted:
        index = int(name) if name.isdigit() else next(k for k, m in enumerate(base.meshes) if m.name == name)
        spec = data["meshes"][index]
        if spec.get("transform"):
            raise SweepError(f"meshes.{name}: an analytic reference needs a sphere without a transform")
        out[index] = (spec["sphere"].get("center", [0.0, 0.0, 0.0]), spec["sphere"].get("radius", 1.0))
    return out


def pareto_front(points: list[Point], metric: str) -> list[int]:
    """Indices of the non-dominated points (no other point is at least as fast and at
    least as accurate, and better in one), ordered by time."""
    lower = metric in LOWER_IS_BETTER
    usable = [(k, p.seconds, p.metrics.get(metric)) for k, p in enumerate(points)
              if p.seconds is not None and p.metrics.get(metric) is not None]
    front = []
    for k, t, e in usable:
        err = e if lower else -e
        dominated = any((t2 <= t and (e2 if lower else -e2) <= err) and (t2 < t or (e2 if lower else -e2) < err)
                        for j, t2, e2 in usable if j != k)
        if not dominated:
            front.append((t, k))
    return [k for _, k in sorted(front)]


def label(settings: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in settings.items())


def sentence(result: SweepResult) -> str:
    """One sentence of what the sweep shows, from its numbers."""
    metric = result.metric
    usable = [p for p in result.points if p.metrics.get(metric) is not None and p.seconds]
    if len(usable) < 2:
        return f"Too few points with a {metric} value to show a trend."
    # one knob: from its first value to its last, as the user listed them; several: by time
    ordered = usable if len(result.vary) == 1 else sorted(usable, key=lambda p: p.seconds)
    first, last = ordered[0], ordered[-1]
    lower = metric in LOWER_IS_BETTER
    best = min(usable, key=lambda p: p.metrics[metric] if lower else -p.metrics[metric])
    front = pareto_front(result.points, metric)
    e0, e1 = first.metrics[metric], last.metrics[metric]
    ratio = (e0 / e1 if e1 > 0 else float("inf")) if e1 < e0 else (e1 / e0 if e0 > 0 else float("inf"))
    change = f" ({ratio:.3g}x)" if e0 != e1 and np.isfinite(ratio) else ""
    moved = f"stayed at {e0:.3g}" if e0 == e1 else f"{'fell' if e1 < e0 else 'rose'} from {e0:.3g} to {e1:.3g}{change}"
    cost = last.seconds / first.seconds
    return (f"From {label(first.settings)} to {label(last.settings)}, {metric} {moved} while the median render time went from {first.seconds * 1e3:.3g} ms to "
            f"{last.seconds * 1e3:.3g} ms ({cost:.3g}x); the most accurate point is {label(best.settings)} "
            f"({best.metrics[metric]:.3g}), and {len(front)} of {len(usable)} points are on the Pareto front.")
