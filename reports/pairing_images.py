"""The images of a comparison, written as it runs: each renderer's frame (EXR, PNG, ids,
depth), the visibility classes and the error heatmaps of each pairing.

`compare(scene, ..., images=PairingImages(folder))`: the harness (comparisons) decides
what is drawn and names the files; this writes them, so that the harness writes no file.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np
from crossrender.comparisons import metrics, visibility
from crossrender.comparisons.harness import BitIdentical


class PairingImages:
    """The images a comparison writes, if it has a folder.

    File names are decided at once, so pairings can point at them; the encoding and
    writing (PNG, EXR, heatmaps: most of the harness's own time, and no input to any
    verdict) go to one background thread while the comparison renders on. `close()`
    waits for them and raises the first error; the main thread's share (deciding,
    then waiting at the end) is the "images" stage, the writer's own time is
    `background_seconds`.
    """

    def __init__(self, out_dir: Path | str):
        self.out_dir, self.work = Path(out_dir), None
        self.written = BitIdentical()  # error images, by their inputs
        self.files: dict[str, dict[str, str]] = {}  # renderer name -> {"png", "exr", "ids", "depth"} file names
        self.background_seconds = 0.0
        self._pending = []
        self._pool = None
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="crossrender-images")

    def bind(self, work) -> "PairingImages":
        """The comparison's stage timer: deciding and waiting count as its "images" stage."""
        self.work = work
        return self

    def _later(self, job: Callable[[], None]) -> None:
        def timed():
            clock = time.perf_counter()
            try:
                job()
            finally:
                self.background_seconds += time.perf_counter() - clock  # this thread's alone

        self._pending.append(self._pool.submit(timed))

    def __enter__(self) -> "PairingImages":
        return self

    def __exit__(self, error_type, error, traceback) -> None:
        # an error of the comparison's own goes on; a write's error is raised only without one
        self.close(raise_errors=error_type is None)

    def close(self, raise_errors: bool = True) -> None:
        """Wait for every image (after an error elsewhere too: none is left half-written)
        and raise the first error a write met."""
        if self._pool is None:
            return
        with self.work.stage("images"):
            self._pool.shutdown(wait=True)
        self._pool = None
        if raise_errors:
            for future in self._pending:
                future.result()

    def _png(self, name: str, rgb8: Callable[[], np.ndarray]) -> dict[str, str]:
        from crossrender.reports.images import slug, write_png

        path = self.out_dir / f"{slug(name)}.png"
        self._later(lambda: write_png(path, rgb8()))
        return {name: path.name}

    def frame(self, frame, name: str) -> None:
        from crossrender.reports.images import (
            frame_image_names,
            id_colours,
            slug,
            write_frame_images,
        )

        with self.work.stage("images"):
            if frame.radiance is not None:
                stem = slug(name)
                self.files[name] = frame_image_names(stem)
                self._later(lambda: write_frame_images(frame, self.out_dir, stem))
            else:
                self.files[name] = {"ids": next(iter(self._png(f"{name} ids", lambda: id_colours(frame.ids)).values()))}

    def array(self, radiance: np.ndarray, name: str) -> None:
        """A reference given as an image: its EXR and PNG, like a Frame's."""
        from crossrender.reports.images import slug, srgb8, write_exr, write_png

        with self.work.stage("images"):
            stem = slug(name)

            def write():
                write_exr(self.out_dir / f"{stem}.exr", radiance)
                write_png(self.out_dir / f"{stem}.png", srgb8(radiance))

            self._later(write)
            self.files[name] = {"exr": f"{stem}.exr", "png": f"{stem}.png"}

    def classes(self, result, name: str) -> dict[str, str]:
        with self.work.stage("images"):
            return self._png(f"{name} visibility classes", lambda: visibility.class_image(result))

    def errors(self, ours, ref, name: str, flip_map: np.ndarray | None) -> dict[str, str]:
        """Absolute and relative error heatmaps and the FLIP map; a pairing whose images
        are bit-identical to an earlier one's points at that one's files."""
        from crossrender.reports.images import heatmap

        kinds = ("abs error", "rel error", "flip")
        with self.work.stage("images"):
            arrays = (ours, ref, flip_map)
            earlier = self.written.get(arrays)
            if earlier is not None:
                return {f"{name} {kind}": file for kind, file in zip(kinds, earlier.values())}

            def absolute():
                return heatmap(np.abs(np.asarray(ours, dtype=np.float64) - ref).max(axis=2))

            def relative():
                ours64, ref64 = np.asarray(ours, dtype=np.float64), np.asarray(ref, dtype=np.float64)
                return heatmap(metrics.relative_error(ours64, ref64, metrics.radiance_floor(ref64)).max(axis=2),
                               log_floor=1e-6)

            written = {}
            written.update(self._png(f"{name} abs error", absolute))
            written.update(self._png(f"{name} rel error", relative))
            if flip_map is not None:
                written.update(self._png(f"{name} flip", lambda: heatmap(flip_map, vmax=1.0)))
            return self.written.put(arrays, written)
