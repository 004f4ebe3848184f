"""Files written whole or not at all: a temporary file beside the target, renamed over it.

A reader never sees half a file, a failed write leaves no temporary file, and the file
gets the mode the umask gives (mkstemp's own 0600 would hide results and reports from
the CI steps, web servers and colleagues that read them).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Callable


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomically(path, write: Callable[[str], None]) -> Path:
    """`write(tmp)` fills a temporary file beside `path`, which then replaces `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def write_bytes_atomically(path, data: bytes) -> Path:
    def write(tmp):
        with open(tmp, "wb") as out:
            out.write(data)
    return write_atomically(path, write)


def write_text_atomically(path, text: str) -> Path:
    return write_bytes_atomically(path, text.encode("utf-8"))
