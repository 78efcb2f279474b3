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

A vector env's processes meet at every step through pipes, and a pipe write wakes its reader
"synchronously": Linux then tends to queue the woken process on the writer's CPU, expecting the
writer to sleep. With as many processes as CPUs, two workers woken by one `step` often share one
CPU while the other idles: on the 2-core reference machine a `SubprocVecEnv(2)` step took 2.2-3.5
ms on some runs and 1.3-1.6 ms on others, the two workers' steps not overlapping at all in the
slow ones (docs/SPEED.md: "Workers pinned to CPUs"). `pin_to_cpus` gives each process of one
vector env a CPU of its own, where the OS has the call (Linux); `MAHRU_GYM_PIN_CPUS=0` turns it
off.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator, Sequence

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: set to 0 (false, no, off) to leave the vector envs' processes where the OS schedules them
#: (`pin_to_cpus`)
PIN_ENV = "MAHRU_GYM_PIN_CPUS"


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


def allowed_cpus() -> list[int]:
    """The CPUs this process may run on, sorted; [] where the OS has no affinity call (macOS,
    Windows)."""
    if not hasattr(os, "sched_getaffinity"):
        return []
    return sorted(os.sched_getaffinity(0))


def usable_cpu_count() -> int:
    """How many CPUs this process may run on (`allowed_cpus`: under `taskset`, a container's
    cpuset or a batch scheduler's allocation fewer than the machine has), else the machine's
    count: the default number of worker processes, one per usable CPU."""
    return len(allowed_cpus()) or os.cpu_count() or 1


def pin_to_cpus(pids: Sequence[int], cpus: Sequence[int] | None = None) -> dict[int, set[int]]:
    """Restrict process `pids[i]` to the one CPU `cpus[i]` (default: `allowed_cpus()`, in
    order), one CPU each, and return each pinned process's affinity before (to put back with
    `unpin`). Linux sets affinity per thread: a pid is its process's main thread (0: the calling
    thread), and threads it starts later inherit the CPU (a worker process of one thread is
    pinned whole; the caller's other threads, e.g. torch's, are not moved). Nothing is pinned,
    and {} returned, where the OS has no affinity call, where `MAHRU_GYM_PIN_CPUS` is 0 (or
    false, no, off), or where there are fewer CPUs than processes (two processes pinned to one
    CPU could not move where the other is idle: the scheduler does better). A process that has
    exited by then, or that the OS will not move, is skipped."""
    cpus = allowed_cpus() if cpus is None else list(cpus)
    off = os.environ.get(PIN_ENV, "1").strip().lower() in ("0", "false", "no", "off")
    if off or not cpus or len(pids) > len(cpus):
        return {}
    before: dict[int, set[int]] = {}
    for pid, cpu in zip(pids, cpus[: len(pids)], strict=True):
        try:
            old = os.sched_getaffinity(pid)
            os.sched_setaffinity(pid, {cpu})
        except OSError:  # exited (ProcessLookupError), not ours, or refused (a cpuset)
            continue
        before[pid] = old
    return before


def unpin(before: dict[int, set[int]]) -> None:
    """Put back the affinities `pin_to_cpus` returned (processes that have exited skipped)."""
    for pid, cpus in before.items():
        with contextlib.suppress(OSError):  # exited (ProcessLookupError), or refused
            os.sched_setaffinity(pid, cpus)


@contextlib.contextmanager
def affinity_kept() -> Iterator[None]:
    """The calling thread's CPUs put back on exit, however the block ends (a run that pinned
    itself, `pin_to_cpus` with pid 0, and failed before it could unpin)."""
    before = allowed_cpus()
    try:
        yield
    finally:
        if before:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, before)
