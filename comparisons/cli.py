"""The `crossrender` command line.

Commands: `render` (one scene through the renderer, images on disk, a one-screen
summary), `scenes` (the bundled library), `doctor` (versions and back ends) and
`export mitsuba` (the Mitsuba translation as XML). Exit codes, shared by every command
(DESIGN.md): 0 pass, 1 an accuracy check failed, 2 bad input, 3 a renderer or
reference crashed. Bad input prints exactly one line, the SceneError, and writes
nothing.
"""

from __future__ import annotations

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
    import scenes

    path = Path(scene)
    if path.exists() or path.suffix in (".toml", ".xml"):
        return path
    for bundled in scenes.bundled_scenes():
        if Path(bundled).stem == scene:
            return Path(bundled)
    return path


def _load(scene: str):
    import scenes

    try:
        return scenes.load(resolve_scene_path(scene))
    except scenes.SceneError as err:
        _bad_input(str(err))


@app.command()
def render(
    scene: str = typer.Argument(..., help="A scene file (.toml), or the name of a bundled scene."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output folder (default: out/<scene name>)."),
    method: Optional[str] = typer.Option(
        None, "--method", help="zbuffer | scanline (default: the scene's [render].method)."
    ),
    shading: Optional[str] = typer.Option(None, "--shading", help="flat | faceted | gouraud | phong."),
    specular: Optional[str] = typer.Option(None, "--specular", help="phong | blinn."),
    depth: Optional[str] = typer.Option(None, "--depth", help="float64 | float32 | fixed24 | reversed32."),
) -> None:
    """Render one scene with the from-scratch renderer and write its images."""
    import renderer
    from renderer.abuffer import FragmentMemoryError
    from reports.images import slug, write_frame_images

    loaded = _load(scene)
    overrides = {k: v for k, v in dict(shading=shading, specular=specular, depth=depth).items() if v is not None}
    try:
        frame = renderer.render(loaded, method, **overrides)
    except (ValueError, TypeError) as err:
        _bad_input(f"{loaded.path}: render: {err}")
    except NotImplementedError as err:
        _bad_input(f"{loaded.path}: render.method: {err}")
    except FragmentMemoryError as err:
        _bad_input(f"{loaded.path}: render.fragment_memory: {err}")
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
        f"shading {settings['shading']}, specular {settings['specular']}, depth {settings['depth']}"
    )
    say(
        f"triangles: {c['triangles']:,} in, {c['culled']:,} culled (back faces), {c['clipped']:,} clipped, "
        f"{c['clipped_away']:,} clipped away, {c['degenerate']:,} degenerate, {c['raster_triangles']:,} rasterised"
    )
    covered = f"{c['pixels_covered']:,} pixels covered of {cam.width * cam.height:,}"
    if "fragments" in c:
        say(f"depth buffer: {c['fragments']:,} fragments, {c['depth_writes']:,} depth writes, {covered}")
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
    say("time: " + ", ".join(f"{name} {t[name] * 1e3:.2f} ms" for name in stages) + f"; total {t['total'] * 1e3:.2f} ms")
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
    import scenes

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
    """Report library versions and the render back ends this machine can use."""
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
    from references.mitsuba.variant import select_variant

    choice = select_variant()
    say(f"mitsuba variant: {choice.variant} (libLLVM: {choice.library or 'none'}; {choice.reason})")
    for probe in choice.probes:
        say(f"  probe {probe.library}: {'passed' if probe.passed else 'failed'}: {probe.detail}")


export_app = typer.Typer(no_args_is_help=True, help="Write a scene in another renderer's format.")
app.add_typer(export_app, name="export")


@export_app.command("mitsuba")
def export_mitsuba(
    scene: str = typer.Argument(..., help="A scene file (.toml or Mitsuba .xml), or the name of a bundled scene."),
    out: Path = typer.Option(..., "-o", "--out", help="The XML file to write; meshes go in <stem>_meshes/ beside it."),
    spp: int = typer.Option(16, "--spp", help="Samples per pixel of the file's stratified sampler."),
) -> None:
    """Write the scene as Mitsuba translates it, so the reference can be reproduced with Mitsuba alone."""
    from references.mitsuba import MitsubaUnsupported
    from references.mitsuba.export import export_xml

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


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the process exit code."""
    try:
        app(args=argv, standalone_mode=True)  # always ends in SystemExit, usage errors with code 2
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else (0 if stop.code is None else EXIT_BAD_INPUT)
    except Exception as err:  # noqa: BLE001 - a crash has its own exit code
        error_console.print(f"crossrender crashed: {type(err).__name__}: {err}", markup=False, soft_wrap=True)
        return EXIT_CRASH
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
