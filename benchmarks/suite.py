"""`crossrender bench`: every method beside both references on fixed workloads, and the
scaling curves.

Every comparison is timed in one run, interleaved (A B A B ...) so that machine drift
affects both sides alike, each round in a shuffled order (seeded) so that no side
always follows the same one, after one warm-up call of each side reported apart; the
numbers are medians with their min and max. Before anything is timed, each pair is
verified to compute the same thing (ids up to ties, radiance within tolerance): a
side that disagrees is reported as unverified and its time is not a result.

Threads: the renderer's sides run on one core, and the depth buffer's also on every
core (`renderer.render(..., threads=N)`: its bands, its shadow maps' faces and its
shading pass; the set-up and the geometry stage stay on one), checked against the
one-core frame first. Embree (tracing and shadow
rays) is timed with one thread and with all cores; Mitsuba's llvm variant
(`ray_intersect`, and every render: illumination, shadows, the area mode) with
`dr.set_thread_count(1)` and with its default pool. The names say which is which.

Mesa's llvmpipe (moderngl, EGL) runs in two peer processes (benchmarks/llvmpipe_peer.py:
its LLVM must not meet Mitsuba's in one process), single-threaded (LP_NUM_THREADS=0)
and default, kept alive for the whole run and asked for one draw at a time, so that
they are interleaved like every other side; where moderngl or EGL is missing the report
says so and goes on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .first_call import SCENE, first_call_costs
from .workloads import WORKLOADS, layered_panes, lit, overlapping_triangles, terrain

# issue 44's first-call targets, by the first-call section's labels: (workload, seconds)
FIRST_CALL_TARGETS = {
    "cold compile, every kernel: compiling alone": ("every kernel", 20.0),
    "first compare: compiling alone": (SCENE, 15.0),
    f"first compare: crossrender compare {SCENE}, empty cache, whole process": (SCENE, 25.0),
    f"warm start: API's first frame of {SCENE} (no image)": (SCENE, 1.0),
    f"warm start: crossrender render {SCENE} (images written)": (SCENE, 1.5),
}

TARGETS = {
    "visibility_100k_ms": 15.0,
    "visibility_vs_embree": 0.1,
    "visibility_vs_mitsuba_1thread": 0.5,
    "visibility_vs_llvmpipe_1thread": 0.5,
}


def round_orders(names: list[str], repeats: int, seed: int = 12) -> list[list[str]]:
    """The order of the sides in each of `repeats` rounds: a fresh shuffle each round
    (seeded, so a run can be repeated), so that no side always follows the same one.

    In a fixed order the first side always follows the last, and what the last leaves
    behind is charged to it; a rotation (A B C, B C A, ...) keeps every side's
    neighbours. A run just after an idle wait (our process waiting for the llvmpipe
    peer) is slower on these machines (docs/decisions/code-history.md)."""
    rng = np.random.default_rng(seed)
    return [[names[k] for k in rng.permutation(len(names))] for _ in range(repeats)]


def interleaved(sides: dict[str, Callable[[], float | None]], repeats: int) -> dict:
    """{side: {"warmup", "median", "min", "max", "times"}}; each callable returns its own
    measured seconds (or None to be timed from outside). Each round runs the sides
    in an order of its own (`round_orders`)."""
    out = {}
    for name, fn in sides.items():
        start = time.perf_counter()
        own = fn()
        out[name] = {"warmup": own if own is not None else time.perf_counter() - start, "times": []}
    for order in round_orders(list(sides), repeats):
        for name in order:
            fn = sides[name]
            start = time.perf_counter()
            own = fn()
            out[name]["times"].append(own if own is not None else time.perf_counter() - start)
    for stats in out.values():
        times = stats["times"]
        stats.update(median=float(np.median(times)), min=float(min(times)), max=float(max(times)))
    return out


def one_thread(run: Callable[[], float | None]) -> Callable[[], float | None]:
    """`run` with Dr.Jit's pool (Mitsuba's llvm variant) set to one thread while it runs."""
    import drjit as dr

    def single() -> float | None:
        default = dr.thread_count()
        dr.set_thread_count(1)
        try:
            return run()
        finally:
            dr.set_thread_count(default)

    return single


def with_threads(name: str, run: Callable[[], float | None]) -> dict[str, Callable[[], float | None]]:
    """Two sides of one Mitsuba run: with one thread, then with Dr.Jit's default pool,
    each named so."""
    import drjit as dr

    return {f"{name}, 1 thread": one_thread(run), f"{name}, default threads ({dr.thread_count()})": run}


def _agreement(scene, ids_a, ids_b, depth_a, depth_b, sample_offsets=None) -> float:
    from crossrender.comparisons import visibility

    return visibility.classify(scene, ids_a, ids_b, depth_a, depth_b,
                               sample_offsets=sample_offsets).agreement_up_to_ties


def verify_visibility(scene, mitsuba: "_Mitsuba | None") -> tuple[dict, dict, object]:
    """Before timing: our three methods (the A-buffer at one sample) against Embree, ids
    equal up to ties everywhere, and Mitsuba's ids against the depth buffer's on 99.9%
    (float32 rays). Returns ({side: verified}, our frames, Embree's frame)."""
    from crossrender.references import embree

    from crossrender import renderer

    # a method of subsamples at one sample: the pixel centre, as Embree's rays
    ours = {m: renderer.render(scene, m, **({"samples": 1} if renderer.METHODS[m].subsamples else {}))
            for m in renderer.METHODS}
    reference = embree.render(scene)
    verified = {m: _agreement(scene, f.ids, reference.ids, f.depth, reference.depth) == 1.0 for m, f in ours.items()}
    if mitsuba is not None and mitsuba.available:
        verified["mitsuba"] = _agreement(scene, ours["zbuffer"].ids, mitsuba.ids(), None, None) >= 0.999
    return verified, ours, reference


def radiance_check(frame, ref, effects) -> tuple[float | None, float | None, bool]:
    """(rel_p999, shadow outlier fraction, verified) of `frame`'s radiance against
    Mitsuba's `ref` where the ids agree: within 1e-4 at the 99.9th percentile, or with
    shadows (maps against exact rays) at most 1% of pixels off by more than 1%."""
    from crossrender.comparisons import metrics

    agree = (frame.ids == ref.ids) & (frame.ids >= 0)
    rel = metrics.radiance_metrics(frame.radiance, ref.radiance, mask=agree, with_flip=False)["rel_p999"]
    if "shadows" in effects:
        errors = metrics.relative_error(frame.radiance.astype(np.float64), ref.radiance.astype(np.float64),
                                        metrics.radiance_floor(ref.radiance))
        outliers = float((errors.max(axis=2) > 1e-2)[agree].mean())
        return rel, outliers, bool(outliers <= 0.01)
    return rel, None, bool(agree.any() and rel is not None and rel <= 1e-4)


class _Mitsuba:
    """Mitsuba's scene and its pixel-centre rays, built once, for timing `ray_intersect` alone."""

    def __init__(self, scene):
        import drjit as dr
        import mitsuba as mi
        from crossrender.references.mitsuba.backends import WideBackend
        from crossrender.references.mitsuba.camera import camera_rays
        from crossrender.references.mitsuba.modes import pixel_centres
        from crossrender.references.mitsuba.translate import translate
        from crossrender.references.mitsuba.variant import LLVM_VARIANT, select_variant

        choice = select_variant()
        self.available = choice.variant == LLVM_VARIANT
        if not self.available:
            return
        mi.set_variant(choice.variant)
        self.mi, self.dr = mi, dr
        self.tr = translate(scene, mi, dr)
        self.backend = WideBackend(mi, dr, self.tr)
        rays = camera_rays(scene.camera, pixel_centres(scene.camera.width, scene.camera.height))
        self.ray = self.backend._ray(rays)
        self.dr.eval(self.ray)
        self.scene = scene

    def intersect(self) -> float:
        """Seconds of one `ray_intersect` over the pixel centres, with Dr.Jit's pool as it
        is (`one_thread` sets it to one)."""
        dr = self.dr
        start = time.perf_counter()
        si = self.tr.mi_scene.ray_intersect(self.ray)
        dr.eval(si.t, si.prim_index)
        dr.sync_thread()
        return time.perf_counter() - start

    def ids(self) -> np.ndarray:
        pixels = self.scene.camera.width * self.scene.camera.height
        hits = self.backend.intersect(self.backend._rays(self.ray, pixels), np.ones(pixels, dtype=bool))
        ids = np.where(hits.mesh >= 0, (hits.mesh << 32) | hits.prim, -1)
        return ids.reshape(self.scene.camera.height, self.scene.camera.width)


def _visibility_seconds(frame) -> float:
    t = frame.timings
    return t["setup"] + t["geometry"] + t["visibility"]


def bench_visibility(scene, repeats: int, llvmpipe: Llvmpipe | None = None) -> dict:
    from crossrender.references import embree

    from crossrender import renderer

    result = {"workload": scene.name, "triangles": scene.triangle_count,
              "size": f"{scene.camera.width}x{scene.camera.height}"}
    mitsuba = _Mitsuba(scene)
    verified, ours, reference = verify_visibility(scene, mitsuba)
    result["verified"] = verified
    result["fragments"] = int(ours["zbuffer"].counters.get("fragments", 0))
    sides = {
        "zbuffer": lambda: _visibility_seconds(renderer.render(scene, "zbuffer")),
        "scanline": lambda: _visibility_seconds(renderer.render(scene, "scanline")),
        "abuffer 1 sample": lambda: _visibility_seconds(renderer.render(scene, "abuffer", samples=1)),
        "embree trace, 1 thread": lambda: embree.render(scene, threads=1).timings["tracing"],
        f"embree trace, {os.cpu_count()} threads": lambda: embree.render(scene).timings["tracing"],
    }
    cores = os.cpu_count() or 1
    if cores > 1:  # the depth buffer's bands on every core (set-up and geometry on one)
        threaded = renderer.render(scene, "zbuffer", threads=cores)
        verified[f"zbuffer {cores} threads"] = bool(np.array_equal(threaded.ids, ours["zbuffer"].ids))
        if verified[f"zbuffer {cores} threads"]:
            sides[f"zbuffer, {cores} threads"] = lambda: _visibility_seconds(
                renderer.render(scene, "zbuffer", threads=cores))
    if scene.name.startswith("overlapping"):
        # the issue asks its depth-test rate of render.depth = "float32" too (float32 keys)
        float32 = renderer.render(scene, "zbuffer", depth="float32")
        verified["zbuffer float32"] = _agreement(scene, float32.ids, reference.ids, float32.depth, reference.depth) == 1.0
        sides["zbuffer float32"] = lambda: _visibility_seconds(renderer.render(scene, "zbuffer", depth="float32"))
    if scene.name.startswith("terrain") and scene.triangle_count < 200_000:
        # the A-buffer target: 4x4 subsamples in at most 10x the depth buffer's time;
        # its ids are those at the subsample nearest the centre, which Embree traces alone
        from crossrender.scenes.sampling import centre_subsample, subsample_offsets

        sixteen = renderer.render(scene, "abuffer", samples=16)
        centre = embree.render(scene, samples=16, centre_only=True)
        verified["abuffer 4x4"] = _agreement(scene, sixteen.ids, centre.ids, sixteen.depth, centre.depth,
                                             subsample_offsets(16)[centre_subsample(16)][None, :]) == 1.0
        sides["abuffer 4x4"] = lambda: _visibility_seconds(renderer.render(scene, "abuffer", samples=16))
    if mitsuba.available:
        sides.update(with_threads("mitsuba ray_intersect", mitsuba.intersect))
    if llvmpipe is not None:
        result["llvmpipe"], peer_sides = llvmpipe_visibility(llvmpipe, scene, ours["zbuffer"])
        sides.update(peer_sides)
    result["times"] = interleaved(sides, repeats)
    result["embree_bvh_build"] = float(np.median([embree.render(scene).timings["bvh build"] for _ in range(3)]))
    return result


def bench_illumination(scene, repeats: int, llvmpipe: Llvmpipe | None = None) -> dict:
    from crossrender.references import mitsuba

    from crossrender import renderer

    frame = renderer.render(scene, "zbuffer")
    effects = set(frame.effects["simulated"])
    ref = mitsuba.render(scene, effects=effects)
    rel, outliers, verified = radiance_check(frame, ref, effects)
    checks = {"radiance": verified,  # and the scan-line method's side: the same model over its own visibility
              "scanline radiance": radiance_check(renderer.render(scene, "scanline"), ref, effects)[2]}
    shading = []  # the shading pass of each timed depth-buffer render, beside llvmpipe's

    def zbuffer() -> float:
        timings = renderer.render(scene, "zbuffer").timings
        shading.append(timings["shading"])
        return timings["total"]

    sides = {"zbuffer (one core)": zbuffer,
             "scanline (one core)": lambda: renderer.render(scene, "scanline").timings["total"],
             **with_threads("mitsuba pixel-centre estimator",
                            lambda: mitsuba.render(scene, effects=effects).timings["total"])}
    sides.update(_threaded_render_side(scene, frame, "zbuffer", checks))
    result = {"workload": scene.name, "effects": sorted(effects), "verified": checks,
              "radiance_rel_p999": rel, "shadow_outlier_fraction": outliers}
    if llvmpipe is not None:
        result["llvmpipe_shading"], peer_sides = llvmpipe_shading(llvmpipe, scene, frame)
        sides.update(peer_sides)
    result["times"] = interleaved(sides, repeats)
    megapixels = frame.ids.size / 1e6
    result["shading_ms_per_megapixel"] = 1e3 * float(np.median(shading[1:])) / megapixels  # [0]: the warm-up
    result["pixels"] = int(frame.ids.size)
    result["mitsuba_scalar"] = scalar_variant_time(scene, effects)
    for stats in (result.get("llvmpipe_shading") or {}).values():
        if isinstance(stats, dict) and "side" in stats:
            stats["ms_per_megapixel"] = 1e3 * result["times"][stats["side"]]["median"] / megapixels
    return result


SCALAR_PIXELS = 128 * 128


def scalar_variant_time(scene, effects, pixels: int = SCALAR_PIXELS) -> dict:
    """Mitsuba's scalar_rgb pixel-centre estimator on `scene` cut down to `pixels` pixels
    (the camera scaled, one ray at a time costs some 40 s at 1024x1024 with 4 lights),
    in a process of its own: its seconds and ms per megapixel. Reported, no target."""
    import pickle
    import tempfile

    camera = scene.camera
    scale = min(1.0, (pixels / (camera.width * camera.height)) ** 0.5)
    small = dataclasses.replace(scene, camera=dataclasses.replace(
        camera, width=max(1, int(camera.width * scale)), height=max(1, int(camera.height * scale))))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.pickle"
        path.write_bytes(pickle.dumps((small, sorted(effects))))
        run = subprocess.run([sys.executable, "-m", "crossrender.benchmarks.scalar_variant", str(path)], capture_output=True,
                             text=True, timeout=1800, cwd=Path(__file__).resolve().parents[1])
    if run.returncode != 0:
        return {"skipped": (run.stderr.strip().splitlines() or ["no output"])[-1][:300]}
    measured = json.loads(run.stdout.strip().splitlines()[-1])
    measured["size"] = f"{small.camera.width}x{small.camera.height}"
    measured["ms_per_megapixel"] = 1e3 * measured["seconds"] / (measured["pixels"] / 1e6)
    return measured


def _threaded_render_side(scene, frame, label: str, checks: dict | None = None) -> dict:
    """The depth buffer's whole render on every core (its bands, its shadow maps' faces
    and its shading pass; the set-up and the geometry stage stay on one), as a side
    named so; none on one core. Its image must be `frame`'s to the bit, or the side is left
    out, and the check says so where `checks` is given."""
    from crossrender import renderer

    cores = os.cpu_count() or 1
    if cores < 2:
        return {}
    same = bool(np.array_equal(renderer.render(scene, "zbuffer", threads=cores).radiance, frame.radiance))
    if checks is not None:
        checks[f"{label}, {cores} threads"] = same
    if not same:
        return {}
    return {f"{label}, {cores} threads": lambda: renderer.render(scene, "zbuffer", threads=cores).timings["total"]}


def bench_shadows(scene, repeats: int) -> dict:
    from crossrender.references import embree, mitsuba

    from crossrender import renderer

    frame = renderer.render(scene, "zbuffer")
    hit = frame.ids >= 0
    points = embree.surface_points(scene.camera, frame.depth)
    normals = frame.normal.astype(np.float64)
    shadowing = [l for l in scene.lights if l.casts_shadows]

    def embree_rays(threads: int | None) -> float:
        start = time.perf_counter()
        for light in shadowing:
            embree.shadow_factor(scene, points[hit], light, normals=normals[hit], threads=threads)
        return time.perf_counter() - start

    effects = set(frame.effects["simulated"])
    # the rule before the triangles rule (shadow_lookup.py), for what the default costs
    midpoint = dataclasses.replace(scene, shadows=dataclasses.replace(scene.shadows, rule="midpoint"))
    sides = {"zbuffer with shadow maps (one core)": lambda: renderer.render(scene, "zbuffer").timings["total"],
             "zbuffer with midpoint shadow maps (one core)":
                 lambda: renderer.render(midpoint, "zbuffer").timings["total"],
             "embree shadow rays, 1 thread": lambda: embree_rays(1),
             f"embree shadow rays, {os.cpu_count()} threads": lambda: embree_rays(None),
             **with_threads("mitsuba estimator with shadows",
                            lambda: mitsuba.render(scene, effects=effects).timings["total"])}
    threaded_check: dict = {}
    sides.update(_threaded_render_side(scene, frame, "zbuffer with shadow maps", threaded_check))
    from crossrender.comparisons.sweep import shadow_errors

    unshadowed = dataclasses.replace(scene, effect_switches=dataclasses.replace(scene.effect_switches, shadows=False))
    errors = shadow_errors(scene, renderer.render(scene, terms=True).terms,
                           renderer.render(unshadowed, terms=True).terms, embree.render(scene))
    verified = errors["shadow_misclassified"] is not None and errors["shadow_misclassified"] <= 0.01
    # Mitsuba's side computes the same radiance, its shadows by exact rays
    same = radiance_check(frame, mitsuba.render(scene, effects=effects), effects)[2]
    return {"workload": scene.name, "verified": {"shadows": bool(verified), "mitsuba radiance": same, **threaded_check},
            **errors,
            "times": interleaved(sides, repeats)}


def bench_antialiasing(scene, repeats: int, spps=(4, 16, 64)) -> dict:
    """The A-buffer at 4x8 against Mitsuba's area mode at the smallest spp whose error
    against a high-spp render is no larger than the A-buffer's."""
    from crossrender.comparisons import metrics
    from crossrender.references import mitsuba

    from crossrender import renderer

    truth = mitsuba.render(scene, mode="area", spp=4 * max(spps) * 4, seed=7)
    ours = renderer.render(scene, "abuffer", samples=32)
    ours_error = metrics.rmse(ours.radiance, truth.radiance)
    chosen, errors = None, {}
    for spp in spps:
        errors[spp] = metrics.rmse(mitsuba.render(scene, mode="area", spp=spp, seed=1).radiance, truth.radiance)
        if chosen is None and errors[spp] <= ours_error:
            chosen = spp
    chosen = chosen or max(spps)
    sides = {"abuffer 4x8 (one core)": lambda: renderer.render(scene, "abuffer", samples=32).timings["total"],
             **with_threads(f"mitsuba area {chosen} spp",
                            lambda: mitsuba.render(scene, mode="area", spp=chosen, seed=1).timings["total"])}
    return {"workload": scene.name, "abuffer_rmse": ours_error, "mitsuba_rmse_by_spp": errors, "matched_spp": chosen,
            "verified": {"matched": errors[chosen] <= ours_error}, "times": interleaved(sides, repeats)}


class _Peer:
    """One `benchmarks.llvmpipe_peer serve` process, asked one request at a time."""

    def __init__(self, threads: str | None, timeout: float = 600.0):
        import tempfile

        env = {**os.environ}
        if threads is not None:
            env["LP_NUM_THREADS"] = threads
        else:
            env.pop("LP_NUM_THREADS", None)
        self.timeout = timeout
        self.errors = tempfile.TemporaryFile(mode="w+")  # Mesa's warnings; read when the peer fails
        self.process = subprocess.Popen([sys.executable, "-m", "crossrender.benchmarks.llvmpipe_peer", "serve"],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.errors,
                                        text=True, env=env, cwd=Path(__file__).resolve().parents[1])

    def ask(self, **request) -> dict:
        import select

        try:
            self.process.stdin.write(json.dumps(request) + "\n")
            self.process.stdin.flush()
        except BrokenPipeError:
            pass  # it has ended: the read below says why
        ready, _, _ = select.select([self.process.stdout], [], [], self.timeout)
        line = self.process.stdout.readline() if ready else ""
        if not line:
            self.process.kill()
            self.errors.seek(0)
            last = (self.errors.read().strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the llvmpipe peer {'ended' if ready else 'did not answer'}: {last}")
        answer = json.loads(line)
        if "error" in answer:
            raise RuntimeError(answer["error"])
        return answer

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.stdin.close()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.errors.close()


class Llvmpipe:
    """Mesa's llvmpipe for a whole bench run: two peer processes, single-threaded
    (LP_NUM_THREADS=0) and with llvmpipe's default threads, kept alive so that their
    draws are timed interleaved with the other sides' runs. `skipped` says why not, where
    moderngl is missing or a peer fails to load."""

    LABELS = (("1 thread", "0"), ("default threads", None))

    def __init__(self):
        import tempfile

        self.peers: dict[str, _Peer] = {}
        self.skipped = None
        self._folder = tempfile.TemporaryDirectory()
        self.folder = Path(self._folder.name)
        try:
            import moderngl  # noqa: F401
        except ImportError:
            self.skipped = "moderngl is not installed (pip install 'crossrender[bench]')"
            return
        self.peers = {label: _Peer(threads) for label, threads in self.LABELS}

    def load(self, kind: str, path: Path, check: Callable[[Path], dict]) -> tuple[dict, dict]:
        """Load `path` into both peers and `check` what each drew (the saved file's path ->
        {"verified": bool, ...}), before anything is timed. Returns (each label's
        renderer and check, or {"skipped": why}; the timed sides for `interleaved`)."""
        if self.skipped:
            return {"skipped": self.skipped}, {}
        info, sides = {}, {}
        try:
            for label, peer in self.peers.items():
                loaded = peer.ask(load=kind, path=str(path))
                saved = Path(peer.ask(save=True)["saved"])
                side = f"llvmpipe, {label}"
                info[label] = {"side": side, "renderer": loaded["renderer"], **check(saved)}
                sides[side] = lambda peer=peer: peer.ask(draw=True)["seconds"]
        except (RuntimeError, OSError, ValueError) as err:
            return {"skipped": f"llvmpipe did not run: {err}"}, {}
        return info, sides

    def close(self) -> None:
        for peer in self.peers.values():
            peer.close()
        self._folder.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def llvmpipe_shading(llvmpipe: Llvmpipe, scene, ours_frame) -> tuple[dict, dict]:
    """The shading pass alone in llvmpipe: the same illumination model over our depth
    buffer's visible surfaces, verified against our radiance (99.9th percentile of the
    relative error <= 1e-4)."""
    from .llvmpipe_peer import export_shading

    if llvmpipe.skipped:
        return {"skipped": llvmpipe.skipped}, {}
    data = llvmpipe.folder / "gbuffer.npz"
    try:
        export_shading(scene, ours_frame, data)
    except ValueError as err:
        return {"skipped": str(err)}, {}
    covered = ours_frame.ids >= 0
    ours = ours_frame.radiance.astype(np.float64)[covered]

    def check(saved: Path) -> dict:
        theirs = np.load(saved).astype(np.float64)[covered]
        relative = np.abs(theirs - ours) / np.maximum(np.abs(ours), 1e-3)
        p999 = float(np.quantile(relative, 0.999)) if relative.size else 0.0
        return {"radiance_rel_p999": p999, "verified": p999 <= 1e-4}

    return llvmpipe.load("shading", data, check)


def llvmpipe_visibility(llvmpipe: Llvmpipe, scene, ours_frame) -> tuple[dict, dict]:
    """Visibility (depth + primitive id) in llvmpipe, verified against our ids up to ties."""
    from .llvmpipe_peer import export_workload

    if llvmpipe.skipped:
        return {"skipped": llvmpipe.skipped}, {}
    data = llvmpipe.folder / "workload.npz"
    export_workload(scene, data)

    def check(saved: Path) -> dict:
        agreement = _agreement(scene, ours_frame.ids, np.load(saved), None, None)
        # llvmpipe rasterises in float32 fixed point: a few edge pixels beyond our 1e-3 px tie
        return {"agreement_up_to_ties": agreement, "verified": agreement >= 0.999}

    return llvmpipe.load("visibility", data, check)


def fit_exponent(x, y) -> float | None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0)
    if keep.sum() < 2:
        return None
    return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])


