"""Two source trees of crossrender timed side by side: the renderer's methods on the
benchmark workloads, the trees' runs interleaved (A B, B A, ...) in fresh processes, so
that machine drift falls on both alike. For a refactor that must not cost speed.

Run: `python -m crossrender.benchmarks.compare_commits OLD_TREE NEW_TREE [--rounds 7]
[--repeats 5]`, each tree a checkout (e.g. `git worktree add /tmp/old <commit>`). Each
process warms up every method first (Numba's cache, then one render), then times
`repeats` renders of each; a tree's figure is the median over rounds of its per-round
medians. Prints a Markdown table with the ratio new / old.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

# Runs inside a tree: its own package, by the name that tree imports it under.
PROBE = r"""
import json, statistics, sys, time
if {packaged}:
    from crossrender import renderer, scenes
    from crossrender.benchmarks import workloads
else:
    import renderer, scenes
    from benchmarks import workloads
cases = [
    ("height field 99k", workloads.terrain(1024, 224), ("zbuffer", "scanline")),
    ("cornell-box", scenes.load(scenes.library_dir() / "cornell-box.toml"), ("zbuffer", "scanline", "abuffer")),
    ("1000 overlapping triangles", workloads.overlapping_triangles(1000, 1024), ("zbuffer",)),
]
out = {{}}
for name, scene, methods in cases:
    for method in methods:
        renderer.render(scene, method)
        times = []
        for _ in range({repeats}):
            start = time.perf_counter()
            renderer.render(scene, method)
            times.append(time.perf_counter() - start)
        out[f"{{name}} | {{method}}"] = statistics.median(times)
print(json.dumps(out))
"""


def probe(tree: Path, repeats: int) -> dict[str, float]:
    packaged = (tree / "crossrender" / "__init__.py").is_file()
    code = PROBE.format(packaged=packaged, repeats=repeats)
    run = subprocess.run([sys.executable, "-c", code], cwd=tree, capture_output=True, text=True, timeout=1800,
                         env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})
    if run.returncode != 0:
        raise SystemExit(f"{tree}: the probe failed:\n{run.stderr[-3000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


COLD = r"""
import tempfile, time, os
start = time.perf_counter()
if {packaged}:
    from crossrender import renderer
else:
    import renderer
renderer.warm_up()
print(time.perf_counter() - start)
"""


def cold_compile(tree: Path) -> float:
    """Every kernel of every method compiled from an empty cache (renderer.warm_up)."""
    import tempfile

    packaged = (tree / "crossrender" / "__init__.py").is_file()
    with tempfile.TemporaryDirectory() as cache:
        run = subprocess.run([sys.executable, "-c", COLD.format(packaged=packaged)], cwd=tree, capture_output=True,
                             text=True, timeout=1800, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin",
                                                           "HOME": str(Path.home()), "NUMBA_CACHE_DIR": cache})
    if run.returncode != 0:
        raise SystemExit(f"{tree}: the cold compile failed:\n{run.stderr[-3000:]}")
    return float(run.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cold", type=int, default=0, help="also time this many cold compiles of each tree")
    args = parser.parse_args(argv)
    trees = {"old": args.old.resolve(), "new": args.new.resolve()}
    for tree in trees.values():
        probe(tree, 1)  # fills each tree's Numba cache: compile time is not what is compared
    runs = {"old": [], "new": []}
    for r in range(args.rounds):
        for side in (("old", "new") if r % 2 == 0 else ("new", "old")):
            runs[side].append(probe(trees[side], args.repeats))
    cold = {"old": [], "new": []}
    for r in range(args.cold):
        for side in (("old", "new") if r % 2 == 0 else ("new", "old")):
            cold[side].append(cold_compile(trees[side]))
    if args.cold:
        old, new = statistics.median(cold["old"]), statistics.median(cold["new"])
        print(f"cold compile of every kernel (renderer.warm_up, empty cache), median of {args.cold}: "
              f"old {old:.1f} s, new {new:.1f} s, new / old {new / old:.3f}\n")
    print("| workload | method | old (ms) | new (ms) | new / old |\n|---|---|---|---|---|")
    for key in runs["old"][0]:
        old = statistics.median(run[key] for run in runs["old"]) * 1e3
        new = statistics.median(run[key] for run in runs["new"]) * 1e3
        workload, method = key.split(" | ")
        print(f"| {workload} | {method} | {old:.2f} | {new:.2f} | {new / old:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
