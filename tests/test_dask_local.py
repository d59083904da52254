"""The LocalCluster that DaskExecutor starts for a run (a module of its own: no other cluster
of this process may hold the scheduler's port meanwhile)."""

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask extra is installed by make test")

from duffing_lattice.dask_executor import LOCAL_CLUSTER_CONFIG, DaskExecutor  # noqa: E402
from duffing_lattice.execution import SerialExecutor, run_study  # noqa: E402

from test_dask import CFG, VARS  # noqa: E402  (tests/ is on sys.path: rootdir-relative imports)


def test_own_local_cluster_is_quiet_and_agrees(tmp_path):
    """Its workers and scheduler run with LOCAL_CLUSTER_CONFIG (no work stealing), and it gives
    the serial run's numbers."""
    import dask

    serial = run_study("robustness", CFG, out=tmp_path / "s", executor=SerialExecutor()).dataset
    ex = DaskExecutor(local_workers=1)
    try:
        seen = ex.client.run(lambda: {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG})
        assert list(seen.values()) == [LOCAL_CLUSTER_CONFIG]
        assert not ex.client.run_on_scheduler(lambda dask_scheduler: "stealing" in dask_scheduler.extensions)
        got = run_study("robustness", CFG, out=tmp_path / "d", executor=ex).dataset
    finally:
        ex.close()
    for v in VARS:
        np.testing.assert_array_equal(serial[v].values, got[v].values, err_msg=v)
