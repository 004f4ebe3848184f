"""Mitsuba's variant is chosen by probing libLLVM in a subprocess, never in this process."""

from __future__ import annotations

import glob
import os

import pytest
from crossrender.references.mitsuba import variant


@pytest.mark.parametrize(
    "name, version",
    [("libLLVM-15.so.1", 15), ("libLLVM.so.19.1", 19), ("libLLVM-19.so", 19), ("libLLVM-14.so", 14), ("libfoo.so", None)],
)
def test_llvm_version_from_the_file_name(name, version):
    assert variant.llvm_version(f"/usr/lib/{name}") == version


def test_old_llvm_is_never_loaded_and_nothing_usable_means_scalar(tmp_path, monkeypatch):
    monkeypatch.delenv("CROSSRENDER_MITSUBA_VARIANT", raising=False)
    old = tmp_path / "libLLVM-15.so.1"
    old.write_bytes(b"not a library")
    choice = variant.select_variant([str(old), str(tmp_path / "libLLVM-19.so.1")])
    assert choice.variant == "scalar_rgb"
    details = [p.detail for p in choice.probes]
    assert "LLVM 15 aborts the process on the first kernel: not tried" in details
    assert "no such file" in details
    assert "no working libLLVM >= 16" in choice.reason


def test_a_broken_library_fails_its_probe_without_harming_this_process(tmp_path):
    fake = tmp_path / "libLLVM-19.so"
    fake.write_bytes(b"\x7fELF garbage")
    probe = variant.probe_library(str(fake))
    assert not probe.passed and probe.version == 19


LLVM15 = sorted(glob.glob("/lib/x86_64-linux-gnu/libLLVM-15.so*") + glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-15.so*"))
LLVM19 = sorted(glob.glob("/lib/x86_64-linux-gnu/libLLVM*19*.so*") + glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM*19*"))


@pytest.mark.skipif(not LLVM15, reason="no libLLVM 15 on this machine to prove the subprocess guard against")
def test_llvm_15_aborts_only_the_probe_subprocess():
    probe = variant.probe_library(LLVM15[0])
    assert not probe.passed


@pytest.mark.skipif(not LLVM19, reason="Debian's libllvm19 is not installed (.ci/run installs it)")
def test_libllvm19_selects_the_llvm_variant(monkeypatch):
    monkeypatch.delenv("CROSSRENDER_MITSUBA_VARIANT", raising=False)
    # this process's own choice and pinned library come back afterwards
    monkeypatch.setattr(variant, "_CHOICE", variant._CHOICE)
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", os.environ.get("DRJIT_LIBLLVM_PATH", ""))
    choice = variant.select_variant(refresh=True)
    assert choice.variant == "llvm_ad_rgb", choice.reason
    assert variant.llvm_version(choice.library) >= 16
    assert os.environ.get("DRJIT_LIBLLVM_PATH") == choice.library


@pytest.mark.parametrize("system, ids, expected", [
    ("Linux", ["debian"], "libllvm19"),
    ("Linux", ["raspbian", "debian"], "libllvm19"),
    ("Linux", ["ubuntu", "debian"], "libllvm18"),
    ("Linux", ["fedora"], "llvm-libs"),
    ("Linux", ["gentoo"], "version 16 or newer"),
    ("Darwin", [], "brew install llvm"),
])
def test_doctor_names_what_to_install_per_platform(system, ids, expected):
    assert expected in variant.install_advice(system, ids)


def test_os_release_ids_read_id_and_id_like(tmp_path):
    release = tmp_path / "os-release"
    release.write_text('PRETTY_NAME="Ubuntu 24.04"\nID=ubuntu\nID_LIKE="debian"\n')
    assert variant.os_release_ids(str(release)) == ["ubuntu", "debian"]
    assert variant.os_release_ids(str(tmp_path / "absent")) == []


def test_doctor_exits_2_without_the_fast_variant_and_says_how_to_get_it(monkeypatch, capsys):
    from crossrender.cli.commands import EXIT_BAD_INPUT, main

    monkeypatch.setattr(variant, "_CHOICE", variant.VariantChoice(variant.SCALAR_VARIANT, None, "no working libLLVM >= 16"))
    assert main(["doctor"]) == EXIT_BAD_INPUT
    assert "unavailable here; to get it:" in capsys.readouterr().out
