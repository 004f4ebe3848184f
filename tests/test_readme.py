"""The README's promises: its test command is what CI runs, its example scene loads, its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

from crossrender import scenes

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def shell_blocks() -> list[str]:
    return [b.strip() for b in re.findall(r"```sh\n(.*?)```", README, flags=re.S)]


def test_readme_gives_exactly_two_set_up_commands_and_ci_runs_the_test_one_verbatim():
    blocks = shell_blocks()
    assert len(blocks) == 2
    main_job, tests = blocks
    assert "crossrender compare" in main_job
    assert "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests in ci.splitlines(), ".ci/run must run exactly the README's test command"


def test_readme_example_scene_is_valid_and_uses_a_bundled_scene_name():
    example = re.search(r"```toml\n(.*?)```", README, flags=re.S).group(1)
    scene = scenes.loads(example)
    assert scene.name == "lambert-plane"
    main_job = shell_blocks()[0]
    bundled = {p.stem for p in scenes.bundled_scenes()}
    name = main_job.split("crossrender compare ")[1].split()[0]
    assert name in bundled


def test_every_cli_command_is_documented():
    from crossrender.cli.commands import app

    for command in app.registered_commands:
        name = command.name or command.callback.__name__
        assert f"crossrender {name}" in README, name
