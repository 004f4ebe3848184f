"""The hard-scene library: every scene says what it attacks and what "stable" means for it,
and the hard suite passes with every method against both references."""

from __future__ import annotations

import pytest
from crossrender.runs.suite import run_suite, spec_from

from crossrender import scenes
from tests.llvm import needs_llvm

HARD = scenes.library_dir() / "hard"


def test_every_hard_scene_loads_and_says_what_it_attacks_and_how_it_is_judged():
    paths = sorted(HARD.glob("*.toml"))
    assert len(paths) >= 12
    for path in paths:
        scene = scenes.load(path)
        assert scene.name.startswith("hard-") and len(scene.description) > 40, path.name
        text = path.read_text()
        # either tolerances of its own, or a comment saying why the defaults are right
        assert "[tolerances" in text or "# Tolerances: the defaults." in text, path.name


def test_the_bundled_library_leaves_the_hard_scenes_to_their_own_suite():
    assert not any("hard" in p.parts for p in scenes.bundled_scenes())


@pytest.mark.slow
@needs_llvm
def test_the_hard_suite_passes(tmp_path):
    suite = run_suite(spec_from(HARD), tmp_path, jobs=2)
    failures = {r.scene["name"]: r.error or [(p.method, p.reference, [m.name for m in p.failures()])
                                             for p in r.pairings if p.failures()]
                for r in suite.results if r.verdict != "pass"}
    assert not failures, failures
    assert suite.counts["scenes"] == len(list(HARD.glob("*.toml")))
