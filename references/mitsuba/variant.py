"""Choosing Mitsuba's variant safely: `llvm_ad_rgb` when a working libLLVM is found, else `scalar_rgb`.

Measured on these machines: Dr.Jit's LLVM backend needs libLLVM >= 16. With LLVM 14 the
backend is disabled ("the LLVM backend is inactive"); with LLVM 15 the first kernel
aborts the whole process (an LLVM selection error, "Cannot select fminimum"). Debian's
libllvm19 works. A library is therefore only ever tried in a *subprocess* that imports
Dr.Jit with DRJIT_LIBLLVM_PATH pinned to it and evaluates a small kernel; the first one
that passes is pinned in this process's environment before Mitsuba is imported here.
The choice, the library and the reason are kept for Frames and `crossrender doctor`.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

LLVM_VARIANT = "llvm_ad_rgb"
SCALAR_VARIANT = "scalar_rgb"
MINIMUM_LLVM = 16
_PROBE_TIMEOUT_S = 120

# evaluates min(x, 2) summed over [1, 2, 3] with the LLVM backend: 1 + 2 + 2 = 5
_PROBE = """
import drjit as dr
from drjit.llvm import Float
x = Float([1.0, 2.0, 3.0])
print("probe-result", float(dr.sum(dr.minimum(x, 2.0))[0]))
"""


@dataclass(frozen=True)
class Probe:
    library: str
    version: int | None
    passed: bool
    detail: str


@dataclass(frozen=True)
class VariantChoice:
    variant: str
    library: str | None
    reason: str
    probes: tuple[Probe, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {
            "variant": self.variant,
            "libllvm": self.library,
            "reason": self.reason,
            "probes": [p.__dict__ for p in self.probes],
        }


def llvm_version(path: str) -> int | None:
    """The major version in a libLLVM file name: libLLVM-15.so.1, libLLVM.so.19.1, libLLVM-19.so."""
    name = Path(path).name
    match = re.search(r"libLLVM[-.](?:so\.)?(\d+)", name)
    return int(match.group(1)) if match else None


def candidate_libraries() -> list[str]:
    """libLLVM shared libraries the dynamic linker knows, newest first."""
    found: list[str] = []
    try:
        listing = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, timeout=20).stdout
        found += [line.split("=>")[-1].strip() for line in listing.splitlines() if "libLLVM" in line and "=>" in line]
    except (OSError, subprocess.SubprocessError):
        pass
    for folder in ("/usr/lib/x86_64-linux-gnu", "/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib"):
        if os.path.isdir(folder):
            found += [str(p) for p in Path(folder).glob("libLLVM*.so*")]
    unique = sorted({os.path.realpath(p) for p in found if os.path.exists(p)})
    return sorted(unique, key=lambda p: llvm_version(p) or 0, reverse=True)


def probe_library(library: str, timeout: float = _PROBE_TIMEOUT_S) -> Probe:
    """Try one libLLVM in a subprocess; a crash or an abort there costs this process nothing."""
    version = llvm_version(library)
    environment = {**os.environ, "DRJIT_LIBLLVM_PATH": library}
    try:
        result = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                                timeout=timeout, env=environment)
    except subprocess.TimeoutExpired:
        return Probe(library, version, False, f"timed out after {timeout:.0f} s")
    output = result.stdout + result.stderr
    if result.returncode == 0 and re.search(r"probe-result\s+5(\.0+)?\b", output):
        return Probe(library, version, True, "a Dr.Jit LLVM kernel ran and gave the right answer")
    last = [line for line in output.strip().splitlines() if line.strip()][-1:] or ["no output"]
    return Probe(library, version, False, f"exit code {result.returncode}: {last[0][:200]}")


# What to install for a libLLVM >= 16, by platform (the os-release ID, or ID_LIKE), for
# `crossrender doctor`; setup.sh does the Debian and Ubuntu case itself.
INSTALL_ADVICE = {
    "debian": "apt-get install libllvm19 (Debian 12 and later; ./setup.sh does this)",
    "ubuntu": "apt-get install libllvm18 (Ubuntu 24.04; any libllvmN with N >= 16 will do)",
    "fedora": "dnf install llvm-libs",
    "arch": "pacman -S llvm-libs",
    "opensuse": "zypper install libLLVM19 (or another libLLVMN with N >= 16)",
    "darwin": "brew install llvm, then DRJIT_LIBLLVM_PATH=$(brew --prefix llvm)/lib/libLLVM.dylib",
    "windows": "the LLVM installer from the LLVM project, then DRJIT_LIBLLVM_PATH=<its bin>\\LLVM-C.dll",
}


def os_release_ids(path: str = "/etc/os-release") -> list[str]:
    """This Linux's os-release ID and ID_LIKE, most specific first (empty elsewhere)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return []
    fields = dict(line.split("=", 1) for line in text.splitlines() if "=" in line)
    ids = [fields.get("ID", "")] + fields.get("ID_LIKE", "").split()
    return [value.strip().strip('"').lower() for value in ids if value.strip().strip('"')]


