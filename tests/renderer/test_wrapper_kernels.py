"""A render compiles no kernel that only calls other kernels: Numba links a callee into
its caller and LLVM optimises the lot again, so such a wrapper costs a compile of
everything below it (the first-call costs record, docs/decisions/README.md)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_CHECK = """
import numba
from crossrender import renderer, scenes
from crossrender.renderer import shading
from crossrender.renderer.fast import banded_depth_buffer
scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
for threads in (1, 2):
    renderer.render(scene, "zbuffer", threads=threads)
print(isinstance(shading.shade_pixels, numba.core.dispatcher.Dispatcher), len(banded_depth_buffer.depth_buffer_into.overloads),
      len(banded_depth_buffer.draw_bands_float64.overloads), len(banded_depth_buffer.draw_bands.overloads), len(shading.shade_rows.overloads))
"""


def test_the_depth_buffer_and_its_shading_compile_no_wrapper():
    # a process of its own: other tests call depth_buffer_into directly
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-c", _CHECK], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    shade_pixels_is_kernel, wrapper, drawing, any_key_drawing, shading_rows = run.stdout.split()
    assert shade_pixels_is_kernel == "False"
    assert wrapper == "0"
    assert drawing == "1" and shading_rows == "1"  # what did run was compiled (or loaded) once
    assert any_key_drawing == "0"  # the default key has a drawing kernel of its own
