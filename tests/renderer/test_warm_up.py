"""The warm-up compiles what the scene calls for: a scene without shadows loads or
compiles none of the kernels that build shadow maps (runtime/warmup.py); `crossrender
warm-up` readies every kernel, in worker processes with --jobs."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from crossrender.renderer.runtime.warmup import tiny_scene

ROOT = Path(__file__).resolve().parents[2]
SHADOW_MAP_KERNELS = ("candidate_rows", "light_nearness", "texel_planes", "two_nearest", "transparent_entries")

_RENDER = r"""
import json, sys
from crossrender import renderer, scenes
from crossrender.renderer import shadows
seen = {}
for name in sys.argv[1:]:
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    renderer.render(scene)
    seen[name] = {kernel: len(getattr(shadows, kernel).signatures) for kernel in %r}
print(json.dumps(seen))
""" % (SHADOW_MAP_KERNELS,)


def test_the_tiny_scene_casts_shadows_only_when_asked():
    assert "shadows" in tiny_scene(True).effects().enabled
    assert "shadows" not in tiny_scene(False).effects().enabled


def test_a_render_without_shadows_takes_no_shadow_map_kernel_and_one_with_them_every_one():
    shadowless, shadowed = "spheres-kd", "shadows-tinted-pane"  # its pane is transparent
    run = subprocess.run([sys.executable, "-c", _RENDER, shadowless, shadowed], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    seen = json.loads(run.stdout.strip().splitlines()[-1])
    assert set(seen[shadowless].values()) == {0}, seen[shadowless]
    assert all(count >= 1 for count in seen[shadowed].values()), seen[shadowed]


def test_the_warm_up_command_readies_every_kernel_and_names_the_cache(capsys):
    from crossrender.cli.commands import main
    from crossrender.renderer.runtime import kernel_cache

    assert main(["warm-up"]) == 0
    printed = capsys.readouterr().out
    assert "every kernel ready in" in printed and str(kernel_cache.cache_root()) in printed


def test_warm_up_refuses_fewer_than_one_job(capsys):
    from crossrender.cli.commands import EXIT_BAD_INPUT, main

    assert main(["warm-up", "--jobs", "0"]) == EXIT_BAD_INPUT
    assert "--jobs must be at least 1" in capsys.readouterr().err


@pytest.mark.slow_only
def test_workers_fill_an_empty_cache_that_then_compiles_nothing(tmp_path):
    cache, profile = tmp_path / "kernels", tmp_path / "profile.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CROSSRENDER_KERNEL_CACHE": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    run = subprocess.run([sys.executable, "-m", "crossrender.cli", "warm-up", "--jobs", "2"], capture_output=True,
                         text=True, env=env, cwd=ROOT, timeout=1800)
    assert run.returncode == 0, run.stderr[-2000:]
    run = subprocess.run([sys.executable, "-m", "crossrender.cli", "warm-up"], capture_output=True, text=True,
                         env={**env, "CROSSRENDER_COMPILE_PROFILE": str(profile)}, cwd=ROOT, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(profile.read_text())["compiles"] == 0


_ONE_SAMPLE = r"""
import json
from crossrender import renderer, scenes
from crossrender.renderer.fast import centre_fragments
from crossrender.renderer.stages import resolve_settings
scene = scenes.load(scenes.library_dir() / "abuffer-panes.toml")  # 16 samples
renderer.warm_up(resolve_settings(scene, method="abuffer"))
print(json.dumps([len(centre_fragments._chunked_centre_fragments_from.signatures),
                  len(centre_fragments.chunk_bounds.signatures)]))
"""


def test_the_warm_up_of_a_subsampling_method_readies_its_one_sample_kernels_too():
    """A render at one sample takes the A-buffer's own kernels (fast/centre_fragments.py),
    whatever the samples of the render that asked for the warm-up: none is left to
    compile inside a timed render."""
    run = subprocess.run([sys.executable, "-c", _ONE_SAMPLE], capture_output=True, text=True, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout.strip().splitlines()[-1]) == [1, 1]
