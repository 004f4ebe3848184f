"""The benchmark report: bench.json, bench.md and the scaling plots (PNG)."""

from __future__ import annotations

import json
from pathlib import Path

from .first_call import table_markdown

REFERENCE_SIDES = ("embree", "mitsuba", "llvmpipe")


def _ms(stats) -> str:
    return f"{stats['median'] * 1e3:.2f} ({stats['min'] * 1e3:.2f}-{stats['max'] * 1e3:.2f})"


def _llvmpipe_lines(entry: dict, key: str, what: str) -> list[str]:
    peers = entry.get(key)
    if not peers:
        return []
    if "skipped" in peers:
        return [f"\nllvmpipe {what}: skipped ({peers['skipped']})"]
    lines = []
    for label, stats in peers.items():
        check = (f"ids agree up to ties on {stats['agreement_up_to_ties']:.4%}" if "agreement_up_to_ties" in stats
                 else f"{stats['ms_per_megapixel']:.4g} ms per megapixel, radiance relative error p99.9 "
                      f"{stats['radiance_rel_p999']:.2e}")
        lines.append(f"\nllvmpipe {what}, {label} ({stats['renderer']}), the side `{stats['side']}` above: {check}"
                     + ("" if stats["verified"] else " (UNVERIFIED: not a result)"))
    return lines


def _scalar_lines(entry: dict) -> list[str]:
    """The Mitsuba scalar_rgb variant's pixel-centre estimator beside the llvm one's side."""
    scalar = entry.get("mitsuba_scalar")
    if not scalar:
        return []
    if "skipped" in scalar:
        return [f"\nMitsuba scalar_rgb: not measured ({scalar['skipped']})"]
    line = (f"\nMitsuba scalar_rgb pixel-centre estimator at {scalar['size']}: {scalar['seconds'] * 1e3:.0f} ms, "
            f"{scalar['ms_per_megapixel']:.4g} ms per megapixel (no target: the fast variant is the remedy)")
    llvm = next((stats for side, stats in entry["times"].items()
                 if side.startswith("mitsuba pixel-centre estimator, default threads")), None)
    pixels = entry.get("pixels")
    if llvm and pixels:
        llvm_per_megapixel = llvm["median"] * 1e3 / (pixels / 1e6)
        line += f"; {scalar['ms_per_megapixel'] / llvm_per_megapixel:.0f}x llvm_ad_rgb's with its default threads"
    return [line]


def _first_call_value(label: str, value) -> str:
    if value is None:
        return "-"
    return str(int(value)) if label.endswith("(count)") else f"{value:.2f} s"


def markdown(report: dict) -> str:
    m = report["machine"]
    lines = ["# crossrender benchmarks" + (" (quick)" if report["quick"] else ""), "",
             f"{m['cpu']}, {m['cpus']} CPUs, {m['platform']}; Mitsuba {m['mitsuba_variant']}. Medians (min-max) in "
             f"ms of {report['repeats']} interleaved runs after one warm-up each. The renderer's kernels run on one "
             "core; each reference's thread count is in its name.", ""]
    if report.get("unverified"):
        lines += ["**Unverified (the two sides disagreed; their times are not results):** "
                  + "; ".join(report["unverified"]), ""]
    if report.get("first_call"):
        lines += ["## First-call costs", ""] + [f"- {k}: {_first_call_value(k, v)}"
                                               for k, v in report["first_call"].items()]
        lines += table_markdown(report.get("compile_table") or [])
    for section, entries in report["sections"].items():
        lines += ["", f"## {section}", ""]
        for entry in entries:
            verified = entry.get("verified", {})
            lines.append(f"### {entry['workload']}" + (f" ({entry.get('triangles'):,} triangles, {entry['size']})"
                                                       if "triangles" in entry else ""))
            lines.append("")
            lines.append("verified before timing: " + ", ".join(f"{k} {'yes' if v else 'NO'}"
                                                                  for k, v in verified.items()))
            lines += ["", "| side | ms |", "|---|---|"]
            for side, stats in entry["times"].items():
                lines.append(f"| {side} | {_ms(stats)} |")
            for key in ("embree_bvh_build", "radiance_rel_p999", "shadow_misclassified", "shadow_abs_error",
                        "matched_spp", "abuffer_rmse", "shading_ms_per_megapixel"):
                if entry.get(key) is not None:
                    value = entry[key]
                    lines.append(f"\n{key}: {value * 1e3:.2f} ms" if key == "embree_bvh_build" else f"\n{key}: {value:.4g}")
            for key, what in (("llvmpipe", "visibility"), ("llvmpipe_shading", "deferred shading")):
                lines += _llvmpipe_lines(entry, key, what)
            lines += _scalar_lines(entry)
            lines.append("")
    if "scaling" in report:
        lines += _scaling_lines(report["scaling"])
    lines += ["", "## Targets (measured, not asserted)", "", "| workload | target | measured | met |", "|---|---|---|---|"]
    for row in report["targets"]:
        lines.append(f"| {row['workload']} | {row['target']} | {row['measured']:.3g} | {'yes' if row['met'] else 'no'} |")
    return "\n".join(lines) + "\n"


