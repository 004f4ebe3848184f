"""Suites and their reports: worker isolation, resume, baselines, Markdown, JUnit and HTML."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from crossrender.comparisons.baseline import compare_to_baseline
from crossrender.comparisons.result import Metric, Pairing, Result
from crossrender.reports.html import suite_html
from crossrender.reports.junit import suite_junit
from crossrender.reports.markdown import suite_markdown
from crossrender.reports.summary import counts
from crossrender.runs.suite import (
    SuiteResult,
    count_results,
    read_suite,
    run_suite,
    spec_from,
)

from crossrender import scenes
from tests.llvm import needs_llvm

ROOT = Path(__file__).resolve().parents[2]


def small_scene(tmp_path: Path, name: str, width=None, height=None, rename=None, description=None) -> Path:
    """A bundled scene, resized where a size is given, written into tmp_path."""
    source = scenes.library_dir() / f"{name}.toml"
    text = source.read_text(encoding="utf-8")
    lines, renamed = [], False
    for line in text.splitlines():
        if width is not None and line.startswith("width ="):
            line = f"width = {width}"
        elif height is not None and line.startswith("height ="):
            line = f"height = {height}"
        elif rename is not None and line.startswith("name =") and not renamed:
            line, renamed = f"name = {json.dumps(rename)}", True
        elif description is not None and line.startswith("description ="):
            line = f"description = {json.dumps(description)}"
        lines.append(line)
    target = tmp_path / f"{(rename and 'renamed') or name}.toml"
    target.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return target


def cli(*args, cwd=None, **kwargs):
    return subprocess.run([sys.executable, "-m", "crossrender.cli", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, **kwargs)


# ---------------------------------------------------------------- without rendering


def _result(name, value=1e-5, error=None) -> Result:
    metric = Metric("radiance_rel_p999", value, 1e-4, "<=", value <= 1e-4)
    pairing = Pairing("zbuffer", "mitsuba", "center", ["diffuse"], {}, metrics=[
        metric, Metric("visibility_agreement", 1.0, 1.0, ">=", True), Metric("radiance_psnr", 60.0)])
    pairing.verdict = "pass" if metric.passed else "fail"
    return Result(scene={"name": name, "path": f"{name}.toml", "description": "d", "sha256": None, "triangles": 2,
                         "width": 4, "height": 4}, effects={"enabled": ["diffuse"], "absent": {}},
                  pairings=[] if error else [pairing], runs=[], provenance={}, settings={},
                  verdict="error" if error else pairing.verdict, error=error)


def _suite(results) -> SuiteResult:
    return SuiteResult(name="t", results=results, settings={}, provenance={}, wall_seconds=1.0,
                       counts=count_results(results), scene_dirs=["."] * len(results))


def test_junit_counts_match_the_markdown_summary_and_the_schema_shape(tmp_path):
    suite = _suite([_result("a"), _result("b", value=3e-4), _result("c", error="worker killed by signal SIGKILL")])
    root = ET.fromstring(suite_junit(suite))
    assert root.tag == "testsuites"
    cases = root.findall("./testsuite/testcase")
    assert len(cases) == int(root.get("tests")) == counts(suite)["checks"] == 5
    assert len(root.findall("./testsuite/testcase/failure")) == int(root.get("failures")) == counts(suite)["failed"] == 1
    assert len(root.findall("./testsuite/testcase/error")) == int(root.get("errors")) == counts(suite)["errors"] == 1
    for testsuite in root.findall("testsuite"):
        assert int(testsuite.get("tests")) == len(testsuite.findall("testcase"))
    markdown = suite_markdown(suite)
    assert "5 checks, 1 failed, 1 errors" in markdown
    assert "3 scenes, 1 passed, 1 failed, 1 errors" in markdown
    assert "## fail: b" in markdown and "radiance_rel_p999 = 0.0003 (must be <= 0.0001)" in markdown
    assert "## error: c" in markdown and "SIGKILL" in markdown
    assert suite.exit_code() == 1
    assert _suite([_result("a"), _result("c", error="timed out")]).exit_code() == 3
    assert _suite([_result("a")]).exit_code() == 0
    bad = _result("d", error="d.toml: camera.width: must be positive")
    bad.settings["error_kind"] = "bad input"
    assert _suite([_result("a"), bad]).exit_code() == 2


def test_the_reports_say_per_pairing_what_the_reference_computed_and_count_it(tmp_path):
    from crossrender.comparisons.independence import pairing_statement

    result = _result("a")
    terms = [{"term": "visibility", "by": "mitsuba", "classes": ["Scene.ray_intersect"], "how": "Mitsuba's own"},
             {"term": "diffuse", "by": "crossrender", "classes": ["ClassicBSDF"], "how": "the plugin"},
             {"term": "lights", "by": "mitsuba", "classes": ["PointLight"], "how": "built-in"}]
    result.pairings[0].independence = pairing_statement(result.pairings[0], terms)
    assert result.pairings[0].independence["independent_judged_terms"] == ["visibility", "lights"]
    suite = _suite([result])
    markdown = suite_markdown(suite)
    assert "Judged terms checked against code not written here: 2 of 3" in markdown
    assert "zbuffer vs mitsuba center (pass): its own code: visibility (Scene.ray_intersect), lights (PointLight); " \
           "crossrender's: diffuse (ClassicBSDF)" in markdown
    html = suite_html(suite, [tmp_path])
    assert "Judged terms checked against code not written here: 2 of 3" in html
    assert "the reference computed with its own code: visibility (Scene.ray_intersect)" in html
    assert SuiteResult.from_json(suite.to_json()).results[0].pairings[0].independence == \
        result.pairings[0].independence


def test_a_baseline_catches_a_metric_that_got_worse_inside_its_tolerance():
    old = _suite([_result("a", value=1e-6)])
    new = _suite([_result("a", value=5e-5)])  # still passes its 1e-4 tolerance
    regressions, deltas, _ = compare_to_baseline(new, old, margin=0.1)
    assert [r["metric"] for r in regressions] == ["radiance_rel_p999"]
    assert not compare_to_baseline(old, old)[0]
    better, _, _ = compare_to_baseline(old, new)  # an improvement is no regression
    assert not better
    new.regressions, new.baseline = regressions, "old.json"
    assert new.exit_code() == 1
    assert "| a | zbuffer vs mitsuba center | radiance_rel_p999 |" in suite_markdown(new)
    assert 'id="regressions"' in suite_html(new, [Path(".")])
    old.improvements = [d for d in compare_to_baseline(old, new)[1] if d["better"]]
    old.baseline = "new.json"
    assert [d["metric"] for d in old.improvements] == ["radiance_rel_p999"]
    assert "Better than the baseline" in suite_markdown(old) and 'id="improvements"' in suite_html(old, [Path(".")])
    root = ET.fromstring(suite_junit(new))
    assert any("regression" in case.get("name") for case in root.iter("testcase"))


def test_the_suite_json_round_trips():
    suite = _suite([_result("a"), _result("c", error="boom")])
    again = SuiteResult.from_json(suite.to_json())
    assert again.to_json() == suite.to_json()
    with pytest.raises(ValueError, match="not a crossrender suite"):
        SuiteResult.from_json(_result("a").to_json())


def test_scene_strings_are_escaped_in_the_html():
    result = _result("<script>alert(1)</script>")
    result.scene["description"] = "<script>alert(2)</script> & more"
    html = suite_html(_suite([result]), [Path(".")])
    assert "<script>alert" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html and "&lt;script&gt;alert(2)" in html


def test_a_bad_suite_file_names_the_file_and_the_field(tmp_path):
    bad = tmp_path / "suite.toml"
    bad.write_text('scenes = ["nothing-*.toml"]\n')
    with pytest.raises(ValueError, match=r"suite\.toml: scenes: 'nothing-\*\.toml' matches no file"):
        spec_from(bad)
    bad.write_text('scenes = ["x.toml"]\nflavour = 1\n')
    with pytest.raises(ValueError, match="flavour: unknown key"):
        spec_from(bad)
    result = cli("suite", str(bad), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and "flavour: unknown key" in result.stderr
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- real runs


@needs_llvm
@pytest.mark.slow
def test_a_killed_worker_is_that_scenes_error_and_the_rest_finish(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    small_scene(folder, "spheres-kd")
    victim = small_scene(folder, "warn-studio", 640, 480)  # long enough to be killed mid-run
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "crossrender.cli", "suite", str(folder), "--out", str(out),
                                "--jobs", "2", "--methods", "zbuffer,abuffer"], cwd=ROOT,
                               env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    marker = out / "scenes" / victim.stem / ".running"
    deadline = time.monotonic() + 120
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marker.exists(), "the worker never started"
    time.sleep(1.0)
    os.kill(json.loads(marker.read_text())["pid"], signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 3, stdout + stderr
    suite = read_suite(out / "suite.json")
    verdicts = {r.scene["name"]: (r.verdict, r.error) for r in suite.results}
    assert verdicts[scenes.load(victim).name][0] == "error"
    assert "SIGKILL" in verdicts[scenes.load(victim).name][1]
    assert verdicts["spheres-kd"][0] == "pass"
    assert (out / "scenes" / "spheres-kd" / "result.json").exists()
    junit = ET.parse(out / "junit.xml").getroot()
    assert int(junit.get("errors")) == 1


@needs_llvm
@pytest.mark.slow
def test_resume_skips_valid_results_and_reruns_changed_scenes(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    first = small_scene(folder, "spheres-kd", 32, 24)
    small_scene(folder, "blue-surface", 32, 24)
    spec = spec_from(folder, methods=["zbuffer"], references=["embree"])
    run_suite(spec, tmp_path / "out")
    again = run_suite(spec, tmp_path / "out", resume=True)
    assert again.counts["resumed"] == 2
    first.write_text(first.read_text().replace("width = 32", "width = 30"))
    changed = run_suite(spec_from(folder, methods=["zbuffer"], references=["embree"]), tmp_path / "out", resume=True)
    assert changed.counts["resumed"] == 1 and changed.counts["passed"] == 2


@needs_llvm
def test_the_suite_command_fails_on_a_baseline_that_was_better(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    small_scene(folder, "spheres-kd", 40, 30)
    out = tmp_path / "out"
    first = cli("suite", str(folder), "--out", str(out), "--methods", "zbuffer", "--against", "embree")
    assert first.returncode == 0, first.stdout + first.stderr
    stored = json.loads((out / "suite.json").read_text())
    metrics = stored["results"][0]["pairings"][0]["metrics"]
    depth = next(m for m in metrics if m["name"] == "depth_rel_max")
    assert depth["value"] > 0
    depth["value"] /= 4.0  # an earlier run that was better than this one, though both pass
    (tmp_path / "old.json").write_text(json.dumps(stored))
    second = cli("suite", str(folder), "--out", str(tmp_path / "again"), "--methods", "zbuffer", "--against", "embree",
                 "--baseline", str(tmp_path / "old.json"))
    assert second.returncode == 1, second.stdout + second.stderr
    assert "| spheres-kd | zbuffer vs embree center | depth_rel_max |" in second.stdout
    rerendered = cli("report", str(tmp_path / "again" / "suite.json"), "--out", str(tmp_path / "report"))
    assert rerendered.returncode == 1 and (tmp_path / "report" / "report.html").exists()
    assert (tmp_path / "report" / "summary.md").read_text() == (tmp_path / "again" / "summary.md").read_text()


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(browser: str, url: str, target: Path, size="1000,1400") -> None:
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                    "--hide-scrollbars", f"--window-size={size}", f"--screenshot={target}", url],
                   check=True, capture_output=True, timeout=120)


@needs_llvm
@pytest.mark.slow
@pytest.mark.skipif(_chromium() is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_the_html_report_in_headless_chromium(tmp_path):
    import numpy as np
    from PIL import Image

    folder = tmp_path / "scenes"
    folder.mkdir()
    # a bright, simple scene so that ours and the reference differ visibly: the A-buffer's
    # 1-sample frame against Embree shows ids, against Mitsuba radiance
    small_scene(folder, "spheres-kd", rename="<script>alert('x')</script>",
                description="<b>not bold</b>")
    out = tmp_path / "out"
    result = cli("suite", str(folder), "--out", str(out), "--methods", "zbuffer", "--flip", "off")
    assert result.returncode == 0, result.stdout + result.stderr
    page = out / "report.html"
    html = page.read_text(encoding="utf-8")
    assert "<script>alert" not in html and "&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;" in html
    assert "&lt;b&gt;not bold&lt;/b&gt;" in html
    browser = _chromium()
    dom = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                          "--dump-dom", page.as_uri()], check=True, capture_output=True, text=True, timeout=120).stdout
    assert dom.count("<table") >= 3 and "radiance_rel_p999" in dom and 'id="suite-table"' in dom
    assert dom.count('src="data:image/png;base64,') >= 6
    pressed = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                              "--dump-dom", page.as_uri() + "#press-f"], check=True, capture_output=True, text=True,
                             timeout=120).stdout
    assert 'class="flip show-reference"' in pressed and 'class="flip show-reference"' not in dom
    before, after = tmp_path / "before.png", tmp_path / "after.png"
    _screenshot(browser, page.as_uri(), before)
    _screenshot(browser, page.as_uri() + "#press-f", after)
    a = np.asarray(Image.open(before).convert("RGB"), dtype=np.int16)
    b = np.asarray(Image.open(after).convert("RGB"), dtype=np.int16)
    assert a.shape == b.shape and a.std() > 10, "the screenshot is blank"
    changed = np.any(a != b, axis=2)
    # the flipped frames change in place; the rest of the page stays where it was
    assert 0.001 < changed.mean() < 0.5


def test_a_scene_named_inf_and_infinite_metrics_survive_the_json_round_trip(tmp_path):
    import math

    named = _result("inf")
    named.pairings[0].metrics[2].value = math.inf  # radiance_psnr of identical images
    named.pairings[0].radiance = {"all": {"psnr": -math.inf}}
    again = Result.from_json(named.to_json())
    assert again.scene["name"] == "inf" and isinstance(again.scene["name"], str)
    assert again.pairings[0].metrics[2].value == math.inf and again.pairings[0].radiance["all"]["psnr"] == -math.inf
    suite = _suite([again, _result("-inf")])
    restored = SuiteResult.from_json(suite.to_json())
    assert [r.scene["name"] for r in restored.results] == ["inf", "-inf"]
    root = ET.fromstring(suite_junit(restored))
    assert {s.get("name") for s in root.findall("testsuite")} == {"inf", "-inf"}


def test_results_written_with_bare_inf_strings_are_read_as_numbers_where_numbers_belong():
    import math

    old = json.loads(_result("inf").to_json())
    old["pairings"][0]["metrics"][2]["value"] = "inf"
    again = Result.from_json(json.dumps(old))
    assert again.pairings[0].metrics[2].value == math.inf and again.scene["name"] == "inf"


def test_junit_keeps_scenes_of_the_same_name_apart():
    first, second = _result("same"), _result("same", value=3e-4)
    first.scene["path"], second.scene["path"] = "a/same.toml", "b/same.toml"
    root = ET.fromstring(suite_junit(_suite([first, second])))
    suites = {s.get("name"): s for s in root.findall("testsuite")}
    assert set(suites) == {"same (a/same.toml)", "same (b/same.toml)"}
    assert suites["same (a/same.toml)"].get("failures") == "0" and suites["same (b/same.toml)"].get("failures") == "1"
