"""The Zarr store: atomic replacement (and recovery from a crash between its renames), provenance."""

import os
import stat

import numpy as np
import pytest
import xarray as xr

from duffing_lattice import store


class Crash(BaseException):
    """The process dying (not an Exception: nothing catches it)."""


def _ds(v):
    return xr.Dataset({"x": (("i",), np.full(3, float(v)), {"long_name": "x"})})


def test_write_zarr_replaces_a_store(tmp_path):
    path = tmp_path / "s.zarr"
    store.write_zarr(_ds(1), path)
    store.write_zarr(_ds(2), path)
    assert store.open_zarr(path).x.values.tolist() == [2.0] * 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.zarr"]  # no temporary or old copy left


def test_write_zarr_copies_arrays_read_from_a_store_and_falls_back_when_they_changed(tmp_path, monkeypatch):
    """copy_arrays: the named arrays' folders come from the source store (bitwise its chunks, the
    source untouched); one whose attributes no longer match the source is written from ``ds``."""
    source = tmp_path / "source.zarr"
    ds = xr.Dataset({"x": (("i",), np.arange(4.0), {"long_name": "x"}),
                     "n": (("i",), np.arange(4, dtype=np.int64), {"long_name": "n"})})
    ds.to_zarr(source, mode="w", consolidated=False, zarr_format=2, encoding={"x": {"chunks": (2,)}})
    stored = xr.open_zarr(source, consolidated=False, chunks=None).load()
    derived = stored.assign(y=stored.x * 2.0)
    chunk = (source / "x" / "0").read_bytes()
    path = store.write_zarr(derived, tmp_path / "final.zarr", copy_arrays=(source, ["x", "n"]))
    assert (path / "x" / "0").read_bytes() == chunk and (source / "x" / "0").read_bytes() == chunk
    xr.testing.assert_identical(store.open_zarr(path), derived)
    # attributes changed after reading: the copy would keep the old ones, so all is written anew
    changed = derived.copy()
    changed["x"].attrs["long_name"] = "x, renamed"
    path = store.write_zarr(changed, tmp_path / "changed.zarr", copy_arrays=(source, ["x"]))
    assert store.open_zarr(path)["x"].attrs["long_name"] == "x, renamed"
    xr.testing.assert_identical(store.open_zarr(path), changed)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["changed.zarr", "final.zarr", "source.zarr"]


def test_a_crash_between_the_renames_leaves_the_old_store_recoverable(tmp_path, monkeypatch):
    path = tmp_path / "s.zarr"
    store.write_zarr(_ds(1), path)
    real = os.replace

    def crash_on_second(src, dst):
        if str(dst) == str(path):  # the new store's rename onto path: the process dies here
            raise Crash
        real(src, dst)
    monkeypatch.setattr(store.os, "replace", crash_on_second)
    with pytest.raises(Crash):
        store.write_zarr(_ds(2), path)
    monkeypatch.setattr(store.os, "replace", real)
    assert not path.exists()  # the window the docstring names
    assert any(p.name.startswith(".s.zarr.old-") for p in tmp_path.iterdir())
    assert store.open_zarr(path).x.values.tolist() == [1.0] * 3  # restored: the old store
    assert not any(p.name.startswith(".s.zarr.old-") for p in tmp_path.iterdir())
    store.write_zarr(_ds(3), path)
    assert store.open_zarr(path).x.values.tolist() == [3.0] * 3


def test_recover_removes_old_copies_of_a_finished_swap(tmp_path):
    path = tmp_path / "s.zarr"
    store.write_zarr(_ds(1), path)
    _ds(0).to_zarr(tmp_path / ".s.zarr.old-deadbeef", zarr_format=2, consolidated=False)
    assert store.recover(path) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.zarr"]
    assert store.open_zarr(path).x.values.tolist() == [1.0] * 3


def test_run_study_restores_an_interrupted_final_write(tmp_path):
    from duffing_lattice import execution
    final = tmp_path / "x.zarr"
    _ds(1).to_zarr(tmp_path / ".x.zarr.old-0001", zarr_format=2, consolidated=False)
    execution.recover(final)
    assert final.exists()


def test_write_text_atomic_is_the_atomic_helper(tmp_path):
    old = os.umask(0o022)
    try:
        p = store.write_text_atomic(tmp_path / "a.txt", "hello")
    finally:
        os.umask(old)
    assert p.read_text() == "hello" and stat.S_IMODE(p.stat().st_mode) == 0o644


def test_provenance_has_version_and_revision():
    attrs = store.provenance({"a": (1, 2)}, extra={"b": np.float64(1.5)})
    assert attrs["config"] == '{"a": [1, 2]}' and attrs["package_version"] and attrs["git_revision"]
    assert attrs["extra"] == '{"b": 1.5}'


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_to_zarr_dir_writes_the_files_zarr_writes(tmp_path):
    # DirectoryMapping against zarr's own LocalStore: the same files, byte for byte, for a Dataset
    # with chunks, NaN, integers, booleans, strings, coordinates and attributes; small variables
    # uncompressed, a large one compressed.
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 5))
    x[2, 3] = np.nan
    ds = xr.Dataset({"x": (("i", "j"), x, {"units": "m"}), "k": (("i",), np.arange(6, dtype=np.int8)),
                     "ok": (("j",), np.array([True, False, True, True, False]))},
                    coords={"i": np.arange(6), "name": (("j",), np.array(list("abcde")))}, attrs={"a": "b"})
    ds["big"] = (("b",), rng.normal(size=store.UNCOMPRESSED_BYTES // 8))    # compressed: not under the bound
    enc = {"x": {"chunks": (2, 5)}}
    store.to_zarr_dir(ds, tmp_path / "mine.zarr", encoding=enc)
    small = {n: {"compressors": None} for n in ds.variables if n != "big"}
    ds.to_zarr(tmp_path / "zarr.zarr", mode="w", consolidated=False, zarr_format=2,
               encoding={**small, "x": {**small["x"], **enc["x"]}})
    mine = _files(tmp_path / "mine.zarr")
    assert mine == _files(tmp_path / "zarr.zarr")
    assert b'"compressor": null' in mine["x/.zarray"] and b'"blosc"' in mine["big/.zarray"]
    assert xr.open_zarr(tmp_path / "mine.zarr", consolidated=False, chunks=None).load().identical(ds)


def test_open_group_writes_regions_atomically_and_lists_no_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "s.zarr"
    store.to_zarr_dir(xr.Dataset({"x": (("i",), np.full(4, np.nan))}), path, encoding={"x": {"chunks": (2,)}})
    (path / "x" / ".1.abcd.tmp").write_bytes(b"left by a killed writer")
    root = store.open_group(path)
    assert sorted(store.DirectoryMapping(path)) == [".zattrs", ".zgroup", "x/.zarray", "x/.zattrs"]
    root["x"][2:4] = [1.0, 2.0]
    root.update_attributes({"done": 1})
    assert store.open_zarr(path).x.values[2:].tolist() == [1.0, 2.0] and store.open_zarr(path).attrs["done"] == 1

    def crash(src, dst):                       # the process dies between writing and renaming
        raise Crash
    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(Crash):
        root["x"][2:4] = [5.0, 6.0]
    monkeypatch.undo()
    assert store.open_zarr(path).x.values[2:].tolist() == [1.0, 2.0]    # the old chunk, whole
    assert store.open_group(path, mode="r")["x"][2:4].tolist() == [1.0, 2.0]