def _visibility_sides(scene) -> tuple[dict[str, Callable[[], float | None]], dict]:
    """The scaling curves' visibility sides: our three methods and both references, one
    thread each (our kernels are serial), and what `verify_visibility` found of them."""
    from crossrender.references import embree

    from crossrender import renderer

    mitsuba = _Mitsuba(scene)
    verified, _, _ = verify_visibility(scene, mitsuba)
    sides = {"zbuffer": lambda: _visibility_seconds(renderer.render(scene)),
             "scanline": lambda: _visibility_seconds(renderer.render(scene, "scanline")),
             "abuffer 1 sample": lambda: _visibility_seconds(renderer.render(scene, "abuffer", samples=1)),
             "embree trace (1 thread)": lambda: embree.render(scene, threads=1).timings["tracing"]}
    if mitsuba.available:
        sides["mitsuba ray_intersect (1 thread)"] = one_thread(mitsuba.intersect)
    return sides, verified


def _lit_sides(scene, methods: dict[str, dict]) -> tuple[dict[str, Callable[[], float | None]], dict]:
    """Whole renders of `methods` ({side: render settings}) beside Mitsuba's estimator on
    one thread, simulating what the first method does, each verified by its radiance."""
    from crossrender.references import mitsuba

    from crossrender import renderer

    frames = {side: renderer.render(scene, **settings) for side, settings in methods.items()}
    effects = set(next(iter(frames.values())).effects["simulated"])
    reference = mitsuba.render(scene, effects=effects)
    verified = {side: radiance_check(frame, reference, effects)[2] for side, frame in frames.items()}
    sides = {side: lambda settings=settings: renderer.render(scene, **settings).timings["total"]
             for side, settings in methods.items()}
    sides["mitsuba estimator (1 thread)"] = one_thread(lambda: mitsuba.render(scene, effects=effects).timings["total"])
    return sides, verified


