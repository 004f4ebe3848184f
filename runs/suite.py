"""A suite: `compare` on every scene of a folder or a suite file, each in its own process.

One worker process per scene, so that a crash in a native library (a segfault in
Embree, Dr.Jit or a Numba kernel) or a scene that runs past its time limit is recorded
as that scene's error while the others still run. A worker writes its Result (and its
images) into `OUT/scenes/<slug>/` atomically (temporary file, then rename) as soon as it
finishes, so an interrupted suite loses nothing that finished, and `resume` skips every
scene whose stored result is still valid: the same scene content (the loaded scene and
every file it read, hashed), the same sources of crossrender (digests.py), the same
library versions and the same comparison settings.

While a scene runs, `OUT/scenes/<slug>/.running` holds its worker's process id.

A suite file (TOML) lists scenes and the comparison settings for all of them:

    name = "nightly"
    scenes = ["../scenes/library/cornell-box.toml", "extra/*.toml"]  # relative to the file; globs allowed
    methods = ["zbuffer", "scanline"]   # default: zbuffer, scanline, abuffer
    references = ["embree", "mitsuba"]  # default: both
    timeout = 600                       # seconds per scene
    mitsuba_spp = 16
    flip = "primary"
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import time
import tomllib
from pathlib import Path
from typing import Callable

import numpy as np
from crossrender.comparisons.digests import RESULT_SOURCES, scene_digest, source_digest  # noqa: F401 - scene_digest re-exported
from crossrender.comparisons.harness import (
    DEFAULT_AREA_SPP,
    DEFAULT_METHODS,
    DEFAULT_REFERENCES,
    FLIP_POLICIES,
    provenance,
)
from crossrender.comparisons.machine import library_versions
from crossrender.comparisons.result import Result
from crossrender.files.atomic import write_text_atomically
from crossrender.scenes.errors import BadInput

from .scene_comparison import OUTPUT_ERRNOS, _error_result, compare_scene  # noqa: F401 - used by the workers

SUITE_SCHEMA_VERSION = 1
DEFAULT_TIMEOUT = 900.0
SUITE_KEYS = {"name", "scenes", "methods", "references", "timeout", "mitsuba_spp", "flip", "repeats"}


class SuiteError(BadInput):
    """A suite file or folder that cannot be run: names the file and the field."""


@dataclasses.dataclass
class SuiteSpec:
    name: str
    scene_paths: list[Path]
    methods: tuple[str, ...] = DEFAULT_METHODS
    references: tuple[str, ...] = DEFAULT_REFERENCES
    timeout: float = DEFAULT_TIMEOUT
    mitsuba_spp: int = DEFAULT_AREA_SPP
    flip: str = "primary"
    repeats: int = 1
    cache: str | None = None  # a reference-render cache folder shared by every worker

    def settings(self) -> dict:
        return {"methods": list(self.methods), "references": list(self.references), "mitsuba_spp": self.mitsuba_spp,
                "flip": self.flip, "repeats": self.repeats}


def spec_from(source: str | os.PathLike | None, **overrides) -> SuiteSpec:
    """The suite a folder (every *.toml and *.xml in it, sorted), a suite file, or None
    (the bundled library) describes; `overrides` (non-None) replace its settings."""
    from crossrender import scenes

    if source is None:
        spec = SuiteSpec("bundled library", list(scenes.bundled_scenes()))
    else:
        path = Path(source)
        if path.is_dir():
            found = sorted(list(path.glob("*.toml")) + list(path.glob("*.xml")))
            if not found:
                raise SuiteError(f"{path}: no scene files (*.toml, *.xml) in this folder")
            spec = SuiteSpec(path.name, found)
        elif path.is_file():
            spec = _read_suite_file(path)
        else:
            raise SuiteError(f"{path}: no such suite file or folder")
    for key, value in overrides.items():
        if value is not None:
            setattr(spec, key, tuple(value) if key in ("methods", "references") else value)
    _validate(spec, str(source) if source is not None else "bundled library")
    return spec


def _read_suite_file(path: Path) -> SuiteSpec:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise SuiteError(f"{path}: cannot read: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise SuiteError(f"{path}: not valid TOML: {err}") from None
    unknown = sorted(set(data) - SUITE_KEYS)
    if unknown:
        raise SuiteError(f"{path}: {unknown[0]}: unknown key (known: {', '.join(sorted(SUITE_KEYS))})")
    entries = data.get("scenes")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, str) for e in entries):
        raise SuiteError(f"{path}: scenes: expected a non-empty list of paths")
    found: list[Path] = []
    for entry in entries:
        pattern = str((path.parent / entry)) if not Path(entry).is_absolute() else entry
        matches = sorted(Path(p) for p in glob.glob(pattern))
        if not matches:
            raise SuiteError(f"{path}: scenes: {entry!r} matches no file")
        found += [m for m in matches if m not in found]
    spec = SuiteSpec(str(data.get("name", path.stem)), found)
    for key in ("methods", "references"):
        if key in data:
            if not isinstance(data[key], list) or not all(isinstance(v, str) for v in data[key]):
                raise SuiteError(f"{path}: {key}: expected a list of names")
            setattr(spec, key, tuple(data[key]))
    for key, kind in (("timeout", (int, float)), ("mitsuba_spp", int), ("repeats", int), ("flip", str)):
        if key in data:
            if not isinstance(data[key], kind) or isinstance(data[key], bool):
                raise SuiteError(f"{path}: {key}: expected {'a number' if kind != str else 'a string'}")
            setattr(spec, key, data[key])
    _validate(spec, str(path))
    return spec


def _validate(spec: SuiteSpec, where: str) -> None:
    from crossrender import renderer

    # a suite that compares nothing would judge nothing: never a pass
    for key in ("methods", "references"):
        if not getattr(spec, key):
            raise SuiteError(f"{where}: {key}: empty: a suite must compare at least one")

    for method in spec.methods:
        if method not in renderer.METHODS:
            raise SuiteError(f"{where}: methods: unknown {method!r} (choose from {', '.join(renderer.METHODS)})")
    for reference in spec.references:
        if reference not in DEFAULT_REFERENCES:
            raise SuiteError(f"{where}: references: unknown {reference!r} (choose from {', '.join(DEFAULT_REFERENCES)})")
    if not (isinstance(spec.timeout, (int, float)) and spec.timeout > 0 and np.isfinite(spec.timeout)):
        raise SuiteError(f"{where}: timeout: must be a positive number of seconds, got {spec.timeout!r}")
    if spec.flip not in FLIP_POLICIES:
        raise SuiteError(f"{where}: flip: choose from {', '.join(FLIP_POLICIES)}, got {spec.flip!r}")
    if spec.repeats < 1:
        raise SuiteError(f"{where}: repeats: must be at least 1, got {spec.repeats}")


def suite_key(scene, spec: SuiteSpec) -> str:
    """What a stored result must match to be reused by `resume`: the scene's content
    (the model and every file it read), the digest of crossrender's sources a verdict
    depends on, the versions of the libraries that render and measure, and the suite's
    settings."""
    text = json.dumps({"scene": scene_digest(scene), "sources": source_digest(RESULT_SOURCES),
                       "versions": library_versions(), "settings": spec.settings()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _slug(path: Path, taken: set[str]) -> str:
    from crossrender.reports.images import slug

    base = slug(path.stem)
    name, k = base, 2
    while name in taken:
        name, k = f"{base}-{k}", k + 1
    taken.add(name)
    return name


def _worker(scene_path: str, scene_dir: str, settings: dict, key: str, cache: str | None = None,
            parent: int | None = None) -> None:
    """In the worker process: compare one scene, write its Result atomically; exit
    as soon as the suite's process is gone (killed, even by SIGKILL)."""
    from crossrender.reports.json_result import write_result

    if parent is not None:
        _die_with_parent(parent)
    # past a file size limit a write fails (EFBIG) instead of the signal killing the
    # worker mid-file, so that its temporary files are removed
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    out = Path(scene_dir)
    try:
        write_result(compare_scene(scene_path, settings, key, out, cache), out / "result.json")
    except OSError as err:
        if err.errno not in OUTPUT_ERRNOS:
            raise
        sys.exit(EXIT_UNWRITABLE)  # the suite says it, in its one line


