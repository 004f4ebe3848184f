"""crossrender scenes: the scene model, loading and validation, effect analysis, the library.

`load(path)` / `loads(text, base_dir=...)` read the TOML format of SCENE_FORMAT.md
(version 1) into a validated `Scene`; bad input raises `SceneError`
("file: field.path: problem"). `bundled_scenes()` lists the library's scenes outside
`hard/` (DESIGN.md: "Bundled scenes").
"""

from __future__ import annotations

from pathlib import Path

from .effects import EffectSet
from .errors import BadInput, SceneError
from .frame import Frame, FrameError
from .loader import load, loads
from .model import (
    Camera,
    EffectSwitches,
    Flaps,
    Light,
    Material,
    Mesh,
    RenderSettings,
    Scene,
    ShadowSettings,
)

__all__ = [
    "Camera",
    "EffectSet",
    "EffectSwitches",
    "Flaps",
    "Frame",
    "FrameError",
    "Light",
    "Material",
    "Mesh",
    "RenderSettings",
    "Scene",
    "BadInput",
    "SceneError",
    "ShadowSettings",
    "bundled_scenes",
    "library_dir",
    "load",
    "loads",
]


def library_dir() -> Path:
    """The folder of the bundled scene library (scenes/library)."""
    return Path(__file__).resolve().parent / "library"


def bundled_scenes() -> list[Path]:
    """The bundled scenes: scenes/library/*.toml, sorted; subfolders such as hard/ are not included."""
    return sorted(library_dir().glob("*.toml"))
