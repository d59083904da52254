"""Atomic file output: write under a temporary name beside the target, then rename.

A crash (or a full disk) never leaves a half-written file at the target: either the old file
or the new one is there, and the temporary file is removed on any error. Files get the mode a
plain ``open()`` would give them (0666 masked by the user's umask), not ``mkstemp``'s 0600.
Temporary files are named ``.NAME.<random>[SUFFIX].tmp``.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator


def _temporary(path: Path, suffix: str) -> tuple[int, Path]:
    """A new, empty file beside ``path`` under a random name, opened for writing: (fd, path).
    Created with mode 0666, which the kernel masks by the umask, as a plain ``open()`` does."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{suffix}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
        except FileNotFoundError:
            path.parent.mkdir(parents=True, exist_ok=True)
    raise FileExistsError(f"no free temporary name beside {path}")


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was. ``suffix``
    keeps a file extension on the temporary name for writers that infer the format from it.
    """
    path = Path(path)
    fd, tmp = _temporary(path, suffix)
    os.close(fd)
    done = False
    try:
        yield tmp
        os.replace(tmp, path)
        done = True
    finally:
        if not done:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file (UTF-8) atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write a binary file atomically (a Zarr store's every file, so kept to four system calls)."""
    path = Path(path)
    fd, tmp = _temporary(path, "")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return path
