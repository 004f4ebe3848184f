"""A comparison Result as a JSON file, written atomically (temporary file, then rename)."""

from __future__ import annotations

from pathlib import Path

from crossrender.files.atomic import write_text_atomically


def write_result(result, path) -> Path:
    return write_text_atomic(path, result.to_json())


def write_text_atomic(path, text: str) -> Path:
    """Write `text` to a temporary file beside `path`, then rename it into place."""
    return write_text_atomically(path, text)


def read_result(path):
    from crossrender.comparisons.result import Result

    return Result.from_json(Path(path).read_text(encoding="utf-8"))
