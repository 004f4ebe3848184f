"""The house's one-way layers (docs/architecture.md), enforced: import-linter's layers
contract from pyproject.toml on the package as it installs, and no import cycle among
the modules of any part."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import crossrender
from tests.layers import ROOT, assemble


@pytest.fixture(scope="module")
def assembled(tmp_path_factory):
    return assemble(tmp_path_factory.mktemp("installed"))


def _in_assembled(assembled, code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          cwd=assembled, env={"PYTHONPATH": str(assembled), "PATH": "/usr/bin:/bin"}, timeout=300)


def _lint(folder) -> subprocess.CompletedProcess:
    lint_imports = Path(sys.executable).parent / "lint-imports"
    return subprocess.run([str(lint_imports), "--config", str(ROOT / "pyproject.toml")], capture_output=True,
                          text=True, cwd=folder, env={"PYTHONPATH": str(folder), "PATH": "/usr/bin:/bin"}, timeout=300)


def test_the_layers_contract_holds(assembled):
    run = _lint(assembled)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "1 kept, 0 broken" in run.stdout


def test_a_backward_import_breaks_the_contract(tmp_path):
    broken = assemble(tmp_path)
    (broken / "crossrender" / "scenes" / "backward.py").write_text("from crossrender.renderer import camera\n")
    run = _lint(broken)
    assert run.returncode != 0 and "crossrender.scenes.backward -> crossrender.renderer.camera" in run.stdout


def test_no_part_has_an_import_cycle_among_its_modules(assembled):
    run = _in_assembled(assembled, f"""
        import grimp, json
        from tests_layers import module_cycles
        graph = grimp.build_graph("crossrender")
        print(json.dumps({{part: module_cycles(graph, "crossrender." + part) for part in {list(crossrender.PARTS)!r}}}))
    """.replace("from tests_layers import module_cycles", f"import sys; sys.path.append({str(ROOT)!r}); from tests.layers import module_cycles"))
    assert run.returncode == 0, run.stderr[-2000:]
    import json

    cycles = {part: found for part, found in json.loads(run.stdout).items() if found}
    assert cycles == {}


def test_the_layers_name_every_part():
    import tomllib

    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]["layers"]
    named = {name.strip().removeprefix("crossrender.") for layer in layers for name in layer.split("|")}
    assert named == set(crossrender.PARTS)
