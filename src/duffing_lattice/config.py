"""Configuration input: TOML files and ``--set key=value`` overrides.

User input is data: values are parsed as TOML literals (``tomllib``), never evaluated.
A bare word that is not a TOML literal (``boundary=free``) is taken as a string.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterable

from .errors import ParameterError

#: The largest config file read (``/dev/zero`` or a data file given by mistake is refused, not
#: read until memory runs out).
MAX_CONFIG_BYTES = 1 << 20


def show_key(key: str) -> str:
    """A key as it can be shown on a terminal: itself if printable, else its ``repr`` (escapes)."""
    return key if key.isprintable() else repr(key)


def deep_merge(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, tables merged key by key (a ``--set case.N=21`` keeps
    the rest of a config file's ``[case]`` table); other values are replaced."""
    out = copy.deepcopy(dict(base))
    for k, v in overrides.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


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
            problems.append((show_key(key), exc.problems[0][1]))
            continue
        target = out
        *parents, leaf = key.split(".")
        clash = None
        for i, p in enumerate(parents):
            nxt = target.setdefault(p, {})
            if not isinstance(nxt, dict):
                clash = ".".join(parents[:i + 1])
                break
            target = nxt
        if clash is None and isinstance(target.get(leaf), dict) and not isinstance(parsed, dict):
            clash = key
        if clash is not None:
            problems.append((show_key(key), f"conflicts with an earlier --set: {show_key(clash)} is given both as "
                                            "a value and as a table"))
            continue
        if isinstance(parsed, dict) and isinstance(target.get(leaf), dict):
            target[leaf] = deep_merge(target[leaf], parsed)
        else:
            target[leaf] = parsed
    if problems:
        raise ParameterError(problems)
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file with a clear error for a missing or malformed file."""
    p = Path(path)
    try:
        if p.is_dir():
            raise ParameterError([("--config", f"{p} is a directory, not a TOML file")])
        with p.open("rb") as fh:
            data = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ParameterError([("--config", f"file not found: {p}")]) from None
    except OSError as exc:
        raise ParameterError([("--config", f"cannot read {p}: {exc.strerror or exc}")]) from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ParameterError([("--config", f"{p} is larger than {MAX_CONFIG_BYTES // 1024} KiB; "
                                           "a config file is a short TOML text")])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError([("--config", f"{p} is not UTF-8 text (byte {data[exc.start]:#04x} at offset "
                                           f"{exc.start}); TOML files are UTF-8")]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError([("--config", f"{p} is not valid TOML: {exc}")]) from None

