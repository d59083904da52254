"""Fault injection (issue 16, fault report H1-H3, M1, M8, L5, L6): two runs on one store, a
damaged partial store, a dead pool worker, a killed CLI, resume of a finished study and of
another code version. Each test failed on main before issue 16."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from duffing_lattice import execution
from duffing_lattice.errors import ParameterError, StoreError
from duffing_lattice.execution import ProcessExecutor, SerialExecutor, run_study
from duffing_lattice.status import Status
from duffing_lattice.store import open_zarr
from duffing_lattice.studies.base import Study, Task, TaskResult, Var, register, status_var
from duffing_lattice.studies.fields import PosInt, StudyConfig

SRC = str(Path(__file__).resolve().parents[1] / "src")


class FaultConfig(StudyConfig):
    n: PosInt = 6
    #: seconds each task sleeps (to be caught mid-run)
    sleep: float = 0.0
    #: a task index whose worker kills itself the first time (a marker file records that it did)
    kill_task: int = -1
    kill_marker: str = ""
    #: task index -> "ParameterError": a bad sample, recorded as failed
    bad_in: dict[str, str] = {}
    seed: int = 0


class Fault(Study[FaultConfig]):
    """Task k stores x = k + seed / 1000 and a status; what goes wrong is set by the config."""

    name = "fault-test"
    title = "fault test"
    Config = FaultConfig

    def layout(self, cfg):
        return {"i": np.arange(cfg.n)}, {"status": status_var(("i",)), "x": Var(("i",), np.float64, {"long_name": "x"})}

    def tasks(self, cfg):
        return [Task(k, {"i": (k, k + 1)}, {}) for k in range(cfg.n)]

    def compute(self, cfg, task):
        k = task.region["i"][0]
        if cfg.sleep:
            time.sleep(cfg.sleep)
        if k == cfg.kill_task and cfg.kill_marker and not os.path.exists(cfg.kill_marker):
            Path(cfg.kill_marker).write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        if cfg.bad_in.get(str(k)) == "ParameterError":
            raise ParameterError([("zeta_eps", "damping ratio must be >= 0"), ("mu", "must be finite")])
        return TaskResult({"status": np.array([k % 3], np.int8), "x": np.array([k + cfg.seed / 1000])})


register(Fault)


def _interrupted(tmp_path, n_done=3, **cfg):
    class Stop(Exception):
        pass

    def progress(done, total):
        if done >= n_done:
            raise Stop

    with pytest.raises(Stop):
        run_study("fault-test", cfg, out=tmp_path, progress=progress)
    return tmp_path / "fault-test.zarr.partial"


# --- H2: a bad sample's ParameterError crosses the process pool --------------------------------
def test_parameter_error_pickles():
    e = ParameterError([("a", "b"), ("c", "d")])
    f = pickle.loads(pickle.dumps(e))
    assert type(f) is ParameterError and f.problems == e.problems and str(f) == str(e)


def test_a_bad_sample_with_the_processes_executor_is_recorded_not_fatal(tmp_path):
    ex = ProcessExecutor(2)
    try:
        ds = run_study("fault-test", {"bad_in": {"1": "ParameterError"}}, out=tmp_path, executor=ex).dataset
    finally:
        ex.close()
    assert ds.status.values.tolist() == [0, Status.FAILED, 2, 0, 1, 2]
    assert json.loads(ds.attrs["failures"])["1"].startswith("ParameterError: 2 invalid parameters")


# --- H3: a dead pool worker costs only time ----------------------------------------------------
def test_a_killed_pool_worker_is_replaced_and_its_task_rerun(tmp_path):
    marker = tmp_path / "killed"
    ex = ProcessExecutor(2)
    try:
        run = run_study("fault-test", {"kill_task": 2, "kill_marker": str(marker), "sleep": 0.05},
                        out=tmp_path / "out", executor=ex)
    finally:
        ex.close()
    assert marker.exists(), "the worker did not kill itself"
    ds = run.dataset
    assert ds.status.values.tolist() == [0, 1, 2, 0, 1, 2] and ds.x.values.tolist() == [0, 1, 2, 3, 4, 5]
    assert json.loads(ds.attrs["failures"]) == {}


def test_resume_recomputes_tasks_an_old_version_stored_as_executor_faults(tmp_path):
    partial = _interrupted(tmp_path)
    root = zarr.open_group(str(partial), mode="r+")
    root["status"][1] = int(Status.FAILED)
    root["x"][1] = np.nan
    root.attrs["failures"] = {"1": "BrokenProcessPool: A child process terminated abruptly"}
    # Re-checksum task 1 as the old runner would have stored it, so only the failure text tells.
    task = Task(1, {"i": (1, 2)}, {})
    _, variables = Fault().layout(Fault().config({}))
    root["task_checksum"][1] = execution._stored_checksum(root, task, variables)
    run = run_study("fault-test", {}, out=tmp_path, resume=True)
    assert run.dataset.x.values.tolist() == [0, 1, 2, 3, 4, 5] and json.loads(run.dataset.attrs["failures"]) == {}
    assert any("recomputed: 1" in n for n in run.notes)


# --- H1: two runs on one --out ----------------------------------------------------------------
def test_a_second_run_on_a_locked_store_is_refused_naming_the_first(tmp_path):
    with execution._StoreLock(tmp_path, "fault-test"):
        with pytest.raises(StoreError, match=rf"being written by another run \(pid {os.getpid()} on "):
            run_study("fault-test", {"seed": 2}, out=tmp_path)
    assert not (tmp_path / "fault-test.zarr.partial").exists()   # the holder's partial is not touched
    run_study("fault-test", {"seed": 2}, out=tmp_path)           # released: runs


def test_two_concurrent_cli_runs_on_one_out(tmp_path):
    code = ("import sys; sys.path.insert(0, {src!r}); sys.path.insert(0, {tests!r}); import test_faults; "
            "from duffing_lattice.execution import run_study; from duffing_lattice.errors import StoreError\n"
            "try:\n    run_study('fault-test', {{'seed': {seed}, 'sleep': 1.5}}, out={out!r})\n"
            "except StoreError as e:\n    print(e, file=sys.stderr); sys.exit(2)\n")
    tests = str(Path(__file__).parent)
    env = dict(os.environ, PYTHONPATH=SRC)
    a = subprocess.Popen([sys.executable, "-c", code.format(src=SRC, tests=tests, seed=1, out=str(tmp_path))], env=env,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (tmp_path / ".fault-test.zarr.lock.info").exists() and time.time() < deadline:
        time.sleep(0.05)
    b = subprocess.run([sys.executable, "-c", code.format(src=SRC, tests=tests, seed=2, out=str(tmp_path))], env=env,
                       capture_output=True, text=True, timeout=120)
    _, a_err = a.communicate(timeout=120)
    assert a.returncode == 0, a_err
    assert b.returncode == 2 and f"pid {a.pid} on" in b.stderr, b.stderr
    ds = open_zarr(tmp_path / "fault-test.zarr")
    assert ds.x.values.tolist() == [k + 0.001 for k in range(6)]      # all seed = 1, all computed


def test_finalize_refuses_a_store_whose_flags_are_not_all_set(tmp_path):
    import zarr

    def lose_one(done, total):     # another writer clears a flag behind our back, after the last task
        if done == total:
            root = zarr.open_group(str(tmp_path / "fault-test.zarr.partial"), mode="r+")
            root["task_done"][4] = False
            root["task_checksum"][4] = 0

    with pytest.raises(StoreError, match=r"1 task\(s\) are not stored intact \(\[4\]\)"):
        run_study("fault-test", {}, out=tmp_path, progress=lose_one)
    assert not (tmp_path / "fault-test.zarr").exists()


# --- M1: a damaged partial store ---------------------------------------------------------------
def _chunk(partial, var, k):
    return partial / var / str(k)


#: A blosc header whose uncompressed size is negative: numcodecs raises SystemError for it (as for
#: 37 of 20 000 random 64-byte chunks; the others raise RuntimeError).
NEGATIVE_SIZE_CHUNK = bytes([2, 1, 1, 8]) + (-100).to_bytes(4, "little", signed=True) + (64).to_bytes(4, "little") * 2 \
    + bytes(48)


@pytest.mark.parametrize("damage", ["delete-data", "delete-status", "garbage-data", "negative-size-data",
                                    "empty-status"])
def test_a_damaged_task_is_recomputed_exactly(tmp_path, damage):
    partial = _interrupted(tmp_path, n_done=4)
    var = "x" if "data" in damage else "status"
    path = _chunk(partial, var, 1)
    if damage.startswith("delete"):
        path.unlink(missing_ok=True)
    elif damage.startswith("garbage"):
        path.write_bytes(np.random.default_rng(0).bytes(64))     # blosc: RuntimeError
    elif damage.startswith("negative"):
        path.write_bytes(NEGATIVE_SIZE_CHUNK)                    # blosc: SystemError
    else:
        path.write_bytes(b"")
    notes = []
    run = run_study("fault-test", {}, out=tmp_path, resume=True, notify=notes.append)
    assert run.tasks_run == 6 - 4 + 1, notes                   # the 2 never done and the damaged one
    assert notes and "recomputed: 1" in notes[0]
    ds = run.dataset
    assert ds.x.values.tolist() == [0, 1, 2, 3, 4, 5] and ds.status.values.tolist() == [0, 1, 2, 0, 1, 2]


@pytest.mark.parametrize("damage", ["garbage", "changed"])
def test_a_chunk_damaged_after_the_last_task_stops_the_finalize(tmp_path, damage):
    # The end of the run checks the Dataset it loads for finalize; a chunk that no longer loads
    # (garbage) is found array by array, one that loads with other values by its checksum.
    import zarr

    def damage_one(done, total):
        if done == total:
            partial = tmp_path / "fault-test.zarr.partial"
            if damage == "garbage":
                _chunk(partial, "x", 2).write_bytes(np.random.default_rng(0).bytes(64))
            else:
                zarr.open_group(str(partial), mode="r+")["x"][2] = 99.0

    with pytest.raises(StoreError, match=r"1 task\(s\) are not stored intact \(\[2\]\)"):
        run_study("fault-test", {}, out=tmp_path, progress=damage_one)
    assert not (tmp_path / "fault-test.zarr").exists()


def test_damaged_flags_are_rebuilt_from_the_checksums(tmp_path):
    partial = _interrupted(tmp_path, n_done=3)
    (partial / "task_done" / "0").write_bytes(b"garbage")
    run = run_study("fault-test", {}, out=tmp_path, resume=True)
    assert run.tasks_run == 3 and run.dataset.x.values.tolist() == [0, 1, 2, 3, 4, 5]


@pytest.mark.parametrize("damage", [".zattrs", "x/.zarray", ".zgroup", "task_checksum-dir"])
def test_damaged_metadata_is_a_clean_store_error(tmp_path, damage):
    partial = _interrupted(tmp_path)
    if damage.endswith("-dir"):
        shutil.rmtree(partial / damage[:-4])
    elif damage == ".zgroup":
        (partial / damage).unlink()
    else:
        (partial / damage).write_text("{not json")
    with pytest.raises(StoreError, match="rerun without --resume|recompute"):
        run_study("fault-test", {}, out=tmp_path, resume=True)


def test_a_deleted_variable_is_a_clean_store_error(tmp_path):
    partial = _interrupted(tmp_path)
    shutil.rmtree(partial / "x")
    with pytest.raises(StoreError):
        run_study("fault-test", {}, out=tmp_path, resume=True)


# --- L5 / L6: resume of a finished study, and of another code version ---------------------------
def test_resume_of_a_finished_study_reuses_it(tmp_path, monkeypatch):
    first = run_study("fault-test", {}, out=tmp_path)
    monkeypatch.setattr(Fault, "compute", lambda self, cfg, task: pytest.fail("recomputed"))
    run = run_study("fault-test", {}, out=tmp_path, resume=True)
    assert run.tasks_run == 0 and "already complete" in run.notes[0]
    assert run.compute_s == first.compute_s > 0.0          # the stored run's, read from the store
    assert run.dataset.x.values.tolist() == first.dataset.x.values.tolist()
    with pytest.raises(StoreError, match="another configuration"):
        run_study("fault-test", {"seed": 3}, out=tmp_path, resume=True)


def test_resume_refuses_another_code_version_unless_forced(tmp_path):
    partial = _interrupted(tmp_path)
    root = zarr.open_group(str(partial), mode="r+")
    root.attrs["git_revision"] = "0" * 40
    with pytest.raises(StoreError, match="another code version"):
        run_study("fault-test", {}, out=tmp_path, resume=True)
    run = run_study("fault-test", {}, out=tmp_path, resume=True, force_resume=True)
    assert run.tasks_run == 3


# --- M8: pool workers exit with their parent ---------------------------------------------------
def _children(pid):
    """The pids whose parent is ``pid``, from /proc/*/stat (field 4, after the command in parentheses)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue                     # the process ended while we looked
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie waiting for its (dead) parent's reaper counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="reads the process tree from /proc, which only Linux has")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_exit_when_the_cli_is_killed(tmp_path, sig):
    code = (f"import sys; sys.path.insert(0, {SRC!r}); sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            "import test_faults; from duffing_lattice.execution import run_study, ProcessExecutor; "
            f"run_study('fault-test', {{'n': 40, 'sleep': 5.0}}, out={str(tmp_path)!r}, executor=ProcessExecutor(2))")
    p = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 60
    workers: list[int] = []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.2)
        workers = _children(p.pid)
    assert len(workers) >= 2, "no pool workers started"
    time.sleep(1.0)        # the workers are inside a task
    p.send_signal(sig)
    p.wait(timeout=30)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)
    left = [w for w in workers if _alive(w)]
    for w in left:
        os.kill(w, signal.SIGKILL)
    assert not left, f"pool workers {left} outlived the killed CLI"


def test_serial_executor_is_unchanged(tmp_path):
    assert run_study("fault-test", {}, out=tmp_path, executor=SerialExecutor()).tasks_run == 6


# --- a task's checksum is taken from what it wrote --------------------------------------------
def test_a_task_checksum_from_its_written_values_equals_the_one_read_back(tmp_path):
    """Values cast to the array's dtype and broadcast to the region as zarr stores them, and a
    region of NaN only with another NaN's bits (zarr leaves such a chunk to its fill value): the
    checksum of the values written equals that of the region read back."""
    root = zarr.open_group(str(tmp_path / "s.zarr"), mode="w")
    root.create_array("x", shape=(4, 3), chunks=(1, 3), dtype="float32", fill_value=np.nan)
    root.create_array("k", shape=(4,), chunks=(1,), dtype="int16", fill_value=0)
    root.create_array("s", shape=(4, 2), chunks=(1, 2), dtype="int8", fill_value=0)
    variables = {"x": Var(("i", "n"), np.float32), "k": Var(("i",), np.int16), "s": Var(("i", "m"), np.int8)}
    negative_nan = -np.full(3, np.nan)          # sign bit set: not the fill value's bits
    assert np.signbit(negative_nan).all()
    cases = [{"x": np.array([[0.1, 2.5, np.nan]]), "k": np.array([7]), "s": 3},      # cast, a scalar broadcast
             {"x": negative_nan[None, :], "k": np.array([0]), "s": np.zeros((1, 2))}]  # NaN and fill only
    for i, values in enumerate(cases):
        task = Task(i, {"i": (i, i + 1)}, {})
        for name, arr in values.items():
            root[name][execution._region_index(variables[name], task.region)] = arr
        written = execution._written_checksum(root, task, variables, values)
        assert written == execution._stored_checksum(root, task, variables)
    # a variable of the region the values lack is read back
    task = Task(0, {"i": (0, 1)}, {})
    assert execution._written_checksum(root, task, variables, {"x": cases[0]["x"]}) == \
        execution._stored_checksum(root, task, variables)
    # and a changed value changes it
    assert execution._written_checksum(root, task, variables, dict(cases[0], k=np.array([8]))) != \
        execution._stored_checksum(root, task, variables)


def test_a_write_that_fails_mid_task_stops_the_run_and_resume_completes_it(tmp_path, monkeypatch, recwarn):
    # a full disk in the middle of a task's writes (the regions are written concurrently): the
    # error stops the run, the writes still in the air are cancelled, and --resume recomputes
    # what is not stored intact
    from duffing_lattice import store
    real = store.DirectoryMapping.__setitem__
    calls = []

    def full(self, key, value):
        if key.startswith("x/") and key[2:].isdigit() and self.root.name.endswith(".partial"):
            calls.append(key)
            if len(calls) == 3:
                raise OSError(28, "No space left on device")
        real(self, key, value)

    monkeypatch.setattr(store.DirectoryMapping, "__setitem__", full)
    with pytest.raises(OSError, match="No space left"):
        run_study("fault-test", {}, out=tmp_path)
    monkeypatch.undo()
    assert (tmp_path / "fault-test.zarr.partial").exists() and not (tmp_path / "fault-test.zarr").exists()
    run = run_study("fault-test", {}, out=tmp_path, resume=True)
    assert run.tasks_run == 4 and run.dataset.x.values.tolist() == [0, 1, 2, 3, 4, 5]
    assert not [w for w in recwarn if "never awaited" in str(w.message) or "destroyed" in str(w.message)]
