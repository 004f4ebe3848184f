"""crossrender: a classic renderer cross-validated against Embree and Mitsuba 3.

The public face of the one installed package:

    import crossrender
    scene = crossrender.load("scene.toml")          # or crossrender.loads(text)
    frame = crossrender.render(scene, "zbuffer")     # a Frame
    result = crossrender.compare(scene)              # a Result with its verdict
    crossrender.references.embree.render(scene)      # a reference's Frame

Its parts are sub-packages: `crossrender.scenes`, `crossrender.renderer`,
`crossrender.references`, `crossrender.comparisons`, `crossrender.runs`,
`crossrender.reports`, `crossrender.cli` and `crossrender.benchmarks`
(docs/architecture.md). The names below load their part on first use, so that
`import crossrender` stays cheap.
"""

from __future__ import annotations

import importlib
from pathlib import Path

# In a source tree the parts are this folder's siblings (scenes/, renderer/, ...), and an
# installed wheel holds them inside it; either way `crossrender.<part>` is found here.
_SOURCE_TREE = Path(__file__).resolve().parent.parent
if not (Path(__file__).parent / "scenes").is_dir() and (_SOURCE_TREE / "scenes" / "__init__.py").is_file():
    __path__.append(str(_SOURCE_TREE))

__version__ = "0.1.0"

PARTS = ("files", "scenes", "renderer", "references", "comparisons", "reports", "runs", "cli", "benchmarks")
_API = {
    "load": ("scenes", "load"),
    "loads": ("scenes", "loads"),
    "Scene": ("scenes", "Scene"),
    "Frame": ("scenes", "Frame"),
    "BadInput": ("scenes", "BadInput"),
    "render": ("renderer", "render"),
    "METHODS": ("renderer", "METHODS"),
    "compare": ("comparisons", "compare"),
    "Result": ("comparisons", "Result"),
}

__all__ = sorted(_API) + list(PARTS)


def __getattr__(name: str):
    if name in PARTS:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _API:
        part, attribute = _API[name]
        return getattr(importlib.import_module(f"{__name__}.{part}"), attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return __all__
