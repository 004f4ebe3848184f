"""The suite as one self-contained HTML file: images embedded as data URIs, no server.

Per scene: the effects it calls for and which each pairing simulated; per pairing our
image and the reference's in one frame, flipped in place by hovering or by the F key;
the error heatmaps with their colour bars, the visibility class map with its legend,
the metric table with pass/fail, and the timings. The suite table at the top links the
scenes and sorts them by verdict. Every string that came from a scene file goes
through jinja2's autoescape.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import numpy as np

from .summary import (
    counts,
    format_value,
    independence_counts,
    min_agreement,
    render_seconds,
    sorted_by_verdict,
    worst_metric,
)

HEATMAPS = (("abs error", "absolute error", "linear", "abs_max"),
            ("rel error", "relative error", "log", "rel_max"),
            ("flip", "FLIP", "linear", None))


def _data_uri(path: Path) -> str | None:
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _png_uri(rgb8: np.ndarray) -> str:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb8)).save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


_COLOUR_BAR_CACHE: dict = {}


def colour_bar() -> str:
    """magma from 0 to 1, left to right, as the heatmaps use it (reports.images.heatmap)."""
    if "magma" not in _COLOUR_BAR_CACHE:
        from .images import heatmap

        ramp = np.tile(np.linspace(0.0, 1.0, 256), (12, 1))
        _COLOUR_BAR_CACHE["magma"] = _png_uri(heatmap(ramp, vmax=1.0))
    return _COLOUR_BAR_CACHE["magma"]


def _exposed(base: Path, exr_name: str | None, png_name: str | None, exposure: float) -> str | None:
    """A display image: the stored PNG, or with an exposure the EXR tone-mapped again."""
    if exposure and exr_name:
        from .images import read_exr, srgb8

        try:
            radiance = read_exr(base / exr_name)
        except Exception:  # noqa: BLE001 - a missing EXR falls back to the stored PNG
            radiance = None
        if radiance is not None:
            return _png_uri(srgb8(radiance * 2.0**exposure))
    return _data_uri(base / png_name) if png_name else None


def _pairing_view(pairing, base: Path, exposure: float) -> dict:
    images = pairing.images
    view = {"pairing": pairing, "ours": None, "reference": None, "heatmaps": [], "classes": None,
            "failures": [m.name for m in pairing.failures()], "anchor": ""}
    view["ours"] = _exposed(base, images.get("ours exr"), images.get("ours"), exposure)
    view["reference"] = _exposed(base, images.get("reference exr"), images.get("reference"), exposure)
    if view["ours"] is None and images.get("ours ids"):
        view["ours"] = _data_uri(base / images["ours ids"])
        view["reference"] = _data_uri(base / images["reference ids"]) if images.get("reference ids") else None
        view["showing"] = "surface ids"
    else:
        view["showing"] = "radiance (sRGB" + (f", exposure {exposure:+g}" if exposure else "") + ")"
    for suffix, title, scale, key in HEATMAPS:
        name = next((n for n in images if n.endswith(" " + suffix) and " vs " in n), None)
        if name is None:
            continue
        top = 1.0 if key is None else (pairing.radiance or {}).get("all", {}).get(key)
        low = 1e-6 if scale == "log" else 0.0
        view["heatmaps"].append({"title": title, "uri": _data_uri(base / images[name]), "scale": scale,
                                 "low": format_value(low, 2), "high": format_value(top, 3)})
    classes = next((n for n in images if n.endswith("visibility classes")), None)
    if classes:
        view["classes"] = _data_uri(base / images[classes])
    return view


def _scene_view(result, base: Path, index: int, exposure: float) -> dict:
    from crossrender.comparisons.visibility import LEGEND

    worst = worst_metric(result)
    return {
        "result": result, "anchor": f"scene-{index}", "pairings": [_pairing_view(p, base, exposure)
                                                                    for p in result.pairings],
        "legend": [(name.replace("_", " "), "#%02x%02x%02x" % rgb) for name, rgb in LEGEND.items()],
        "called_for": (result.effects or {}).get("enabled", []),
        "worst": None if worst is None else f"{worst[0].method} vs {worst[0].reference}: {worst[1].name} "
                                            f"{format_value(worst[1].value, 3)} {worst[1].passes_when} "
                                            f"{worst[1].tolerance:g}",
        "agreement": min_agreement(result), "render_seconds": render_seconds(result),
    }


def suite_html(suite, scene_dirs: list[Path], exposure: float = 0.0) -> str:
    """The report page; scene_dirs[i] is where results[i]'s images are."""
    import jinja2

    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("crossrender.reports", "templates"), autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    environment.filters["num"] = format_value
    order = sorted_by_verdict(suite.results)
    index_of = {id(r): k for k, r in enumerate(suite.results)}
    scenes = [_scene_view(r, Path(scene_dirs[index_of[id(r)]]), index_of[id(r)], exposure) for r in order]
    for scene in scenes:
        for k, pairing in enumerate(scene["pairings"]):
            pairing["anchor"] = f"{scene['anchor']}-pairing-{k}"
    template = environment.get_template("report.html.j2")
    return template.render(suite=suite, scenes=scenes, counts=counts(suite), independence=independence_counts(suite),
                           colour_bar=colour_bar(),
                           exit_code=suite.exit_code())
