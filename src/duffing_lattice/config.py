"""Configuration input: TOML files and ``--set key=value`` overrides.

User input is data: values are parsed as TOML literals (``tomllib``), never evaluated.
A bare word that is not a TOML literal (``boundary=free``) is taken as a string.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Iterable

from .errors import ParameterError


def parse_value(text: str) -> Any:
    """One TOML literal (number, string, boolean, array, inline table) or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        stripped = text.strip()
        if stripped and all(c.isalnum() or c in "-_.+" for c in stripped):
            return stripped
        raise ParameterError([("--set", f"value {text!r} is not a TOML literal "
                               "(quote strings, write lists as [1, 2])")]) from None


def parse_sets(items: Iterable[str]) -> dict[str, Any]:
    """``["N=21", "Theta=0.33"]`` -> ``{"N": 21, "Theta": 0.33}``; dotted keys nest."""
    out: dict[str, Any] = {}
    problems = []
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            problems.append(("--set", f"expected key=value, got {item!r}"))
            continue
        try:
            parsed = parse_value(value)
        except ParameterError as exc:
            problems.append((key, exc.problems[0][1]))
            continue
        target = out
        *parents, leaf = key.split(".")
        for p in parents:
            target = target.setdefault(p, {})
        target[leaf] = parsed
    if problems:
        raise ParameterError(problems)
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file with a clear error for a missing or malformed file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError([("--config", f"file not found: {p}")]) from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError([("--config", f"{p} is not valid TOML: {exc}")]) from None

