"""The digest matrix: a SHA-256 of every image the renderer makes for every bundled and
hard scene under its own settings and every method, and for a matrix of settings on
four scenes. The stored digests (tests/data/image_digests.json) were taken before the
redesign of issue 43, so a refactor that changes one bit of one image fails
tests/renderer/test_image_digests.py.

`python -m tests.image_digests write` stores the digests of the current code;
`python -m tests.image_digests print` prints them (JSON), for comparing two commits.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np

STORE = Path(__file__).parent / "data" / "image_digests.json"
LIBRARY = Path(__file__).resolve().parents[1] / "scenes" / "library"
METHODS = ("zbuffer", "scanline", "abuffer")
MATRIX_SCENES = ("cornell-box", "abuffer-layers", "shadows-several-lights", "spheres-kd")


def scene_paths() -> list[Path]:
    return sorted(LIBRARY.glob("*.toml")) + sorted((LIBRARY / "hard").glob("*.toml"))


def frame_digest(frame) -> str:
    digest = hashlib.sha256()
    parts = [("ids", frame.ids), ("depth", frame.depth), ("radiance", frame.radiance), ("alpha", frame.alpha),
             ("normal", frame.normal)]
    parts += sorted((frame.terms or {}).items())
    if "subsample_ids" in frame.source:
        parts.append(("subsample_ids", frame.source["subsample_ids"]))
    for name, array in parts:
        if array is None:
            continue
        array = np.ascontiguousarray(array)
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def cases() -> list[tuple[str, Path, dict]]:
    """(case name, scene file, render keyword arguments)."""
    out = []
    for path in scene_paths():
        name = path.relative_to(LIBRARY).with_suffix("").as_posix()
        out.append((f"{name}", path, {}))
        for method in METHODS:
            out.append((f"{name} method={method} terms", path, {"method": method, "terms": True}))
    for path in (LIBRARY / f"{n}.toml" for n in MATRIX_SCENES):
        name = path.stem
        for method in METHODS:
            for shading in ("flat", "faceted", "gouraud", "phong"):
                for specular in ("phong", "blinn"):
                    out.append((f"{name} method={method} shading={shading} specular={specular}", path,
                                {"method": method, "shading": shading, "specular": specular}))
            for depth in ("float32", "fixed24", "reversed32"):
                out.append((f"{name} method={method} depth={depth}", path, {"method": method, "depth": depth}))
            if method != "abuffer":
                out.append((f"{name} method={method} threads=2", path, {"method": method, "threads": 2}))
                out.append((f"{name} method={method} threads=2 terms", path,
                            {"method": method, "threads": 2, "terms": True}))
        for samples in (1, 4, 16, 32, 64):
            for rate in ("fragment", "sample"):
                out.append((f"{name} method=abuffer samples={samples} shading_rate={rate}", path,
                            {"method": "abuffer", "samples": samples, "shading_rate": rate}))
        out.append((f"{name} method=abuffer subsample_ids", path, {"method": "abuffer", "subsample_ids": True}))
        out.append((f"{name} effects off", path, {"effects_off": True}))
    return out


def render_case(path: Path, kwargs: dict):
    from crossrender import renderer, scenes

    kwargs = dict(kwargs)
    scene = scenes.load(path)
    if kwargs.pop("effects_off", False):
        import dataclasses

        scene = dataclasses.replace(scene, effect_switches=scenes.EffectSwitches(False, False, False, False, False))
    return renderer.render(scene, **kwargs)


def machine() -> str:
    """What the digests may depend on: the CPU's vector width (Numba compiles for the host)."""
    try:
        flags = next(line for line in open("/proc/cpuinfo") if line.startswith("flags")).split()
    except (OSError, StopIteration):
        flags = []
    width = "avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else "sse"
    return f"{platform.machine()} {width}"


def compute(selected=None) -> dict[str, str]:
    return {name: frame_digest(render_case(path, kwargs)) for name, path, kwargs in cases()
            if selected is None or name in selected}


if __name__ == "__main__":
    command = sys.argv[1] if len(sys.argv) > 1 else "print"
    digests = compute()
    if command == "write":
        STORE.write_text(json.dumps({"machine": machine(), "digests": digests}, indent=1, sort_keys=True) + "\n")
        print(f"{len(digests)} digests written to {STORE}")
    else:
        print(json.dumps(digests, indent=1, sort_keys=True))
