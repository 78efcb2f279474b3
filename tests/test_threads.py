"""Worker processes start with one BLAS/OpenMP thread, without overriding the user's choice."""

import json
import os
import subprocess
import sys

import pytest

from mahru_gym.threads import (
    PIN_ENV,
    THREAD_VARS,
    allowed_cpus,
    pin_to_cpus,
    single_threaded_workers,
    unpin,
)

READ = f"import json, os; print(json.dumps({{k: os.environ.get(k) for k in {THREAD_VARS!r}}}))"


def _child_env() -> dict:
    out = subprocess.run([sys.executable, "-c", READ], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_workers_started_in_the_block_get_one_thread(monkeypatch):
    for k in THREAD_VARS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # the user's setting stays
    with single_threaded_workers():
        child = _child_env()
    assert child == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}
    # the caller's environment is restored, the user's variable kept
    assert "OMP_NUM_THREADS" not in os.environ and "OPENBLAS_NUM_THREADS" not in os.environ
    assert os.environ["MKL_NUM_THREADS"] == "3"
    assert _child_env()["OPENBLAS_NUM_THREADS"] is None


def test_environment_restored_when_the_block_raises(monkeypatch):
    for k in THREAD_VARS:
        monkeypatch.delenv(k, raising=False)
    try:
        with single_threaded_workers():
            raise RuntimeError("worker start failed")
    except RuntimeError:
        pass
    assert not any(k in os.environ for k in THREAD_VARS)


def test_the_evaluation_pool_workers_run_one_blas_thread(monkeypatch):
    from mahru_gym.evaluation import _pool_map

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    seen = _pool_map(os.getenv, ["OPENBLAS_NUM_THREADS"] * 4, 2, None)  # spawn workers
    assert seen == ["1"] * 4
    assert "OPENBLAS_NUM_THREADS" not in os.environ


def test_the_evaluation_pool_reports_a_trial_error_and_a_dead_worker():
    """A trial's exception reaches the caller; a worker that dies (a crash, the OOM killer)
    raises BrokenProcessPool instead of a hang (`multiprocessing.Pool` would wait forever for
    the lost trial)."""
    from concurrent.futures.process import BrokenProcessPool

    from mahru_gym.evaluation import _pool_map

    assert _pool_map(int, ["1", "2", "3"], 2, None) == [1, 2, 3]  # in order
    with pytest.raises(ValueError, match="invalid literal"):
        _pool_map(int, ["1", "x", "3"], 2, None)
    with pytest.raises(BrokenProcessPool):
        _pool_map(os._exit, [3, 3, 3], 2, None)


def _sleeper() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])


@pytest.mark.skipif(len(allowed_cpus()) < 2, reason="needs two CPUs and an affinity call")
def test_pin_to_cpus_gives_each_process_one_cpu_and_unpin_puts_it_back(monkeypatch):
    monkeypatch.delenv(PIN_ENV, raising=False)
    cpus = allowed_cpus()
    a, b = _sleeper(), _sleeper()
    try:
        before = pin_to_cpus([a.pid, b.pid])
        assert os.sched_getaffinity(a.pid) == {cpus[0]}
        assert os.sched_getaffinity(b.pid) == {cpus[1]}
        assert before == {a.pid: set(cpus), b.pid: set(cpus)}
        unpin(before)
        assert os.sched_getaffinity(a.pid) == set(cpus) == os.sched_getaffinity(b.pid)
        # more processes than CPUs, or the variable at 0: nothing pinned
        assert pin_to_cpus([a.pid, b.pid], cpus=cpus[:1]) == {}
        monkeypatch.setenv(PIN_ENV, "0")
        assert pin_to_cpus([a.pid]) == {} and os.sched_getaffinity(a.pid) == set(cpus)
        monkeypatch.delenv(PIN_ENV)
        # an exited process is skipped, the others pinned
        b.kill()
        b.wait()
        assert set(pin_to_cpus([b.pid, a.pid])) == {a.pid}
        assert os.sched_getaffinity(a.pid) == {cpus[1]}
    finally:
        for p in (a, b):
            p.kill()
            p.wait()


def test_the_default_worker_count_is_the_cpus_this_process_may_use(monkeypatch):
    """Under `taskset`, a cpuset or a scheduler's allocation: not the machine's CPU count (which
    started too many workers, and pinning then switched itself off)."""
    import mahru_gym.threads as th

    monkeypatch.setattr(th.os, "sched_getaffinity", lambda pid: {1}, raising=False)
    assert th.usable_cpu_count() == 1
    monkeypatch.setattr(th.os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    assert th.usable_cpu_count() == 3
    monkeypatch.delattr(th.os, "sched_getaffinity")  # (macOS, Windows)
    assert th.usable_cpu_count() == (os.cpu_count() or 1)
