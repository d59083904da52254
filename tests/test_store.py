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
