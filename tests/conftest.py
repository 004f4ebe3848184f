"""Test-wide options and rules.

`--slow` runs the tests marked slow-only and the property-based tests with many more
examples. A skip whose reason tests/skips.toml does not list fails the run: a run that
skipped the llvm variant's checks, or the browser's, must not be green.
"""

from __future__ import annotations

import fnmatch
import os
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

SKIPS = Path(__file__).with_name("skips.toml")

# CI: a fixed, seeded number of examples (derandomized: the same examples every run)
settings.register_profile("ci", max_examples=12, deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.large_base_example])
settings.register_profile("slow", max_examples=300, deadline=None, derandomize=False, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.large_base_example])


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="run the slow-only tests, and the property-based tests with 300 random examples each "
                          "instead of 12 fixed ones")


def pytest_configure(config):
    settings.load_profile("slow" if config.getoption("--slow") else "ci")
    config.addinivalue_line("markers", "slow_only: runs only with --slow (a longer form of a test CI runs)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    # not a skip: the quick form of each of these runs by default
    kept = [item for item in items if item.get_closest_marker("slow_only") is None]
    deselected = [item for item in items if item.get_closest_marker("slow_only") is not None]
    if deselected:
        config.hook.pytest_deselected(items=deselected)
        items[:] = kept


def allowed_skips(on_ci: bool) -> list[str]:
    """The skip-reason patterns tests/skips.toml allows, on CI or elsewhere."""
    entries = tomllib.loads(SKIPS.read_text(encoding="utf-8")).get("skip", [])
    return [entry["reason"] for entry in entries if not on_ci or entry.get("on_ci", True)]


def skip_reason(report) -> str:
    longrepr = report.longrepr
    text = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    return text.removeprefix("Skipped: ")


_UNLISTED: list[tuple[str, str]] = []  # (node id, reason) of this run's skips that no entry allows


def _note_skip(report):
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = skip_reason(report)
        patterns = allowed_skips(on_ci=bool(os.environ.get("CI")))
        if not any(fnmatch.fnmatchcase(reason, pattern) for pattern in patterns):
            _UNLISTED.append((report.nodeid, reason))


@pytest.hookimpl(trylast=True)
def pytest_runtest_logreport(report):
    _note_skip(report)


@pytest.hookimpl(trylast=True)
def pytest_collectreport(report):
    _note_skip(report)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _UNLISTED:
        terminalreporter.section("skips not allowed by tests/skips.toml", red=True)
        for nodeid, reason in _UNLISTED:
            terminalreporter.line(f"{nodeid}: {reason}")


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    if _UNLISTED and exitstatus in (0, 5):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
