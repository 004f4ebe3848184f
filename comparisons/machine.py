"""What a result depends on besides its inputs: library versions, the CPU, and a
JSON-able copy of a Frame's metadata. One place for the harness's provenance, the
suite's resume key, the reference cache's key and the sweep's machine record."""

from __future__ import annotations

import importlib.metadata as metadata
import platform
from pathlib import Path

import numpy as np

PACKAGES = ("crossrender", "numpy", "numba", "mitsuba", "drjit", "embreex", "colour-science", "flip-evaluator")


def library_versions(packages=PACKAGES) -> dict[str, str | None]:
    versions = {}
    for package in packages:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return versions


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def plain(value):
    """JSON-able copy of a Frame's source or counters (no arrays: Embree's subsample ids live there)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items() if not isinstance(v, np.ndarray)}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value
