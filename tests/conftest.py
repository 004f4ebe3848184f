"""Test-wide options: `--slow` runs the property-based tests with many more examples."""

from __future__ import annotations

from hypothesis import HealthCheck, settings

# CI: a fixed, seeded number of examples (derandomized: the same examples every run)
settings.register_profile("ci", max_examples=12, deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("slow", max_examples=300, deadline=None, derandomize=False, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="run the property-based tests with 300 random examples each instead of 12 fixed ones")


def pytest_configure(config):
    settings.load_profile("slow" if config.getoption("--slow") else "ci")
