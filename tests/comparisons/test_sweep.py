"""Sweeps: what accuracy costs, reproducibly, with the knobs the issue names."""

from __future__ import annotations

import csv
import json

import pytest
from crossrender.comparisons.sweep import (
    Point,
    SweepError,
    SweepResult,
    pareto_front,
    parse_vary,
    sentence,
    sweep,
)
from crossrender.reports.sweep_report import write_sweep

from crossrender import scenes
from tests.llvm import needs_llvm

SLIVERS = scenes.library_dir() / "abuffer-slivers.toml"
SHADOWS = scenes.library_dir() / "shadows-sphere-directional.toml"


def _errors(result, metric):
    return [p.metrics[metric] for p in result.points]


@needs_llvm
def test_the_abuffer_error_against_the_area_mode_falls_over_the_square_masks(tmp_path):
    result = sweep(SLIVERS, {"render.samples": [1, 4, 16, 64]}, "mitsuba", fixed={"render.method": "abuffer"},
                   repeats=1, reference_spp=4096)
    errors = _errors(result, "radiance_rmse")
    assert errors == sorted(errors, reverse=True) and errors[0] > 4 * errors[-1], errors
    assert result.references == [result.references[0]] and result.references[0]["settings"] == {"mode": "area",
                                                                                                 "spp": 4096}
    # the reference's own noise (the RMS of its standard error, from its variance of the
    # mean) is well below the 8x8 mask's error
    import numpy as np
    from crossrender.references import mitsuba

    reference = mitsuba.render(scenes.load(SLIVERS), mode="area", spp=4096, seed=0)
    assert np.sqrt(reference.variance.astype(np.float64).mean()) < 0.25 * errors[-1]
    reference_cost = sweep(SLIVERS, {"mitsuba.spp": [16, 256]}, "mitsuba", repeats=1, reference_spp=4096)
    assert reference_cost.subject == "reference"
    assert _errors(reference_cost, "radiance_rmse")[1] < _errors(reference_cost, "radiance_rmse")[0]
    written = write_sweep(result, tmp_path)
    rows = list(csv.DictReader(written["csv"].open()))
    assert [int(r["render.samples"]) for r in rows] == [1, 4, 16, 64]
    assert float(rows[0]["radiance_rmse"]) == errors[0]
    assert written["png"].stat().st_size > 1000 and written["svg"].read_text().lstrip().startswith("<?xml")
    assert "Pareto" in written["html"].read_text() and "data:image/svg+xml;base64," in written["html"].read_text()
    again = SweepResult.from_json(written["json"].read_text())
    assert [p.metrics for p in again.points] == [p.metrics for p in result.points]
    assert "radiance_rmse fell from" in sentence(result)


def test_shadow_misclassification_falls_with_the_map_resolution():
    result = sweep(SHADOWS, {"lights.0.shadow.resolution": [64, 256, 1024]}, "embree",
                   fixed={"render.method": "zbuffer"}, repeats=1)
    assert result.metric == "shadow_misclassified"
    errors = _errors(result, "shadow_misclassified")
    assert errors[0] > errors[1] > errors[2] > 0, errors
    assert all(p.metrics["visibility_agreement"] == 1.0 for p in result.points)


@needs_llvm
def test_a_sweep_run_twice_gives_identical_errors():
    first = sweep(SLIVERS, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                  reference_spp=64)
    second = sweep(SLIVERS, {"render.samples": [1, 16]}, "mitsuba", fixed={"render.method": "abuffer"}, repeats=1,
                   reference_spp=64)
    assert [p.metrics for p in first.points] == [p.metrics for p in second.points]
    assert first.machine["cpus"] and first.repeats == 1