PARENT_POLL_SECONDS = 0.5


def _die_with_parent(parent: int) -> None:
    """Linux's parent-death signal where it exists, and a thread that watches the parent
    everywhere: an orphaned worker must not keep rendering (and writing) for a suite
    that is gone."""
    import threading

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before the signal was asked for
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_POLL_SECONDS)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="crossrender parent watch", daemon=True).start()


def _process_start(pid: int) -> str | None:
    """A live process's start time (Linux /proc), to tell it from a later one with its
    pid; None where it is gone (a zombie included: it has exited, unreaped)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return None if fields[0] in ("Z", "X") else fields[19]


def _marker_text(pid: int) -> str:
    return json.dumps({"pid": pid, "start": _process_start(pid)})


def _live_marker(marker: Path) -> int | None:
    """The pid of the process a `.running` marker names, where that very process still
    runs; None for a stale marker (its process gone, or its pid taken by another)."""
    try:
        record = json.loads(marker.read_text())
        pid = int(record["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    start = _process_start(pid)
    return pid if start is not None and start == record.get("start") else None


# a worker that cannot write its results exits so; the suite then stops
EXIT_UNWRITABLE = 75  # sysexits' EX_TEMPFAIL


class OutputUnwritable(Exception):
    """The output folder is full or read-only: the suite stops, what it wrote before kept."""

    def __init__(self, folder: Path, why: str):
        super().__init__(f"{folder}: cannot write the suite's results ({why}); the results written before are kept")


def write_or_stop(write: Callable[[], object], folder: Path):
    """`write()`, an OSError of a full or read-only disk raised as OutputUnwritable naming `folder`."""
    try:
        return write()
    except OSError as err:
        if err.errno not in OUTPUT_ERRNOS:
            raise
        raise OutputUnwritable(folder, err.strerror or str(err)) from None


class SuiteInterrupted(Exception):
    """The suite's process was asked to stop (SIGTERM); its workers are stopped first."""

    def __init__(self, signum: int):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


