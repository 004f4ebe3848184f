"""Mitsuba's scalar_rgb variant on a benchmark workload, in a process of its own.

The variant is chosen once per process and the bench's own process runs llvm_ad_rgb, so
the scalar back end's time is measured here: `python -m benchmarks.scalar_variant
SCENE.pickle`, which prints one JSON line with the pixel-centre estimator's seconds (two
renders, the first apart as warm-up: translation and plugin registration). What a
machine without a libLLVM >= 16 pays for every Mitsuba render; no target, its remedy is
setup.sh.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time


def main(path: str) -> int:
    os.environ["CROSSRENDER_MITSUBA_VARIANT"] = "scalar_rgb"
    from crossrender.references import mitsuba

    with open(path, "rb") as handle:
        scene, effects = pickle.load(handle)
    seconds = []
    for _ in range(2):
        start = time.perf_counter()
        frame = mitsuba.render(scene, effects=effects)
        seconds.append(time.perf_counter() - start)
    print(json.dumps({"variant": frame.source["variant"], "warmup": seconds[0], "seconds": seconds[1],
                      "pixels": int(frame.ids.size)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
