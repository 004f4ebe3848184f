#!/usr/bin/env bash
# Set up crossrender on this machine, from nothing but Python >= 3.11 and the package
# registries: the system libraries it needs, a virtual environment in .venv, the project.
#
#   ./setup.sh          the main job: a libLLVM >= 16 for Mitsuba's fast variant
#                       (llvm_ad_rgb), .venv and the project
#   ./setup.sh --test   also what the tests drive: Debian's chromium (the HTML report's
#                       browser test), EGL and Mesa (the llvmpipe peer), the test and
#                       bench extras
#
# System packages come from apt-get, as root or through sudo. Tested on Debian 12
# (bookworm), whose main archive has libllvm19. Without apt-get, or without the rights
# to use it, it says what is missing and goes on: Mitsuba then falls back to its scalar
# variant (the same verdicts, much slower), and `crossrender doctor` names what to
# install for this platform.
set -euo pipefail
cd "$(dirname "$0")"

extras=""
with_tests=0
for argument in "$@"; do
    case "$argument" in
        --test) with_tests=1; extras="[test,bench]" ;;
        -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "setup.sh: unknown option $argument (use --test or nothing)" >&2; exit 2 ;;
    esac
done

say() { echo "setup.sh: $*" >&2; }

python=${PYTHON:-python3}
if ! "$python" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    say "crossrender needs Python 3.11 or newer as $python (set PYTHON=/path/to/python3.11)"
    exit 2
fi

# the Dr.Jit LLVM backend needs libLLVM >= 16: 14 disables it, 15 aborts the process
have_llvm() {
    ldconfig -p 2>/dev/null | grep -oE 'libLLVM[-.](so\.)?[0-9]+' | grep -oE '[0-9]+$' \
        | awk '$1 >= 16 { found = 1 } END { exit !found }'
}

# (each reads a command's whole output first: under pipefail, grep -q closing the pipe
# early would fail the command before it)
debian_installed() {  # true where dpkg is absent: nothing to install that way
    command -v dpkg-query >/dev/null || return 0
    local status
    status=$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null || true)
    [[ "$status" == *"ok installed"* ]]
}

installable() {  # a Debian package apt-get can install here
    local policy
    policy=$(apt-cache policy "$1" 2>/dev/null || true)
    [[ "$policy" =~ Candidate:\ [^\(] ]]
}

packages=()
if ! have_llvm; then
    llvm_package=""
    if command -v apt-cache >/dev/null; then
        for version in 19 18 17 16 20 21; do
            if installable "libllvm$version"; then llvm_package="libllvm$version"; break; fi
        done
    fi
    if [ -n "$llvm_package" ]; then
        packages+=("$llvm_package")
    else
        say "no libLLVM >= 16 here and none apt-get knows of: Mitsuba will use scalar_rgb (run 'crossrender doctor')"
    fi
fi
if ! "$python" -c 'import ensurepip, venv' 2>/dev/null; then
    packages+=(python3-venv)
fi
if [ "$with_tests" -eq 1 ]; then
    command -v chromium >/dev/null || packages+=(chromium)
    for package in libegl1 libgl1-mesa-dri; do
        debian_installed "$package" || packages+=("$package")
    done
fi

if [ "${#packages[@]}" -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then
        as_root=()
    elif command -v sudo >/dev/null; then
        as_root=(sudo)
    else
        as_root=(none)
    fi
    if ! command -v apt-get >/dev/null || [ "${as_root[*]}" = none ]; then
        say "cannot install ${packages[*]} (needs apt-get as root or through sudo): install them by hand"
    else
        say "installing ${packages[*]} with apt-get"
        "${as_root[@]}" apt-get update -qq
        "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${packages[@]}" >/dev/null
    fi
fi

if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
.venv/bin/pip install -q --disable-pip-version-check -e ".$extras"
