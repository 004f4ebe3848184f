"""Images of a Frame: linear OpenEXR, sRGB PNG, and id / depth visualisations.

The sRGB encoding is colour-science's (IEC 61966-2-1:1999 via `colour.cctf_encoding`),
not a hand-written gamma. Every file is written to a temporary name in the same
folder and renamed into place, so an interrupted run never leaves a half-written image.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

with warnings.catch_warnings():
    # colour warns about optional back ends it does not need for sRGB encoding
    warnings.simplefilter("ignore")
    import colour


def _atomic(path: Path, write) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_exr(path, radiance: np.ndarray) -> Path:
    """Linear RGB, float32, ZIP-compressed."""
    import OpenEXR

    pixels = np.ascontiguousarray(radiance, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"{path}: radiance must be (H, W, 3), got {pixels.shape}")
    if not np.isfinite(pixels).all():
        raise ValueError(f"{path}: radiance holds NaN or Inf; refusing to write it")

    def write(tmp):
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, {"RGB": pixels}) as exr:
            exr.write(tmp)

    return _atomic(path, write)


def read_exr(path) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, dtype=np.float32)
        return np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)


def srgb8(radiance: np.ndarray) -> np.ndarray:
    """Linear radiance to 8-bit sRGB: clipped to [0, 1], encoded, rounded."""
    encoded = colour.cctf_encoding(np.clip(radiance, 0.0, 1.0), function="sRGB")
    return np.round(np.asarray(encoded) * 255.0).astype(np.uint8)


def write_png(path, rgb8: np.ndarray) -> Path:
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(rgb8))
    return _atomic(path, lambda tmp: image.save(tmp, format="PNG"))


def id_colours(ids: np.ndarray) -> np.ndarray:
    """A stable pseudo-random colour per surface id; background black.

    The hash (splitmix64) makes neighbouring triangles contrast, so the mesh structure
    and any visibility disagreement stand out.
    """
    x = ids.astype(np.uint64)
    with np.errstate(over="ignore"):
        x = (x + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    rgb = np.stack([(x >> np.uint64(s)) & np.uint64(0xFF) for s in (0, 8, 16)], axis=-1).astype(np.uint8)
    rgb = np.maximum(rgb, 40)  # no surface may look like the background
    rgb[ids < 0] = 0
    return rgb


def depth_grey(depth: np.ndarray) -> np.ndarray:
    """Eye depth as grey, near white and far dark, scaled to the visible range; background black.

    Inverse depth spreads the grey levels the way perspective spreads detail.
    """
    finite = np.isfinite(depth)
    grey = np.zeros(depth.shape, dtype=np.uint8)
    if finite.any():
        inv = 1.0 / depth[finite]
        lo, hi = inv.min(), inv.max()
        scaled = np.ones_like(inv) if hi == lo else (inv - lo) / (hi - lo)
        grey[finite] = np.round(55.0 + 200.0 * scaled).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=-1)


def write_frame_images(frame, out_dir, stem: str) -> dict[str, Path]:
    """<stem>.exr (linear), <stem>.png (sRGB), <stem>.ids.png, <stem>.depth.png."""
    out_dir = Path(out_dir)
    written = {}
    if frame.radiance is not None:
        written["exr"] = write_exr(out_dir / f"{stem}.exr", frame.radiance)
        written["png"] = write_png(out_dir / f"{stem}.png", srgb8(frame.radiance))
    written["ids"] = write_png(out_dir / f"{stem}.ids.png", id_colours(frame.ids))
    written["depth"] = write_png(out_dir / f"{stem}.depth.png", depth_grey(frame.depth))
    return written


def slug(name: str) -> str:
    """A file-name-safe slug of a scene, material or mesh name (any characters allowed there)."""
    out = "".join(c.lower() if c.isalnum() else "-" for c in name)
    out = "-".join(part for part in out.split("-") if part)
    return out or "scene"


def heatmap(values: np.ndarray, vmax: float | None = None, log_floor: float | None = None) -> np.ndarray:
    """An (H, W) error map as 8-bit colour (matplotlib's perceptually uniform 'magma').

    Linear from 0 to `vmax` (default: the map's largest value), or, with `log_floor`,
    logarithmic from the floor to vmax, so that relative errors from 1e-6 to 1 all show.
    """
    from matplotlib import colormaps

    values = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=0.0)
    top = float(values.max()) if vmax is None else float(vmax)
    if log_floor is not None:
        top = max(top, log_floor * 10.0)
        scaled = (np.log10(np.maximum(values, log_floor)) - np.log10(log_floor)) / (np.log10(top) - np.log10(log_floor))
    else:
        scaled = values / top if top > 0 else np.zeros_like(values)
    rgba = colormaps["magma"](np.clip(scaled, 0.0, 1.0))
    return np.round(rgba[..., :3] * 255.0).astype(np.uint8)
