"""A kernel cache filled by one clone serves a clone of the same sources at another path,
with fresh modification times, without compiling; an edit of a kernel, or of a file it
inlines, still compiles afresh (renderer/runtime/kernel_cache.py).

Compiling is counted by Numba itself: its "numba:compile" events and its dispatchers'
cache hit and miss counters, never by timing."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from crossrender import renderer
from crossrender.renderer.runtime import kernel_cache

ROOT = Path(__file__).resolve().parents[2]
# what a render needs of the source tree (the parts a renderer imports, and the package)
CLONED = ("crossrender", "files", "scenes", "renderer")

# Runs in the clone: counts Numba's compile events and its dispatchers' cache hits and
# misses over every kernel of the renderer while `warm_up` (every method and mode) runs.
# With STOP_AT_FIRST_COMPILE it reports the first kernel compiled and stops there.
_COUNT = r"""
import importlib, json, os, pkgutil, sys
from numba.core import event
from numba.core.registry import CPUDispatcher
compiled = []
class Count(event.Listener):
    def on_start(self, e):
        compiled.append(e.data["dispatcher"].py_func.__qualname__)
        if os.environ.get("STOP_AT_FIRST_COMPILE"):
            print(json.dumps({"first_compiled": compiled[0]}), flush=True)
            os._exit(0)
    def on_end(self, e):
        pass
event.register("numba:compile", Count())
from crossrender import renderer
renderer.warm_up()
hits = misses = 0
for info in pkgutil.walk_packages(renderer.__path__, "crossrender.renderer."):
    for value in vars(importlib.import_module(info.name)).values():
        if isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name:
            hits += sum(value.stats.cache_hits.values())
            misses += sum(value.stats.cache_misses.values())
print(json.dumps({"compiled": compiled, "hits": hits, "misses": misses, "renderer": renderer.__file__,
                  "keyed": renderer.CONTENT_KEYED_CACHE}))
"""


def _clone(destination: Path) -> Path:
    """A copy of the sources a render needs, every file with a fresh modification time
    (as a fresh checkout has), and no cache of any kind."""
    for part in CLONED:
        shutil.copytree(ROOT / part, destination / part, copy_function=shutil.copyfile,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return destination


def _warm_up_in(clone: Path, cache: Path, stop_at_first_compile: bool = False) -> dict:
    env = {**os.environ, "PYTHONPATH": str(clone), kernel_cache.ENVIRONMENT: str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    if stop_at_first_compile:
        env["STOP_AT_FIRST_COMPILE"] = "1"
    run = subprocess.run([sys.executable, "-c", _COUNT], capture_output=True, text=True, env=env, cwd=clone,
                         timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def _filled_cache() -> Path:
    """The cache this test session uses, with every kernel `warm_up` compiles for the
    checkout's sources (this process compiles or loads them now, if it has not)."""
    renderer.warm_up()
    return kernel_cache.cache_root()


def test_a_clone_at_another_path_loads_every_kernel_without_compiling(tmp_path):
    cache = _filled_cache()
    clone = _clone(tmp_path / "another" / "clone")
    seen = _warm_up_in(clone, cache)
    assert Path(seen["renderer"]).is_relative_to(clone), "the clone imported another copy of the renderer"
    assert seen["keyed"]
    assert seen["compiled"] == [], f"compiled in the clone: {seen['compiled'][:5]}"
    assert seen["misses"] == 0
    assert seen["hits"] >= 20  # every top-level kernel of every method came from the cache


@pytest.mark.parametrize("edited, line", [
    # a kernel's own source
    ("renderer/scanline.py", "\n\ndef _an_edit():\n    return 1\n"),
    # a file of scalar helpers the depth buffer's kernels inline, and nothing of its own cached
    ("renderer/raster.py", "\n\ndef _an_edit():\n    return 1\n"),
    # a fast path's intrinsics, in a sub-package
    ("renderer/fast/span_depth_test.py", "\n\ndef _an_edit():\n    return 1\n"),
])
def test_an_edit_of_a_kernel_or_of_what_it_inlines_compiles_afresh(tmp_path, edited, line):
    cache = _filled_cache()
    clone = _clone(tmp_path / "edited")
    with open(clone / edited, "a") as source:
        source.write(line)
    seen = _warm_up_in(clone, cache, stop_at_first_compile=True)
    assert seen.get("first_compiled"), "an edited clone loaded the kernels compiled before the edit"


@pytest.mark.slow_only
def test_a_cache_filled_by_one_temporary_clone_serves_another(tmp_path):
    cache = tmp_path / "kernel-cache"
    first = _warm_up_in(_clone(tmp_path / "first"), cache)
    assert first["compiled"] and first["misses"] > 0
    second = _warm_up_in(_clone(tmp_path / "second" / "elsewhere"), cache)
    assert second["compiled"] == [] and second["misses"] == 0 and second["hits"] > 0
