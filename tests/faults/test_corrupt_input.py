"""Corrupted input, a byte at a time: a scene file, a PLY mesh file and a reference cache
entry, truncated and bit-flipped at many offsets. Each case ends in a SceneError, a
cache miss, or a correct result; never another exception, never a hang past a bound."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from crossrender.runs.cache import ReferenceCache
from crossrender.scenes import SceneError
from crossrender.scenes.frame import Frame
from hypothesis import given, settings
from hypothesis import strategies as st

from crossrender import scenes

BOUND_SECONDS = 10.0
SCENE = """name = "corrupt"
[camera]
eye = [0.0, 1.0, 5.0]
target = [0.0, 0.0, 0.0]
width = 16
height = 12
[[materials]]
name = "m"
kd = [0.5, 0.5, 0.5]
[[meshes]]
name = "ball"
material = "m"
file = "ball.ply"
[[lights]]
type = "point"
position = [0.0, 4.0, 4.0]
intensity = 1.0
"""
MANY = settings(max_examples=5 * settings.default.max_examples)


def _ply() -> bytes:
    import trimesh

    return trimesh.exchange.ply.export_ply(trimesh.creation.icosphere(subdivisions=1), encoding="binary")


PLY = _ply()


def _damaged(data: bytes, offset: int, bit: int | None) -> bytes:
    """`data` cut at `offset` (bit None), or with one bit flipped there."""
    offset = offset % len(data)
    if bit is None:
        return data[:offset]
    flipped = bytearray(data)
    flipped[offset] ^= 1 << bit
    return bytes(flipped)


def _load(folder: Path, scene: bytes, ply: bytes):
    (folder / "scene.toml").write_bytes(scene)
    (folder / "ball.ply").write_bytes(ply)
    start = time.perf_counter()
    try:
        loaded = scenes.load(folder / "scene.toml")
    except SceneError as err:
        assert "\n" not in str(err) and str(err).startswith(str(folder)), str(err)
        loaded = None
    assert time.perf_counter() - start < BOUND_SECONDS
    if loaded is not None:  # a correct result: a well-formed, finite model
        for mesh in loaded.meshes:
            assert np.isfinite(mesh.vertices).all()
            assert mesh.triangles.min(initial=0) >= 0 and mesh.triangles.max(initial=0) < len(mesh.vertices)
    return loaded


@MANY
@given(offset=st.integers(0, 10**6), bit=st.one_of(st.none(), st.integers(0, 7)))
def test_a_damaged_scene_file(tmp_path_factory, offset, bit):
    _load(tmp_path_factory.mktemp("scene"), _damaged(SCENE.encode(), offset, bit), PLY)


@MANY
@given(offset=st.integers(0, 10**6), bit=st.one_of(st.none(), st.integers(0, 7)))
def test_a_damaged_ply_file(tmp_path_factory, offset, bit):
    loaded = _load(tmp_path_factory.mktemp("ply"), SCENE.encode(), _damaged(PLY, offset, bit))
    if loaded is not None and bit is None:
        raise AssertionError("a truncated binary PLY loaded")


def _frame() -> Frame:
    ids = np.arange(12, dtype=np.int64).reshape(3, 4)
    depth = np.linspace(1.0, 2.0, 12).reshape(3, 4)
    radiance = np.linspace(0.0, 1.0, 36, dtype=np.float32).reshape(3, 4, 3)
    return Frame(ids=ids, depth=depth, radiance=radiance, timings={"total": 0.5}, counters={"rays": 12},
                 effects={"simulated": ["diffuse"]}, source={"renderer": "test"})


KEY = "ef" + "2" * 62


@MANY
@given(part=st.sampled_from(["npz", "json"]), offset=st.integers(0, 10**6),
       bit=st.one_of(st.none(), st.integers(0, 7)))
def test_a_damaged_cache_entry(tmp_path_factory, part, offset, bit):
    cache = ReferenceCache(tmp_path_factory.mktemp("cache") / "cache")
    cache.put(KEY, _frame())
    target = cache.root / KEY[:2] / f"{KEY}.{part}"
    target.write_bytes(_damaged(target.read_bytes(), offset, bit))
    start = time.perf_counter()
    got = cache.get(KEY)
    assert time.perf_counter() - start < BOUND_SECONDS
    if got is None:
        assert cache.corrupt and cache.misses == 1
    else:  # a flip the entry's digests cannot see changes nothing that is read
        original = _frame()
        for name in ("ids", "depth", "radiance"):
            assert np.array_equal(getattr(got, name), getattr(original, name))
        assert (got.timings, got.counters, got.effects) == (original.timings, original.counters, original.effects)
