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
