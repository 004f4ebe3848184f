"""A suite under faults: a worker killed mid-scene, a worker past --timeout, the suite's
own process stopped by SIGTERM or killed. In each case every finished scene's result is
intact, no process of the suite is left (checked by its process group), no marker stays
behind, and --resume then finishes the rest to what an uninterrupted run gives."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.llvm import needs_llvm

from .resized import resized_scene

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow,
              needs_llvm]

# what must differ between an interrupted-then-resumed run and an uninterrupted one
DIFFERING = {"timings", "warmup", "wall_seconds", "harness_seconds", "harness_stages", "harness_background",
             "resumed", "reference_cache_hits", "reference_renders", "cache", "worker", "traceback"}


@pytest.fixture(scope="module")
def scene_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scenes")
    resized_scene(folder, "spheres-kd", 80, 20)
    resized_scene(folder, "blue-surface", 32, 24)
    resized_scene(folder, "warn-studio", 640, 480)  # long enough to be interrupted mid-run
    return folder


def _interrupt_by_default() -> None:
    # a run started in the background by a shell without job control inherits SIGINT
    # ignored, and Python then keeps it ignored; a user's Ctrl-C finds it at its default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(folder: Path, out: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "crossrender.cli", "suite", str(folder), "--out", str(out),
                             "--jobs", "2", "--methods", "zbuffer,abuffer", "--against", "embree", *extra], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_interrupt_by_default)


def _run(folder: Path, out: Path, *extra) -> subprocess.CompletedProcess:
    process = _start(folder, out, *extra)
    stdout, stderr = process.communicate(timeout=600)
    _no_process_left(process.pid)
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def _group(pgid: int) -> list[int]:
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                members.append(int(entry.name))
    return members


def _no_process_left(pgid: int, within: float = 10.0) -> None:
    deadline = time.monotonic() + within
    while _group(pgid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _group(pgid), f"processes of the suite left behind: {_group(pgid)}"


def _wait_for_marker(out: Path, scene: str) -> dict:
    marker = out / "scenes" / scene / ".running"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            return json.loads(marker.read_text())
        except (OSError, ValueError):
            time.sleep(0.05)
    raise AssertionError("the worker never started")


def _normalised(path: Path) -> dict:
    def strip(node):
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if k not in DIFFERING and "seconds" not in k}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node
    return strip(json.loads(path.read_text()))


def _finished(out: Path) -> dict[str, str]:
    """Each scene folder's result.json, as text, where one is there."""
    return {d.name: (d / "result.json").read_text() for d in (out / "scenes").iterdir() if (d / "result.json").exists()}


def _markers(out: Path) -> list[Path]:
    return list((out / "scenes").glob("*/.running"))


@pytest.fixture(scope="module")
def uninterrupted(scene_folder, tmp_path_factory):
    whole = tmp_path_factory.mktemp("whole")
    run = _run(scene_folder, whole)
    assert run.returncode == 0, run.stdout + run.stderr
    return _normalised(whole / "suite.json")


def _resume_and_compare(scene_folder, out, before: dict, uninterrupted: dict) -> None:
    for name, text in before.items():  # finished results are intact: they parse
        json.loads(text)
    resumed = _run(scene_folder, out, "--resume")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert not _markers(out)
    assert _normalised(out / "suite.json") == uninterrupted


def test_a_worker_killed_mid_scene(scene_folder, tmp_path, uninterrupted):
    out = tmp_path / "out"
    process = _start(scene_folder, out)
    marker = _wait_for_marker(out, "warn-studio")
    time.sleep(1.0)
    os.kill(marker["pid"], signal.SIGKILL)
    process.communicate(timeout=600)
    assert process.returncode == 3
    _no_process_left(process.pid)
    assert not _markers(out)
    before = _finished(out)
    assert "killed by signal SIGKILL" in json.loads(before["warn-studio"])["error"]
    _resume_and_compare(scene_folder, out, before, uninterrupted)


def test_a_worker_past_the_timeout(scene_folder, tmp_path, uninterrupted):
    out = tmp_path / "out"
    run = _run(scene_folder, out, "--timeout", "2")
    assert run.returncode == 3, run.stdout + run.stderr
    assert not _markers(out)
    before = _finished(out)
    assert json.loads(before["warn-studio"])["error"].startswith("timed out after 2 s")
    _resume_and_compare(scene_folder, out, before, uninterrupted)


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_the_suite_stopped_by_a_signal_stops_its_workers(scene_folder, tmp_path, uninterrupted, stop):
    out = tmp_path / "out"
    process = _start(scene_folder, out)
    _wait_for_marker(out, "warn-studio")
    time.sleep(1.0)
    process.send_signal(stop)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + stop, stdout + stderr
    assert f"stopped by {signal.Signals(stop).name}" in stderr and len(stderr.strip().splitlines()) >= 1
    _no_process_left(process.pid)
    assert not _markers(out)
    _resume_and_compare(scene_folder, out, _finished(out), uninterrupted)


def test_workers_of_a_killed_suite_exit_and_resume_takes_over(scene_folder, tmp_path, uninterrupted):
    out = tmp_path / "out"
    process = _start(scene_folder, out)
    _wait_for_marker(out, "warn-studio")
    time.sleep(1.0)
    process.kill()  # SIGKILL: no handler runs in the suite's process
    process.communicate(timeout=60)
    _no_process_left(process.pid)  # its workers saw their parent go, and exited
    assert _markers(out), "a killed suite cannot remove its markers: resume must take them as stale"
    _resume_and_compare(scene_folder, out, _finished(out), uninterrupted)


def test_a_resume_refuses_while_another_run_renders_the_same_scene(scene_folder, tmp_path):
    out = tmp_path / "out"
    process = _start(scene_folder, out)
    try:
        _wait_for_marker(out, "warn-studio")
        second = subprocess.run([sys.executable, "-m", "crossrender.cli", "suite", str(scene_folder), "--out",
                                 str(out), "--resume", "--methods", "zbuffer,abuffer", "--against", "embree"],
                                cwd=ROOT,
                                env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                                timeout=120)
        assert second.returncode == 2 and "is being rendered by process" in second.stderr, second.stderr
    finally:
        process.send_signal(signal.SIGTERM)
        process.communicate(timeout=120)
    _no_process_left(process.pid)