def test_keys_and_values_are_checked_before_anything_renders():
    assert parse_vary(["render.samples=1,4", "render.shading=flat,phong", "camera.near=1e-4"]) == {
        "render.samples": [1, 4], "render.shading": ["flat", "phong"], "camera.near": [1e-4]}
    with pytest.raises(SweepError, match="expected KEY=V1,V2"):
        parse_vary(["render.samples"])
    with pytest.raises(SweepError, match="mitsuba.spp: a setting of mitsuba, but the sweep is against embree"):
        sweep(SLIVERS, {"mitsuba.spp": [4]}, "embree")
    with pytest.raises(SweepError, match="mitsuba has no setting 'sp'"):
        sweep(SLIVERS, {"mitsuba.sp": [4]}, "mitsuba")
    with pytest.raises(SweepError, match="render.samples"):
        sweep(SLIVERS, {"render.samples": [3]}, "mitsuba")  # not a mask size the format allows
    with pytest.raises(SweepError, match="meshes.nothing"):
        sweep(SLIVERS, {"meshes.nothing.material": ["x"]}, "embree")


def test_the_pareto_front_keeps_the_non_dominated_points_in_time_order():
    def point(t, e):
        return Point({"k": t}, t, t, t, {"radiance_rmse": e})

    points = [point(1.0, 0.5), point(2.0, 0.6), point(3.0, 0.1), point(0.5, 0.9), point(3.0, 0.2)]
    assert pareto_front(points, "radiance_rmse") == [3, 0, 2]


def test_the_cli_refuses_an_unknown_study_and_a_bad_key(tmp_path):
    from crossrender.cli.commands import main

    assert main(["sweep", "--study", "nothing"]) == 2
    assert main(["sweep", "abuffer-slivers", "--vary", "render.nothing=1,2", "--against", "embree",
                 "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
    assert json.loads(json.dumps({"ok": 1}))  # the CLI left the interpreter usable


@needs_llvm
@pytest.mark.slow
def test_the_accuracy_cost_study_writes_one_report_with_a_sentence_per_knob(tmp_path):
    from crossrender.runs.study import STUDIES, run_study

    results = run_study("accuracy-cost", tmp_path, repeats=1)
    assert len(results) == len(STUDIES["accuracy-cost"])
    markdown = (tmp_path / "study.md").read_text()
    assert markdown.count("\n## ") == len(results)
    assert markdown.count(" on the Pareto front.") == len(results)
    html = (tmp_path / "study.html").read_text()
    assert html.count("data:image/svg+xml;base64,") == len(results)
    by_knob = {entry["knob"]: r for entry, r in zip(STUDIES["accuracy-cost"], results)}
    masks = [p.metrics["radiance_rmse"] for p in by_knob["A-buffer mask size"].points]
    assert masks == sorted(masks, reverse=True)
    shadows = [p.metrics["shadow_misclassified"] for p in by_knob["shadow-map resolution"].points]
    assert shadows == sorted(shadows, reverse=True)


@needs_llvm
def test_sphere_tessellation_is_measured_against_mitsubas_analytic_sphere():
    spheres = scenes.library_dir() / "spheres-kd.toml"
    result = sweep(spheres, {"meshes.sphere-kd-0.50.sphere.subdivisions": [1, 2, 3, 4]}, "mitsuba",
                   fixed={"render.method": "zbuffer"}, repeats=1)
    errors = _errors(result, "radiance_rmse")
    assert errors == sorted(errors, reverse=True) and errors[0] > 10 * errors[-1], errors
    assert any("analytic sphere" in note and "sphere-kd-0.50" in note for note in result.notes)


def test_dotted_names_reach_array_elements_whose_names_hold_dots():
    from crossrender.scenes.loader import set_dotted

    data = {"meshes": [{"name": "a.b", "sphere": {"subdivisions": 1}}, {"name": "a", "sphere": {}}]}
    set_dotted(data, "meshes.a.b.sphere.subdivisions", 4)
    set_dotted(data, "meshes.1.sphere.radius", 2.0)
    assert data["meshes"][0]["sphere"]["subdivisions"] == 4 and data["meshes"][1]["sphere"]["radius"] == 2.0
    with pytest.raises(scenes.SceneError, match="meshes.nothing: no element"):
        set_dotted(data, "meshes.nothing.sphere.radius", 1.0)
