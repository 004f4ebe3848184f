"""The bench's first-call section: what a user waits for before the first frame, each
figure a whole process, started fresh, timed from outside.

- cold compile (an empty kernel cache): every kernel (`crossrender warm-up`), each
  method's first render of spheres-kd, and a first `crossrender compare spheres-kd`
  (everything it waits for: the Mitsuba variant probe and Dr.Jit's kernels too);
- the cache-restored start: `crossrender render spheres-kd` from a copy of the sources
  at another path, with fresh modification times, on the cache the first compare filled
  (its compiles counted, which should be none);
- the warm start: the API's first frame (`crossrender.render` in a fresh process, no
  image written) and the whole `crossrender render spheres-kd`, images written;
- Mitsuba's first render (JIT) against its second;
- per kernel, where the cold compile of every kernel went, and its load from the cache
  (compile_profile.py).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = "spheres-kd"
# the parts a render imports, and the package: what a clone at another path needs
CLONED = ("crossrender", "files", "scenes", "renderer", "references", "comparisons", "reports", "runs", "cli",
          "benchmarks")
API_FIRST_FRAME = ("from crossrender import renderer, scenes; "
                   f"renderer.render(scenes.load(scenes.library_dir() / '{SCENE}.toml'))")


def _environment(cache: Path | None, root: Path = ROOT) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["CROSSRENDER_KERNEL_CACHE"] = str(cache)
    return env


def _timed(args: list[str], env: dict, cwd: Path) -> float | None:
    """Seconds from the process's start to its end, or None if it failed."""
    start = time.perf_counter()
    run = subprocess.run(args, capture_output=True, text=True, env=env, cwd=cwd, timeout=1200)
    took = time.perf_counter() - start
    return took if run.returncode == 0 else None


def _profiled(command: list[str], env: dict, cwd: Path, scratch: Path) -> dict | None:
    """A crossrender command with its compile profile (compile_profile.py), timed from
    outside: the profile with `process_seconds` added."""
    out = scratch / f"profile-{time.monotonic_ns()}.json"
    took = _timed([sys.executable, "-m", "crossrender.cli", *command], {**env, "CROSSRENDER_COMPILE_PROFILE": str(out)},
                  cwd)
    if took is None or not out.is_file():
        return None
    profile = json.loads(out.read_text())
    profile["process_seconds"] = took
    return profile


def _compile_seconds(profile: dict | None) -> float | None:
    if profile is None:
        return None
    return sum(row[s] for row in profile["kernels"] for s in ("type_inference", "lowering", "llvm", "other_passes"))


def _clone(destination: Path) -> Path:
    for part in CLONED:
        shutil.copytree(ROOT / part, destination / part, copy_function=shutil.copyfile,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return destination


def _median(samples: list) -> float | None:
    kept = [s for s in samples if s is not None]
    return statistics.median(kept) if kept else None


def first_call_costs(cold: bool = True, repeats: int = 5) -> tuple[dict, list[dict]]:
    """(figures, compile table): figures by label in seconds (counts where named so);
    with `cold` False (quick mode) only the warm start, on the kernel cache as it is."""
    from crossrender.renderer.runtime import kernel_cache

    figures: dict = {}
    table: list[dict] = []
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        out = scratch / "out"
        render = ["render", SCENE, "--out", str(out)]
        if cold:
            everything = _profiled(["warm-up"], _environment(scratch / "every"), ROOT, scratch)
            figures["cold compile, every kernel: crossrender warm-up, whole process"] = \
                everything and everything["process_seconds"]
            figures["cold compile, every kernel: compiling alone"] = _compile_seconds(everything)
            for method in ("zbuffer", "scanline", "abuffer"):
                method_profile = _profiled([*render, "--method", method], _environment(scratch / method), ROOT,
                                           scratch)
                figures[f"cold compile, first render of {SCENE}: {method} (compiling)"] = _compile_seconds(method_profile)
            cache = scratch / "compare"
            compare = _profiled(["compare", SCENE, "--out", str(out)], _environment(cache), ROOT, scratch)
            figures[f"first compare: crossrender compare {SCENE}, empty cache, whole process"] = \
                compare and compare["process_seconds"]
            figures["first compare: compiling alone"] = _compile_seconds(compare)
            clone = _clone(scratch / "another" / "clone")
            restored = _profiled(render, _environment(cache, clone), clone, scratch)
            figures[f"cache-restored start: crossrender render {SCENE} in a clone elsewhere, whole process"] = \
                restored and restored["process_seconds"]
            figures["cache-restored start: kernels compiled (count)"] = None if restored is None else restored["compiles"]
            warm_cache = cache
            if everything is not None:
                loads = _profiled(["warm-up"], _environment(scratch / "every"), ROOT, scratch)
                loaded = {row["kernel"]: row["cache_load"] for row in (loads or {}).get("kernels", [])}
                table = [{**row, "cache_load": loaded.get(row["kernel"], 0.0)} for row in everything["kernels"]]
        else:
            warm_cache = kernel_cache.cache_root()
            _timed([sys.executable, "-m", "crossrender.cli", "warm-up"], _environment(warm_cache), ROOT)
        env = _environment(warm_cache)
        figures[f"warm start: API's first frame of {SCENE} (no image)"] = _median(
            [_timed([sys.executable, "-c", API_FIRST_FRAME], env, ROOT) for _ in range(repeats)])
        figures[f"warm start: crossrender render {SCENE} (images written)"] = _median(
            [_timed([sys.executable, "-m", "crossrender.cli", *render], env, ROOT) for _ in range(repeats)])
    figures.update(_mitsuba_first_render())
    return figures, table


def _mitsuba_first_render() -> dict:
    code = ("import time; from crossrender import scenes; from crossrender.references import mitsuba; "
            f"scene=scenes.load(scenes.library_dir()/'{SCENE}.toml'); s=time.perf_counter(); "
            "mitsuba.render(scene); a=time.perf_counter()-s; s=time.perf_counter(); mitsuba.render(scene); "
            "print(a, time.perf_counter()-s)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_environment(None),
                         cwd=ROOT, timeout=900)
    if run.returncode != 0:
        return {}
    first, second = map(float, run.stdout.strip().splitlines()[-1].split())
    return {"mitsuba first render (JIT)": first, "mitsuba second render": second}


def table_markdown(table: list[dict], limit: int = 30) -> list[str]:
    """The compile table's largest `limit` rows and a total, as Markdown lines."""
    if not table:
        return []
    stages = ("type_inference", "lowering", "llvm", "other_passes", "cache_load")
    lines = ["", "Cold compile of every kernel, kernel by kernel (s; `llvm` is LLVM's optimisation and code "
             "generation; a kernel compiled while typing another has a row of its own):", "",
             "| kernel | signatures | type inference | lowering | llvm | other passes | total | cache load |",
             "|---|---|---|---|---|---|---|---|"]
    for row in table[:limit]:
        total = sum(row[s] for s in stages[:4])
        lines.append(f"| {row['kernel']} | {row['signatures']} | "
                     + " | ".join(f"{row[s]:.2f}" for s in stages[:4]) + f" | {total:.2f} | {row['cache_load']:.3f} |")
    sums = {s: sum(row[s] for row in table) for s in stages}
    lines.append(f"| all {len(table)} | {sum(r['signatures'] for r in table)} | "
                 + " | ".join(f"{sums[s]:.2f}" for s in stages[:4])
                 + f" | {sum(sums[s] for s in stages[:4]):.2f} | {sums['cache_load']:.3f} |")
    return lines
