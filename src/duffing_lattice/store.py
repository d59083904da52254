"""Results as data: xarray Datasets with units and provenance, written atomically to Zarr."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import uuid
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__


def git_revision() -> str:
    """The git revision of the source tree this package runs from, or 'unknown'."""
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


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def provenance(config: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """Dataset attributes: the full configuration (JSON), package version, git revision, time."""
    attrs = {
        "config": json.dumps(_jsonable(config), sort_keys=True),
        "package": "duffing-lattice",
        "package_version": __version__,
        "git_revision": git_revision(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    for k, v in extra.items():
        attrs[k] = json.dumps(_jsonable(v)) if isinstance(v, (dict, list, tuple)) else _jsonable(v)
    return attrs


def write_zarr(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a Dataset to a Zarr store atomically: a temporary store beside it, then renames.

    A crash leaves either the old store or the new one, never a half-written store.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    ds.to_zarr(tmp, mode="w", consolidated=False, zarr_format=2)
    old = None
    if path.exists():
        old = path.parent / f".{path.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write a text file through a temporary name and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return path


def open_zarr(path: str | Path) -> xr.Dataset:
    return xr.open_zarr(path, consolidated=False).load()


def _site_var(values: np.ndarray, long_name: str, units: str = "1") -> xr.DataArray:
    return xr.DataArray(np.asarray(values), dims=("site",), attrs={"long_name": long_name, "units": units})


def result_dataset(result: Any, config: dict[str, Any]) -> xr.Dataset:
    """Per-site Dataset of a :class:`SimulationResult` (lattice) or :class:`SteadyState`.

    Complex quantities are stored as modulus and phase (Zarr-portable).
    """
    chain = result.chain
    data: dict[str, xr.DataArray] = {}
    if getattr(result, "max_abs_u", None) is not None:
        data["max_abs_u"] = _site_var(result.max_abs_u, "max |u_n| over the retained window (dimensionless)")
        for h, name in ((1, "Theta"), (3, "3Theta")):
            c = result.harmonics[h]
            data[f"harmonic_{name}_abs"] = _site_var(np.abs(c), f"amplitude of u_n at {name}")
            data[f"harmonic_{name}_phase"] = _site_var(np.angle(c), f"phase of u_n at {name}", "rad")
    if hasattr(result, "A") and getattr(result, "E_c", None) is not None:
        data["A_abs"] = _site_var(np.abs(result.A), "|A_n| (rotating frame)")
        data["A_phase"] = _site_var(np.angle(result.A), "arg A_n", "rad")
        data["u_amplitude"] = _site_var(result.u_amplitude, "max_t |u_n(t)| reconstructed (Eq. solu_1DOF)")
        data["E_c"] = _site_var(result.E_c, "kinetic energy over one period (Eq. E_c)")
    ds = xr.Dataset(data, coords={"site": np.arange(chain.N)})
    ds["mu"] = _site_var(chain.mu, "disorder mu(n)")
    ds["K"] = _site_var(chain.K, "forcing amplitude K_n")
    ds.attrs.update(provenance(config, model=result.model, status=result.status, message=result.message,
                               nfev=result.nfev, t_end=result.t_end, wall_s=result.wall_s,
                               settings=result.settings, chain=chain.to_dict()))
    return ds
