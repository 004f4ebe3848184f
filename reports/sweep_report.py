"""A sweep's outputs: the table (CSV, JSON), the Pareto plot (PNG, SVG), Markdown and a
self-contained HTML page; for a study, one page with a section per knob."""

from __future__ import annotations

import base64
import csv
import io
from pathlib import Path

from crossrender.files.atomic import write_bytes_atomically

from .json_result import write_text_atomic


def _columns(result) -> list[str]:
    names = []
    for point in result.points:
        for key in point.metrics:
            if key != "reference" and key not in names:
                names.append(key)
    return names


def sweep_csv(result) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    metrics = _columns(result)
    writer.writerow(list(result.vary) + ["seconds_median", "seconds_min", "seconds_max"] + metrics + ["reference"])
    for p in result.points:
        writer.writerow([p.settings[k] for k in result.vary] + [p.seconds, p.seconds_min, p.seconds_max]
                        + [p.metrics.get(m) for m in metrics] + [p.metrics.get("reference")])
    return buffer.getvalue()


def pareto_figure(result):
    import matplotlib

    matplotlib.use("Agg")
    from crossrender.comparisons.sweep import label, pareto_front
    from matplotlib import pyplot as plt

    metric = result.metric
    points = [p for p in result.points if p.seconds and p.metrics.get(metric) is not None]
    figure, axes = plt.subplots(figsize=(6.4, 4.2), dpi=100)
    if points:
        times = [p.seconds for p in points]
        errors = [p.metrics[metric] for p in points]
        spread = [[p.seconds - p.seconds_min for p in points], [p.seconds_max - p.seconds for p in points]]
        axes.errorbar(times, errors, xerr=spread, fmt="o", color="#888", ecolor="#bbb", label="points (time min-max)")
        front = [result.points[k] for k in pareto_front(result.points, metric)]
        axes.plot([p.seconds for p in front], [p.metrics[metric] for p in front], "-o", color="#d55e00",
                  label="Pareto front")
        for p in front:
            axes.annotate(label(p.settings), (p.seconds, p.metrics[metric]), textcoords="offset points",
                          xytext=(5, 5), fontsize=8)
        axes.set_xscale("log")
        if all(e > 0 for e in errors) and max(errors) / min(errors) > 20:
            axes.set_yscale("log")
    axes.set_xlabel(f"time per render, s (median of {result.repeats})")
    axes.set_ylabel(metric)
    axes.set_title(f"{result.scene}: {', '.join(result.vary)} against {result.against}", fontsize=10)
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    return figure


def _figure_bytes(result, fmt: str) -> bytes:
    from matplotlib import pyplot as plt

    figure = pareto_figure(result)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt)
    plt.close(figure)
    return buffer.getvalue()


def sweep_markdown(result, heading: str | None = None) -> str:
    from crossrender.comparisons.sweep import label, pareto_front, sentence

    front = set(pareto_front(result.points, result.metric))
    metrics = _columns(result)
    lines = [f"## {heading or result.scene + ': ' + ', '.join(result.vary)}", "", sentence(result), "",
             f"Against {result.against} ({'; '.join(str(r['settings']) for r in result.references)}); "
             f"{result.machine.get('cpu')}, {result.machine.get('cpus')} CPUs, Numba threads "
             f"{result.machine.get('numba_threads')}; times are medians of {result.repeats} renders after a warm-up, "
             f"with min-max.", ""]
    lines += [f"- {note}" for note in result.notes]
    lines += ["", "| " + " | ".join(["settings", "time (ms)", "min-max"] + metrics + ["Pareto"]) + " |",
              "|" + "---|" * (len(metrics) + 4)]
    for k, p in enumerate(result.points):
        cells = [label(p.settings), f"{p.seconds * 1e3:.3g}", f"{p.seconds_min * 1e3:.3g}-{p.seconds_max * 1e3:.3g}"]
        cells += ["-" if p.metrics.get(m) is None else f"{p.metrics[m]:.4g}" for m in metrics]
        cells.append("yes" if k in front else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sweep_html(results: list, headings: list[str] | None = None, title: str = "crossrender sweep") -> str:
    import jinja2
    from crossrender.comparisons.sweep import label, pareto_front, sentence

    sections = []
    for k, result in enumerate(results):
        front = set(pareto_front(result.points, result.metric))
        svg = _figure_bytes(result, "svg")
        sections.append({
            "heading": (headings or [None] * len(results))[k] or f"{result.scene}: {', '.join(result.vary)}",
            "sentence": sentence(result), "result": result, "metrics": _columns(result),
            "plot": "data:image/svg+xml;base64," + base64.b64encode(svg).decode("ascii"),
            "rows": [{"label": label(p.settings), "point": p, "front": i in front} for i, p in enumerate(result.points)],
        })
    environment = jinja2.Environment(loader=jinja2.PackageLoader("crossrender.reports", "templates"),
                                     autoescape=jinja2.select_autoescape(["html", "j2"]),
                                     undefined=jinja2.StrictUndefined)
    return environment.get_template("sweep.html.j2").render(title=title, sections=sections)


def write_sweep(result, out, heading: str | None = None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = {"json": write_text_atomic(out / "sweep.json", result.to_json()),
               "csv": write_text_atomic(out / "sweep.csv", sweep_csv(result)),
               "markdown": write_text_atomic(out / "sweep.md", sweep_markdown(result, heading)),
               "html": write_text_atomic(out / "sweep.html", sweep_html([result], [heading] if heading else None))}
    for fmt in ("png", "svg"):
        data = _figure_bytes(result, fmt)
        written[fmt] = write_bytes_atomically(out / f"pareto.{fmt}", data)
    return written
