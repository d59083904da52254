"""The LocalCluster that DaskExecutor starts for a run (a module of its own: no other cluster
of this process may hold the scheduler's port meanwhile)."""

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask extra is installed by make test")

from duffing_lattice.dask_executor import LOCAL_CLUSTER_CONFIG, DaskExecutor  # noqa: E402
from duffing_lattice.execution import SerialExecutor, run_study  # noqa: E402

from test_dask import CFG, VARS  # noqa: E402  (tests/ is on sys.path: rootdir-relative imports)


def test_own_local_cluster_is_quiet_and_agrees(tmp_path):
    """Its workers and scheduler run with LOCAL_CLUSTER_CONFIG (no work stealing, no profiler), and it gives
    the serial run's numbers."""
    import dask

    serial = run_study("robustness", CFG, out=tmp_path / "s", executor=SerialExecutor()).dataset
    ex = DaskExecutor(local_workers=1)
    try:
        seen = ex.client.run(lambda: {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG})
        assert list(seen.values()) == [LOCAL_CLUSTER_CONFIG]
        assert not ex.client.run_on_scheduler(lambda dask_scheduler: "stealing" in dask_scheduler.extensions)
        # no stack sampling every 10 ms on the workers (the dashboard's profile)
        assert list(ex.client.run(lambda dask_worker: "profile" in dask_worker.periodic_callbacks).values()) == [False]
        got = run_study("robustness", CFG, out=tmp_path / "d", executor=ex).dataset
    finally:
        ex.close()
    for v in VARS:
        np.testing.assert_array_equal(serial[v].values, got[v].values, err_msg=v)


def test_worker_environment_is_the_local_config_and_the_readme_gives_it():
    """The environment variables for servers started by hand parse, in Dask, to LOCAL_CLUSTER_CONFIG,
    and README "Running on a cluster" prints exactly them."""
    import pathlib

    import dask

    from duffing_lattice.dask_executor import worker_environment

    env = worker_environment()
    with dask.config.set(dask.config.collect_env(env)):
        assert {k: dask.config.get(k) for k in LOCAL_CLUSTER_CONFIG} == LOCAL_CLUSTER_CONFIG
    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "export " + " ".join(f"{k}={v}" for k, v in env.items()) + "\n" in readme
