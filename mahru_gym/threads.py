"""Thread counts of worker processes (vector envs, evaluation pools).

NumPy's OpenBLAS (and OpenMP, MKL) starts one thread per core in every process that loads it.
An env step is many small linear-algebra calls, so in a pool of one worker per core those
threads only contend: on this project's 2-core reference machine `SubprocVecEnv(2)` ran the flat
env at 811 env steps/s with the default threads and 1109 with one BLAS thread per worker
(`benchmarks/bench_env.py`). The variables are read when a process loads the library, so they
must be in the environment the workers start with; a variable the user has set is left alone.

Use it with the "spawn" start method, which starts every worker from the current environment.
A "forkserver" worker inherits the environment of the fork server, which Python starts once per
process: one started before the block ignores the setting, one started inside keeps it after.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_workers() -> Iterator[None]:
    """Processes started inside this block use one BLAS/OpenMP thread each (unless the user
    set the variable); the calling process's environment is restored on exit."""
    added = [k for k in THREAD_VARS if k not in os.environ]
    for k in added:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)
