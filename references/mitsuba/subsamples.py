"""The subsample mode: the classic estimator at the A-buffer's own sample positions.

A deterministic reference for an antialiased A-buffer. For the mask of S samples, one
camera ray through each subsample of each pixel, at exactly the positions
`scenes.sampling` defines (the A-buffer's bit order); each ray composited front to back
by the seed's rule I = (1 - kt) I_refl + kt I_trans, as estimator.py does; the pixel the
box-filtered average of its S rays,

    R = (1/S) sum_s [ sum_l w_sl I_f(s) + T_s B ],

w_sl the weight T (1 - kt) of the l-th surface f along subsample s's ray, I_f(s) its
reflected radiance there, T_s what the ray lets through to the background B. An
A-buffer that shades every covered subsample (`shading_rate = "sample"`) computes this
very sum: it is judged against R.

One that shades once per fragment (Carpenter's rate, the default) evaluates each
surface f once, at a point c_f of the pixel, the centroid of the subsamples its
fragment covers (or the covered subsample nearest it, where the centroid falls outside
the triangle), and uses I_f(c_f) at every subsample the fragment reaches. Where both
sides agree on the surfaces each subsample sees and their order, the reference gives
what that A-buffer must compute, to within a slack:

- a surface met by the rays of all S subsamples (its fragment covers the whole grid)
  is shaded at the grid's centroid, the pixel centre: the reference traces the centre
  ray too and uses I_f(centre) there, exactly;
- a surface met by only some of them is shaded somewhere inside their hull: the
  reference uses I_f(s) at each, and the slack grows by w_sl Delta_f, Delta_f the range
  of I_f over the subsamples of the pixel whose rays meet f, in front or hidden;
- so is a surface that crosses the near or the far plane wherever it is seen: clipping
  makes it a polygon, triangulated into pieces that may share a pixel as several
  fragments, each shaded at its own centroid.

So the fragment-rate value F = R + (1/S) sum over layers of whole-grid surfaces of
w_sl (I_f(centre) - I_f(s)), and the slack D = (1/S) sum over layers of partial surfaces
of w_sl Delta_f. In a pixel whose subsamples all see the same surfaces in the same
order (the inside of every surface), every surface is whole-grid: F is the pixel-centre
composite and D = 0, a judgement as strict as the pixel-centre one. The surfaces each
ray meets behind the first opaque one are traced only in the other pixels (at edges).
The slack holds for shading that is monotone between subsamples; a highlight narrower
than the subsample spacing can exceed it at its peak, which the verdict's 99.9th
percentile allows for, as it does for ill-conditioned pixels.
"""

from __future__ import annotations

import numpy as np
from crossrender.scenes.sampling import centre_subsample, subsample_offsets

from .camera import camera_rays
from .estimator import Layers

RAYS_PER_BATCH = 1 << 17
# a polynomial hash of the surfaces along a ray, to find pixels whose rays all see the same
_HASH = np.uint64(0x9E3779B97F4A7C15)


def film_positions(width: int, height: int, samples: int) -> np.ndarray:
    """Film positions (H W S, 2) in [0, 1]^2 of every subsample, pixel by pixel, each
    pixel's subsamples in the A-buffer's bit order."""
    offsets = subsample_offsets(samples)
    jj, ii = np.mgrid[0:height, 0:width]
    x = (ii[..., None] + offsets[:, 0]) / width
    y = (jj[..., None] + offsets[:, 1]) / height
    return np.stack([x.ravel(), y.ravel()], axis=1)


def _empty_layers() -> Layers:
    return Layers(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                  np.zeros(0, np.int64))


def _concatenated(parts: list[Layers]) -> Layers:
    if not parts:
        return _empty_layers()
    return Layers(*(np.concatenate([getattr(p, name) for p in parts])
                    for name in ("ray", "surface", "weight", "shading", "layer")))


def _surfaces_signature(layers: Layers, n_rays: int) -> np.ndarray:
    """Per ray, a hash of the ordered surfaces it composited (0 for none)."""
    signature = np.zeros(n_rays, dtype=np.uint64)
    with np.errstate(over="ignore"):
        powers = _HASH ** (layers.layer.astype(np.uint64) + np.uint64(1))
        np.add.at(signature, layers.ray, (layers.surface.astype(np.uint64) + np.uint64(2)) * powers)
    return signature


