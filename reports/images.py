"""Images of a Frame: linear OpenEXR, sRGB PNG, and id / depth visualisations.

The sRGB encoding is IEC 61966-2-1:1999's, written here as colour-science's
`cctf_encoding(..., "sRGB")` computes it, operation for operation, and held to it to the
bit (tests/reports/test_images.py): importing colour-science takes longer than a small
render and its writing together. Every file is written to a temporary name in the same
folder and renamed into place, so an interrupted run never leaves a half-written image.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
from crossrender.files.atomic import write_atomically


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
            try:
                exr.write(tmp)
            except RuntimeError as err:
                raise _as_os_error(err) from None

    return write_atomically(path, write)


def _as_os_error(err: RuntimeError) -> Exception:
    """OpenEXR reports a failed write as a RuntimeError ending in the C library's
    message: the OSError it stands for, so that a full disk is told from a bug."""
    import errno

    for number in (errno.ENOSPC, errno.EFBIG, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EIO):
        if str(err).rstrip(". ").endswith(os.strerror(number)):
            return OSError(number, os.strerror(number), str(err))
    return err


def read_exr(path) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, dtype=np.float32)
        return np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)


def srgb8(radiance: np.ndarray) -> np.ndarray:
    """Linear radiance to 8-bit sRGB: clipped to [0, 1], encoded, rounded."""
    return np.round(srgb_encoding(np.clip(radiance, 0.0, 1.0)) * 255.0).astype(np.uint8)


def srgb_encoding(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function of IEC 61966-2-1:1999 on values in [0, 1], in float64."""
    L = np.asarray(linear, dtype=np.float64)
    return np.where(L <= 0.0031308, L * 12.92, 1.055 * L ** (1 / 2.4) - 0.055)


def write_png(path, rgb8: np.ndarray) -> Path:
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(rgb8))
    # zlib level 1: a PNG written fast, a little larger (docs/decisions/code-history.md)
    return write_atomically(path, lambda tmp: image.save(tmp, format="PNG", compress_level=1))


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


def frame_image_names(stem: str, radiance: bool = True) -> dict[str, str]:
    """The files `write_frame_images` writes, by kind, before it writes them."""
    names = {"exr": f"{stem}.exr", "png": f"{stem}.png"} if radiance else {}
    return {**names, "ids": f"{stem}.ids.png", "depth": f"{stem}.depth.png"}


def write_frame_images(frame, out_dir, stem: str) -> dict[str, Path]:
    """<stem>.exr (linear), <stem>.png (sRGB), <stem>.ids.png, <stem>.depth.png."""
    out_dir = Path(out_dir)
    names = frame_image_names(stem, frame.radiance is not None)
    written = {}
    if frame.radiance is not None:
        written["exr"] = write_exr(out_dir / names["exr"], frame.radiance)
        written["png"] = write_png(out_dir / names["png"], srgb8(frame.radiance))
    written["ids"] = write_png(out_dir / names["ids"], id_colours(frame.ids))
    written["depth"] = write_png(out_dir / names["depth"], depth_grey(frame.depth))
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
    values = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=0.0)
    top = float(values.max()) if vmax is None else float(vmax)
    if log_floor is not None:
        top = max(top, log_floor * 10.0)
        scaled = (np.log10(np.maximum(values, log_floor)) - np.log10(log_floor)) / (np.log10(top) - np.log10(log_floor))
    else:
        scaled = values / top if top > 0 else np.zeros_like(values)
    return _magma_bytes()[_colormap_index(np.clip(scaled, 0.0, 1.0), len(_magma_bytes()))]


@functools.cache
def _magma_bytes() -> np.ndarray:
    """matplotlib's 'magma' as an (N, 3) uint8 table, each entry rounded."""
    from matplotlib import colormaps

    cmap = colormaps["magma"]
    return np.round(cmap(np.arange(cmap.N))[:, :3] * 255.0).astype(np.uint8)


def _colormap_index(scaled: np.ndarray, n: int) -> np.ndarray:
    """The table entry matplotlib's Colormap picks for values in [0, 1]: floor(x N), 1.0
    in the last entry. Indexing a uint8 table is several times faster than calling the
    colormap, which builds float64 RGBA for every pixel."""
    return np.minimum((scaled * n).astype(np.intp), n - 1)