@dataclasses.dataclass
class SuiteResult:
    name: str
    results: list[Result]
    settings: dict
    provenance: dict
    wall_seconds: float
    counts: dict  # scenes, passed, failed, errors, resumed
    scene_dirs: list[str] = dataclasses.field(default_factory=list)  # results[i]'s folder, relative to the suite's
    regressions: list[dict] = dataclasses.field(default_factory=list)  # from a baseline, if any
    improvements: list[dict] = dataclasses.field(default_factory=list)  # metrics better beyond the margin
    slowdowns: list[dict] = dataclasses.field(default_factory=list)
    baseline: str | None = None
    schema_version: int = SUITE_SCHEMA_VERSION

    def to_json(self) -> str:
        from crossrender.comparisons.result import _finite

        data = dataclasses.asdict(self)
        data["kind"] = "crossrender-suite"
        return json.dumps(_finite(data), indent=2)

    @classmethod
    def from_json(cls, text: str) -> "SuiteResult":
        data = json.loads(text)
        if data.get("kind") != "crossrender-suite":
            raise ValueError("not a crossrender suite result (no kind = crossrender-suite)")
        if data.get("schema_version") != SUITE_SCHEMA_VERSION:
            raise ValueError(f"suite schema version {data.get('schema_version')}, "
                             f"this crossrender reads {SUITE_SCHEMA_VERSION}")
        from crossrender.comparisons.result import _restore

        data.pop("kind")
        results = [Result.from_json(json.dumps(r)) for r in data.pop("results")]
        return cls(**_restore(data), results=results)

    def exit_code(self) -> int:
        """DESIGN.md's exit codes: 1 when an accuracy check failed (a regression is one) or
        a scene judged too little (unjudged), else 2 when a scene file is bad input, else 3
        when a scene crashed or timed out, else 0."""
        if self.counts["failed"] or self.counts.get("unjudged") or self.regressions:
            return 1
        errors = [r for r in self.results if r.verdict == "error"]
        if any(r.settings.get("error_kind") == "bad input" for r in errors):
            return 2
        if errors:
            return 3
        return 0


def run_suite(spec: SuiteSpec, out, *, jobs: int = 1, resume: bool = False,
              progress: Callable[[str, str], None] | None = None, dask: str | None = None) -> SuiteResult:
    """Run every scene of `spec` in worker processes, `jobs` at a time, or on a Dask
    cluster (`dask`: a scheduler address, or "local" for a LocalCluster of `jobs`
    workers); results land in OUT/scenes/<slug>/result.json as they finish.
    `progress(scene, status)` is called when a scene starts ("running"), is resumed,
    passes, fails or errs."""
    from crossrender import scenes

    out = Path(out)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    say = progress or (lambda scene, status: None)
    started = time.perf_counter()
    settings = spec.settings()
    context = multiprocessing.get_context("spawn")  # no inherited JIT or thread state
    taken: set[str] = set()
    pending, results, resumed, dirs = [], {}, 0, {}
    for index, path in enumerate(spec.scene_paths):
        slug = _slug(path, taken)
        scene_dir = out / "scenes" / slug
        dirs[index] = f"scenes/{slug}"
        try:
            scene = scenes.load(path)
        except scenes.SceneError as err:
            results[index] = _error_result(path, None, "bad input", str(err), None, 0.0)
            from crossrender.reports.json_result import write_result

            write_or_stop(lambda: write_result(results[index], scene_dir / "result.json"), scene_dir)
            say(path.stem, "error")
            continue
        key = suite_key(scene, spec)
        marker = scene_dir / ".running"
        if marker.exists():
            live = _live_marker(marker)
            if live is not None:
                raise SuiteError(f"{scene_dir}: is being rendered by process {live}, of a suite still running: "
                                 "stop it, or give this suite another --out")
            marker.unlink(missing_ok=True)  # stale: its worker is gone
        stored = scene_dir / "result.json"
        if resume and stored.exists():
            try:
                old = Result.from_json(stored.read_text(encoding="utf-8"))
            except (ValueError, KeyError, TypeError):
                old = None
            if old is not None and old.settings.get("suite_key") == key and old.verdict != "error":
                results[index] = old
                resumed += 1
                say(scene.name, "resumed")
                continue
        pending.append((index, path, scene, scene_dir, key))

    if dask is not None:
        from .dask_executor import run_on_dask

        for index, result in run_on_dask(pending, settings, spec, dask, jobs, say):
            results[index] = result
        pending = []
    running: dict[int, tuple] = {}
    with _stopping_workers_on_exit(running):
        _run_local(pending, running, results, context, settings, spec, jobs, say)
    ordered = [results[i] for i in sorted(results)]
    counts = count_results(ordered, resumed)
    return SuiteResult(name=spec.name, results=ordered, settings={**settings, "timeout": spec.timeout, "jobs": jobs},
                       provenance=provenance(), wall_seconds=time.perf_counter() - started, counts=counts,
                       scene_dirs=[dirs[i] for i in sorted(results)])


