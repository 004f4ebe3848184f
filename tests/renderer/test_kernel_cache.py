"""renderer.kernel_cache: a kernel cached before an edit of a file it calls into is not
run after the edit."""

import os
import subprocess
import sys
from pathlib import Path

from crossrender.renderer.runtime import kernel_cache

from crossrender import renderer

ROOT = Path(__file__).resolve().parents[2]

# A package shaped like the renderer: a cached kernel in one file calls a kernel of
# another, and the package drops stale kernels when it is imported.
_PACKAGE = {
    "__init__.py": (
        "from pathlib import Path\n"
        "from crossrender.renderer.runtime.kernel_cache import cache_directory, drop_stale_kernels\n"
        "from .outer import outer\n"
        "dropped = drop_stale_kernels(Path(__file__).parent, [cache_directory(outer)])\n"
    ),
    "outer.py": (
        "from numba import njit\nfrom .inner import inner\n\n@njit(cache=True)\ndef outer():\n    return inner()\n"
    ),
    "inner.py": "from numba import njit\n\n@njit(cache=True)\ndef inner():\n    return 1\n",
}


def _run(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    env.pop("NUMBA_CACHE_DIR", None)
    run = subprocess.run([sys.executable, "-c", "import edited; print(edited.outer(), edited.dropped)"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    value, dropped = run.stdout.split()
    return int(value), dropped == "True"


def test_an_edit_of_a_called_file_reaches_the_cached_kernel(tmp_path):
    package = tmp_path / "edited"
    package.mkdir()
    for name, text in _PACKAGE.items():
        (package / name).write_text(text)
    assert _run(tmp_path) == (1, True)  # no stamp yet
    assert _run(tmp_path) == (1, False)  # loaded from the cache, as before any edit
    assert list((package / "__pycache__").glob("outer.outer-*.nbi"))
    # outer.py is untouched, so Numba alone would load outer's cached code and return 1
    (package / "inner.py").write_text(_PACKAGE["inner.py"].replace("return 1", "return 2"))
    assert _run(tmp_path) == (2, True)
    assert _run(tmp_path) == (2, False)


def _crossrender_kernels():
    """Every cached kernel of the renderer and the comparisons, by module and name."""
    import importlib
    import pkgutil

    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    import crossrender.comparisons

    found = {}
    for package in (renderer, crossrender.comparisons):
        for info in pkgutil.walk_packages(package.__path__, f"{package.__name__}."):
            module = importlib.import_module(info.name)
            for name, value in vars(module).items():
                if isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name \
                        and not isinstance(value._cache, NullCache):
                    found[f"{info.name}.{name}"] = value
    return found


def test_every_kernel_is_filed_under_its_parts_sources_digest():
    assert renderer.CONTENT_KEYED_CACHE, "the content-keyed kernel cache is not in use (kernel_cache.install)"
    kernels = _crossrender_kernels()
    assert len(kernels) > 50
    root = kernel_cache.cache_root()
    for name, kernel in kernels.items():
        part = name.split(".")[1]
        assert type(kernel._cache._impl.locator) is kernel_cache.locator_in_use(), name
        digest = kernel_cache.sources_digest(kernel_cache.PARTS_ROOT / part)
        source = Path(kernel.py_func.__code__.co_filename).parent.relative_to(kernel_cache.PARTS_ROOT / part)
        assert kernel_cache.cache_directory(kernel) == root / f"crossrender-{part}-{digest[:20]}" / source, name
        assert kernel._cache._impl.locator.get_source_stamp() == (f"crossrender-{part}-{digest[:20]}", kernel.__module__)


def test_every_folder_with_cached_kernels_is_stamped_in_the_fallback():
    package = Path(renderer.__file__).parent
    folders = {path.parent.relative_to(package.parent).as_posix() for path in package.rglob("*.py")
               if "cache=True" in path.read_text()}
    assert folders == set(renderer.KERNEL_FOLDERS)


def test_the_digest_changes_with_any_source_and_only_then(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    first = kernel_cache.sources_digest(tmp_path)
    assert kernel_cache.sources_digest(tmp_path) == first
    (tmp_path / "notes.txt").write_text("not a source")
    assert kernel_cache.sources_digest(tmp_path) == first
    (tmp_path / "b.py").write_text("y = 3\n")
    assert kernel_cache.sources_digest(tmp_path) != first
    second = kernel_cache.sources_digest(tmp_path)
    (tmp_path / "fast").mkdir()
    (tmp_path / "fast" / "lanes.py").write_text("z = 1\n")  # a sub-package's source counts too
    third = kernel_cache.sources_digest(tmp_path)
    assert third != second
    (tmp_path / "fast" / "lanes.py").write_text("z = 2\n")
    assert kernel_cache.sources_digest(tmp_path) != third


def test_kernels_compiled_under_another_import_name_are_dropped(tmp_path):
    package, cache = tmp_path / "package", tmp_path / "cache"
    package.mkdir()
    cache.mkdir()
    (package / "a.py").write_text("x = 1\n")
    assert kernel_cache.drop_stale_kernels(package, [cache], "crossrender.renderer")
    (cache / "a.f-1.py311.nbi").write_text("compiled under crossrender.renderer")
    assert not kernel_cache.drop_stale_kernels(package, [cache], "crossrender.renderer")
    assert (cache / "a.f-1.py311.nbi").exists()
    # the same sources imported as a top-level `renderer`: its kernels name other modules
    assert kernel_cache.drop_stale_kernels(package, [cache], "renderer")
    assert not (cache / "a.f-1.py311.nbi").exists()


def test_an_untested_numba_falls_back_to_its_own_locators_with_a_warning(tmp_path):
    code = (
        "import warnings, numba\n"
        "numba.__version__ = '0.99.0'\n"
        "with warnings.catch_warnings(record=True) as seen:\n"
        "    warnings.simplefilter('always')\n"
        "    from crossrender import renderer\n"
        "from crossrender.renderer.runtime import kernel_cache\n"
        "kernel = renderer.scanline.scan_lines\n"
        "print(renderer.CONTENT_KEYED_CACHE, type(kernel._cache._impl.locator).__name__,\n"
        "      (kernel_cache.cache_directory(kernel) / kernel_cache.STAMP).is_file(),\n"
        "      any('Numba 0.99.0' in str(w.message) for w in seen))\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    # Numba's own locator under NUMBA_CACHE_DIR, and the fallback's stamp beside its kernels
    assert run.stdout.split() == ["False", "UserProvidedCacheLocator", "True", "True"]


_TOY = "from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x * 2\n\n" \
       "@njit(cache=True)\ndef g():\n    return 3\n"
_CALLS = (
    "import json, sys\n"
    "from numba.core import event\n"
    "compiled = []\n"
    "class Count(event.Listener):\n"
    "    def on_start(self, e):\n"
    "        compiled.append(e.data['dispatcher'].py_func.__name__)\n"
    "    def on_end(self, e):\n"
    "        pass\n"
    "event.register('numba:compile', Count())\n"
    "import toy\n"
    "for call in sys.argv[1:]:\n"
    "    eval(call)\n"
    "hits = sum(sum(k.stats.cache_hits.values()) for k in (toy.f, toy.g))\n"
    "print(json.dumps({'compiled': compiled, 'hits': hits}))\n"
)


def _toy_calls(folder: Path, cache: Path, *calls: str) -> dict:
    import json

    env = {**os.environ, "PYTHONPATH": str(folder), "NUMBA_CACHE_DIR": str(cache)}
    run = subprocess.run([sys.executable, "-c", _CALLS, *calls], capture_output=True, text=True, env=env,
                         cwd=folder, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_caches_filled_by_separate_processes_merge_into_one_that_compiles_nothing(tmp_path):
    (tmp_path / "toy.py").write_text(_TOY)
    first, second, merged = tmp_path / "first", tmp_path / "second", tmp_path / "merged"
    assert _toy_calls(tmp_path, first, "toy.f(1)", "toy.g()")["compiled"] == ["f", "g"]
    assert _toy_calls(tmp_path, second, "toy.f(1.5)", "toy.g()")["compiled"] == ["f", "g"]
    # f for int64 and for float64, g once: the second g is already there
    assert kernel_cache.merge_caches([first, second], merged) == 3
    assert kernel_cache.merge_caches([first, second], merged) == 0
    seen = _toy_calls(tmp_path, merged, "toy.f(1)", "toy.f(1.5)", "toy.g()")
    assert seen == {"compiled": [], "hits": 3}
