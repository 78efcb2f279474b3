"""Worker processes start with one BLAS/OpenMP thread, without overriding the user's choice."""

import json
import os
import subprocess
import sys

import pytest

from mahru_gym.threads import THREAD_VARS, single_threaded_workers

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
