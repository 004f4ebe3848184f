"""The installed shape of the package, assembled from the repository's folders in a
temporary directory (crossrender/<part>/...), so that import-linter and grimp, which
walk a package's own folder, see every part."""

from __future__ import annotations

import shutil
from pathlib import Path

import crossrender

ROOT = Path(__file__).resolve().parents[1]


def assemble(target: Path) -> Path:
    package = target / "crossrender"
    shutil.copytree(ROOT / "crossrender", package, ignore=shutil.ignore_patterns("__pycache__"))
    for part in crossrender.PARTS:
        shutil.copytree(ROOT / part, package / part, ignore=shutil.ignore_patterns("__pycache__", "library", "templates"))
    return target


def module_cycles(graph, package: str) -> list[list[str]]:
    """The import cycles among the modules of `package` (strongly connected components
    of more than one module, by Tarjan's algorithm); a sub-package's modules count apart."""
    modules = sorted(m for m in graph.find_descendants(package))
    edges = {m: sorted(i for i in graph.find_modules_directly_imported_by(m) if i in modules) for m in modules}
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(module):
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for imported in edges[module]:
            if imported not in index:
                visit(imported)
                low[module] = min(low[module], low[imported])
            elif imported in on_stack:
                low[module] = min(low[module], index[imported])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for module in modules:
        if module not in index:
            visit(module)
    return components
