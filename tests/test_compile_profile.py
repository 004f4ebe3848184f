"""benchmarks/compile_profile.py charges Numba's compile time to the kernel compiling, by
stage, and times loads from the cache (never timed here: only which rows and columns fill)."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_TOY = "from numba import njit\n\n@njit(cache=True)\ndef inner(x):\n    return x + 1\n\n" \
       "@njit(cache=True)\ndef outer(x):\n    return inner(x) * 2\n"
_RUN = (
    "import json, sys\n"
    "from crossrender.benchmarks.compile_profile import CompileProfile\n"
    "profile = CompileProfile(); profile.install()\n"
    "import toy\n"
    "assert toy.outer(1) == 4\n"
    "print(json.dumps({'compiles': profile.compiles, 'rows': profile.rows()}))\n"
)


def _profile(folder: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT)])}
    env.pop("NUMBA_CACHE_DIR", None)
    run = subprocess.run([sys.executable, "-c", _RUN], capture_output=True, text=True, env=env, cwd=folder,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_a_cold_compile_is_charged_by_stage_and_a_warm_one_to_the_cache(tmp_path):
    (tmp_path / "toy.py").write_text(_TOY)
    cold = _profile(tmp_path)
    rows = {row["kernel"]: row for row in cold["rows"]}
    assert cold["compiles"] >= 2 and {"toy.outer", "toy.inner"} <= set(rows)
    for name in ("toy.outer", "toy.inner"):
        assert rows[name]["signatures"] == 1
        assert rows[name]["type_inference"] > 0 and rows[name]["lowering"] > 0 and rows[name]["llvm"] > 0
    warm = _profile(tmp_path)
    rows = {row["kernel"]: row for row in warm["rows"]}
    assert warm["compiles"] == 0
    assert rows["toy.outer"]["cache_load"] > 0 and rows["toy.outer"]["type_inference"] == 0


def test_the_command_line_writes_a_profile_when_asked(tmp_path):
    out = tmp_path / "profile.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CROSSRENDER_COMPILE_PROFILE": str(out)}
    run = subprocess.run([sys.executable, "-m", "crossrender.cli", "warm-up"], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    profile = json.loads(out.read_text())
    assert profile["command"] == ["warm-up"] and profile["exit"] == 0 and profile["seconds"] > 0
    kernels = {row["kernel"] for row in profile["kernels"]}
    # every kernel came from the cache or was compiled: either way the renderer's appear
    assert "renderer.scanline.scan_lines_of_table" in kernels and "comparisons.error_sums.error_pass" in kernels
