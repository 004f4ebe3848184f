"""`crossrender bench --quick` runs (never timed here), so the benchmarks cannot rot."""

from __future__ import annotations

import json

import pytest

from tests.llvm import needs_llvm


@pytest.mark.slow
@needs_llvm
def test_the_quick_benchmark_runs_and_verifies_every_pair_before_timing(tmp_path):
    from crossrender.cli.commands import main

    assert main(["bench", "--quick", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "bench.json").read_text())
    assert report["unverified"] == []
    for section in ("visibility", "illumination", "shadows", "antialiasing"):
        entries = report["sections"][section]
        assert entries and all(entry["verified"] and all(entry["verified"].values()) for entry in entries)
        for entry in entries:
            for stats in entry["times"].values():
                assert stats["min"] <= stats["median"] <= stats["max"] and len(stats["times"]) == report["repeats"]
            # every reference is timed single-threaded and with all its threads, and says which
            references = {}
            for side in entry["times"]:
                if side.startswith(("embree", "mitsuba", "llvmpipe")):
                    base, _, threads = side.rpartition(", ")
                    references.setdefault(base, []).append(threads)
            assert references and all(len(threads) == 2 and "1 thread" in threads
                                      for threads in references.values()), references
    # the shading pass beside llvmpipe's, the same model over our visible surfaces (or a
    # stated reason it did not run)
    shading = report["sections"]["illumination"][0]["llvmpipe_shading"]
    assert "skipped" in shading or all(stats["verified"] for stats in shading.values())
    assert set(report["scaling"]["exponents"]) == {"triangles", "pixels", "depth_complexity", "lights",
                                                   "transparent_layers"}
    for curve in ("triangles", "pixels", "depth_complexity"):  # our methods and both references
        assert set(report["scaling"]["exponents"][curve]) == {
            "zbuffer", "scanline", "abuffer 1 sample", "embree trace (1 thread)", "mitsuba ray_intersect (1 thread)"}
    assert (tmp_path / "bench.md").read_text().startswith("# crossrender benchmarks (quick)")
    assert len(list(tmp_path.glob("scaling-*.png"))) == 5


@needs_llvm
def test_one_section_with_its_own_repeats_runs_alone(tmp_path):
    from crossrender.cli.commands import main

    assert main(["bench", "--quick", "--section", "shadows", "--repeats", "2", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "bench.json").read_text())
    assert set(report["sections"]) == {"shadows"} and "scaling" not in report and report["first_call"] == {}
    (entry,) = report["sections"]["shadows"]
    assert all(len(stats["times"]) == 2 for stats in entry["times"].values())
    markdown = (tmp_path / "bench.md").read_text()
    assert "## shadows" in markdown and "## Scaling" not in markdown and "## visibility" not in markdown
    assert not list(tmp_path.glob("scaling-*.png"))


@pytest.mark.parametrize("arguments, message", [(["--section", "speed"], "'speed' is not a section"),
                                                (["--repeats", "0"], "--repeats must be at least 1")])
def test_a_bad_section_or_repeat_count_is_refused_before_anything_runs(tmp_path, capsys, arguments, message):
    from crossrender.cli.commands import main

    assert main(["bench", "--quick", *arguments, "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_each_round_runs_every_side_once_and_no_side_always_follows_the_same_one():
    from crossrender.benchmarks.suite import interleaved, round_orders

    names = ["zbuffer", "scanline", "embree", "mitsuba", "llvmpipe 1", "llvmpipe default"]
    orders = round_orders(names, 9)
    assert all(sorted(order) == sorted(names) for order in orders)
    assert orders == round_orders(names, 9)  # seeded: a run can be repeated
    # in a fixed order zbuffer, first in every round, always followed the peer, last; in
    # a rotation (A B C, B C A, ...) it still follows it in all rounds but one
    sequence = [name for order in orders for name in order]
    for name in names:
        before = [sequence[k - 1] for k in range(1, len(sequence)) if sequence[k] == name]
        assert max(before.count(other) for other in set(before)) <= len(orders) // 2, name

    ran = []
    sides = {name: (lambda name=name: ran.append(name) or 0.001) for name in names}
    times = interleaved(sides, 4)
    assert ran[: len(names)] == names  # the warm-up calls, apart
    timed = ran[len(names):]
    assert [timed[k * len(names):(k + 1) * len(names)] for k in range(4)] == round_orders(names, 4)
    assert all(stats["times"] == [0.001] * 4 and stats["warmup"] == 0.001 for stats in times.values())


def test_the_visibility_targets_of_about_100k_triangles_apply_to_those_workloads_alone():
    """The issue sets 15 ms, 0.1x Embree and 0.5x Mitsuba for visibility on ~100k
    triangles at 1024x1024, and 0.5x llvmpipe on each workload: a 1M-triangle workload
    gets the llvmpipe row alone, and a slow one of ~100k is reported as not met."""
    from crossrender.benchmarks.suite import targets

    def entry(name, triangles, ours, embree, mitsuba, llvmpipe):
        return {"workload": name, "triangles": triangles, "size": "1024x1024",
                "times": {"zbuffer": {"median": ours}, "embree trace, 1 thread": {"median": embree},
                          "mitsuba ray_intersect, 1 thread": {"median": mitsuba},
                          "llvmpipe, 1 thread": {"median": llvmpipe}},
                "llvmpipe": {"1 thread": {"verified": True, "side": "llvmpipe, 1 thread"}}}

    report = {"sections": {"visibility": [entry("terrain-99k", 99_000, 0.012, 0.1, 0.02, 0.05),
                                          entry("terrain-1m", 1_000_000, 0.05, 0.2, 0.1, 0.2)]}}
    rows = {(row["workload"], row["target"]): row["met"] for row in targets(report)}
    about_100k = [target for workload, target in rows if workload == "terrain-99k"]
    assert len(about_100k) == 4 and all("llvmpipe" in t or "~100k" in t for t in about_100k)
    assert [target for workload, target in rows if workload == "terrain-1m"] == [
        "visibility <= 0.5x llvmpipe (1 thread)"]
    assert rows[("terrain-99k", "visibility on ~100k triangles <= 0.1x Embree's trace (1 thread)")] is False  # 0.12x
    assert rows[("terrain-99k", "visibility on ~100k triangles <= 0.5x Mitsuba ray_intersect (1 thread)")] is False
    assert rows[("terrain-99k", "visibility on ~100k triangles <= 15 ms")] is True
    assert rows[("terrain-1m", "visibility <= 0.5x llvmpipe (1 thread)")] is True
