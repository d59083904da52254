"""The size of an example run: ``small`` (CI, seconds) or ``paper`` (the paper's settings).

Each example reads it from its first command-line argument or from the environment variable
``DUFFING_EXAMPLE_SIZE`` (default ``small``), and writes its files under ``DUFFING_EXAMPLE_OUT``
(default ``examples-out``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

SIZES = ("small", "paper")


def size() -> str:
    args = [a for a in sys.argv[1:] if not a.startswith("-")]
    value = args[0] if args else os.environ.get("DUFFING_EXAMPLE_SIZE", "small")
    if value not in SIZES:
        raise SystemExit(f"size must be one of {SIZES}, got {value!r}")
    return value


def out_dir() -> Path:
    p = Path(os.environ.get("DUFFING_EXAMPLE_OUT", "examples-out"))
    p.mkdir(parents=True, exist_ok=True)
    return p