class _PixelSurfaces:
    """(pixel, surface id) pairs as one sortable int64 key each."""

    def __init__(self, *surfaces: np.ndarray):
        self.ids = np.unique(np.concatenate(surfaces)) if surfaces else np.zeros(0, np.int64)

    def key(self, pixel: np.ndarray, surface: np.ndarray) -> np.ndarray:
        return pixel * max(len(self.ids), 1) + np.searchsorted(self.ids, surface)


def _lookup(sorted_keys: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of `keys` is in `sorted_keys`, and whether it is there at all."""
    if not len(sorted_keys):
        return np.zeros(len(keys), dtype=np.int64), np.zeros(len(keys), dtype=bool)
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return at, sorted_keys[at] == keys


def clipped_surfaces(scene) -> np.ndarray:
    """Sorted ids of the triangles that cross the near or the far plane: every renderer
    clips them into a polygon and triangulates it, so one surface may reach a pixel as
    several fragments, each shaded where it lies; such a surface is never whole-grid."""
    camera = scene.camera
    forward = np.asarray(camera.target, dtype=np.float64) - camera.eye
    forward = forward / np.linalg.norm(forward)
    found = []
    for index, mesh in enumerate(scene.meshes):
        if not len(mesh.triangles):
            continue
        depth = ((mesh.vertices - camera.eye) @ forward)[mesh.triangles]
        low, high = depth.min(axis=1), depth.max(axis=1)
        crossing = ((low < camera.near) & (high > camera.near)) | ((low < camera.far) & (high > camera.far))
        found.append((np.int64(index) << 32) | np.flatnonzero(crossing).astype(np.int64))
    return np.sort(np.concatenate(found)) if found else np.zeros(0, dtype=np.int64)


def fragment_rate_value(composited: Layers, every: Layers, centre: Layers, mixed: np.ndarray, samples: int,
                        average: np.ndarray, centre_radiance: np.ndarray,
                        clipped: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """F and D of the module docstring, (P, 3) each: `composited`, the layers every
    subsample ray composited (ray = pixel * S + subsample); `every`, every surface along
    the subsample rays of the `mixed` pixels; `centre`, every surface along those
    pixels' centre rays (ray = pixel); `average` R and `centre_radiance` the pixel-centre
    composite, per pixel."""
    value = centre_radiance.copy()  # pixels whose subsamples all see the same surfaces
    slack = np.zeros_like(value)
    if not len(mixed):
        return value, slack
    value[mixed] = average[mixed]
    chosen = np.isin(composited.ray // samples, mixed)
    pixel, surface = composited.ray[chosen] // samples, composited.surface[chosen]
    weight, shading = composited.weight[chosen], composited.shading[chosen]
    pairs = _PixelSurfaces(surface, every.surface, centre.surface)
    key = pairs.key(pixel, surface)
    # per (pixel, surface): how many of the pixel's subsample rays meet it, and its range
    groups, group = np.unique(pairs.key(every.ray // samples, every.surface), return_inverse=True)
    met = np.bincount(group, minlength=len(groups))
    low = np.full((len(groups), 3), np.inf)
    high = np.full((len(groups), 3), -np.inf)
    np.minimum.at(low, group, every.shading)
    np.maximum.at(high, group, every.shading)
    row_group, known = _lookup(groups, key)
    order = np.argsort(pairs.key(centre.ray, centre.surface))
    at, on_centre = _lookup(pairs.key(centre.ray, centre.surface)[order], key)
    whole = known & on_centre & (met[row_group] == samples)
    if clipped is not None and len(clipped):
        whole &= ~np.isin(surface, clipped)
    np.add.at(value, pixel[whole], weight[whole] * (centre.shading[order[at[whole]]] - shading[whole]) / samples)
    partial = ~whole
    # a surface not found again (never, tracing the same rays) counts its whole value as slack
    spread = np.where(known[partial, None], (high - low)[row_group[partial]], np.abs(shading[partial]))
    np.add.at(slack, pixel[partial], weight[partial] * spread / samples)
    return value, slack


def _trace_layers(estimator, wide, camera, film, start):
    """One batch: the radiance, alpha, ids, depth, normal and composited layers of the
    rays through `film`, their rows numbered from `start`."""
    if wide is not None:
        traced = wide.trace_first_hits(film)
        hit = np.flatnonzero(traced["ids"] >= 0)
        layers = Layers(hit, traced["ids"][hit], np.ones((len(hit), 3)), traced["radiance"][hit],
                        np.zeros(len(hit), dtype=np.int64))
        values = (traced["radiance"], traced["alpha"], traced["ids"], traced["depth"], traced["normal"])
        most = 1
    else:
        traced = estimator.trace(camera_rays(camera, film), record_layers=True)
        layers = traced.composited
        values = (traced.radiance, traced.alpha, traced.ids, traced.depth, traced.normal)
        most = traced.layers
    return values, Layers(layers.ray + start, layers.surface, layers.weight, layers.shading, layers.layer), most


def _every_hit(estimator, camera, film, rays):
    """Every surface along the rays through film[rays], numbered by `rays`; and the
    number of rays cut off by the estimator's layer limit."""
    parts, cut_off = [], 0
    for start in range(0, len(rays), RAYS_PER_BATCH):
        chosen = rays[start:start + RAYS_PER_BATCH]
        every, cut = estimator.every_hit(camera_rays(camera, film[chosen]))
        cut_off += cut
        parts.append(Layers(chosen[every.ray], every.surface, every.weight, every.shading, every.layer))
    return _concatenated(parts), cut_off


def render_subsamples(scene, estimator, samples: int, wide=None) -> dict:
    """The subsample mode's images: R (radiance) and alpha averaged over each pixel's S
    rays; ids, depth and normal of the subsample nearest the centre (as the A-buffer
    reports them); every subsample's id; the fragment-rate value F and its slack D; and
    counters. `wide` (a WideEstimator) traces the composited layers of an opaque scene
    in the estimator's place; the surfaces hidden behind them are always estimator.py's."""
    camera = scene.camera
    width, height = camera.width, camera.height
    pixels, film = width * height, film_positions(width, height, samples)
    n = len(film)
    radiance, alpha = np.zeros((n, 3)), np.zeros(n)
    ids, depth, normal = np.full(n, -1, dtype=np.int64), np.full(n, np.inf), np.zeros((n, 3))
    parts, most_layers = [], 0
    for start in range(0, n, RAYS_PER_BATCH):
        batch = slice(start, min(start + RAYS_PER_BATCH, n))
        values, layers, most = _trace_layers(estimator, wide, camera, film[batch], start)
        for array, value in zip((radiance, alpha, ids, depth, normal), values):
            array[batch] = value
        parts.append(layers)
        most_layers = max(most_layers, most)
    composited = _concatenated(parts)
    jj, ii = np.mgrid[0:height, 0:width]
    centre_film = np.stack([(ii.ravel() + 0.5) / width, (jj.ravel() + 0.5) / height], axis=1)
    centre_radiance, centre_parts = np.zeros((pixels, 3)), []
    for start in range(0, pixels, RAYS_PER_BATCH):
        batch = slice(start, min(start + RAYS_PER_BATCH, pixels))
        values, layers, _ = _trace_layers(estimator, wide, camera, centre_film[batch], start)
        centre_radiance[batch] = values[0]
        centre_parts.append(layers)
    # pixels whose subsamples do not all see the same surfaces, or whose centre sees others
    # (a sliver between the subsamples): every surface is traced there
    signature = _surfaces_signature(composited, n).reshape(pixels, samples)
    centre_signature = _surfaces_signature(_concatenated(centre_parts), pixels)
    clipped = clipped_surfaces(scene)
    split = np.zeros(pixels, dtype=bool)  # a clipped surface may reach a pixel in pieces
    split[composited.ray[np.isin(composited.surface, clipped)] // samples] = True
    mixed = np.flatnonzero(np.any(signature != signature[:, :1], axis=1) | (centre_signature != signature[:, 0])
                           | split)
    every, cut_off = _every_hit(estimator, camera, film, (mixed[:, None] * samples + np.arange(samples)).ravel())
    centre, centre_cut = _every_hit(estimator, camera, centre_film, mixed)
    average = radiance.reshape(pixels, samples, 3).mean(axis=1)
    value, slack = fragment_rate_value(composited, every, centre, mixed, samples, average, centre_radiance, clipped)
    middle = np.arange(pixels) * samples + centre_subsample(samples)
    return {
        "radiance": average, "alpha": alpha.reshape(pixels, samples).mean(axis=1),
        "ids": ids[middle], "depth": depth[middle], "normal": normal[middle],
        "subsample_ids": ids.reshape(height, width, samples),
        "fragment_rate_value": value, "fragment_rate_slack": slack,
        "counters": {"rays": int(n + pixels), "hits": int((ids >= 0).sum()), "layers": int(most_layers),
                     "mixed_pixels": int(len(mixed)), "hidden_rows": int(len(every.ray) + len(centre.ray)),
                     "cut_off_rays": int(cut_off + centre_cut), "samples": int(samples)},
    }
