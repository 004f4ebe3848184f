"""A test run fails on a skip that tests/skips.toml does not allow, and only then."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.conftest import allowed_skips

ROOT = Path(__file__).resolve().parents[1]


def run_pytest(tmp_path: Path, body: str, ci: bool = False) -> subprocess.CompletedProcess:
    test_file = tmp_path / "test_sample.py"
    test_file.write_text(textwrap.dedent(body))
    environment = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        environment["CI"] = "true"
    # the project's conftest as a plugin, on a test file outside the project
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tests.conftest", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), "-c", os.devnull, str(test_file)],
                          cwd=ROOT, capture_output=True, text=True, env=environment, timeout=120)


def test_an_unlisted_skip_fails_the_run_and_is_named(tmp_path):
    run = run_pytest(tmp_path, """
        import pytest

        def test_fine():
            assert True

        @pytest.mark.skip(reason="needs Mitsuba's llvm variant")
        def test_llvm():
            pass
    """)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "skips not allowed by tests/skips.toml" in run.stdout
    assert "test_llvm: needs Mitsuba's llvm variant" in run.stdout


def test_a_listed_skip_keeps_the_run_green_and_one_not_allowed_on_ci_fails_there(tmp_path):
    body = """
        import pytest

        def test_fine():
            assert True

        def test_data():
            pytest.skip("shared test data not present: ../shared/data/mitsuba-data/x.ply")
    """
    assert run_pytest(tmp_path, body).returncode == 0
    on_ci = run_pytest(tmp_path, body, ci=True)
    assert on_ci.returncode == 1 and "test_data: shared test data not present" in on_ci.stdout


def test_a_skip_at_collection_is_held_to_the_list_too(tmp_path):
    run = run_pytest(tmp_path, """
        import pytest

        pytest.importorskip("a_module_that_does_not_exist_here")

        def test_never():
            pass
    """)
    assert run.returncode == 1 and "a_module_that_does_not_exist_here" in run.stdout


@pytest.mark.parametrize("on_ci", [False, True])
def test_every_allowed_reason_says_why(on_ci):
    import tomllib

    entries = tomllib.loads((ROOT / "tests" / "skips.toml").read_text())["skip"]
    assert all(entry["why"].strip() and entry["reason"].strip() for entry in entries)
    assert len(allowed_skips(on_ci)) == len(entries) - (sum(not e.get("on_ci", True) for e in entries) if on_ci else 0)
