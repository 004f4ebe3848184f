"""The comparison harness: verdicts that hold on good renders and catch broken ones."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest
from crossrender.comparisons import harness
from crossrender.comparisons.harness import ImageReference, compare
from crossrender.comparisons.result import Result
from crossrender.reports.pairing_images import PairingImages

from crossrender import renderer, scenes
from tests.llvm import needs_llvm

pytestmark = needs_llvm


def small(name: str, width=64, height=48):
    scene = scenes.load(scenes.library_dir() / f"{name}.toml")
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


def metric(result, method, reference, name):
    """The metric of the first pairing whose method is `method`, or starts with it and a space."""
    for pairing in result.pairings:
        exact = pairing.method == method or (pairing.method.startswith(method + " ") and "without" not in pairing.method)
        if exact and pairing.reference == reference:
            return next(m for m in pairing.metrics if m.name == name)
    raise KeyError((method, reference, name))


def test_a_bundled_scene_passes_and_its_result_survives_json(tmp_path):
    result = compare(small("spheres-kd"), methods=("zbuffer", "scanline"), images=PairingImages(tmp_path))
    assert result.verdict == "pass", [(p.method, p.reference, [m.name for m in p.failures()]) for p in result.pairings]
    assert {(p.method, p.reference, p.reference_mode) for p in result.pairings} == {
        ("zbuffer", "embree", "center"), ("zbuffer", "mitsuba", "center"), ("zbuffer", "mitsuba", "center built-ins"),
        ("scanline", "embree", "center"), ("scanline", "mitsuba", "center"),
        ("scanline", "mitsuba", "center built-ins")}
    assert {p.reference_mode for p in result.pairings if not p.primary} == {"center built-ins"}
    assert metric(result, "zbuffer", "embree", "visibility_agreement").value == 1.0
    again = Result.from_json(result.to_json())
    assert again.to_json() == result.to_json()
    assert again.provenance["mitsuba_variant"] == "llvm_ad_rgb" and again.provenance["versions"]["numba"]
    assert any(p.images for p in result.pairings)
    for pairing in result.pairings:
        for file in pairing.images.values():
            assert (tmp_path / file).exists()


def _shifted(render):
    def broken(scene, method=None, **settings):
        frame = render(scene, method, **settings)
        for name in ("ids", "depth", "radiance", "normal", "alpha"):
            setattr(frame, name, np.roll(getattr(frame, name), 1, axis=1))
        return frame
    return broken


def _one_light_less(render):
    def broken(scene, method=None, **settings):
        return render(dataclasses.replace(scene, lights=scene.lights[:-1]), method, **settings)
    return broken


def test_an_image_shifted_by_one_pixel_fails_on_visibility(monkeypatch):
    monkeypatch.setattr(harness.renderer, "render", _shifted(renderer.render))
    result = compare(small("spheres-kd"), methods=("zbuffer",), references=("embree",))
    assert result.verdict == "fail"
    failed = metric(result, "zbuffer", "embree", "visibility_agreement")
    assert failed.passed is False and failed.value < 0.99
    counts = result.pairings[0].visibility["counts"]
    assert counts["wrong_surface"] + counts["missing"] + counts["unexpected"] > 0


def test_a_dropped_light_fails_on_radiance_not_visibility(monkeypatch):
    monkeypatch.setattr(harness.renderer, "render", _one_light_less(renderer.render))
    scene = small("coloured-lights")
    assert len(scene.lights) > 1
    result = compare(scene, methods=("zbuffer",), references=("mitsuba",))
    assert result.verdict == "fail"
    assert metric(result, "zbuffer", "mitsuba", "visibility_agreement").passed is True
    # with shadow maps the factors still agree with the exact ones, so the radiance where
    # they do is what fails; without shadows, the strict 1e-4 everywhere
    assert metric(result, "zbuffer", "mitsuba", "shadow_unexplained_fraction").passed is True
    assert metric(result, "zbuffer", "mitsuba", "shadow_agreeing_rel_p999").passed is False
    assert metric(result, "zbuffer without shadows", "mitsuba", "radiance_rel_p999").passed is False
    # term tracing names the light that is gone, in both pairings against Mitsuba
    dropped = f"light{len(scene.lights) - 1}."
    for pairing in (p for p in result.pairings if p.reference == "mitsuba" and p.primary):
        assert pairing.terms["worst"].startswith(dropped), pairing.terms
        assert pairing.terms["terms"][pairing.terms["worst"]]["missing_in"] == "ours"
        assert pairing.terms["worst_share"] > 0.5 and dropped in pairing.terms["note"]


def test_term_tracing_on_a_scene_that_passes_finds_the_terms_agree():
    result = compare(small("warn-studio"), methods=("zbuffer",), references=("mitsuba",), trace_terms="always")
    unshadowed = next(p for p in result.pairings if p.method == "zbuffer without shadows")
    assert unshadowed.verdict == "pass"
    assert set(unshadowed.terms["terms"]) == {"ambient"} | {f"light{k}.{part}" for k in range(5)
                                                           for part in ("diffuse", "specular")}
    assert all(t["rel_p999"] <= 1e-4 and t["missing_in"] is None for t in unshadowed.terms["terms"].values())
    assert Result.from_json(result.to_json()).pairings[-1].terms == unshadowed.terms


def test_flat_shading_is_reported_not_judged_and_faceted_is_judged():
    scene = scenes.load(scenes.library_dir() / "spheres-kd.toml")
    flat = compare(scene, methods=("zbuffer",), references=("mitsuba",), render_settings={"shading": "flat"})
    rel = metric(flat, "zbuffer", "mitsuba", "radiance_rel_p999")
    assert rel.passed is None and "flat shading differs" in rel.note and rel.value > 1e-3
    faceted = compare(scene, methods=("zbuffer",), references=("mitsuba",), render_settings={"shading": "faceted"})
    assert metric(faceted, "zbuffer", "mitsuba", "radiance_rel_p999").passed is True


def test_scene_tolerances_override_the_defaults_and_unknown_names_are_refused():
    scene = small("spheres-kd")
    strict = dataclasses.replace(scene, tolerances={"mitsuba": {"radiance_rel_p999": 1e-12}})
    result = compare(strict, methods=("zbuffer",), references=("mitsuba",))
    m = metric(result, "zbuffer", "mitsuba", "radiance_rel_p999")
    assert m.tolerance == 1e-12 and m.passed is False and result.verdict == "fail"
    with pytest.raises(ValueError, match="tolerances.radiance_typo"):
        compare(dataclasses.replace(scene, tolerances={"radiance_typo": 1.0}), methods=("zbuffer",))


def test_the_radiance_where_shadows_agree_follows_the_pixel_centre_tolerance():
    from crossrender.comparisons.tolerances import resolve

    assert resolve(None, "mitsuba")["shadow_agreeing_rel_p999"].value == resolve(None, "mitsuba")[
        "radiance_rel_p999"].value
    assert resolve({"radiance_rel_p999": 3e-4}, "mitsuba")["shadow_agreeing_rel_p999"].value == 3e-4
    assert resolve({"mitsuba": {"shadow_agreeing_rel_p999": 1e-3}}, "mitsuba")["shadow_agreeing_rel_p999"].value == 1e-3
    scene = small("shadows-several-lights")
    strict = dataclasses.replace(scene, tolerances={"mitsuba": {"radiance_rel_p999": 1e-12}})
    result = compare(strict, methods=("zbuffer",), references=("mitsuba",))
    m = metric(result, "zbuffer", "mitsuba", "shadow_agreeing_rel_p999")
    assert m.tolerance == 1e-12 and m.passed is False and result.verdict == "fail"
    assert metric(result, "zbuffer", "mitsuba", "shadow_unexplained_fraction").passed is True


def pairing_of(result, reference, mode):
    return next(p for p in result.pairings if p.reference == reference and p.reference_mode == mode)


def test_the_antialiased_abuffer_is_judged_at_every_subsample_and_the_area_mode_is_reported():
    result = compare(small("abuffer-panes", 48, 36), methods=("abuffer",))
    modes = {(p.reference, p.reference_mode, p.primary) for p in result.pairings}
    assert modes == {("embree", "subsample", True), ("mitsuba", "subsample", True), ("mitsuba", "area", False)}
    assert result.verdict == "pass" and result.unjudged == []
    embree_pairing = pairing_of(result, "embree", "subsample")
    assert embree_pairing.visibility["covered"] > 16 * 48 * 36 // 4  # samples, not pixels
    assert metric(result, "abuffer", "embree", "visibility_agreement").value == 1.0
    subsample = pairing_of(result, "mitsuba", "subsample")
    judged = {m.name for m in subsample.judged()}
    # the default rate shades once per fragment: judged beyond the slack, the plain error reported
    assert {"visibility_agreement", "radiance_excess_p999"} <= judged and "radiance_rel_p999" not in judged
    assert subsample.verdict == "pass" and "transparency" in subsample.simulated
    area = pairing_of(result, "mitsuba", "area")
    z = next(m for m in area.metrics if m.name == "ztest_fraction")
    assert z.value is not None and 0.0 < z.value <= 1.0 and z.passed is None and area.verdict == "reported"


def test_an_abuffer_shading_every_subsample_is_held_to_the_pixel_centre_tolerances():
    result = compare(small("abuffer-panes", 48, 36), methods=("abuffer",), references=("mitsuba",),
                     render_settings={"shading_rate": "sample"})
    subsample = pairing_of(result, "mitsuba", "subsample")
    rel = next(m for m in subsample.metrics if m.name == "radiance_rel_p999")
    assert rel.passed is True and rel.value <= 1e-5 and subsample.verdict == "pass"
    assert not any(m.name == "radiance_excess_p999" for m in subsample.metrics)


def _shaded_elsewhere(render, dx):
    """An A-buffer whose fragments' shading is taken dx pixels away: what a bug in the
    shading point would do."""
    def broken(scene, method=None, **settings):
        frame = render(scene, method, **settings)
        if method == "abuffer":
            moved = dataclasses.replace(scene, camera=dataclasses.replace(
                scene.camera, eye=scene.camera.eye + np.array([dx * 0.02, 0.0, 0.0]),
                target=scene.camera.target + np.array([dx * 0.02, 0.0, 0.0])))
            frame.radiance = render(moved, method, **settings).radiance
        return frame
    return broken


def test_a_fragment_rate_abuffer_that_shades_in_the_wrong_place_fails(monkeypatch):
    scene = small("spheres-ka-kd", 64, 64)
    monkeypatch.setattr(harness.renderer, "render", _shaded_elsewhere(renderer.render, 0.05))
    result = compare(scene, methods=("abuffer",), references=("mitsuba",))
    excess = next(m for m in pairing_of(result, "mitsuba", "subsample").metrics if m.name == "radiance_excess_p999")
    assert excess.passed is False and result.verdict == "fail"


def test_a_depth_buffer_frame_of_panes_is_compared_with_opaque_panes():
    result = compare(small("abuffer-panes", 48, 36), methods=("zbuffer",), references=("mitsuba",))
    pairing = result.pairings[0]
    assert "transparency" not in pairing.simulated and "transparency" in pairing.not_simulated
    assert pairing.verdict == "pass", [m.name for m in pairing.failures()]


FLOATING = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mitsuba-data" / "tests" / "scenes" / \
    "floating_sphere"


def test_the_abuffer_with_8x8_per_sample_shading_passes_mitsubas_test_on_its_own_scene():
    xml = FLOATING / "test_directional_direct.xml"
    if not xml.exists():
        pytest.skip(f"shared test data not present: {xml}")
    from crossrender.reports.images import read_exr

    reference = ImageReference(read_exr(FLOATING / "refs" / "test_directional_ref_rgb.exr"),
                               read_exr(FLOATING / "refs" / "test_directional_ref_rgb_var.exr"), name="mitsuba-ref")
    scene = scenes.load(xml)
    result = compare(scene, methods=("abuffer",), references=(), reference_image=reference,
                     render_settings={"samples": 64, "shading_rate": "sample"})
    z = metric(result, "abuffer", "mitsuba-ref", "ztest_fraction")
    assert z.passed is True, z.value
    coarse = compare(scene, methods=("abuffer",), references=(), reference_image=reference,
                     render_settings={"samples": 4, "shading_rate": "sample"})
    assert metric(coarse, "abuffer", "mitsuba-ref", "ztest_fraction").value < z.value


def test_the_compare_command_prints_the_table_writes_the_result_and_exits_by_verdict(tmp_path, capsys):
    from crossrender.cli.commands import main

    out = tmp_path / "c"
    assert main(["compare", "spheres-kd", "--methods", "zbuffer", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "verdict" in text and "harness (metrics and images)" in text and "tolerances:" in text
    result = Result.from_json((out / "result.json").read_text())
    assert result.verdict == "pass" and len([p for p in result.pairings if p.primary]) == 2
    strict = tmp_path / "strict.toml"
    strict.write_text((scenes.library_dir() / "spheres-kd.toml").read_text()
                      + "\n[tolerances.mitsuba]\nradiance_rel_max = 1e-12\n")
    assert main(["compare", str(strict), "--methods", "zbuffer", "--out", str(tmp_path / "s")]) == 1
    assert "failed zbuffer vs mitsuba center: radiance_rel_max" in capsys.readouterr().out
    assert main(["compare", "spheres-kd", "--methods", "zbufer"]) == 2
    assert "--methods" in capsys.readouterr().err


def test_compare_takes_dotted_scene_settings(tmp_path, capsys):
    from crossrender.cli.commands import main

    out = tmp_path / "wide"
    assert main(["compare", "spheres-kd", "--methods", "zbuffer", "--against", "embree", "--set", "camera.width=40",
                 "--set", "camera.height=30", "--out", str(out)]) == 0
    result = Result.from_json((out / "result.json").read_text())
    assert result.scene["width"] == 40 and result.scene["height"] == 30
    # the settings are part of what the Result's hash says was rendered
    plain = hashlib.sha256((scenes.library_dir() / "spheres-kd.toml").read_text().encode("utf-8")).hexdigest()
    assert result.scene["sha256"] != plain
    for bad, said in ((["--set", "camera.widht=40"], "camera.widht"), (["--set", "camera.width"], "KEY=VALUE"),
                      (["--set", "camera.width=0"], "camera.width")):
        assert main(["compare", "spheres-kd", "--methods", "zbuffer", *bad]) == 2
        assert said in capsys.readouterr().err


def test_inspect_prints_every_renderer_for_one_pixel(capsys):
    from crossrender.cli.commands import main

    assert main(["inspect", "coloured-lights", "--pixel", "160,150"]) == 0
    text = capsys.readouterr().out
    for name in ("zbuffer:", "scanline:", "embree:", "mitsuba center:", "light1.diffuse"):
        assert name in text
    assert main(["inspect", "coloured-lights", "--pixel", "9999,1"]) == 2


def test_flip_policy_and_the_reuse_of_bit_identical_pairings(tmp_path):
    scene = small("shadows-several-lights")
    result = compare(scene, methods=("zbuffer", "scanline"), references=("mitsuba",), images=PairingImages(tmp_path), flip="primary")
    by_method = {p.method: p for p in result.pairings}
    assert metric(result, "zbuffer", "mitsuba", "radiance_flip_mean").value is not None
    companion = next(m for m in by_method["zbuffer without shadows"].metrics if m.name == "radiance_flip_mean")
    assert companion.value is None and "--flip primary leaves out" in companion.note
    # the two methods render the same image here: the second pairing reuses the first's numbers and files
    zbuffer, scanline = by_method["zbuffer"], by_method["scanline"]
    assert [m.value for m in zbuffer.metrics] == [m.value for m in scanline.metrics]
    assert zbuffer.images["zbuffer vs mitsuba center flip"] == scanline.images["scanline vs mitsuba center flip"]
    assert set(result.harness_stages) == {"visibility", "metrics", "flip", "images", "shadows"}
    assert abs(sum(result.harness_stages.values()) - result.harness_seconds) < 1e-9
    assert 0 < result.harness_seconds < result.wall_seconds
    off = compare(scene, methods=("zbuffer",), references=("mitsuba",), flip="off")
    assert all(m.value is None for p in off.pairings for m in p.metrics if m.name == "radiance_flip_mean")
    assert off.harness_stages["flip"] == 0.0
    with pytest.raises(ValueError, match="flip must be one of"):
        compare(scene, methods=("zbuffer",), flip="sometimes")


def test_flip_by_default_only_where_a_tolerance_judges_it():
    scene = small("spheres-kd")
    default = compare(scene, methods=("zbuffer",), references=("mitsuba",))
    skipped = metric(default, "zbuffer", "mitsuba", "radiance_flip_mean")
    assert default.settings["flip"] == "auto" and default.harness_stages["flip"] == 0.0
    assert skipped.value is None and skipped.passed is None and "--flip auto" in skipped.note
    # a scene that sets a FLIP tolerance gets FLIP, judged, without asking on the command line
    strict = dataclasses.replace(scene, tolerances={"mitsuba": {"radiance_flip_mean": 1e-9}})
    judged = compare(strict, methods=("zbuffer",), references=("mitsuba",))
    flip_metric = metric(judged, "zbuffer", "mitsuba", "radiance_flip_mean")
    assert flip_metric.value is not None and flip_metric.value > 1e-9
    assert flip_metric.passed is False and judged.verdict == "fail"
    assert judged.harness_stages["flip"] > 0.0


def test_images_are_written_beside_the_renders_and_a_failed_write_fails_the_comparison(tmp_path, monkeypatch):
    scene = small("spheres-kd")
    result = compare(scene, methods=("zbuffer",), references=("embree",), images=PairingImages(tmp_path / "ok"))
    assert result.harness_background["images"] > 0.0
    files = [file for pairing in result.pairings for file in pairing.images.values()]
    assert files and all((tmp_path / "ok" / file).stat().st_size > 0 for file in files)
    assert not list((tmp_path / "ok").glob(".*"))  # no temporary file left behind

    from crossrender.reports import images

    def full_disk(path, rgb8):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(images, "write_png", full_disk)
    with pytest.raises(OSError, match="No space left"):
        compare(scene, methods=("zbuffer",), references=("embree",), images=PairingImages(tmp_path / "full"))