def install_advice(system: str | None = None, release_ids: list[str] | None = None) -> str:
    """What to install on this platform so that the llvm variant can be chosen."""
    import platform

    system = (system or platform.system()).lower()
    if system == "linux":
        for name in release_ids if release_ids is not None else os_release_ids():
            for key, advice in INSTALL_ADVICE.items():
                if name == key or name.startswith(key):
                    return advice
        return ("a libLLVM shared library of version 16 or newer from this system's packages, "
                "then DRJIT_LIBLLVM_PATH=/path/to/libLLVM.so if it is not on the linker's path")
    return INSTALL_ADVICE.get(system, "a libLLVM of version 16 or newer, with DRJIT_LIBLLVM_PATH pointing at it")


_CHOICE: VariantChoice | None = None


def select_variant(candidates: list[str] | None = None, refresh: bool = False) -> VariantChoice:
    """The variant this process uses, probing once; pins DRJIT_LIBLLVM_PATH when llvm wins.

    CROSSRENDER_MITSUBA_VARIANT=scalar_rgb forces the scalar variant (no probing).
    """
    global _CHOICE
    if _CHOICE is not None and not refresh and candidates is None:
        return _CHOICE
    forced = os.environ.get("CROSSRENDER_MITSUBA_VARIANT")
    if forced == SCALAR_VARIANT:
        choice = VariantChoice(SCALAR_VARIANT, None, "forced by CROSSRENDER_MITSUBA_VARIANT")
    else:
        pinned = os.environ.get("DRJIT_LIBLLVM_PATH")
        libraries = list(candidates) if candidates is not None else ([pinned] if pinned else []) + candidate_libraries()
        probes: list[Probe] = []
        choice = None
        for library in dict.fromkeys(libraries):
            version = llvm_version(library)
            if not os.path.exists(library):
                probes.append(Probe(library, version, False, "no such file"))
                continue
            if version is not None and version < MINIMUM_LLVM:
                why = "disables Dr.Jit's LLVM backend" if version <= 14 else "aborts the process on the first kernel"
                probes.append(Probe(library, version, False, f"LLVM {version} {why}: not tried"))
                continue
            probe = probe_library(library)
            probes.append(probe)
            if probe.passed:
                choice = VariantChoice(LLVM_VARIANT, library, f"libLLVM {version} passed a probe kernel", tuple(probes))
                break
        if choice is None:
            tried = "; ".join(f"{Path(p.library).name}: {p.detail}" for p in probes) or "no libLLVM found"
            choice = VariantChoice(SCALAR_VARIANT, None, f"no working libLLVM >= {MINIMUM_LLVM} ({tried})", tuple(probes))
    if choice.variant == LLVM_VARIANT and "drjit" not in sys.modules:
        os.environ["DRJIT_LIBLLVM_PATH"] = choice.library
    if candidates is None:
        _CHOICE = choice
    return choice
