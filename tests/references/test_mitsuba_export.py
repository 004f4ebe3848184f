"""`crossrender export mitsuba`: the XML reproduces the reference with Mitsuba alone."""

from __future__ import annotations

import numpy as np
import pytest
from crossrender.cli.commands import main
from crossrender.references.mitsuba import plugins, render
from crossrender.references.mitsuba.export import export_xml

from crossrender import scenes
from tests.llvm import needs_llvm
from tests.references.test_mitsuba import BUILTIN_ONLY
from tests.references.test_mitsuba_plugins import FLAPS

pytestmark = needs_llvm

ONE_LIGHT = BUILTIN_ONLY[: BUILTIN_ONLY.index("[[lights]]\ntype = \"point\"\nposition = [-3.0")]
SMOOTH = ONE_LIGHT.replace('box = { min = [-1.0, 0.0, -1.0], max = [1.0, 1.5, 1.0] }',
                           'sphere = { center = [0.0, 1.0, 0.0], radius = 1.0, subdivisions = 3 }').replace(
    'kd = [0.7, 0.6, 0.5]', 'kd = [0.7, 0.6, 0.5]\nks = 0.4\nshininess = 30.0\ntwo_sided = false')


@pytest.mark.parametrize("text", [ONE_LIGHT, FLAPS, SMOOTH], ids=["built-ins", "warn-spot", "classic-bsdf"])
def test_mitsuba_alone_renders_the_exported_file_as_the_reference_does(tmp_path, text):
    import mitsuba as mi

    scene = scenes.loads(text)
    # one light: Mitsuba's direct integrator picks one light per sample, the estimator sums them
    assert len(scene.lights) == 1
    path = export_xml(scene, tmp_path / "scene.xml", spp=1, jitter=False)
    reference = render(scene)
    mi.set_variant("llvm_ad_rgb")
    plugins.register(mi)
    loaded = mi.load_file(str(path))
    image = np.asarray(mi.render(loaded, spp=1), dtype=np.float64)
    assert reference.radiance.max() > 0.05
    floor = 1e-3 * np.percentile(reference.radiance, 99)
    rel = np.abs(image[..., :3] - reference.radiance) / np.maximum(reference.radiance, floor)
    # Mitsuba hits back faces the estimator culls only from inside a closed mesh: not here
    assert np.percentile(rel, 99.9) < 1e-4 and rel.max() < 1e-3, rel.max()


def test_the_export_command_writes_the_file_and_its_meshes(tmp_path, capsys):
    target = tmp_path / "out" / "studio.xml"
    assert main(["export", "mitsuba", "warn-studio", "-o", str(target)]) == 0
    text = target.read_text()
    assert "classic_point" in text and "needs crossrender's Python plugins" in text
    assert "left out: ambient light" in text
    assert sorted(p.name for p in (tmp_path / "out" / "studio_meshes").iterdir()) == [
        "mesh00000.ply", "mesh00001.ply", "mesh00002.ply"]
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    assert "register them first" in capsys.readouterr().out


def test_export_of_a_missing_scene_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["export", "mitsuba", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "x.xml")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "x.xml").exists()
