"""The llvmpipe peer that `crossrender bench` drives request by request, so that its
draws are interleaved with the other sides' runs."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from crossrender.benchmarks import llvmpipe_peer, suite


def _answers(*requests: str) -> list[dict]:
    out = io.StringIO()
    llvmpipe_peer.serve(io.StringIO("".join(r + "\n" for r in requests)), out)
    return [json.loads(line) for line in out.getvalue().splitlines()]


def test_the_peer_answers_every_request_with_one_line_and_bad_ones_with_an_error():
    answers = _answers('{"draw": true}', "not json", '{"load": "nonsense", "path": "x"}',
                       '{"save": true}')
    assert len(answers) == 4
    assert answers[0] == {"error": "nothing loaded"}
    assert all("error" in a for a in answers)
    assert "nonsense" in answers[2]["error"]


def _egl_or_skip():
    moderngl = pytest.importorskip("moderngl", reason="the bench extra (moderngl) is not installed")
    try:
        moderngl.create_standalone_context(backend="egl").release()
    except Exception as err:
        pytest.skip(f"no EGL context here ({err}): Debian's libegl1 and libgl1-mesa-dri")


def test_both_peers_draw_what_the_depth_buffer_sees_and_time_one_draw_per_request(tmp_path):
    _egl_or_skip()
    from crossrender.benchmarks.workloads import bundled

    from crossrender import renderer

    scene = bundled("cornell-box", 64)
    frame = renderer.render(scene)
    with suite.Llvmpipe() as llvmpipe:
        info, sides = suite.llvmpipe_visibility(llvmpipe, scene, frame)
        assert set(info) == {"1 thread", "default threads"}
        assert all(entry["verified"] and entry["agreement_up_to_ties"] >= 0.999 for entry in info.values())
        assert set(sides) == {entry["side"] for entry in info.values()}
        times = suite.interleaved(sides, 2)
        assert all(len(stats["times"]) == 2 and 0 < stats["min"] <= stats["max"] for stats in times.values())
        # a second workload in the same peers replaces the first
        other = bundled("cornell-box", 32)
        info, _ = suite.llvmpipe_visibility(llvmpipe, other, renderer.render(other))
        assert all(entry["verified"] for entry in info.values())
        ids = np.load(llvmpipe.folder / "ids.npy")
        assert ids.shape == (32, 32) and (ids >= 0).any() and (ids == -1).any()


def test_a_peer_that_fails_is_reported_as_skipped_and_one_that_dies_names_itself(tmp_path):
    _egl_or_skip()
    with suite.Llvmpipe() as llvmpipe:
        info, sides = llvmpipe.load("visibility", tmp_path / "missing.npz", lambda saved: {"verified": True})
        assert sides == {} and "missing.npz" in info["skipped"]
        peer = llvmpipe.peers["1 thread"]
        peer.process.kill()
        peer.process.wait()
        with pytest.raises(RuntimeError, match="the llvmpipe peer ended"):
            peer.ask(draw=True)
