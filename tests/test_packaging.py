"""One installed package: `pip install .` puts exactly `crossrender` into site-packages,
with every part, the bundled library and the report templates, and the documented
entry points work through it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import crossrender

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_list_names_every_folder_of_every_part():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {"crossrender"} | {
        "crossrender." + path.parent.relative_to(ROOT).as_posix().replace("/", ".")
        for part in crossrender.PARTS for path in (ROOT / part).rglob("__init__.py")}
    assert set(config["packages"]) == folders
    assert {name for name in config["package-dir"]} == {"crossrender"} | {f"crossrender.{p}" for p in crossrender.PARTS}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    site, source = tmp_path_factory.mktemp("site"), tmp_path_factory.mktemp("source") / "crossrender"
    # a copy, so the build's folders (build/, *.egg-info) are not left in the checkout
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".*", "build", "out", "tests", "__pycache__",
                                                                  "*.egg-info"))
    run = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(site),
                          str(source)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    return site


def _run(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


@pytest.mark.slow
def test_pip_install_puts_one_top_level_package(installed):
    top = {p.name for p in installed.iterdir() if not p.name.endswith((".dist-info", ".egg-info"))}
    assert top - {"bin"} == {"crossrender"}
    package = installed / "crossrender"
    assert {p.name for p in package.iterdir() if p.is_dir()} >= set(crossrender.PARTS)
    assert (package / "scenes" / "library" / "cornell-box.toml").is_file()
    assert (package / "scenes" / "library" / "hard" / "one-pixel.toml").is_file()
    assert (package / "reports" / "templates" / "report.html.j2").is_file()


@pytest.mark.slow
def test_the_installed_package_loads_traces_and_runs_its_command_line(installed, tmp_path):
    code = ("import crossrender, numpy as np\n"
            "assert crossrender.__file__.startswith(%r), crossrender.__file__\n"
            "scene = crossrender.load(crossrender.scenes.library_dir() / 'spheres-kd.toml')\n"
            "ids = crossrender.references.embree.render(scene).ids\n"
            "print(crossrender.render, float(np.mean(ids >= 0)))\n") % str(installed)
    run = _run(installed, "-c", code, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    assert float(run.stdout.split()[-1]) > 0.1
    listed = _run(installed, "-m", "crossrender", "scenes", cwd=tmp_path)
    assert listed.returncode == 0 and "cornell-box" in listed.stdout, listed.stderr[-2000:]


@pytest.mark.slow_only
def test_the_installed_package_renders_and_compares(installed, tmp_path):
    # its kernels compile afresh in the installed copy, which takes long for CI
    compared = _run(installed, "-m", "crossrender", "compare", "spheres-kd", "--against", "embree", "--out",
                    str(tmp_path / "out"), cwd=tmp_path)
    assert compared.returncode == 0, compared.stdout[-2000:] + compared.stderr[-2000:]
    assert (tmp_path / "out" / "result.json").is_file()