@contextlib.contextmanager
def _stopping_workers_on_exit(running: dict):
    """While the suite runs: SIGTERM raises SuiteInterrupted in it (SIGINT raises
    KeyboardInterrupt); on any way out, every worker still running is killed and its
    marker removed, so that nothing is left rendering and a resume starts clean."""
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        def interrupted(signum, frame):
            raise SuiteInterrupted(signum)
        previous = signal.signal(signal.SIGTERM, interrupted)
    try:
        yield
    finally:
        for process, _, _, scene_dir, _, _ in running.values():
            if process.is_alive():
                process.kill()
            process.join()
            (scene_dir / ".running").unlink(missing_ok=True)
        running.clear()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run_local(pending, running, results, context, settings, spec, jobs, say) -> None:
    while pending or running:
        while pending and len(running) < max(1, jobs):
            index, path, scene, scene_dir, key = pending.pop(0)
            scene_dir.mkdir(parents=True, exist_ok=True)
            (scene_dir / "result.json").unlink(missing_ok=True)
            process = context.Process(target=_worker, args=(str(path), str(scene_dir), settings, key, spec.cache,
                                                            os.getpid()),
                                      name=f"crossrender suite: {scene.name}")
            process.start()
            write_text_atomically(scene_dir / ".running", _marker_text(process.pid))
            running[index] = (process, path, scene, scene_dir, key, time.perf_counter())
            say(scene.name, "running")
        time.sleep(0.05)
        for index in list(running):
            process, path, scene, scene_dir, key, begun = running[index]
            elapsed = time.perf_counter() - begun
            if process.is_alive() and elapsed <= spec.timeout:
                continue
            if process.is_alive():
                process.kill()
                process.join()
                result = _error_result(path, scene, "timeout", f"timed out after {spec.timeout:g} s", key, elapsed)
            else:
                process.join()
                result = _collect(process.exitcode, path, scene, scene_dir, key, elapsed)
            (scene_dir / ".running").unlink(missing_ok=True)
            if result.verdict == "error":
                from crossrender.reports.json_result import write_result

                write_or_stop(lambda: write_result(result, scene_dir / "result.json"), scene_dir)
            results[index] = result
            del running[index]
            say(scene.name, result.verdict)


def count_results(results: list[Result], resumed: int = 0) -> dict:
    caches = [r.settings.get("cache") for r in results if r.settings.get("cache")]
    return {"scenes": len(results), "passed": sum(r.verdict == "pass" for r in results),
            "failed": sum(r.verdict == "fail" for r in results),
            "unjudged": sum(r.verdict == "unjudged" for r in results),
            "errors": sum(r.verdict == "error" for r in results), "resumed": resumed,
            "reference_renders": sum(c["misses"] for c in caches) if caches else None,
            "reference_cache_hits": sum(c["hits"] for c in caches) if caches else None}


def _collect(exitcode: int, path: Path, scene, scene_dir: Path, key: str, elapsed: float) -> Result:
    if exitcode == EXIT_UNWRITABLE:
        raise OutputUnwritable(scene_dir, "its worker found the disk full or read-only")
    stored = scene_dir / "result.json"
    if exitcode == 0 and stored.exists():
        try:
            return Result.from_json(stored.read_text(encoding="utf-8"))
        except (ValueError, KeyError, TypeError) as err:
            return _error_result(path, scene, "crash", f"unreadable result: {err}", key, elapsed)
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name if -exitcode in signal.valid_signals() else str(-exitcode)
        return _error_result(path, scene, "crash", f"worker killed by signal {name}", key, elapsed)
    return _error_result(path, scene, "crash", f"worker exited with status {exitcode}", key, elapsed)


def write_suite(suite: SuiteResult, path) -> Path:
    from crossrender.reports.json_result import write_text_atomic

    return write_text_atomic(path, suite.to_json())


def read_suite(path) -> SuiteResult:
    return SuiteResult.from_json(Path(path).read_text(encoding="utf-8"))

