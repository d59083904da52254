"""Results as data: xarray Datasets with units and provenance, written atomically to Zarr."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Collection, Iterator, Mapping, MutableMapping
from datetime import datetime, timezone
from enum import Enum
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr
import zarr
from zarr.core.buffer.cpu import Buffer

from . import atomic
from .provenance import git_revision, version
from .solvers.results import observable_attrs


#: Age (s) after which a ``.NAME.tmp-*`` store beside a target is a dead writer's left-over.
STALE_TMP_S = 3600.0


def _jsonable(x: Any) -> Any:
    if isinstance(x, Enum):          # a Status or SpecialKind: its label, not its integer
        return str(x)
    if isinstance(x, Mapping):       # dicts and the read-only settings of results
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return str(x)  # a Status, a path: its text


def provenance(config: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """Dataset attributes: the full configuration (JSON), package version, git revision, time."""
    attrs = {
        "config": json.dumps(_jsonable(config), sort_keys=True),
        "package": "duffing-lattice",
        "package_version": version(),
        "git_revision": git_revision(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    for k, v in extra.items():
        attrs[k] = json.dumps(_jsonable(v)) if isinstance(v, (Mapping, list, tuple)) else _jsonable(v)
    return attrs


def _old_copies(path: Path) -> list[Path]:
    return sorted(path.parent.glob(f".{path.name}.old-*"), key=lambda p: p.stat().st_mtime)


def recover(path: str | Path) -> Path | None:
    """Finish a :func:`write_zarr` that was interrupted between its two renames.

    With nothing at ``path`` and the previous store beside it (``.NAME.old-*``), that store is
    renamed back; with a store at ``path``, old copies are left-overs of a finished swap and are
    removed. Returns the path restored, or None.
    """
    path = Path(path)
    old = _old_copies(path) if path.parent.is_dir() else []
    restored = None
    if old and not path.exists():
        restored = old.pop()  # the newest one is the store that was at path
        os.replace(restored, path)
    for p in old:
        shutil.rmtree(p, ignore_errors=True)
    return restored


class DirectoryMapping(MutableMapping[str, Any]):
    """A folder as the key -> bytes mapping behind a zarr ``MemoryStore``: each key a file under
    ``root`` (the layout of zarr's LocalStore), read and written in the calling thread; with
    ``atomic_files`` each file is written atomically (:mod:`duffing_lattice.atomic`), as
    LocalStore writes them. Open a store on a folder with :func:`open_group`.

    Why: zarr's LocalStore sends every file read and write through a thread pool, and on two
    cores that the workers keep busy each hop waits for a core. Side by side (medians of 5): a
    Monte Carlo's final write (54 arrays) 0.52 s through LocalStore, 0.30 s through this;
    the runner's writes of its 34 tasks and skeleton, replayed, 0.92-0.97 s against 0.64 s.
    """

    def __init__(self, root: str | Path, atomic_files: bool = True):
        self.root = Path(root)
        self.atomic_files = atomic_files
        self._folders: set[Path] = set()
        # The keys, listed once: zarr lists a prefix (every key) each time it creates an array.
        # One writer at a time (the study runner's lock, or a temporary store's own writer).
        self._keys: set[str] = set()
        for folder, _, files in os.walk(self.root):
            rel = Path(folder).relative_to(self.root).as_posix()
            self._keys.update(f if rel == "." else f"{rel}/{f}" for f in files
                              if not (f.startswith(".") and f.endswith(".tmp")))   # a writer's temporary file

    def __getitem__(self, key: str) -> Any:
        if key not in self._keys:
            raise KeyError(key)
        try:
            data = (self.root / key).read_bytes()
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            raise KeyError(key) from None
        return Buffer.from_bytes(data)

    def __setitem__(self, key: str, value: Any) -> None:
        target = self.root / key
        if self.atomic_files:
            atomic.write_bytes(target, value.to_bytes())
        else:
            if target.parent not in self._folders:
                target.parent.mkdir(parents=True, exist_ok=True)
                self._folders.add(target.parent)
            target.write_bytes(value.to_bytes())
        self._keys.add(key)

    def __delitem__(self, key: str) -> None:
        if key not in self._keys:
            raise KeyError(key)
        self._keys.discard(key)
        with contextlib.suppress(FileNotFoundError):
            (self.root / key).unlink()

    def __contains__(self, key: object) -> bool:
        return key in self._keys

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._keys))

    def __len__(self) -> int:
        return len(self._keys)


#: Variables smaller than this (bytes) are written uncompressed: compressing a few kilobytes saves
#: next to nothing on disk, and zarr compresses each chunk in a thread pool, one more hop of
#: threads per array (a Monte Carlo's 54 arrays: 0.237 s compressed, 0.174 s so, medians of 7).
UNCOMPRESSED_BYTES = 65536


def directory_store(path: str | Path, *, read_only: bool = False, atomic_files: bool = True) -> Any:
    """A zarr store of a folder through :class:`DirectoryMapping` (for ``zarr.open_group``,
    ``xr.open_zarr`` and ``to_zarr``)."""
    return zarr.storage.MemoryStore(store_dict=DirectoryMapping(path, atomic_files), read_only=read_only)


def open_group(path: str | Path, mode: Literal["r", "r+"] = "r+") -> Any:
    """The zarr group of a (version 2) store folder, through :class:`DirectoryMapping`."""
    return zarr.open_group(store=directory_store(path, read_only=mode == "r"), mode=mode, zarr_format=2)


def to_zarr_dir(ds: xr.Dataset, path: str | Path, **kwargs: Any) -> None:
    """``ds.to_zarr(path, mode="w")``, a version 2 store without consolidated metadata, written
    through :class:`DirectoryMapping` (the same files as zarr's LocalStore writes, byte for byte)
    into a new folder ``path``: its files are plain writes, since the folder is whole or removed
    (:func:`write_zarr` renames it into place; the study runner removes a half-made skeleton).
    Variables under :data:`UNCOMPRESSED_BYTES` are stored uncompressed. ``kwargs`` go to
    ``to_zarr`` (``encoding``)."""
    # An encoding given for a variable replaces its own (its chunks, read from a store): the
    # default goes into whichever of the two to_zarr uses.
    ds = ds.copy(deep=False)
    encoding = {name: dict(enc) for name, enc in kwargs.pop("encoding", {}).items()}
    for name, var in ds.variables.items():
        if var.nbytes < UNCOMPRESSED_BYTES:
            if name in encoding:
                encoding[name].setdefault("compressors", None)
            else:
                var.encoding = {**var.encoding, "compressors": None}
    ds.to_zarr(directory_store(path, atomic_files=False), mode="w", consolidated=False, zarr_format=2, encoding=encoding, **kwargs)


def write_zarr(ds: xr.Dataset, path: str | Path, *, copy_arrays: tuple[str | Path, Collection[str]] | None = None) -> Path:
    """Write a Dataset to a Zarr store through a temporary store beside it and two renames.

    The new store is complete before anything at ``path`` moves: it is written to
    ``.NAME.tmp-*``; then the old store (if any) is renamed to ``.NAME.old-*`` and the new one
    onto ``path``; the old one is then removed. A crash leaves the old store or the new one at
    ``path``, except between the two renames, when the old store is at ``.NAME.old-*`` and
    nothing at ``path``: :func:`recover` (called by :func:`open_zarr`, by this function and by the
    study runner) puts it back. An error while writing (a full disk) removes the temporary store;
    one left by a killed process is removed by a later write once it is :data:`STALE_TMP_S` old
    (a younger one may be another writer's, still writing).

    ``copy_arrays = (store, names)``: the variables ``names`` of ``ds`` are the arrays of that
    (version 2) Zarr store as they are, with the encoding they were read with, so their folders are
    copied from it instead of encoded again (a study's raw results, read back from its partial
    store: 0.03 s against 0.24 s for the Monte Carlo's). The source is only read. The copy is
    checked to open as ``ds`` would (the same variables, coordinates, dims, dtypes and
    attributes); where it does not, the whole Dataset is written as without the option.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recover(path)
    for stale in path.parent.glob(f".{path.name}.tmp-*"):   # left by a writer killed mid-write
        with contextlib.suppress(OSError):
            if time.time() - stale.stat().st_mtime > STALE_TMP_S:
                shutil.rmtree(stale, ignore_errors=True)
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    written = False
    try:
        if copy_arrays is None or not _write_copying(ds, tmp, Path(copy_arrays[0]), list(copy_arrays[1])):
            shutil.rmtree(tmp, ignore_errors=True)          # a copy that did not open as ds
            to_zarr_dir(ds, tmp)
        written = True
    finally:
        if not written:
            # A full disk (or Ctrl-C) while writing: remove the half-written copy, so that a retry
            # does not find the disk fuller each time; the previous store at path is untouched.
            shutil.rmtree(tmp, ignore_errors=True)
    old = None
    if path.exists():
        old = path.parent / f".{path.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return path


def _write_copying(ds: xr.Dataset, tmp: Path, source: Path, names: list[str]) -> bool:
    """``ds`` at ``tmp`` with the variables ``names`` copied from ``source``; whether the result
    opens as ``ds`` (else the caller writes it all)."""
    names = [n for n in names if n in ds.data_vars and (source / n).is_dir()]
    to_zarr_dir(ds.drop_vars(names), tmp)
    for name in names:
        shutil.copytree(source / name, tmp / name)
    got = xr.open_zarr(directory_store(tmp, read_only=True), consolidated=False, chunks=None,
                       zarr_format=2)                               # lazy: the metadata only
    if set(got.data_vars) != set(ds.data_vars) or set(got.coords) != set(ds.coords):
        return False
    return all(got[n].dims == ds[n].dims and got[n].shape == ds[n].shape and got[n].dtype == ds[n].dtype
               and got[n].attrs == ds[n].attrs for n in names)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Deprecated alias of :func:`duffing_lattice.atomic.write_text` (cli.py and report.py call it)."""
    return atomic.write_text(path, text)


def open_zarr(path: str | Path) -> xr.Dataset:
    """A stored Dataset, loaded into memory (restoring an interrupted :func:`write_zarr` first)."""
    recover(path)
    ds: xr.Dataset = xr.open_zarr(path, consolidated=False, chunks=None).load()  # numpy, no dask graph
    return ds


def _site_var(values: np.ndarray, attrs: Mapping[str, str]) -> xr.DataArray:
    return xr.DataArray(np.asarray(values), dims=("site",), attrs=dict(attrs))


def result_dataset(result: Any, config: dict[str, Any]) -> xr.Dataset:
    """Per-site Dataset of a :class:`SimulationResult` (lattice) or :class:`SteadyState`.

    Complex quantities are stored as modulus and phase (Zarr-portable).
    """
    chain = result.chain
    data: dict[str, xr.DataArray] = {}
    if getattr(result, "max_abs_u", None) is not None:
        data["max_abs_u"] = _site_var(result.max_abs_u, observable_attrs("max_abs_u"))
        for h, name in ((1, "Theta"), (3, "3Theta")):
            c = result.harmonics[h]
            data[f"harmonic_{name}_abs"] = _site_var(np.abs(c), observable_attrs(f"harmonic_{name}_abs"))
            data[f"harmonic_{name}_phase"] = _site_var(np.angle(c), observable_attrs(f"harmonic_{name}_phase"))
    if hasattr(result, "A") and getattr(result, "E_c", None) is not None:
        data["A_abs"] = _site_var(np.abs(result.A), observable_attrs("A_abs"))
        data["A_phase"] = _site_var(np.angle(result.A), observable_attrs("A_phase"))
        data["u_amplitude"] = _site_var(result.u_amplitude, observable_attrs("u_amplitude"))
        data["E_c"] = _site_var(result.E_c, observable_attrs("E_c"))
    ds = xr.Dataset(data, coords={"site": np.arange(chain.N)})
    ds["mu"] = _site_var(chain.mu, {"long_name": "disorder mu(n)", "units": "1"})
    ds["K"] = _site_var(chain.K, {"long_name": "forcing amplitude K_n", "units": "1"})
    ds.attrs.update(provenance(config, model=result.model, status=str(result.status), message=result.message,
                               nfev=result.nfev, t_end=result.t_end, wall_s=getattr(result, "wall_s", None),
                               settings=dict(result.settings), chain=chain.to_dict()))
    return ds
