"""No verdict without judgment: a pairing that judges nothing is never a pass, and a
comparison or a suite that judged too little, or compared nothing, does not exit 0."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from crossrender.cli.commands import EXIT_ACCURACY, EXIT_BAD_INPUT, main
from crossrender.comparisons import harness
from crossrender.comparisons.result import (
    Metric,
    Pairing,
    Result,
    pairing_verdict,
    result_verdict,
)
from crossrender.reports.markdown import suite_markdown
from crossrender.reports.summary import checks
from crossrender.runs.suite import (
    SuiteError,
    SuiteResult,
    count_results,
    spec_from,
)

from crossrender import scenes
from tests.llvm import needs_llvm


def pairing(primary: bool, *metrics: Metric) -> Pairing:
    p = Pairing("zbuffer", "mitsuba", "center", [], {}, metrics=list(metrics), primary=primary)
    p.verdict = pairing_verdict(p)
    return p


def test_a_pairing_is_pass_or_fail_only_where_something_was_judged():
    judged = Metric("visibility_agreement", 1.0, 1.0, ">=", True)
    shown = Metric("radiance_psnr", 50.0)
    assert pairing(True, judged, shown).verdict == "pass"
    assert pairing(True, dataclasses.replace(judged, passed=False)).verdict == "fail"
    assert pairing(True, shown).verdict == "unjudged"
    assert pairing(False, shown).verdict == "reported"


def test_a_result_with_an_unjudged_primary_pairing_or_none_at_all_is_unjudged():
    assert result_verdict([], ["zbuffer"]) == ("unjudged", ["no pairing was compared: nothing was judged"])
    verdict, reasons = result_verdict([pairing(True, Metric("radiance_psnr", 50.0))], ["zbuffer"])
    assert verdict == "unjudged" and any("zbuffer vs mitsuba center: unjudged" in r for r in reasons)
    # a method judged only by a pairing not meant to judge it is not judged
    verdict, reasons = result_verdict([pairing(False, Metric("visibility_agreement", 1.0, 1.0, ">=", True))],
                                      ["zbuffer"])
    assert verdict == "unjudged" and "zbuffer: no judged primary pairing" in reasons[0]
    assert result_verdict([pairing(True, Metric("visibility_agreement", 1.0, 1.0, ">=", True))],
                          ["zbuffer"]) == ("pass", [])


def _nothing_judged(monkeypatch):
    """Every metric of the harness reported and none judged: what a pairing that judges
    nothing looks like."""
    original = harness._metric
    monkeypatch.setattr(harness, "_metric", lambda name, value, tolerances, note="", judged=True:
                        original(name, value, tolerances, note=note, judged=False))


@needs_llvm
def test_compare_exits_1_and_names_the_pairings_when_nothing_was_judged(monkeypatch, tmp_path, capsys):
    _nothing_judged(monkeypatch)
    code = main(["compare", "spheres-kd", "--methods", "zbuffer", "--set", "camera.width=40",
                 "--set", "camera.height=10", "--out", str(tmp_path)])
    assert code == EXIT_ACCURACY
    printed = capsys.readouterr().out
    assert "verdict UNJUDGED" in printed and "unjudged zbuffer vs embree center: unjudged, no metric judged" in printed


@needs_llvm
def test_a_method_with_only_a_reference_image_in_flat_shading_is_unjudged():
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=40, height=10))
    image = harness.ImageReference(np.zeros((10, 40, 3)), name="black")
    result = harness.compare(scene, methods=("zbuffer",), references=(), reference_image=image,
                             render_settings={"shading": "flat"})
    assert result.verdict == "unjudged" and result.pairings[0].verdict == "unjudged"


def test_empty_lists_of_methods_or_references_are_bad_input(tmp_path, capsys):
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    with pytest.raises(ValueError, match="no methods"):
        harness.compare(scene, methods=())
    with pytest.raises(ValueError, match="no references"):
        harness.compare(scene, references=())
    assert main(["compare", "spheres-kd", "--methods", ""]) == EXIT_BAD_INPUT
    assert main(["compare", "spheres-kd", "--against", " , "]) == EXIT_BAD_INPUT
    suite_file = tmp_path / "nightly.toml"
    suite_file.write_text(f'scenes = ["{scenes.library_dir() / "spheres-kd.toml"}"]\nmethods = []\n')
    with pytest.raises(SuiteError, match="methods: empty"):
        spec_from(suite_file)
    capsys.readouterr()
    assert main(["suite", str(suite_file), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    assert main(["suite", "--methods", "", "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 2 and all("empty" in line for line in lines)


def test_a_suite_with_an_unjudged_scene_exits_1_and_its_reports_say_why():
    unjudged = Result(scene={"name": "s", "path": "s.toml", "description": "", "sha256": None, "triangles": 2,
                             "width": 4, "height": 4}, effects={}, pairings=[pairing(True, Metric("radiance_psnr", 5.0))],
                      runs=[], provenance={}, settings={}, verdict="unjudged",
                      unjudged=["zbuffer vs mitsuba center: unjudged, no metric judged"])
    suite = SuiteResult(name="t", results=[unjudged], settings={}, provenance={}, wall_seconds=1.0,
                        counts=count_results([unjudged]), scene_dirs=["."])
    assert suite.exit_code() == EXIT_ACCURACY
    assert [c.status for c in checks(suite)] == ["fail"]
    assert "unjudged: zbuffer vs mitsuba center: unjudged" in suite_markdown(suite)
