"""Write every report of a suite into a folder: suite.json, summary.md, report.html, junit.xml."""

from __future__ import annotations

from pathlib import Path

from .html import suite_html
from .json_result import write_text_atomic
from .junit import suite_junit
from .markdown import suite_markdown


def write_reports(suite, out, scene_root=None, junit=None, exposure: float = 0.0, write_json: bool = True) -> dict:
    """Reports of `suite` in `out`; images are read from `scene_root / suite.scene_dirs[i]`
    (default: `out`). Returns the paths written."""
    out = Path(out)
    root = Path(scene_root) if scene_root is not None else out
    written = {}
    if write_json:
        written["json"] = write_text_atomic(out / "suite.json", suite.to_json())
    written["markdown"] = write_text_atomic(out / "summary.md", suite_markdown(suite))
    dirs = [root / d for d in suite.scene_dirs] if suite.scene_dirs else [root] * len(suite.results)
    written["html"] = write_text_atomic(out / "report.html", suite_html(suite, dirs, exposure=exposure))
    written["junit"] = write_text_atomic(Path(junit) if junit else out / "junit.xml", suite_junit(suite))
    return written