def scaling(quick: bool, repeats: int) -> dict:
    """Time against triangle count, pixels, depth complexity (visibility: our three
    methods, Embree and Mitsuba), lights (full illumination: the depth buffer and the
    scan-line method against Mitsuba's estimator) and transparent layers (the A-buffer
    against Mitsuba's estimator); every side on one thread, with a fitted growth
    exponent each. Every point is verified before it is timed, as the benchmarks are
    ("verified": per curve, per point, per side)."""
    counts = [1_000, 10_000, 100_000] + ([] if quick else [1_000_000])
    grids = [max(3, int(round(math.sqrt(c / 2)))) + 1 for c in counts]
    points = {
        "triangles": [(lambda g=g: terrain(256 if quick else 1024, g), None) for g in grids],
        "pixels": [(lambda n=n: terrain(n, 100), n * n)
                   for n in ([128, 256, 512] if quick else [256, 512, 1024, 2048])],
        "depth_complexity": [(lambda c=c: overlapping_triangles(c, 256 if quick else 1024), c)
                             for c in ([10, 100] if quick else [10, 100, 1000])],
        "lights": [(lambda n=n: lit(terrain(128 if quick else 512, 60), n), n)
                   for n in ([1, 4] if quick else [1, 2, 4, 8])],
        "transparent_layers": [(lambda n=n: layered_panes(n, 64 if quick else 256), n)
                               for n in ([1, 8] if quick else [1, 4, 16, 64])],
    }
    curves, checks = {}, {}
    for name, made in points.items():
        curves[name], checks[name] = [], []
        for make, x in made:
            scene = make()
            if name == "lights":
                sides, verified = _lit_sides(scene, {"zbuffer": {}, "scanline": {"method": "scanline"}})
            elif name == "transparent_layers":
                sides, verified = _lit_sides(scene, {"abuffer": {"method": "abuffer", "samples": 1}})
            else:
                sides, verified = _visibility_sides(scene)
            x = scene.triangle_count if x is None else x
            t = interleaved(sides, repeats)
            curves[name].append({"x": x, **{k: v["median"] for k, v in t.items()}})
            checks[name].append({"x": x, **verified})
    fits = {}
    for name, rows in curves.items():
        sides = [k for k in rows[0] if k != "x"]
        fits[name] = {side: fit_exponent([r["x"] for r in rows], [r[side] for r in rows]) for side in sides}
    return {"curves": curves, "exponents": fits, "verified": checks}


