"""The bundled accuracy-cost study: a fixed set of sweeps on bundled scenes, one per knob,
written as one report with each knob's curve and a sentence generated from its numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

STUDIES = {
    "accuracy-cost": [
        {"knob": "A-buffer mask size", "scene": "abuffer-slivers", "vary": {"render.samples": [1, 4, 16, 64]},
         "fixed": {"render.method": "abuffer"}, "against": "mitsuba", "reference_spp": 4096},
        {"knob": "shadow-map resolution", "scene": "shadows-sphere-directional",
         "vary": {"lights.0.shadow.resolution": [64, 256, 1024, 4096]}, "fixed": {"render.method": "zbuffer"},
         "against": "embree"},
        {"knob": "shadow-map filter kernel", "scene": "shadows-sphere-directional",
         "vary": {"lights.0.shadow.filter": [1, 3, 5]},
         "fixed": {"render.method": "zbuffer", "lights.0.shadow.resolution": 512},
         "against": "embree", "metric": "shadow_abs_error"},
        {"knob": "shading mode", "scene": "spheres-kd",
         "vary": {"render.shading": ["flat", "gouraud", "faceted", "phong"]}, "fixed": {"render.method": "zbuffer"},
         "against": "mitsuba"},
        {"knob": "sphere tessellation", "scene": "spheres-kd",
         "vary": {"meshes.sphere-kd-0.50.sphere.subdivisions": [1, 2, 3, 4, 5]},
         "fixed": {"render.method": "zbuffer"}, "against": "mitsuba"},
        {"knob": "depth-buffer precision", "scene": "scanline-interpenetrating",
         "vary": {"render.depth": ["fixed24", "float32", "reversed32", "float64"]},
         "fixed": {"render.method": "zbuffer", "camera.near": 1e-4, "camera.far": 1e6}, "against": "embree"},
        {"knob": "visible-surface method", "scene": "cornell-box",
         "vary": {"render.method": ["zbuffer", "scanline", "abuffer"]}, "fixed": {"render.samples": 1},
         "against": "embree"},
        {"knob": "Mitsuba's own spp", "scene": "abuffer-slivers", "vary": {"mitsuba.spp": [4, 16, 64, 256]},
         "fixed": {}, "against": "mitsuba", "reference_spp": 4096},
    ],
}


def run_study(name: str, out, repeats: int = 3, jobs: int = 1, progress: Callable[[str], None] | None = None):
    from crossrender.comparisons.sweep import sweep
    from crossrender.reports.json_result import write_text_atomic
    from crossrender.reports.sweep_report import sweep_html, sweep_markdown, write_sweep

    from crossrender import scenes

    if name not in STUDIES:
        raise ValueError(f"--study: unknown {name!r} (known: {', '.join(STUDIES)})")
    out = Path(out)
    results, headings = [], []
    for k, entry in enumerate(STUDIES[name]):
        say = progress or (lambda text: None)
        say(f"{entry['knob']} ({k + 1}/{len(STUDIES[name])})")
        result = sweep(scenes.library_dir() / f"{entry['scene']}.toml", entry["vary"], entry["against"],
                       fixed=entry["fixed"], repeats=repeats, jobs=jobs, reference_spp=entry.get("reference_spp"),
                       metric=entry.get("metric"),
                       progress=progress)
        heading = f"{entry['knob']} ({entry['scene']})"
        write_sweep(result, out / f"{k:02d}-{'-'.join(entry['knob'].lower().replace(chr(39), '').split())}", heading)
        results.append(result)
        headings.append(heading)
    markdown = f"# crossrender study: {name}\n\n" + "\n".join(
        sweep_markdown(r, h) for r, h in zip(results, headings))
    write_text_atomic(out / "study.md", markdown)
    write_text_atomic(out / "study.html", sweep_html(results, headings, title=f"crossrender study: {name}"))
    return results
