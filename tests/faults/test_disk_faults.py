"""A suite whose output folder fills up or turns read-only halfway: the run stops with one
line naming the folder (exit 3), no result file is half-written (every result.json
there parses, no temporary file is left), and the results written before stay readable.

Root ignores permission bits, so chmod proves nothing here: the faults are a real
tmpfs too small for the run (where this machine lets the test mount one), a file-size
limit (RLIMIT_FSIZE) on the suite and its workers, and EROFS or ENOSPC injected into
the writer's file calls."""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.llvm import needs_llvm

from .resized import resized_scene

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow,
              needs_llvm]


@pytest.fixture(scope="module")
def scene_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scenes")
    resized_scene(folder, "blue-surface", 16, 12)  # first, small: its results fit
    resized_scene(folder, "spheres-kd", 20, 8)
    resized_scene(folder, "warn-studio", 320, 240)  # its images do not
    return folder


def _suite_args(folder: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "crossrender.cli", "suite", str(folder), "--out", str(out), "--jobs", "1",
            "--methods", "zbuffer", "--against", "embree"]


def _check_left_behind(out: Path) -> list[Path]:
    """The result files there, each whole; no temporary file anywhere below `out`."""
    temporary = [p for p in out.rglob(".*") if p.is_file()]
    assert not temporary, f"temporary files left behind: {temporary}"
    results = list(out.rglob("result.json"))
    for path in results:
        json.loads(path.read_text())
    return results


def _stopped_with_one_line(run: subprocess.CompletedProcess, folder: Path) -> None:
    assert run.returncode == 3, run.stdout[-2000:] + run.stderr[-2000:]
    lines = [line for line in run.stderr.strip().splitlines() if "cannot write" in line]
    assert len(lines) == 1 and str(folder) in lines[0], run.stderr[-2000:]
    assert "Traceback" not in run.stderr


def test_a_file_size_limit_in_the_workers_stops_the_suite(scene_folder, tmp_path):
    out = tmp_path / "out"
    limit = 48 * 1024  # the small scenes' files fit; warn-studio's EXR does not

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    run = subprocess.run(_suite_args(scene_folder, out), cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                         capture_output=True, text=True, timeout=600, preexec_fn=limited)
    _stopped_with_one_line(run, out / "scenes" / "warn-studio")
    results = _check_left_behind(out)
    assert {p.parent.name for p in results} >= {"blue-surface"}, "the results written before stay"


def _mount_tmpfs(target: Path, size: str) -> bool:
    target.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(target)],
                              capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def test_a_full_tmpfs_stops_the_suite(scene_folder, tmp_path):
    out = tmp_path / "small-disk"
    if not _mount_tmpfs(out, "400k"):
        pytest.skip("cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)")
    try:
        run = subprocess.run(_suite_args(scene_folder, out), cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                             capture_output=True, text=True, timeout=600)
        assert run.returncode == 3, run.stdout[-2000:] + run.stderr[-2000:]
        line = [line for line in run.stderr.strip().splitlines() if "cannot write" in line]
        assert len(line) == 1 and str(out) in line[0] and "No space left" in line[0], run.stderr[-2000:]
        results = _check_left_behind(out)
        assert results, "the results written before the disk filled stay"
    finally:
        subprocess.run(["umount", "-l", str(out)], capture_output=True, timeout=30)


@pytest.mark.parametrize("error", [errno.EROFS, errno.ENOSPC], ids=["read-only", "full"])
def test_an_unwritable_report_stops_the_suite_and_keeps_the_results(scene_folder, tmp_path, monkeypatch, capsys,
                                                                      error):
    from crossrender.cli.commands import main
    from crossrender.files import atomic

    real = atomic.write_atomically

    def failing(path, write):
        if Path(path).name in ("suite.json", "summary.md", "report.html", "junit.xml"):
            def partial(tmp):
                write(tmp)
                raise OSError(error, os.strerror(error))
            return real(path, partial)
        return real(path, write)

    monkeypatch.setattr(atomic, "write_atomically", failing)
    out = tmp_path / "out"
    code = main(["suite", str(scene_folder), "--out", str(out), "--jobs", "1", "--methods", "zbuffer",
                 "--against", "embree"])
    assert code == 3
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "cannot write" in line]
    assert len(lines) == 1 and str(out) in lines[0] and os.strerror(error) in lines[0]
    results = _check_left_behind(out)
    assert len(results) == 3 and not (out / "suite.json").exists()
