"""The `crossrender` command line.

Commands: `render` (one scene through the renderer, images on disk, a one-screen
summary), `compare` (the renderer's methods against the references, pixel by pixel,
with verdicts), `suite` (every scene of a folder or suite file, each in its own process,
with reports), `report` (the reports again from stored results), `sweep` (the renderer
over a grid of settings, with the accuracy-cost front), `bench` (every method beside
the references, verified before timing), `inspect` (one pixel, every renderer side by
side), `doctor` (versions and back ends), `scenes` (the bundled library), `cache info`
and `cache clear` (the reference cache), and `export mitsuba` (the Mitsuba translation
as XML). Exit codes, shared by every command (DESIGN.md, docs/reliability.md): 0 pass,
1 an accuracy check failed or too little was judged, 2 bad input, 3 a renderer or
reference crashed. Bad input (scenes.errors.BadInput and its subclasses) prints exactly
one line and writes nothing; a crash prints one line naming a file that holds its
traceback.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

EXIT_OK, EXIT_ACCURACY, EXIT_BAD_INPUT, EXIT_CRASH = 0, 1, 2, 3

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="crossrender: a classic renderer cross-validated against Embree and Mitsuba 3.",
)
console = Console(highlight=False)
error_console = Console(stderr=True, highlight=False)


def _bad_input(message: str) -> None:
    error_console.print(message, markup=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT)


def resolve_scene_path(scene: str) -> Path:
    """A path, or the name of a bundled scene (its file stem)."""
    from crossrender import scenes

    path = Path(scene)
    if path.exists() or path.suffix in (".toml", ".xml"):
        return path
    for bundled in scenes.bundled_scenes():
        if Path(bundled).stem == scene:
            return Path(bundled)
    return path


def _load(scene: str, settings: list[str] | None = None):
    """The scene, with `KEY=VALUE` settings (dotted scene names, as a sweep's) applied."""
    from crossrender import scenes

    path = resolve_scene_path(scene)
    try:
        if not settings:
            return scenes.load(path)
        from crossrender.comparisons.sweep import SweepError, parse_vary

        try:
            overrides = {k: v[0] for k, v in parse_vary(settings, "--set", "KEY=VALUE").items()}
        except SweepError as err:
            _bad_input(str(err))
        if path.suffix.lower() == ".xml":
            _bad_input(f"{path}: --set: applies to TOML scenes; a Mitsuba scene has no dotted settings")
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            _bad_input(f"{path}: cannot read the scene file: {err}")
        return scenes.loads(text, base_dir=path.parent, path=path, overrides=overrides)
    except scenes.SceneError as err:
        _bad_input(str(err))


@app.command()
def render(
    scene: str = typer.Argument(..., help="A scene file (.toml), or the name of a bundled scene."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output folder (default: out/<scene name>)."),
    method: Optional[str] = typer.Option(
        None, "--method", help="zbuffer | scanline | abuffer (default: the scene's [render].method)."
    ),
    shading: Optional[str] = typer.Option(None, "--shading", help="flat | faceted | gouraud | phong."),
    specular: Optional[str] = typer.Option(None, "--specular", help="phong | blinn."),
    depth: Optional[str] = typer.Option(None, "--depth", help="float64 | float32 | fixed24 | reversed32."),
    kernel: Optional[str] = typer.Option(
        None, "--kernel", help="fast | textbook: the method's textbook kernel, the seed's loop (the same images)."
    ),
    threads: int = typer.Option(
        1, "--threads",
        help="Draw the depth buffer's bands, the shadow maps and the shading on this many threads (the same images).",
    ),
) -> None:
    """Render one scene with the from-scratch renderer and write its images."""
    from crossrender.renderer.abuffer import FragmentMemoryError
    from crossrender.renderer.shadows import ShadowMemoryError
    from crossrender.reports.images import slug, write_frame_images
    from crossrender.scenes.errors import BadInput

    from crossrender import renderer

    loaded = _load(scene)
    overrides = {k: v for k, v in dict(shading=shading, specular=specular, depth=depth, kernel=kernel).items()
                 if v is not None}
    try:
        frame = renderer.render(loaded, method, threads=threads, **overrides)
    except FragmentMemoryError as err:  # bad input: caught first, to name its setting
        _bad_input(f"{loaded.path}: render.fragment_memory: {err}")
    except ShadowMemoryError as err:  # names its own setting
        _bad_input(f"{loaded.path}: {err}")
    except BadInput as err:  # anything else the renderer raises is a crash (exit 3)
        _bad_input(f"{loaded.path}: render: {err}")
    out_dir = out if out is not None else Path("out") / slug(loaded.name)
    written = write_frame_images(frame, out_dir, slug(loaded.name))
    _print_summary(loaded, frame, written)


def _print_summary(scene, frame, written) -> None:
    cam = scene.camera
    c, t = frame.counters, frame.timings
    settings = frame.source["settings"]
    say = lambda text: console.print(text, soft_wrap=True)  # noqa: E731 - one screen, no wrapping tables
    say(f"[bold]{scene.name}[/bold]: {scene.description}")
    say(
        f"image: {cam.width} x {cam.height} {cam.projection}; method {frame.source['method']}, "
        f"shading {settings['shading']}, specular {settings['specular']}, depth {settings['depth']}, "
        f"kernel {settings.get('kernel', 'fast')}"
    )
    say(
        f"triangles: {c['triangles']:,} in, {c['culled']:,} culled (back faces), {c['clipped']:,} clipped, "
        f"{c['clipped_away']:,} clipped away, {c['degenerate']:,} degenerate, {c['raster_triangles']:,} rasterised"
    )
    covered = f"{c['pixels_covered']:,} pixels covered of {cam.width * cam.height:,}"
    if "fragments" in c:
        say(
            f"depth buffer: {c['fragments']:,} fragments"
            + (f" ({c['fragments_bounded']:,} rejected by a chunk's depth bound)" if "fragments_bounded" in c else "")
            + f", {c['depth_writes']:,} depth writes, {covered}"
        )
    if "fragments_stored" in c:
        say(
            f"A-buffer: {c['samples']} samples per pixel, shading per {frame.source['settings']['shading_rate']}; "
            f"{c['fragments_stored']:,} fragments stored, {c['fragments_discarded']:,} discarded behind opaque "
            f"coverage, longest list {c['longest_list']}, {c['bytes_used'] / 2**20:.1f} MiB; {covered}"
        )
    if c.get("shadow_maps"):
        say(
            f"shadows: {c['shadow_maps']} maps of {', '.join(str(r) for r in c['shadow_map_resolutions'])} texels "
            f"per side, {c['shadow_texels']:,} texels, {c['shadow_transparent_entries']:,} transparent entries, "
            f"{c.get('shadow_lookups', 0):,} lookups"
        )
    if "spans" in c:
        say(
            f"scan lines: {c['spans']:,} spans, {c['pixels_without_depth']:,} pixels filled without a depth "
            f"calculation, {c['depth_calculations']:,} depth calculations, {c['span_splits']:,} span splits, {covered}"
        )
    stages = [k for k in t if k not in ("total", "warmup")]
    threaded = f" ({c['threads']} threads)" if c.get("threads", 1) > 1 else ""
    say("time: " + ", ".join(f"{name} {t[name] * 1e3:.2f} ms" for name in stages) + f"; total {t['total'] * 1e3:.2f} ms"
        + threaded)
    if "warmup" in t:
        say(f"warm-up (kernel compilation or cache load, not in the total): {t['warmup'] * 1e3:.0f} ms")
    visibility = t.get("visibility", 0.0)
    if visibility > 0:
        rate = f"visibility: {c['triangles'] / visibility:,.0f} triangles/s"
        if "fragments" in c:
            rate += f", {c['fragments'] / visibility:,.0f} fragments/s"
        say(rate)
    say(f"simulated: {', '.join(frame.effects['simulated']) or 'nothing'}")
    for effect, reason in frame.effects["skipped"].items():
        say(f"skipped {effect}: {reason}")
    for path in written.values():
        say(f"wrote {path}")


@app.command("scenes")
def list_scenes() -> None:
    """List the bundled scenes with what each one exercises."""
    from crossrender import scenes

    table = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    table.add_column("name")
    table.add_column("file")
    table.add_column("exercises")
    for path in scenes.bundled_scenes():
        try:
            scene = scenes.load(path)
        except scenes.SceneError as err:
            table.add_row(Path(path).stem, str(path), f"[red]invalid: {err}[/red]")
            continue
        table.add_row(scene.name, str(Path(path).relative_to(Path(scenes.library_dir()).parent.parent)), scene.description)
    console.print(table)


@app.command()
def doctor() -> None:
    """Report library versions and the render back ends this machine can use; exit 2 without the fast variant."""
    import importlib.metadata as metadata
    import os
    import platform

    say = lambda text: console.print(text, soft_wrap=True, markup=False)  # noqa: E731
    say(f"python {platform.python_version()} on {platform.platform()}, {os.cpu_count()} CPUs")
    for package in ("numpy", "numba", "trimesh", "pydantic", "colour-science", "embreex", "mitsuba", "drjit"):
        try:
            say(f"{package} {metadata.version(package)}")
        except metadata.PackageNotFoundError:
            say(f"{package}: not installed")
    from crossrender.references.mitsuba.variant import (
        LLVM_VARIANT,
        install_advice,
        select_variant,
    )

    say(f"kernel cache: {_kernel_cache_in_use()}")
    choice = select_variant()
    say(f"mitsuba variant: {choice.variant} (libLLVM: {choice.library or 'none'}; {choice.reason})")
    for probe in choice.probes:
        say(f"  probe {probe.library}: {'passed' if probe.passed else 'failed'}: {probe.detail}")
    if choice.variant != LLVM_VARIANT:
        # the verdicts stay the same; every Mitsuba render is much slower one ray at a time
        if choice.reason.startswith("forced"):
            say(f"the fast variant {LLVM_VARIANT} is switched off: unset CROSSRENDER_MITSUBA_VARIANT to use it")
        else:
            say(f"the fast variant {LLVM_VARIANT} is unavailable here; to get it: {install_advice()}")
        raise typer.Exit(EXIT_BAD_INPUT)


@app.command("warm-up")
def warm_up(
    jobs: int = typer.Option(1, "--jobs", "-j", help="Compile in this many worker processes, each into a cache of "
                             "its own, then merge them into the kernel cache (for an empty cache)."),
    share: str = typer.Option(None, "--share", hidden=True, help="K/N: a worker's share, the methods i with i % N == K."),
) -> None:
    """Compile every kernel a bundled scene can reach into the kernel cache (or load it from there)."""
    import time

    from crossrender import renderer
    from crossrender.comparisons import error_sums
    from crossrender.renderer.runtime import kernel_cache

    if jobs < 1:
        _bad_input(f"warm-up: --jobs must be at least 1, got {jobs}")
    start = time.perf_counter()
    if share is not None:
        worker, _, workers = share.partition("/")
        methods = [m for i, m in enumerate(renderer.METHODS) if i % int(workers) == int(worker)]
        renderer.warm_up(methods=methods)
        if int(worker) == 0:
            error_sums.warm_up()
        return
    if jobs == 1:
        renderer.warm_up()
        error_sums.warm_up()
    else:
        _warm_up_in_workers(jobs, kernel_cache)
    console.print(f"every kernel ready in {time.perf_counter() - start:.1f} s; kernel cache: "
                  f"{_kernel_cache_in_use()}", soft_wrap=True, markup=False)


def _kernel_cache_in_use() -> str:
    """The kernel cache's folder, and whether it is keyed by content or Numba's own."""
    from crossrender import renderer
    from crossrender.renderer.runtime import kernel_cache

    keyed = "keyed by the sources' content" if renderer.CONTENT_KEYED_CACHE else "Numba's own locators"
    return f"{kernel_cache.cache_root()} ({keyed})"


def _warm_up_in_workers(jobs: int, kernel_cache) -> None:
    """`warm-up --share K/N` in `jobs` processes at once, each compiling into a kernel
    cache of its own (Numba's index is not safe for two writers), then merged."""
    import subprocess
    import tempfile

    from crossrender import renderer

    jobs = min(jobs, len(renderer.METHODS))
    with tempfile.TemporaryDirectory(prefix="crossrender-warm-up-") as scratch:
        roots = [Path(scratch) / str(k) for k in range(jobs)]
        env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
        workers = [subprocess.Popen([sys.executable, "-m", "crossrender.cli", "warm-up", "--share", f"{k}/{jobs}"],
                                    env={**env, kernel_cache.ENVIRONMENT: str(root)}, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, text=True)
                   for k, root in enumerate(roots)]
        failed = [(worker, worker.communicate()[1]) for worker in workers]
        failed = [(worker, errors) for worker, errors in failed if worker.returncode != 0]
        if failed:
            worker, errors = failed[0]
            lines = (errors or "").strip().splitlines()
            raise RuntimeError(f"a warm-up worker exited {worker.returncode}: {lines[-1] if lines else 'no message'}")
        kernel_cache.merge_caches(roots, kernel_cache.cache_root())


def _csv(text: str, allowed, option: str) -> list[str]:
    items = [item.strip() for item in text.split(",") if item.strip()]
    for item in items:
        if item not in allowed:
            _bad_input(f"{option}: unknown {item!r} (choose from {', '.join(allowed)})")
    if not items:
        _bad_input(f"{option}: empty list")
    return items


def _fmt(value, digits=3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and (value == 0 or 1e-3 <= abs(value) < 1e4):
        return f"{value:.{digits}g}" if abs(value) < 1 else f"{value:.{digits + 1}g}"
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


@app.command()
def compare(
    scene: str = typer.Argument(..., help="A scene file (.toml or Mitsuba .xml), or the name of a bundled scene."),
    methods: str = typer.Option("zbuffer,scanline,abuffer", "--methods", help="Comma-separated methods."),
    against: str = typer.Option("embree,mitsuba", "--against", help="Comma-separated references."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder (default: out/<scene>/compare)."),
    repeats: int = typer.Option(1, "--repeats", help="Timed renders per renderer (after one warm-up when > 1)."),
    mitsuba_spp: int = typer.Option(16, "--mitsuba-spp", help="Samples per pixel of Mitsuba's area mode."),
    samples: Optional[int] = typer.Option(None, "--samples", help="A-buffer mask size (overrides render.samples)."),
    shading: Optional[str] = typer.Option(None, "--shading", help="flat | faceted | gouraud | phong."),
    reference_image: Optional[Path] = typer.Option(None, "--reference-image", help="A reference radiance EXR."),
    reference_variance: Optional[Path] = typer.Option(
        None, "--reference-variance", help="Its per-sample variance EXR (enables Mitsuba's z-test)."),
    flip: str = typer.Option(
        "auto", "--flip",
        help="auto | primary | all | off: which pairings get HDR-FLIP (auto: where a tolerance judges it; "
             "primary: all but the without-shadows companions)."),
    trace_terms: str = typer.Option(
        "on-failure", "--trace-terms",
        help="on-failure | always | never: render per-term images to find the term and light an error is in."),
    cache: Optional[Path] = typer.Option(None, "--cache", help="A folder caching reference renders by content."),
    settings_given: list[str] = typer.Option(
        [], "--set", help="KEY=VALUE: a dotted scene setting, e.g. camera.width=512 (repeatable)."),
) -> None:
    """Compare the renderer's methods with the references; exit 1 when a metric fails its tolerance."""
    from crossrender.comparisons.harness import (
        DEFAULT_REFERENCES,
        FLIP_POLICIES,
        ImageReference,
    )
    from crossrender.comparisons.harness import compare as run_compare
    from crossrender.reports.images import read_exr, slug
    from crossrender.reports.json_result import write_result
    from crossrender.reports.pairing_images import PairingImages
    from crossrender.runs.cache import ReferenceCache
    from crossrender.scenes.errors import BadInput
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from crossrender import renderer

    loaded = _load(scene, settings_given)
    method_list = _csv(methods, renderer.METHODS, "--methods")
    reference_list = _csv(against, DEFAULT_REFERENCES, "--against")
    if repeats < 1:
        _bad_input(f"--repeats: must be at least 1, got {repeats}")
    if flip not in FLIP_POLICIES:
        _bad_input(f"--flip: choose {', '.join(FLIP_POLICIES)}, got {flip!r}")
    if trace_terms not in ("on-failure", "always", "never"):
        _bad_input(f"--trace-terms: choose on-failure, always or never, got {trace_terms!r}")
    image = None
    if reference_variance is not None and reference_image is None:
        _bad_input("--reference-variance: needs --reference-image")
    if reference_image is not None:
        try:
            radiance = read_exr(reference_image)
            variance = read_exr(reference_variance) if reference_variance is not None else None
        except Exception as err:  # noqa: BLE001 - an unreadable image is bad input
            _bad_input(f"{reference_variance if reference_image.exists() else reference_image}: cannot read: {err}")
        image = ImageReference(radiance, variance, name=reference_image.stem)
    settings = {k: v for k, v in dict(samples=samples, shading=shading).items() if v is not None}
    out_dir = out if out is not None else Path("out") / slug(loaded.name) / "compare"
    steps = len(method_list) * (1 + len(reference_list))
    try:
        with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                      console=error_console, transient=True) as bar:
            task = bar.add_task("starting", total=steps)
            result = run_compare(loaded, method_list, reference_list, repeats=repeats, mitsuba_spp=mitsuba_spp,
                                 reference_image=image, images=PairingImages(out_dir),
                                 render_settings=settings,
                                 trace_terms=trace_terms, flip=flip,
                                 cache=None if cache is None else ReferenceCache(cache).open_for_use(),
                                 progress=lambda text: bar.update(task, description=text, advance=1))
    except BadInput as err:  # a renderer's or a reference's own ValueError is a crash (exit 3)
        _bad_input(f"{loaded.path}: {err}")
    written = write_result(result, out_dir / "result.json")
    _print_result(result)
    console.print(f"wrote {written} and the images beside it", markup=False, soft_wrap=True)
    if result.verdict in ("fail", "unjudged"):
        raise typer.Exit(EXIT_ACCURACY)


VERDICT_MARKUP = {"pass": "[green]pass[/green]", "fail": "[red]FAIL[/red]", "unjudged": "[red]UNJUDGED[/red]",
                  "reported": "reported", "skipped": "[yellow]skipped[/yellow]", "error": "[red]ERROR[/red]"}


RADIANCE_CELL = (("radiance_excess_p999", "*"), ("radiance_rel_p999", ""), ("shadow_unexplained_fraction", " s"),
                 ("shadow_outlier_fraction", " o"))


def _radiance_cell(values: dict) -> str:
    """The pairing's judged radiance figure, marked by what it is (the legend under the
    table); the relative error's p99.9 where none is judged."""
    for name, mark in RADIANCE_CELL:
        metric = values.get(name)
        if metric is not None and metric.value is not None and metric.passed is not None:
            text = _fmt(metric.value) + mark
            return f"[red]{text}[/red]" if metric.passed is False else text
    metric = values.get("radiance_rel_p999")
    return "-" if metric is None or metric.value is None else f"({_fmt(metric.value)})"


def _print_result(result) -> None:
    table = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    for column in ("method", "reference", "ids", "depth", "radiance", "z-test", "verdict"):
        table.add_column(column)
    for pairing in result.pairings:
        values = {m.name: m for m in pairing.metrics}

        def cell(name):
            metric = values.get(name)
            if metric is None:
                return "-"
            text = _fmt(metric.value)
            return f"[red]{text}[/red]" if metric.passed is False else text

        table.add_row(pairing.method, f"{pairing.reference} {pairing.reference_mode}", cell("visibility_agreement"),
                      cell("depth_rel_max"), _radiance_cell(values), cell("ztest_fraction"),
                      VERDICT_MARKUP.get(pairing.verdict, pairing.verdict))
    variant = result.provenance.get("mitsuba_variant")
    console.print(f"[bold]{result.scene['name']}[/bold]: {result.scene['width']} x {result.scene['height']}, "
                  f"{result.scene['triangles']:,} triangles" + (f"; Mitsuba {variant}" if variant else "")
                  + "; verdict " + VERDICT_MARKUP.get(result.verdict, result.verdict), soft_wrap=True)
    console.print(table)
    console.print("ids: agreement up to ties; depth: largest relative error; radiance: the judged figure, p99.9 of "
                  "the relative error (* beyond the slack of shading once per fragment; s: the unexplained share of "
                  "misclassified shadow factors; o: the share of shadowed pixels off by 1e-2; in brackets where "
                  "nothing is judged); reported: shown, judged by nothing", soft_wrap=True, markup=False)
    for reason in result.unjudged:
        console.print(f"[red]unjudged[/red] {reason}", soft_wrap=True)
    statements = [p.independence for p in result.pairings if p.independence]
    judged = sum(len(s.get("judged_terms", [])) for s in statements)
    independent = sum(len(s.get("independent_judged_terms", [])) for s in statements)
    console.print(f"judged terms checked against code not written here: {independent} of {judged} "
                  "(per pairing: what the reference computed with its own code, below)", soft_wrap=True, markup=False)
    # each line once, with the pairings it is about: the same note on every pairing of a
    # reference is one line, not one per method
    lines: dict[str, list[str]] = {}

    def note(text: str, pairing) -> None:
        lines.setdefault(text, []).append(f"{pairing.method} vs {pairing.reference} {pairing.reference_mode}")

    for pairing in result.pairings:
        for metric in pairing.failures():
            console.print(f"[red]failed[/red] {pairing.method} vs {pairing.reference} {pairing.reference_mode}: "
                          f"{metric.name} = {_fmt(metric.value, 4)} (must be {metric.passes_when} "
                          f"{metric.tolerance:g})", soft_wrap=True)
        if pairing.visibility is not None:
            counts = {k: v for k, v in pairing.visibility["counts"].items() if v and k != "agree"}
            if counts:
                note("visibility disagreements " + ", ".join(f"{k} {v}" for k, v in counts.items()), pairing)
        for effect, why in pairing.not_simulated.items():
            note(f"{effect} not simulated ({why})", pairing)
        if pairing.terms and pairing.terms.get("note"):
            note(pairing.terms["note"], pairing)
        for text in sorted({m.note for m in pairing.metrics if m.note}):
            note(text, pairing)
        if pairing.independence and pairing.independence.get("summary"):
            note(f"the reference computed with {pairing.independence['summary']}", pairing)
    for text, pairings in lines.items():
        console.print(f"{'; '.join(pairings)}: {text}", soft_wrap=True, markup=False)
    timing = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    for column in ("renderer", "total", "warm-up", "repeats", "stages"):
        timing.add_column(column)
    for run in result.runs:
        stages = ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in run.timings.items() if k != "total")
        timing.add_row(run.name, f"{run.timings.get('total', 0.0) * 1e3:.1f} ms",
                       "-" if run.warmup is None else f"{run.warmup * 1e3:.0f} ms", str(run.repeats), stages)
    console.print(timing)
    stages = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in result.harness_stages.items())
    share = result.harness_seconds / result.wall_seconds if result.wall_seconds > 0 else 0.0
    background = result.harness_background.get("images", 0.0)
    console.print(f"harness (metrics and images): {result.harness_seconds * 1e3:.0f} ms of "
                  f"{result.wall_seconds:.2f} s in all ({share:.0%}): {stages}"
                  + (f"; images written beside the renders in {background * 1e3:.0f} ms" if background else ""),
                  soft_wrap=True, markup=False)
    console.print("tolerances: " + ", ".join(
        f"{k} {t['passes_when']} {t['value']:g}" for k, t in result.settings["tolerances"]["mitsuba"].items())
        + "; visibility: " + ", ".join(f"{k} {v:g}" for k, v in result.settings["visibility_tolerances"].items()),
        soft_wrap=True, markup=False)


@app.command()
def inspect(
    scene: str = typer.Argument(..., help="A scene file (.toml or Mitsuba .xml), or the name of a bundled scene."),
    pixel: str = typer.Option(..., "--pixel", help="X,Y: column and row (row 0 at the top)."),
    methods: str = typer.Option("zbuffer,scanline", "--methods", help="Comma-separated methods."),
    against: str = typer.Option("embree,mitsuba", "--against", help="Comma-separated references."),
) -> None:
    """Print one pixel as every renderer sees it: id, depth, normal, radiance and our per-term values."""
    import numpy as np
    from crossrender.comparisons.harness import DEFAULT_REFERENCES
    from crossrender.references import embree
    from crossrender.references import mitsuba as mitsuba_reference

    from crossrender import renderer

    loaded = _load(scene)
    try:
        x, y = (int(v) for v in pixel.split(","))
    except ValueError:
        _bad_input(f"--pixel: expected X,Y as two integers, got {pixel!r}")
    if not (0 <= x < loaded.camera.width and 0 <= y < loaded.camera.height):
        _bad_input(f"--pixel: {x},{y} is outside the {loaded.camera.width} x {loaded.camera.height} image")
    rows = []
    for method in _csv(methods, renderer.METHODS, "--methods"):
        frame = renderer.render(loaded, method, terms=True)
        rows.append((method, frame))
    for reference in _csv(against, DEFAULT_REFERENCES, "--against"):
        if reference == "embree":
            rows.append(("embree", embree.render(loaded)))
        else:
            effects = set(rows[0][1].effects["simulated"]) if rows else None
            rows.append(("mitsuba center", mitsuba_reference.render(loaded, effects=effects, terms=True)))
    say = lambda text: console.print(text, soft_wrap=True, markup=False)  # noqa: E731
    say(f"{loaded.name}: pixel ({x}, {y}), centre at ({x + 0.5}, {y + 0.5})")
    for name, frame in rows:
        surface = int(frame.ids[y, x])
        where = "background" if surface < 0 else f"mesh {surface >> 32} ({loaded.meshes[surface >> 32].name}) triangle {surface & 0xFFFFFFFF}"
        line = f"{name:>16}: id {surface} = {where}; depth {frame.depth[y, x]:.9g}"
        if frame.normal is not None:
            line += f"; normal ({', '.join(f'{v:.6f}' for v in frame.normal[y, x])})"
        if frame.radiance is not None:
            line += f"; radiance ({', '.join(f'{v:.7g}' for v in frame.radiance[y, x])})"
        say(line)
    with_terms = [(name, frame) for name, frame in rows if frame.terms]
    if not with_terms:
        return
    table = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    table.add_column("term")
    for name, _ in with_terms:
        table.add_column(name)
    names = list(dict.fromkeys(term for _, frame in with_terms for term in frame.terms))
    for term in names:
        cells = []
        for _, frame in with_terms:
            image = frame.terms.get(term)
            cells.append("-" if image is None else "(" + ", ".join(f"{v:.7g}" for v in np.asarray(image[y, x])) + ")")
        if any(cell not in ("-", "(0, 0, 0)") for cell in cells):
            table.add_row(term, *cells)
    console.print(table)
    say("terms that are zero for every renderer at this pixel are left out")


@app.command()
def suite(
    source: Optional[str] = typer.Argument(
        None, help="A folder of scene files, a suite file (.toml), or nothing for the bundled library."),
    out: Path = typer.Option(Path("out/suite"), "--out", "-o", help="Output folder."),
    junit: Optional[Path] = typer.Option(None, "--junit", help="Also write JUnit XML here (default OUT/junit.xml)."),
    jobs: int = typer.Option(1, "--jobs", "-j", help="Scenes compared at once, each in its own process."),
    resume: bool = typer.Option(False, "--resume", help="Skip scenes whose stored result is still valid."),
    baseline: Optional[Path] = typer.Option(None, "--baseline", help="An earlier suite.json: fail where accuracy got worse."),
    margin: float = typer.Option(0.10, "--baseline-margin", help="Relative worsening a baseline comparison allows."),
    timeout: Optional[float] = typer.Option(None, "--timeout", help="Seconds per scene (default 900, or the suite file's)."),
    methods: Optional[str] = typer.Option(None, "--methods", help="Comma-separated methods (default: the suite's)."),
    against: Optional[str] = typer.Option(None, "--against", help="Comma-separated references (default: the suite's)."),
    flip: Optional[str] = typer.Option(None, "--flip", help="auto | primary | all | off (default: the suite's, else primary)."),
    exposure: float = typer.Option(0.0, "--exposure", help="Exposure (stops) of the HTML report's images."),
    cache: Optional[Path] = typer.Option(None, "--cache", help="A folder caching reference renders by content."),
    dask: Optional[str] = typer.Option(None, "--dask", help="A Dask scheduler address, or 'local' for a LocalCluster."),
) -> None:
    """Compare every scene of a suite, each in its own process; write JSON, Markdown, JUnit and HTML reports."""
    import signal

    from crossrender.comparisons.baseline import compare_to_baseline
    from crossrender.reports.write import write_reports
    from crossrender.runs.suite import (
        OutputUnwritable,
        SuiteError,
        SuiteInterrupted,
        read_suite,
        run_suite,
        spec_from,
        write_or_stop,
    )

    if jobs < 1:
        _bad_input(f"--jobs: must be at least 1, got {jobs}")
    if margin < 0:
        _bad_input(f"--baseline-margin: must be at least 0, got {margin}")
    try:
        spec = spec_from(source, timeout=timeout, flip=flip,
                         methods=None if methods is None else [m.strip() for m in methods.split(",") if m.strip()],
                         references=None if against is None else [r.strip() for r in against.split(",") if r.strip()])
    except SuiteError as err:
        _bad_input(str(err))
    old = None
    if baseline is not None:
        try:
            old = read_suite(baseline)
        except (OSError, ValueError, KeyError, TypeError) as err:
            _bad_input(f"{baseline}: cannot read as a suite result: {err}")
    say = lambda text: console.print(text, soft_wrap=True, markup=False)  # noqa: E731
    say(f"suite {spec.name}: {len(spec.scene_paths)} scenes, {jobs} at a time, into {out}")
    marks = {"pass": "pass", "fail": "FAIL", "error": "ERROR", "resumed": "resumed (stored result still valid)"}

    def progress(scene, status):
        if status != "running":
            error_console.print(f"  {scene}: {marks.get(status, status)}", soft_wrap=True, markup=False)

    spec.cache = None if cache is None else str(cache.resolve())
    if cache is not None:
        from crossrender.runs.cache import CacheError, ReferenceCache

        try:
            ReferenceCache(cache).open_for_use()
        except CacheError as err:
            _bad_input(f"--cache: {err}")
    if dask is not None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            _bad_input("--dask: Dask is not installed: pip install 'crossrender[dask]'")
    try:
        result = run_suite(spec, out, jobs=jobs, resume=resume, progress=progress, dask=dask)
    except SuiteError as err:
        _bad_input(str(err))
    except OutputUnwritable as err:
        error_console.print(str(err), markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_CRASH)
    except (SuiteInterrupted, KeyboardInterrupt) as stop:
        signum = stop.signum if isinstance(stop, SuiteInterrupted) else signal.SIGINT
        error_console.print(f"suite stopped by {signal.Signals(signum).name}: its workers are stopped; the scenes "
                            "that finished are kept, and --resume runs the rest", markup=False, soft_wrap=True)
        raise typer.Exit(128 + int(signum))
    if old is not None:
        result.regressions, deltas, result.slowdowns = compare_to_baseline(result, old, margin=margin)
        result.improvements = [d for d in deltas if d["better"]]
        result.baseline = str(baseline)
    try:
        written = write_or_stop(lambda: write_reports(result, out, junit=junit, exposure=exposure), out)
    except OutputUnwritable as err:
        error_console.print(str(err), markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_CRASH)
    console.print(written["markdown"].read_text(encoding="utf-8"), markup=False, soft_wrap=True)
    say("wrote " + ", ".join(str(p) for p in written.values()))
    raise typer.Exit(result.exit_code())


@app.command()
def report(
    result_file: Path = typer.Argument(..., help="A suite.json, or the result.json of one comparison."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder for the reports."),
    junit: Optional[Path] = typer.Option(None, "--junit", help="Where to write JUnit XML (default OUT/junit.xml)."),
    exposure: float = typer.Option(0.0, "--exposure", help="Exposure (stops) of the HTML report's images."),
) -> None:
    """Write the reports again from stored results, without rendering anything."""
    import json

    from crossrender.comparisons.result import Result
    from crossrender.reports.write import ReportPathError, write_reports
    from crossrender.runs.suite import SuiteResult, count_results

    try:
        data = json.loads(result_file.read_text(encoding="utf-8"))
        if data.get("kind") == "crossrender-suite":
            stored = SuiteResult.from_json(json.dumps(data))
        else:
            single = Result.from_json(json.dumps(data))
            stored = SuiteResult(name=single.scene["name"], results=[single], settings=single.settings,
                                 provenance=single.provenance, wall_seconds=single.wall_seconds,
                                 counts=count_results([single]), scene_dirs=["."])
    except (OSError, ValueError, KeyError, TypeError) as err:
        _bad_input(f"{result_file}: cannot read as a crossrender result: {err}")
    try:
        written = write_reports(stored, out, scene_root=result_file.parent, junit=junit, exposure=exposure,
                                write_json=Path(out).resolve() != result_file.parent.resolve())
    except ReportPathError as err:
        _bad_input(f"{result_file}: {err}")
    console.print("wrote " + ", ".join(str(p) for p in written.values()), markup=False, soft_wrap=True)
    raise typer.Exit(stored.exit_code())


@app.command()
def sweep(
    scene: Optional[str] = typer.Argument(None, help="A scene file or bundled scene name (not with --study)."),
    vary: list[str] = typer.Option([], "--vary", help="KEY=V1,V2,...: a dotted scene setting, or mitsuba.spp."),
    fixed: list[str] = typer.Option([], "--set", help="KEY=VALUE held fixed for every point (scene or reference)."),
    against: str = typer.Option("mitsuba", "--against", help="embree | mitsuba."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder (default out/<scene>/sweep)."),
    repeats: int = typer.Option(3, "--repeats", help="Timed renders per point, after one warm-up."),
    jobs: int = typer.Option(1, "--jobs", "-j", help="Points rendered at once in worker processes."),
    metric: Optional[str] = typer.Option(None, "--metric", help="The error metric of the Pareto plot."),
    reference_spp: Optional[int] = typer.Option(None, "--reference-spp", help="Mitsuba area spp of the reference."),
    study: Optional[str] = typer.Option(None, "--study", help="Run a bundled study instead: accuracy-cost."),
    dask: Optional[str] = typer.Option(None, "--dask", help="A Dask scheduler address, or 'local', for the points."),
) -> None:
    """Time the renderer over a grid of settings against one reference; write the table, Pareto plot and report."""
    from crossrender.comparisons.sweep import SweepError, parse_vary
    from crossrender.comparisons.sweep import sweep as run_sweep
    from crossrender.reports.sweep_report import sweep_markdown, write_sweep

    say = lambda text: console.print(text, soft_wrap=True, markup=False)  # noqa: E731
    progress = lambda text: error_console.print(f"  {text}", soft_wrap=True, markup=False)  # noqa: E731
    if repeats < 1 or jobs < 1:
        _bad_input("--repeats and --jobs: must be at least 1")
    if study is not None:
        from crossrender.runs.study import STUDIES, run_study

        if study not in STUDIES:
            _bad_input(f"--study: unknown {study!r} (known: {', '.join(STUDIES)})")
        if scene is not None or vary:
            _bad_input("--study: runs its own scenes and settings; give no SCENE or --vary")
        target = out or Path("out") / "study" / study
        run_study(study, target, repeats=repeats, jobs=jobs, progress=progress)
        say((target / "study.md").read_text(encoding="utf-8"))
        say(f"wrote {target / 'study.md'}, {target / 'study.html'} and a folder per knob")
        return
    if scene is None:
        _bad_input("SCENE: give a scene (or --study NAME)")
    loaded = _load(scene)
    try:
        values = parse_vary(vary)
        held = {k: v[0] for k, v in parse_vary(fixed).items()}
        if dask is not None:
            try:
                import distributed  # noqa: F401
            except ImportError:
                _bad_input("--dask: Dask is not installed: pip install 'crossrender[dask]'")
        result = run_sweep(loaded.path, values, against, fixed=held, repeats=repeats, jobs=jobs, metric=metric,
                           reference_spp=reference_spp, progress=progress, dask=dask)
    except SweepError as err:
        _bad_input(f"{loaded.path}: {err}")
    from crossrender.reports.images import slug

    target = out or Path("out") / slug(loaded.name) / "sweep"
    written = write_sweep(result, target)
    say(sweep_markdown(result))
    say("wrote " + ", ".join(str(p) for p in written.values()))


@app.command()
def bench(
    quick: bool = typer.Option(False, "--quick", help="Small workloads (under two minutes); for CI and a first look."),
    out: Path = typer.Option(Path("out/bench"), "--out", "-o", help="Output folder."),
    section: list[str] = typer.Option(
        None, "--section", "-s",
        help="Run only this section (repeatable): first-call, visibility, illumination, shadows, antialiasing, "
             "scaling. Default: all."),
    repeats: int = typer.Option(None, "--repeats", "-n", help="Timed runs of each side (default 9; 3 with --quick)."),
) -> None:
    """Time every method beside both references on fixed workloads, verified first; write JSON, Markdown, plots."""
    from crossrender.benchmarks import suite as bench_suite

    unknown = sorted(set(section or ()) - set(bench_suite.SECTIONS))
    if unknown:
        _bad_input(f"bench: --section {unknown[0]!r} is not a section: choose from {', '.join(bench_suite.SECTIONS)}")
    if repeats is not None and repeats < 1:
        _bad_input(f"bench: --repeats must be at least 1, got {repeats}")
    progress = lambda text: error_console.print(f"  {text}", soft_wrap=True, markup=False)  # noqa: E731
    report = bench_suite.run(quick, out, progress=progress, sections=section or None, repeats=repeats)
    console.print((out / "bench.md").read_text(encoding="utf-8"), markup=False, soft_wrap=True)
    console.print(f"wrote {out / 'bench.json'}, {out / 'bench.md'}"
                  + (" and the scaling plots" if "scaling" in report else ""), markup=False)
    if report["unverified"]:
        raise typer.Exit(EXIT_ACCURACY)


cache_app = typer.Typer(no_args_is_help=True, help="The cache of reference renders (--cache DIR).")
app.add_typer(cache_app, name="cache")


@cache_app.command("info")
def cache_info(folder: Path = typer.Argument(..., help="The cache folder.")) -> None:
    """How many reference renders the cache holds, and their size."""
    from crossrender.runs.cache import CacheError, ReferenceCache

    try:
        info = ReferenceCache(folder).info()
    except CacheError as err:
        _bad_input(str(err))
    console.print(f"{info['root']}: {info['entries']} reference renders, {info['bytes'] / 1e6:.1f} MB",
                  markup=False, soft_wrap=True)


@cache_app.command("clear")
def cache_clear(folder: Path = typer.Argument(..., help="The cache folder.")) -> None:
    """Remove every cached reference render, and the folder where nothing else is in it."""
    from crossrender.runs.cache import CacheError, ReferenceCache

    try:
        removed = ReferenceCache(folder).clear()
    except CacheError as err:
        _bad_input(str(err))
    console.print(f"{folder}: removed {removed} reference renders", markup=False, soft_wrap=True)


export_app = typer.Typer(no_args_is_help=True, help="Write a scene in another renderer's format.")
app.add_typer(export_app, name="export")


@export_app.command("mitsuba")
def export_mitsuba(
    scene: str = typer.Argument(..., help="A scene file (.toml or Mitsuba .xml), or the name of a bundled scene."),
    out: Path = typer.Option(..., "-o", "--out", help="The XML file to write; meshes go in <stem>_meshes/ beside it."),
    spp: int = typer.Option(16, "--spp", help="Samples per pixel of the file's stratified sampler."),
) -> None:
    """Write the scene as Mitsuba translates it, so the reference can be reproduced with Mitsuba alone."""
    from crossrender.references.mitsuba import MitsubaUnsupported
    from crossrender.references.mitsuba.export import export_xml

    loaded = _load(scene)
    if spp < 1:
        _bad_input(f"--spp: must be at least 1, got {spp}")
    try:
        written = export_xml(loaded, out, spp=spp)
    except MitsubaUnsupported as err:
        _bad_input(f"{loaded.path}: {err}")
    except OSError as err:
        _bad_input(f"{out}: cannot write: {err}")
    console.print(f"wrote {written}", markup=False, soft_wrap=True)
    text = written.read_text(encoding="utf-8")
    if "needs crossrender's Python plugins" in text:
        console.print("the file uses crossrender's Python plugins: register them first "
                      "(references.mitsuba.plugins.register(mi) after mi.set_variant)", markup=False, soft_wrap=True)


def _write_traceback(err: BaseException) -> Path | None:
    """The crash's traceback in a file of its own, for the bug report; None where no
    file can be written (the crash is still reported, in one line)."""
    import tempfile
    import traceback

    text = "".join(traceback.format_exception(err))
    try:
        fd, path = tempfile.mkstemp(prefix="crossrender-crash-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(text)
    except OSError:
        return None
    return Path(path)


# off a terminal (a CI log, a pipe) tables print at their full width: a figure is never cut
FULL_WIDTH = 10_000


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the process exit code. With
    CROSSRENDER_COMPILE_PROFILE set, also writes there where Numba's time went, kernel
    by kernel (benchmarks/compile_profile.py)."""
    profile_path = os.environ.get("CROSSRENDER_COMPILE_PROFILE")
    if not profile_path:
        return _main(argv)
    import time

    from crossrender.benchmarks.compile_profile import CompileProfile

    profile = CompileProfile()
    profile.install()
    start = time.perf_counter()
    code = _main(argv)
    profile.write(profile_path, list(sys.argv[1:] if argv is None else argv), time.perf_counter() - start, code)
    return code


def _main(argv: list[str] | None) -> int:
    for output in (console, error_console):
        output.width = FULL_WIDTH if not output.is_terminal else None
    try:
        app(args=argv, standalone_mode=True)  # always ends in SystemExit, usage errors with code 2
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else (0 if stop.code is None else EXIT_BAD_INPUT)
    except Exception as err:  # noqa: BLE001 - a crash has its own exit code
        written = _write_traceback(err)
        error_console.print(f"crossrender crashed: {type(err).__name__}: {err}"
                            + (f" (traceback in {written})" if written else ""), markup=False, soft_wrap=True)
        return EXIT_CRASH
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
