"""The command line: render writes images and a summary; bad input is one line and exit 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from crossrender.cli.commands import EXIT_BAD_INPUT, EXIT_OK, main
from crossrender.reports.images import read_exr

from crossrender import scenes

ROOT = Path(__file__).resolve().parents[2]


def test_render_a_bundled_scene_writes_images_and_a_summary(tmp_path, capsys):
    from crossrender.renderer import (
        _warm,  # the warm-up line shows only for kernels not yet warm in this process
    )

    path = scenes.library_dir() / "backface-polyhedron.toml"
    loaded = scenes.load(path)
    warmed = ("zbuffer", loaded.render.shading, False, 1, "fast")
    cold = (*warmed, True) not in _warm and (*warmed, "shadows" in loaded.effects().enabled) not in _warm
    code = main(["render", str(path), "-o", str(tmp_path / "out")])
    assert code == EXIT_OK
    printed = capsys.readouterr().out
    scene = scenes.load(path)
    for expected in (scene.name, f"{scene.camera.width} x {scene.camera.height}", f"{scene.triangle_count:,} in",
                     "culled", "fragments", "visibility", "total", "triangles/s"):
        assert expected in printed, expected
    assert ("warm-up" in printed) == cold
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    stem = written[0].split(".")[0]
    assert written == sorted([f"{stem}.exr", f"{stem}.png", f"{stem}.ids.png", f"{stem}.depth.png"])
    radiance = read_exr(tmp_path / "out" / f"{stem}.exr")
    assert radiance.shape == (scene.camera.height, scene.camera.width, 3)
    assert np.isfinite(radiance).all() and radiance.max() > 0


def test_render_by_bundled_name_with_method_and_shading(tmp_path, capsys):
    name = scenes.bundled_scenes()[0].stem
    code = main(["render", name, "-o", str(tmp_path), "--method", "zbuffer", "--shading", "gouraud"])
    assert code == EXIT_OK
    assert "shading gouraud" in capsys.readouterr().out


def test_render_with_the_abuffer_prints_its_fragments(tmp_path, capsys):
    assert main(["render", "abuffer-slivers", "-o", str(tmp_path)]) == EXIT_OK
    printed = capsys.readouterr().out
    assert "A-buffer: 16 samples per pixel" in printed and "fragments stored" in printed


def test_render_with_the_scanline_method_prints_its_coherence(tmp_path, capsys):
    code = main(["render", "scanline-fig-13-10", "-o", str(tmp_path), "--method", "scanline"])
    assert code == EXIT_OK
    printed = capsys.readouterr().out
    assert "method scanline" in printed
    assert "pixels filled without a depth calculation" in printed and "span splits" in printed


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: no second thread to shade on")
def test_render_draws_and_shades_on_threads_and_says_so(tmp_path, capsys):
    assert main(["render", "cornell-box", "-o", str(tmp_path), "--threads", "2"]) == EXIT_OK
    assert "(2 threads)" in capsys.readouterr().out


@pytest.mark.parametrize("threads", ["0", "999"])
def test_a_thread_count_out_of_range_is_one_line_of_bad_input(tmp_path, capsys, threads):
    out_dir = tmp_path / "out"
    assert main(["render", "cornell-box", "-o", str(out_dir), "--threads", threads]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and f"threads = {threads}" in lines[0], captured.err
    assert not out_dir.exists()


BAD = [
    ('name = "x"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nfov = 45\n', "camera.fov"),
    ('name = "x"\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nnear = 0\n', "camera.near"),
    ('name = "x"\n[camera]\neye = [0, nan, 5]\ntarget = [0, 0, 0]\n', "camera.eye"),
]


@pytest.mark.parametrize("text, field", BAD)
def test_bad_input_is_one_line_naming_file_and_field_and_exit_2(tmp_path, capsys, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out_dir = tmp_path / "out"
    code = main(["render", str(path), "-o", str(out_dir)])
    assert code == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert str(path) in lines[0] and field in lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert not out_dir.exists(), "nothing is written for bad input"


def test_missing_scene_file_is_bad_input(tmp_path, capsys):
    code = main(["render", str(tmp_path / "nowhere.toml")])
    assert code == EXIT_BAD_INPUT
    assert "nowhere.toml" in capsys.readouterr().err


def test_unknown_option_value_is_bad_input(tmp_path, capsys):
    code = main(["render", str(scenes.bundled_scenes()[0]), "-o", str(tmp_path / "o"), "--shading", "glossy"])
    assert code == EXIT_BAD_INPUT
    assert "shading" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_scenes_lists_every_bundled_scene(capsys):
    assert main(["scenes"]) == EXIT_OK
    printed = capsys.readouterr().out
    for path in scenes.bundled_scenes():
        assert scenes.load(path).name in printed


def test_console_script_exit_code_reaches_the_shell(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nunknown_key = 1\n[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\n')
    result = subprocess.run(
        [sys.executable, "-m", "crossrender.cli", "render", str(bad)],
        capture_output=True, text=True, cwd=tmp_path, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == EXIT_BAD_INPUT, result.stderr
    assert "unknown_key" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_crash_in_a_renderer_is_exit_code_3_with_one_line(tmp_path, capsys, monkeypatch):
    from crossrender import renderer

    def explode(*args, **kwargs):
        raise RuntimeError("kernel fell over")

    monkeypatch.setattr(renderer, "render", explode)
    code = main(["render", "backface-polyhedron", "-o", str(tmp_path / "o")])
    assert code == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("crossrender crashed: RuntimeError: kernel fell over (traceback in ")
    assert not (tmp_path / "o").exists()
    written = Path(err[0].rsplit("(traceback in ", 1)[1].rstrip(")"))
    assert "kernel fell over" in written.read_text() and "Traceback" in written.read_text()
    written.unlink()


def _raising(error):
    def render(*args, **kwargs):
        raise error
    return render


@pytest.mark.parametrize("error", [ValueError("operands could not be broadcast together"),
                                   TypeError("unsupported operand"), NotImplementedError("not yet")],
                         ids=["value-error", "type-error", "not-implemented"])
@pytest.mark.parametrize("command", ["render", "compare"])
def test_a_renderer_bug_is_a_crash_not_bad_input(tmp_path, capsys, monkeypatch, error, command):
    from crossrender.scenes.frame import FrameError

    from crossrender import renderer

    monkeypatch.setattr(renderer, "render", _raising(error))
    args = ["render", "backface-polyhedron", "-o", str(tmp_path / "o")] if command == "render" else \
        ["compare", "backface-polyhedron", "--methods", "zbuffer", "--against", "embree", "--out", str(tmp_path / "o")]
    assert main(args) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "crossrender crashed" in err[0]
    Path(err[0].rsplit("(traceback in ", 1)[1].rstrip(")")).unlink()
    monkeypatch.setattr(renderer, "render", _raising(FrameError("depth holds NaN")))
    assert main(args) == 3
    err = capsys.readouterr().err.strip().splitlines()
    Path(err[0].rsplit("(traceback in ", 1)[1].rstrip(")")).unlink()


def test_bad_input_is_one_base_class():
    from crossrender.comparisons.sweep import SweepError
    from crossrender.references.mitsuba.translate import MitsubaUnsupported
    from crossrender.renderer.abuffer import FragmentMemoryError
    from crossrender.renderer.shadows import ShadowMemoryError
    from crossrender.reports.write import ReportPathError
    from crossrender.runs.cache import CacheError
    from crossrender.runs.suite import SuiteError
    from crossrender.scenes import BadInput, SceneError
    from crossrender.scenes.frame import FrameError

    for error in (SceneError, SuiteError, SweepError, CacheError, FragmentMemoryError, ShadowMemoryError,
                  MitsubaUnsupported, ReportPathError):
        assert issubclass(error, BadInput), error
    assert not issubclass(FrameError, BadInput)


@pytest.mark.parametrize("args, says", [
    (["compare", "backface-polyhedron", "--methods", ""], "--methods"),
    (["compare", "backface-polyhedron", "--against", "nothing"], "--against"),
    (["render", "backface-polyhedron", "--shading", "wobbly"], "shading"),
])
def test_usage_errors_of_compare_and_render_exit_2(tmp_path, capsys, args, says):
    assert main(args + ["--out" if args[0] == "compare" else "-o", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


@pytest.mark.parametrize("table, field", [
    ("[tolerances]\nmitsuba = 0.5\n", "tolerances.mitsuba"),
    ("[tolerances]\nradiance_rel_p99_9 = 1e-3\n", "tolerances.radiance_rel_p99_9"),
    ("[tolerances.embree]\nvisibility_agrement = 0.9\n", "tolerances.embree.visibility_agrement"),
])
def test_bad_tolerances_fail_at_load_naming_the_field(tmp_path, capsys, table, field):
    path = tmp_path / "s.toml"
    path.write_text((scenes.library_dir() / "backface-polyhedron.toml").read_text() + "\n" + table)
    assert main(["compare", str(path), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}: {field}: ")
    assert not (tmp_path / "o").exists()


def test_usage_errors_are_bad_input(capsys):
    assert main(["render", "--no-such-option"]) == EXIT_BAD_INPUT


def test_doctor_reports_versions_and_the_mitsuba_variant(capsys):
    assert main(["doctor"]) == EXIT_OK
    printed = capsys.readouterr().out
    for expected in ("numpy", "numba", "embreex", "mitsuba variant", "libLLVM"):
        assert expected in printed
    assert "llvm_ad_rgb" in printed or "scalar_rgb" in printed


def test_off_a_terminal_the_verdict_table_is_printed_whole(tmp_path, capsys):
    code = main(["compare", "coloured-lights", "--set", "camera.width=40", "--set", "camera.height=30",
                 "--methods", "zbuffer", "--out", str(tmp_path / "o")])
    assert code in (0, 1)
    out = capsys.readouterr().out
    assert "…" not in out
    rows = [line for line in out.splitlines() if line.startswith("zbuffer without shadows  ") and "mitsuba" in line]
    assert rows and all(line.split()[-1] in ("pass", "fail", "reported") for line in rows), out
    assert any("mitsuba center built-ins" in line for line in rows)


@pytest.mark.parametrize("method", ["zbuffer", "scanline", "abuffer"])
def test_render_with_the_textbook_kernel_says_so_and_writes_the_fast_kernels_images(tmp_path, capsys, method):
    from crossrender.reports.images import read_exr

    for kernel in ("fast", "textbook"):
        code = main(["render", "spheres-kd", "--method", method, "--kernel", kernel, "-o", str(tmp_path / kernel)])
        assert code == EXIT_OK
        assert f"kernel {kernel}" in capsys.readouterr().out
    fast, textbook = (read_exr(next((tmp_path / k).glob("*.exr"))) for k in ("fast", "textbook"))
    np.testing.assert_array_equal(fast, textbook)
