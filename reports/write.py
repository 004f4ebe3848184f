"""Write every report of a suite into a folder: suite.json, summary.md, report.html, junit.xml."""

from __future__ import annotations

from pathlib import Path

from crossrender.scenes.errors import BadInput

from .html import suite_html
from .json_result import write_text_atomic
from .junit import suite_junit
from .markdown import suite_markdown


class ReportPathError(BadInput):
    """A stored result names a file outside its results folder: refused (bad input)."""


def _inside(root: Path, path: Path, field: str) -> Path:
    """`path`, once it resolves (links followed) inside `root`; ReportPathError naming `field` if not."""
    resolved = path.resolve()
    if not resolved.is_relative_to(root):
        raise ReportPathError(f"{field}: {path} is outside the results folder {root}")
    return resolved


def check_paths(suite, root: Path) -> list[Path]:
    """Every folder and image a suite's reports would read, each inside `root`; the
    scene folders. A result.json is somebody's file: its paths are never trusted."""
    root = Path(root).resolve()
    names = suite.scene_dirs if suite.scene_dirs else ["."] * len(suite.results)
    dirs = []
    for i, name in enumerate(names):
        if not isinstance(name, str):
            raise ReportPathError(f"scene_dirs[{i}]: not a path")
        dirs.append(_inside(root, root / name, f"scene_dirs[{i}]"))
    for i, (result, base) in enumerate(zip(suite.results, dirs)):
        for j, pairing in enumerate(result.pairings):
            for name, image in pairing.images.items():
                if not isinstance(image, str):
                    raise ReportPathError(f"results[{i}].pairings[{j}].images[{name!r}]: not a path")
                _inside(root, base / image, f"results[{i}].pairings[{j}].images[{name!r}]")
    return dirs


def write_reports(suite, out, scene_root=None, junit=None, exposure: float = 0.0, write_json: bool = True) -> dict:
    """Reports of `suite` in `out`; images are read from `scene_root / suite.scene_dirs[i]`
    (default: `out`), every path checked to lie inside it before anything is written
    (ReportPathError). Returns the paths written."""
    out = Path(out)
    root = Path(scene_root) if scene_root is not None else out
    dirs = check_paths(suite, root)
    written = {}
    if write_json:
        written["json"] = write_text_atomic(out / "suite.json", suite.to_json())
    written["markdown"] = write_text_atomic(out / "summary.md", suite_markdown(suite))
    written["html"] = write_text_atomic(out / "report.html", suite_html(suite, dirs, exposure=exposure))
    written["junit"] = write_text_atomic(Path(junit) if junit else out / "junit.xml", suite_junit(suite))
    return written