def _scaling_lines(scaling: dict) -> list[str]:
    failed = [f"{curve} at {point['x']:,}: {side}" for curve, points in scaling.get("verified", {}).items()
              for point in points for side, ok in point.items() if side != "x" and not ok]
    lines = ["## Scaling", "", "verified before timing: " + ("every point" if not failed else "NO: " + "; ".join(failed)),
             "", "| curve | side | growth exponent |", "|---|---|---|"]
    for curve, fits in scaling["exponents"].items():
        for side, exponent in fits.items():
            lines.append(f"| {curve} | {side} | {'-' if exponent is None else f'{exponent:.2f}'} |")
    for curve, rows in scaling["curves"].items():
        sides = [k for k in rows[0] if k != "x"]
        references = [s for s in sides if s.startswith(REFERENCE_SIDES)]
        ours = [s for s in sides if s not in references]
        reference = references[0] if references else None
        ratios = [f"{side} / {reference}" for side in ours] if reference else []
        lines += ["", f"{curve}:", "", "| x | " + " | ".join([f"{s} ms" for s in sides] + ratios) + " |",
                  "|" + "---|" * (len(sides) + len(ratios) + 1)]
        for row in rows:
            cells = [f"{row[s] * 1e3:.2f}" for s in sides]
            cells += [f"{row[s] / row[reference]:.3g}" if row[reference] else "-" for s in ours] if reference else []
            lines.append(f"| {row['x']:,} | " + " | ".join(cells) + " |")
    return lines


def plots(report: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    written = []
    for curve, rows in report.get("scaling", {}).get("curves", {}).items():
        figure, axes = plt.subplots(figsize=(5, 3.5), dpi=100)
        for side in (k for k in rows[0] if k != "x"):
            exponent = report["scaling"]["exponents"][curve][side]
            axes.loglog([r["x"] for r in rows], [r[side] * 1e3 for r in rows], "-o",
                        label=f"{side} (exponent {exponent:.2f})" if exponent is not None else side)
        axes.set_xlabel(curve.replace("_", " "))
        axes.set_ylabel("ms (median)")
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize=8)
        figure.tight_layout()
        path = out / f"scaling-{curve}.png"
        figure.savefig(path)
        plt.close(figure)
        written.append(path)
    return written


def write(report: dict, out: Path) -> dict:
    from crossrender.reports.json_result import write_text_atomic

    out.mkdir(parents=True, exist_ok=True)
    written = {"json": write_text_atomic(out / "bench.json", json.dumps(report, indent=2, default=float)),
               "markdown": write_text_atomic(out / "bench.md", markdown(report))}
    written["plots"] = plots(report, out)
    return written
