"""The reference cache deletes only what it wrote, and a bad entry or a failing disk costs
a render, never a comparison (runs/cache.py)."""

from __future__ import annotations

import errno
import json
import os

import numpy as np
import pytest
from crossrender.cli.commands import main
from crossrender.files import atomic
from crossrender.runs import cache as cache_module
from crossrender.runs.cache import MARKER, CacheError, ReferenceCache
from crossrender.scenes.frame import Frame

from crossrender import scenes

KEY = "ab" + "0" * 62


def _frame() -> Frame:
    ids = np.array([[0, -1], [1, 2]], dtype=np.int64)
    depth = np.where(ids >= 0, 2.0, np.inf)
    radiance = np.repeat(np.where(ids >= 0, 0.5, 0.0)[..., None], 3, axis=2).astype(np.float32)
    return Frame(ids=ids, depth=depth, radiance=radiance, timings={"render": 0.1}, counters={"rays": 4},
                 effects={"simulated": []}, source={"renderer": "test", "extra": np.arange(3)})


def _tree(root) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def test_clear_refuses_a_folder_that_is_not_a_cache_and_touches_nothing(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "ab").mkdir()
    (tmp_path / "ab" / f"{KEY}.npz").write_bytes(b"looks like an entry")
    before = _tree(tmp_path)
    assert main(["cache", "clear", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "not a crossrender cache" in err and len(err.strip().splitlines()) == 1
    assert _tree(tmp_path) == before and (tmp_path / "notes.txt").read_text() == "mine"
    assert main(["cache", "info", str(tmp_path)]) == 2
    with pytest.raises(CacheError):
        ReferenceCache(tmp_path).open_for_use()
    assert not (tmp_path / MARKER).exists()


def test_clear_removes_what_the_cache_wrote_and_the_folder_once_empty(tmp_path, capsys):
    root = tmp_path / "cache"
    cache = ReferenceCache(root)
    assert cache.put(KEY, _frame()) and cache.put("cd" + "1" * 62, _frame())
    assert (root / MARKER).read_text().startswith("Signature: 8a477f597d28d172789f06886806bc55")
    assert ReferenceCache(root).info()["entries"] == 2
    assert main(["cache", "clear", str(root)]) == 0
    assert "removed 2 reference renders" in capsys.readouterr().out
    assert not root.exists()


def test_clear_leaves_what_the_cache_did_not_write(tmp_path):
    root = tmp_path / "cache"
    cache = ReferenceCache(root)
    cache.put(KEY, _frame())
    (root / "README.txt").write_text("someone's notes")
    (root / "ab" / "unrelated.bin").write_bytes(b"x")
    assert cache.clear() == 1
    assert _tree(root) == {MARKER, "README.txt", "ab", "ab/unrelated.bin"}


def test_a_folder_of_todays_entries_without_a_marker_is_adopted(tmp_path):
    root = tmp_path / "old-cache"
    ReferenceCache(root).put(KEY, _frame())
    (root / MARKER).unlink()
    assert ReferenceCache(root).get(KEY) is not None
    ReferenceCache(root).open_for_use()
    assert (root / MARKER).exists()
    (root / MARKER).unlink()
    assert ReferenceCache(root).clear() == 1 and not root.exists()


def test_a_link_inside_a_cache_is_never_followed(tmp_path):
    outside = tmp_path / "precious"
    outside.mkdir()
    (outside / f"{KEY}.npz").write_bytes(b"keep")
    root = tmp_path / "cache"
    ReferenceCache(root).put("cd" + "1" * 62, _frame())
    (root / "ab").symlink_to(outside, target_is_directory=True)
    ReferenceCache(root).clear()
    assert (outside / f"{KEY}.npz").read_bytes() == b"keep"


def _entry(root):
    return root / KEY[:2] / f"{KEY}.npz", root / KEY[:2] / f"{KEY}.json"


def _spoil_truncated(arrays, meta):
    arrays.write_bytes(arrays.read_bytes()[:40])


def _spoil_flipped(arrays, meta):
    data = bytearray(arrays.read_bytes())
    data[len(data) // 2] ^= 0x10
    arrays.write_bytes(bytes(data))


def _spoil_without_ids(arrays, meta):
    import hashlib
    import io

    buffer = io.BytesIO()
    np.savez_compressed(buffer, depth=np.ones((2, 2)), radiance=np.zeros((2, 2, 3), np.float32))
    arrays.write_bytes(buffer.getvalue())
    record = json.loads(meta.read_text())
    record["digest"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    record["meta_digest"] = cache_module._meta_digest(record)  # a consistent entry, only without ids
    meta.write_text(json.dumps(record))


def _spoil_field(name):
    def spoil(arrays, meta):
        record = json.loads(meta.read_text())
        del record[name]
        meta.write_text(json.dumps(record))
    return spoil


def _spoil_json(arrays, meta):
    meta.write_text("{not json")


@pytest.mark.parametrize("spoil", [_spoil_truncated, _spoil_flipped, _spoil_without_ids, _spoil_field("source"),
                                   _spoil_field("timings"), _spoil_json],
                         ids=["truncated", "flipped", "no-ids", "no-source", "no-timings", "bad-json"])
def test_a_corrupt_entry_is_a_reported_miss_and_is_rewritten(tmp_path, spoil):
    cache = ReferenceCache(tmp_path / "cache")
    cache.put(KEY, _frame())
    spoil(*_entry(cache.root))
    assert cache.get(KEY) is None
    assert cache.misses == 1 and cache.hits == 0 and cache.corrupt[0]["key"] == KEY and cache.corrupt[0]["why"]
    if spoil is _spoil_without_ids:
        assert "no ids" in cache.corrupt[0]["why"]
    assert cache.put(KEY, _frame())
    again = cache.get(KEY)
    assert again is not None and np.array_equal(again.ids, _frame().ids)
    assert np.array_equal(again.source["extra"], np.arange(3))


@pytest.mark.parametrize("error", [errno.ENOSPC, errno.EROFS])
def test_a_failed_write_is_reported_and_leaves_no_temporary_file(tmp_path, monkeypatch, error):
    cache = ReferenceCache(tmp_path / "cache")
    cache.put("cd" + "1" * 62, _frame())
    real_open = open

    def failing_open(path, mode="r", *args, **kwargs):
        handle = real_open(path, mode, *args, **kwargs)
        if "w" not in mode:
            return handle

        class Failing:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                handle.close()

            def write(self, data):
                raise OSError(error, os.strerror(error))
        return Failing()

    monkeypatch.setattr(atomic, "open", failing_open, raising=False)
    before = _tree(cache.root)
    assert cache.put(KEY, _frame()) is False
    assert cache.put_failures and os.strerror(error) in cache.put_failures[0]["why"]
    assert _tree(cache.root) == before


def test_a_comparison_goes_on_when_its_cache_cannot_be_written(tmp_path, monkeypatch):
    from crossrender.comparisons.harness import compare

    def refuse(path, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(cache_module, "_write_atomically", refuse)
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    result = compare(scene, methods=("zbuffer",), references=("embree",), cache=ReferenceCache(tmp_path / "cache").open_for_use())
    assert result.verdict == "pass"
    assert result.settings["cache"]["put_failures"] and result.settings["cache"]["hits"] == 0


def test_entries_follow_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        cache = ReferenceCache(tmp_path / "cache")
        cache.put(KEY, _frame())
    finally:
        os.umask(previous)
    for path in _entry(cache.root):
        assert path.stat().st_mode & 0o777 == 0o644


def test_compare_refuses_a_cache_folder_that_is_not_one(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["compare", "spheres-kd", "--against", "embree", "--methods", "zbuffer",
                 "--cache", str(tmp_path)]) == 2
    assert "not a crossrender cache" in capsys.readouterr().err
    assert _tree(tmp_path) == {"notes.txt"}


def test_results_and_reports_follow_the_umask(tmp_path):
    from crossrender.reports.images import write_png
    from crossrender.reports.json_result import write_text_atomic

    previous = os.umask(0o027)
    try:
        text = write_text_atomic(tmp_path / "result.json", "{}")
        image = write_png(tmp_path / "a.png", np.zeros((2, 2, 3), np.uint8))
    finally:
        os.umask(previous)
    assert text.stat().st_mode & 0o777 == 0o640 and image.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "result.json"]