def machine() -> dict:
    from crossrender.comparisons.harness import provenance

    info = provenance()
    return {"cpu": info["cpu"], "cpus": info["cpus"], "platform": platform.platform(),
            "mitsuba_variant": info["mitsuba_variant"], "versions": info["versions"]}


SECTIONS = ("first-call", "visibility", "illumination", "shadows", "antialiasing", "scaling")


def run(quick: bool, out, progress: Callable[[str], None] | None = None, sections=None,
        repeats: int | None = None) -> dict:
    """The benchmark report, written to `out`: `sections` (default all of SECTIONS) with
    `repeats` timed runs of each side (default 9, 3 with `quick`; the scaling curves a
    third of that)."""
    say = progress or (lambda text: None)
    chosen = set(SECTIONS if not sections else sections)
    unknown = chosen - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown benchmark section {sorted(unknown)[0]!r}: choose from {', '.join(SECTIONS)}")
    repeats = repeats or (3 if quick else 9)
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    report = {"quick": quick, "machine": machine(), "repeats": repeats, "sections": {}, "first_call": {}}
    workloads = WORKLOADS(quick)
    if "first-call" in chosen:
        say("first-call costs")
        report["first_call"], report["compile_table"] = first_call_costs(cold=not quick, repeats=3 if quick else 5)
    with Llvmpipe() if chosen & {"visibility", "illumination"} else contextlib.nullcontext() as llvmpipe:
        if "visibility" in chosen:
            report["sections"]["visibility"] = []
            for name, scene in workloads["visibility"]:
                say(f"visibility: {name}")
                report["sections"]["visibility"].append(bench_visibility(scene, repeats, llvmpipe))
        if "illumination" in chosen:
            say("illumination")
            report["sections"]["illumination"] = [bench_illumination(s, repeats, llvmpipe)
                                                  for _, s in workloads["illumination"]]
    if "shadows" in chosen:
        say("shadows")
        report["sections"]["shadows"] = [bench_shadows(s, repeats) for _, s in workloads["shadows"]]
    if "antialiasing" in chosen:
        say("antialiasing and transparency")
        report["sections"]["antialiasing"] = [bench_antialiasing(s, repeats) for _, s in workloads["antialiasing"]]
    if "scaling" in chosen:
        say("scaling curves")
        report["scaling"] = scaling(quick, max(1, repeats // 3))
    report["targets"] = targets(report)
    report["unverified"] = [f"{section}: {entry['workload']}: {check}" for section, entries in report["sections"].items()
                            for entry in entries for check, ok in entry.get("verified", {}).items() if not ok]
    report["unverified"] += [f"visibility: {e['workload']}: llvmpipe {label}"
                             for e in report["sections"].get("visibility", [])
                             for label, lp in (e.get("llvmpipe") or {}).items()
                             if isinstance(lp, dict) and lp.get("verified") is False]
    report["unverified"] += [f"scaling: {curve} at {point['x']:,}: {side}"
                             for curve, points in report.get("scaling", {}).get("verified", {}).items()
                             for point in points for side, ok in point.items() if side != "x" and not ok]
    report["unverified"] += [f"illumination: {e['workload']}: llvmpipe shading {label}"
                             for e in report["sections"].get("illumination", [])
                             for label, lp in (e.get("llvmpipe_shading") or {}).items()
                             if isinstance(lp, dict) and lp.get("verified") is False]
    from .report import write

    write(report, Path(out))
    return report


def targets(report) -> list[dict]:
    """The issue's speed targets against what was measured (reported, never asserted)."""
    rows = []
    for entry in report["sections"].get("visibility", []):
        times = entry["times"]
        ours = times["zbuffer"]["median"]
        # The issue sets 15 ms, 0.1x Embree and 0.5x Mitsuba for "visibility on ~100k
        # triangles" at 1024x1024, 0.5x llvmpipe "on each workload". The ratios of the
        # other workloads are in the visibility section and the summary, not targets.
        about_100k = entry["size"] == "1024x1024" and 50_000 <= entry["triangles"] <= 200_000
        if about_100k:
            embree_1 = times["embree trace, 1 thread"]["median"]
            rows.append({"workload": entry["workload"], "target": "visibility on ~100k triangles <= 0.1x Embree's trace "
                         "(1 thread)", "measured": ours / embree_1, "met": ours / embree_1 <= 0.1})
        mitsuba_1 = next((v["median"] for k, v in times.items() if k.startswith("mitsuba ray_intersect, 1")), None)
        if about_100k and mitsuba_1:
            rows.append({"workload": entry["workload"], "target": "visibility on ~100k triangles <= 0.5x Mitsuba "
                         "ray_intersect (1 thread)", "measured": ours / mitsuba_1, "met": ours / mitsuba_1 <= 0.5})
        lp = (entry.get("llvmpipe") or {}).get("1 thread")
        if lp and lp.get("verified"):
            theirs = times[lp["side"]]["median"]
            rows.append({"workload": entry["workload"], "target": "visibility <= 0.5x llvmpipe (1 thread)",
                         "measured": ours / theirs, "met": ours / theirs <= 0.5})
        if about_100k:
            rows.append({"workload": entry["workload"], "target": "visibility on ~100k triangles <= 15 ms",
                         "measured": ours * 1e3, "met": ours * 1e3 <= 15.0})
        # issue 44: every method within a small factor of its algorithm, on every workload
        for side, limit in (("scanline", 4.0), ("abuffer 1 sample", 2.0)):
            if side in times:
                ratio = times[side]["median"] / ours
                rows.append({"workload": entry["workload"], "target": f"{side} <= {limit:g}x the depth buffer's time",
                             "measured": ratio, "met": ratio <= limit})
        if entry["workload"].startswith("overlapping") and entry.get("fragments"):
            rate = entry["fragments"] / ours
            rows.append({"workload": entry["workload"], "target": "depth tests >= 1.5e9 per second (float64)",
                         "measured": rate, "met": rate >= 1.5e9})
            if "zbuffer float32" in times:
                rate = entry["fragments"] / times["zbuffer float32"]["median"]
                rows.append({"workload": entry["workload"], "target": "depth tests >= 3e9 per second (float32)",
                             "measured": rate, "met": rate >= 3e9})
        if "abuffer 4x4" in times:
            ratio = times["abuffer 4x4"]["median"] / ours
            rows.append({"workload": entry["workload"], "target": "abuffer 4x4 <= 10x the depth buffer's time",
                         "measured": ratio, "met": ratio <= 10.0})
    for entry in report["sections"].get("illumination", []):
        times = entry["times"]
        ours = times["zbuffer (one core)"]["median"]
        ref = next(v["median"] for k, v in times.items() if k.startswith("mitsuba pixel-centre estimator, default"))
        rows.append({"workload": entry["workload"],
                     "target": "full illumination <= Mitsuba's pixel-centre estimator (default threads)",
                     "measured": ours / ref, "met": ours <= ref})
        lp = (entry.get("llvmpipe_shading") or {}).get("1 thread")
        if lp and lp.get("verified"):
            ratio = entry["shading_ms_per_megapixel"] / lp["ms_per_megapixel"]
            rows.append({"workload": entry["workload"],
                         "target": "shading pass <= 1.5x llvmpipe's deferred shading (1 thread)",
                         "measured": ratio, "met": ratio <= 1.5})
        rows.append({"workload": entry["workload"], "target": "shading pass <= 31 ms per megapixel (the issue's figure)",
                     "measured": entry["shading_ms_per_megapixel"], "met": entry["shading_ms_per_megapixel"] <= 31.0})
    # only the full run measures both from a cache of its own; the quick one reads the
    # project's, which may be stale
    first_call = {} if report.get("quick") else report.get("first_call") or {}
    for key, (workload, limit) in FIRST_CALL_TARGETS.items():
        if first_call.get(key) is not None:
            rows.append({"workload": workload, "target": f"{key} <= {limit:g} s",
                         "measured": first_call[key], "met": first_call[key] <= limit})
    return rows
