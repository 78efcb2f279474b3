"""Thread counts and Ctrl-C of worker processes (vector envs, evaluation pools).

NumPy's OpenBLAS (and OpenMP, MKL) starts one thread per core in every process that loads it.
An env step is many small linear-algebra calls, so in a pool of one worker per core those
threads only contend: on this project's 2-core reference machine `SubprocVecEnv(2)` ran the flat
env at 811 env steps/s with the default threads and 1109 with one BLAS thread per worker
(`benchmarks/bench_env.py`). The variables are read when a process loads the library, so they
must be in the environment the workers start with; a variable the user has set is left alone.

Use it with the "spawn" start method, which starts every worker from the current environment.
A "forkserver" worker inherits the environment of the fork server, which Python starts once per
process: one started before the block ignores the setting, one started inside keeps it after.

Ctrl-C is the calling process's: a terminal sends SIGINT to the whole process group, and the
trainer defers it to a safe point (`training.interrupt`), where a worker that died of it would
fail the next step. `children_ignore_sigint` starts workers with SIGINT ignored, and
`ignore_sigint` is a worker's own first line (or a pool's initializer).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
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


@contextlib.contextmanager
def children_ignore_sigint():
    """Processes started inside this block start with SIGINT ignored (an ignored disposition
    survives the exec of a spawned interpreter, which then installs no handler of its own), so
    an interrupt during their imports cannot kill them. The calling process ignores it too
    while the block lasts: keep it to the process starts, milliseconds (the children's imports
    run after it, with the caller's handler back). Only the main
    thread may change a handler; elsewhere nothing changes (a worker still ignores SIGINT from
    its first line on: `ignore_sigint`)."""
    # None: a handler not installed from Python, which could not be put back
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is None
    ):
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def ignore_sigint() -> None:
    """This process ignores SIGINT from now on: a worker's first line (Ctrl-C is the calling
    process's, module doc)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
