"""Where Numba's time went, per kernel: type inference, lowering, LLVM's optimisation and
code generation, Numba's other passes, and loading from the cache.

`crossrender` records it for one command when CROSSRENDER_COMPILE_PROFILE names a JSON
file to write (cli/commands.py), as the bench's first-call section runs it:

    CROSSRENDER_COMPILE_PROFILE=out.json crossrender render spheres-kd

Numba announces each compile ("numba:compile"), each pass of its pipeline
("numba:run_pass") and each hold of the LLVM lock ("numba:llvm_lock") as nested events
(numba.core.event); each one's time is charged to the kernel compiling at that moment,
less what nested in it, so the columns add up to the time spent compiling. A kernel
Numba compiles while typing another (a callee it does not inline) has a row of its own.
"""

from __future__ import annotations

import collections
import json
import time
from pathlib import Path

STAGES = ("type_inference", "lowering", "llvm", "other_passes", "cache_load")
_PASS_STAGE = {"nopython_type_inference": "type_inference", "partial_type_inference": "type_inference",
               "native_lowering": "lowering"}


class CompileProfile:
    """Listens to Numba's events and times cache loads; `rows()` is the table."""

    def __init__(self):
        self.table = collections.defaultdict(collections.Counter)
        self.compiles = 0
        self._open = []  # [kind, name, start, time of nested events]

    def install(self):
        from numba.core import caching
        from numba.core import event

        profile = self

        class Listener(event.Listener):
            def on_start(self, e):
                profile._start(e)

            def on_end(self, e):
                profile._end(e)

        for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
            event.register(kind, Listener())
        load = caching.Cache.load_overload

        def timed_load(cache, sig, target_context):
            start = time.perf_counter()
            try:
                return load(cache, sig, target_context)
            finally:
                self.table[_name(cache._py_func)]["cache_load"] += time.perf_counter() - start

        caching.Cache.load_overload = timed_load

    def _start(self, e):
        if e.kind == "numba:compile":
            name = _name(e.data["dispatcher"].py_func)
            self.compiles += 1
        elif e.kind == "numba:run_pass":
            name = e.data["name"].split(" [")[0]
        else:
            name = e.kind
        self._open.append([e.kind, name, time.perf_counter(), 0.0])

    def _end(self, e):
        kind, name, start, nested = self._open.pop()
        took = time.perf_counter() - start
        if self._open:
            self._open[-1][3] += took
        own = took - nested
        compiling = next((f[1] for f in reversed(self._open) if f[0] == "numba:compile"), None)
        if kind == "numba:compile":
            self.table[name]["signatures"] += 1
            self.table[name]["other_passes"] += own
        elif compiling is None:
            return  # LLVM work outside any compile (a cached library's set-up): in cache_load
        elif kind == "numba:run_pass":
            self.table[compiling][_PASS_STAGE.get(name, "other_passes")] += own
        else:
            self.table[compiling]["llvm"] += own

    def rows(self) -> list[dict]:
        rows = [{"kernel": name, "signatures": int(c["signatures"]),
                 **{stage: round(c[stage], 4) for stage in STAGES}} for name, c in self.table.items()]
        rows.sort(key=lambda r: -sum(r[s] for s in STAGES))
        return rows

    def write(self, path, command: list[str], seconds: float, code) -> None:
        Path(path).write_text(json.dumps({"command": command, "exit": code, "seconds": seconds,
                                          "compiles": self.compiles, "kernels": self.rows()}, indent=1))


def _name(py_func) -> str:
    return f"{py_func.__module__}.{py_func.__qualname__}".removeprefix("crossrender.")


