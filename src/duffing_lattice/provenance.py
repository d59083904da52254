"""Where a result came from: the package version and the git revision of the source tree.

Both are computed lazily and once per process (the git revision needs two subprocesses).
"""

from __future__ import annotations

import functools
import subprocess
from importlib import metadata
from pathlib import Path


@functools.cache
def version() -> str:
    """The installed package version (``importlib.metadata``), or ``"unknown"`` when not installed."""
    try:
        return metadata.version("duffing-lattice")
    except metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def git_revision() -> str:
    """The git revision of the source tree this package runs from (``-dirty`` if modified), or 'unknown'."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        rev = out.stdout.strip()
        if out.returncode == 0 and rev:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                   capture_output=True, text=True, timeout=5).stdout.strip()
            return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def provenance() -> dict[str, str]:
    """``{"package": ..., "version": ..., "git_revision": ...}`` for a result's attributes."""
    return {"package": "duffing-lattice", "version": version(), "git_revision": git_revision()}
