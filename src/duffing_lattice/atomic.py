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


@contextlib.contextmanager
def _replacing(path: Path, suffix: str) -> Iterator[tuple[int, Path]]:
    """A new, empty file beside ``path`` under a random name, opened for writing: (fd, its path);
    renamed onto ``path`` when the block ends, removed if it raises (or is interrupted). Created
    with mode 0666, which the kernel masks by the umask, as a plain ``open()`` does."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{suffix}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
        except FileNotFoundError:
            path.parent.mkdir(parents=True, exist_ok=True)
    else:
        raise FileExistsError(f"no free temporary name beside {path}")
    done = False
    try:
        yield fd, tmp
        os.replace(tmp, path)
        done = True
    finally:
        if not done:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was. ``suffix``
    keeps a file extension on the temporary name for writers that infer the format from it.
    """
    with _replacing(Path(path), suffix) as (fd, tmp):
        os.close(fd)
        yield tmp


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file (UTF-8) atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write a binary file atomically (a Zarr store's every file, so kept to four system calls)."""
    path = Path(path)
    with _replacing(path, "") as (fd, _), os.fdopen(fd, "wb") as f:
        f.write(data)
    return path
