"""Dask distributed: identical results to serial and local processes, worker death, bad scheduler.

Real cluster processes on loopback, no mocks."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask extra is installed by make test")

from duffing_lattice.dask_executor import DaskExecutor  # noqa: E402
from duffing_lattice.execution import ProcessExecutor, SerialExecutor, run_study  # noqa: E402
from duffing_lattice.errors import ExecutorError  # noqa: E402

CFG = {"samples": 6, "chunk": 1, "deltas": [0.01, 0.05], "terms": ["derived"], "regimes": ["hardening"],
       "model": "order1", "case": {"N": 13}, "t_max_periods": 300.0}
VARS = ("status", "A_abs", "u_amplitude", "E_c", "t_end", "nfev", "soliton", "acceptance_rate")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        with distributed.Client(c) as client:
            yield c, client


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return run_study("robustness", CFG, out=tmp_path_factory.mktemp("serial"), executor=SerialExecutor()).dataset


def assert_same(a, b):
    for v in VARS:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)


def test_serial_processes_and_dask_agree(serial, cluster, tmp_path):
    proc = run_study("robustness", CFG, out=tmp_path / "p", executor=ProcessExecutor(2)).dataset
    dask = run_study("robustness", CFG, out=tmp_path / "d", executor=DaskExecutor(client=cluster[1])).dataset
    assert_same(serial, proc)
    assert_same(serial, dask)


def test_killed_worker_loses_nothing(serial, cluster, tmp_path):
    c, client = cluster
    client.wait_for_workers(2, timeout=60)
    pids = list(client.run(os.getpid).values())
    killed = []

    def progress(done, total):
        if done == 3 and not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    run = run_study("robustness", CFG, out=tmp_path, executor=DaskExecutor(client=client), progress=progress)
    assert killed, "a worker was killed mid-study"
    assert run.tasks_run == run.tasks_total  # every task written exactly once
    assert_same(serial, run.dataset)
    assert int((run.dataset.status >= 0).sum()) == run.dataset.status.size


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    port = _free_port()
    t0 = time.perf_counter()
    with pytest.raises(ExecutorError, match=f"--scheduler: no Dask scheduler answered at tcp://127.0.0.1:{port}"):
        DaskExecutor(scheduler=f"tcp://127.0.0.1:{port}", connect_timeout=2)
    assert time.perf_counter() - t0 < 10


def test_unreachable_scheduler_on_the_cli_exits_2_and_writes_nothing(tmp_path):
    port = _free_port()
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "duffing_lattice", "study", "robustness", "--quick", "--out", str(out),
                        "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no Dask scheduler answered" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists() or not any(out.iterdir())


def test_a_running_scheduler_on_the_cli_gives_the_serial_results(serial, cluster, tmp_path):
    """``--scheduler`` on a scheduler that is up, from a fresh interpreter (the CLI's own), where no
    Dask client is the default: the study runs there and stores the serial results. Before, the
    executor's ``as_completed`` looked for a default client and the run stopped with "No clients
    found" (this module's other tests pass a client, which is the default in their process)."""
    c, _client = cluster
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in CFG.items()
                             if not isinstance(v, dict)) + '\n[case]\nN = 13\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "duffing_lattice", "study", "robustness", "--config", str(cfg),
                        "--out", str(out), "--executor", "dask", "--scheduler", c.scheduler_address],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    from duffing_lattice.store import open_zarr

    (store,) = [p for p in out.iterdir() if p.suffix == ".zarr"]
    assert_same(serial, open_zarr(store))
