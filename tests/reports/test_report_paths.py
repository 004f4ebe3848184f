"""`crossrender report` reads no file outside the results folder a stored result names
(reports/write.py: check_paths), and refuses, naming the field, before writing anything."""

from __future__ import annotations

import pytest
from crossrender.cli.commands import main
from crossrender.comparisons.result import Metric, Pairing, Result
from crossrender.runs.suite import SuiteResult, count_results

SECRET = b"\x89PNG secret bytes that must not reach the report"


def _stored(tmp_path, image: str, scene_dir: str = ".", suite: bool = False):
    results = tmp_path / "results"
    results.mkdir()
    (results / "ours.png").write_bytes(b"\x89PNG ours")
    pairing = Pairing("zbuffer", "embree", "center", [], {}, metrics=[Metric("visibility_agreement", 1.0, 1.0,
                                                                             ">=", True)])
    pairing.verdict = "pass"
    pairing.images = {"ours ids": "ours.png", "reference ids": image}
    result = Result(scene={"name": "s", "path": "s.toml", "description": "", "sha256": None, "triangles": 1,
                           "width": 2, "height": 2}, effects={"enabled": [], "absent": {}}, pairings=[pairing],
                    runs=[], provenance={}, settings={}, verdict="pass")
    if not suite:
        path = results / "result.json"
        path.write_text(result.to_json())
        return path
    stored = SuiteResult(name="t", results=[result], settings={}, provenance={}, wall_seconds=1.0,
                         counts=count_results([result]), scene_dirs=[scene_dir])
    path = results / "suite.json"
    path.write_text(stored.to_json())
    return path


@pytest.fixture
def secret(tmp_path):
    path = tmp_path / "secret.png"
    path.write_bytes(SECRET)
    return path


def _refused(tmp_path, stored, capsys, field):
    out = tmp_path / "report"
    assert main(["report", str(stored), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and "outside the results folder" in err
    assert not out.exists() or not any(out.iterdir()), "nothing written"


def test_an_absolute_image_path_is_refused(tmp_path, secret, capsys):
    _refused(tmp_path, _stored(tmp_path, str(secret)), capsys, "images['reference ids']")


def test_a_parent_image_path_is_refused(tmp_path, secret, capsys):
    _refused(tmp_path, _stored(tmp_path, "../secret.png"), capsys, "images['reference ids']")


def test_a_link_out_of_the_folder_is_refused(tmp_path, secret, capsys):
    stored = _stored(tmp_path, "innocent.png")
    (stored.parent / "innocent.png").symlink_to(secret)
    _refused(tmp_path, stored, capsys, "images['reference ids']")


def test_a_scene_dir_outside_the_folder_is_refused(tmp_path, secret, capsys):
    _refused(tmp_path, _stored(tmp_path, "secret.png", scene_dir="..", suite=True), capsys, "scene_dirs[0]")


def test_paths_inside_the_folder_are_embedded(tmp_path, capsys):
    stored = _stored(tmp_path, "ours.png")
    out = tmp_path / "report"
    assert main(["report", str(stored), "--out", str(out)]) == 0
    html = (out / "report.html").read_text()
    import base64

    assert "data:image/png;base64," + base64.b64encode(b"\x89PNG ours").decode() in html
