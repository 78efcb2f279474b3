"""A Stable-Baselines3 vector env that steps several envs per worker process.

SB3's `SubprocVecEnv` runs one env per process and pays a pipe round trip per env step, and at
every step it waits for the slowest of its envs. On this project's 2-core reference machine a
`SubprocVecEnv(1)` stepped `MahruWalkRobust-v0` 15 % slower than the same env in-process (the
round trip, about 0.8 ms against a 4-5 ms step), and `SubprocVecEnv(2)` reached 1.3x one
process, not 2x. `BatchedSubprocVecEnv` runs a `DummyVecEnv` of `n_envs / n_workers` envs in
each of `n_workers` processes (one per core by default): one round trip per worker per step,
and each worker's time is a sum of several env steps, so the wait for the slowest varies less.

With `in_main` the calling process (the trainer) steps the first block itself, between handing
the workers their actions and reading their results: it would otherwise sit in a pipe read
while they step. On 2 cores that is the trainer plus one worker, one process per core, and the
pipe round trips of one block. PPO on the shipped recipe's envs collected its rollouts 1.04-1.20x
faster so (docs/SPEED.md); the trainer's own per-step work (the policy's forward pass, the
normalizer) still runs while the workers wait.

Its results are those of `DummyVecEnv` over the same env functions, bit for bit: each env is
stepped, auto-reset (`terminal_observation` in its info) and seeded (`seed(s)`: env i gets
`s + i` at the next `reset`) exactly as there; only where it runs differs (tested). A worker
that raises re-raises in the main process with the worker's traceback, instead of a bare
`EOFError` (a `WorkerAttributeError`, also an `AttributeError`, for a missing attribute, so
SB3's `has_attr` answers as over a `DummyVecEnv`). Indices count from the end when negative,
as in a `DummyVecEnv`. A Ctrl-C inside the block this process steps reads the workers' replies
of that command before it propagates, so none is left for the next command.

Workers start with the "spawn" method inside `threads.single_threaded_workers()`: one BLAS
thread each (see `mahru_gym.threads`). With `pin_cpus` each block's process (the calling one
too, with `in_main`, until `close`) runs on a CPU of its own (`threads.pin_to_cpus`: the OS
otherwise often queues two processes woken by one step on one CPU).

Ctrl-C belongs to the main process: a terminal sends SIGINT to the whole process group, and a
worker that died of it would fail the main process's next step even where the main process
defers the interrupt to a safe point (the trainer does: `training.interrupt`). The workers
ignore SIGINT from their start (they inherit the ignored disposition across the spawn, so an
interrupt during their imports cannot kill them either); they end when the main process closes
them or exits (a closed pipe ends their loop, and they are daemons).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from mahru_gym.errors import MahruGymError
from mahru_gym.threads import (
    children_ignore_sigint,
    ignore_sigint,
    pin_to_cpus,
    single_threaded_workers,
    unpin,
    usable_cpu_count,
)

CLOSE_TIMEOUT_S = 10.0  # how long `close` waits for a worker before terminating it


class WorkerError(MahruGymError, RuntimeError):
    """An env in a worker process raised; the message holds the worker's traceback."""


class WorkerAttributeError(WorkerError, AttributeError):
    """The env's error was an `AttributeError` (a missing attribute or method): also an
    `AttributeError`, as `DummyVecEnv` raises it, so SB3's `VecEnv.has_attr` answers False."""


def _error_reply() -> tuple[str, str]:
    """The reply for the exception being handled: its traceback, tagged with its kind."""
    kind = "attribute_error" if isinstance(sys.exc_info()[1], AttributeError) else "error"
    return kind, traceback.format_exc()


def _worker(remote, parent_remote, fns: CloudpickleWrapper) -> None:
    ignore_sigint()
    parent_remote.close()
    venv = None
    while True:
        try:
            cmd, data = remote.recv()
        except EOFError:
            break
        if cmd == "close":
            if venv is not None:
                venv.close()
            remote.send(("ok", None))
            remote.close()
            break
        try:
            if venv is None:  # built on the first command: a failing constructor is reported
                venv = DummyVecEnv(fns.var)
            out = _command(venv, cmd, data)
        except Exception:  # noqa: BLE001  (handed to the main process, which raises it)
            remote.send(_error_reply())
            continue
        try:  # pickled before a byte is written: a reply that cannot be is reported instead
            remote.send(("ok", out))
        except OSError:  # the main process has gone (a broken pipe, a reset connection)
            break
        except Exception:  # noqa: BLE001  (e.g. an info holding a lambda)
            remote.send(("error", "the reply could not be sent:\n" + traceback.format_exc()))


class IgnoringSigint:
    """An env function that makes its process ignore SIGINT before building the env: for the
    workers of SB3's `SubprocVecEnv`, which build their env first thing (picklable by
    cloudpickle like the function it wraps)."""

    def __init__(self, fn: Callable[[], gym.Env]) -> None:
        self.fn = fn

    def __call__(self) -> gym.Env:
        ignore_sigint()
        return self.fn()


def _command(venv: DummyVecEnv, cmd: str, data):
    """The reply to one command on a worker's envs."""
    if cmd == "step":
        venv.step_async(data)
        return (*venv.step_wait(), list(venv.reset_infos))
    if cmd == "reset":
        venv._seeds, venv._options = data  # what `VecEnv.seed` and `set_options` set
        return venv.reset(), list(venv.reset_infos)
    if cmd == "spaces":
        return venv.observation_space, venv.action_space
    if cmd == "get_attr":
        return venv.get_attr(*data)
    if cmd == "set_attr":  # one (None) result per env, like the other per-env commands
        venv.set_attr(*data)
        return [None] * len(data[2])
    if cmd == "env_method":
        name, args, kwargs, indices = data
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if cmd == "is_wrapped":
        return venv.env_is_wrapped(*data)
    if cmd == "render":
        return venv.get_images()
    raise NotImplementedError(f"command {cmd!r}")


def split_counts(n_envs: int, n_workers: int) -> list[int]:
    """Envs per worker: `n_envs` split into `n_workers` contiguous blocks differing by at
    most one (the first blocks the larger)."""
    base, extra = divmod(n_envs, n_workers)
    return [base + (w < extra) for w in range(n_workers)]


class BatchedSubprocVecEnv(VecEnv):
    """`n_envs` envs in `n_workers` blocks, each a `DummyVecEnv` of a contiguous block, each
    block in its own worker process, or the first one in this process (`in_main`).

    With `in_main`, the calling process steps the first block itself between sending the
    other blocks their actions and reading their results, instead of waiting in a pipe read
    while the workers step: on a machine with one core per block, one process per core and no
    process idle during a step. The results stay `DummyVecEnv`'s, bit for bit.

    Args:
        env_fns: one callable per env, returning a `gymnasium.Env` (picklable with cloudpickle).
        n_workers: blocks (default: one per CPU, at most one per env), 1..len(env_fns); with
            `in_main`, the calling process counts as one of them.
        start_method: multiprocessing start method ("spawn" by default, see the module doc).
        in_main: step the first block in the calling process (its BLAS threads are its own:
            `mahru_gym.threads` sets only the workers').
        pin_cpus: one CPU per block's process, block w on the w-th CPU this process may use
            (`threads.pin_to_cpus`; the calling process's own affinity, with `in_main`, is put
            back at `close`). Nothing is pinned where there are fewer CPUs than blocks, where
            the OS has no affinity call, or with `MAHRU_GYM_PIN_CPUS=0`.
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        n_workers: int | None = None,
        start_method: str = "spawn",
        in_main: bool = False,
        pin_cpus: bool = False,
    ) -> None:
        n = len(env_fns)
        if n < 1:
            raise ValueError("env_fns: expected at least one env function")
        if n_workers is None:
            n_workers = min(n, usable_cpu_count())
        if not 1 <= int(n_workers) <= n:
            raise ValueError(f"n_workers: expected 1..{n} (the number of envs), got {n_workers!r}")
        self.counts = split_counts(n, int(n_workers))
        self._bounds = [int(b) for b in np.cumsum([0, *self.counts])]
        # the block stepped in this process (block 0 with `in_main`: its remote is None), its
        # env functions and its pending reply
        self._local: DummyVecEnv | None = None
        self._local_fns: list = []
        self._local_reply: tuple | None = None
        self._pinned: dict[int, set[int]] = {}  # pid (0: this process) -> affinity before
        self._unsent: set[int] = set()  # workers a command could not reach (exited)
        self._pending: set[int] = set()  # workers sent a command whose reply is not read yet
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        with single_threaded_workers(), children_ignore_sigint():
            try:
                for w, k in enumerate(self.counts):
                    fns = list(env_fns[self._bounds[w] : self._bounds[w] + k])
                    if w == 0 and in_main:
                        self._local_fns = fns
                        self.remotes.append(None)
                        self.processes.append(None)
                        continue
                    remote, work_remote = ctx.Pipe()
                    p = ctx.Process(
                        target=_worker,
                        args=(work_remote, remote, CloudpickleWrapper(fns)),
                        daemon=True,
                    )
                    p.start()  # an env function that cannot be pickled raises here
                    work_remote.close()
                    self.remotes.append(remote)
                    self.processes.append(p)
            except BaseException:  # the workers started before it would be left running
                for p in self.processes:
                    if p is not None:
                        p.kill()
                        p.join(timeout=5)
                for remote in self.remotes:
                    if remote is not None:
                        remote.close()
                raise
        self.closed = False
        self.waiting = False
        try:  # every worker builds its envs now: a failing constructor fails here
            (obs_space, act_space), *_ = self._call_all("spaces", [None] * len(self.remotes))
            # SB3's own checks (e.g. every env's render_mode the same) may refuse the envs too
            super().__init__(n, obs_space, act_space)
        except BaseException:
            self.close()
            raise
        if pin_cpus:
            self._pinned = pin_to_cpus([0 if p is None else p.pid for p in self.processes])

    @property
    def pinned(self) -> bool:
        """Whether `pin_cpus` pinned the blocks' processes (see `threads.pin_to_cpus`)."""
        return bool(self._pinned)

    # -- messaging --------------------------------------------------------------------------------
    def _send(self, w: int, cmd: str, data) -> None:
        """Hand worker `w` a command; the in-process block runs it now and keeps the reply
        (an error as a traceback, raised by `_receive_all` like a worker's)."""
        if self.remotes[w] is not None:
            try:
                self.remotes[w].send((cmd, data))
                self._pending.add(w)
            except OSError:  # it has exited (a broken pipe): `_receive_all` says so
                self._unsent.add(w)
            return
        try:
            if self._local is None:  # built on the first command, as in a worker
                self._local = DummyVecEnv(self._local_fns)
            self._local_reply = ("ok", _command(self._local, cmd, data))
        except Exception:  # noqa: BLE001  (raised by _receive_all after every reply is read)
            self._local_reply = _error_reply()
        except BaseException:  # a Ctrl-C inside the local block: the workers' replies of this
            self._drain()  # command are read first, so that none is left for the next one
            raise

    def _recv(self, w: int) -> tuple:
        if self.remotes[w] is not None:
            try:
                reply = self.remotes[w].recv()
            except (EOFError, OSError):  # exited: no reply will come
                self._pending.discard(w)
                raise
            self._pending.discard(w)  # only once read: a Ctrl-C inside recv leaves it due
            return reply
        reply, self._local_reply = self._local_reply, None
        return reply

    def _drain(self) -> None:
        """Read and drop the replies still due (each waited for up to `CLOSE_TIMEOUT_S`; a
        worker that does not answer in time is treated as exited by the next command)."""
        for w in sorted(self._pending):
            remote = self.remotes[w]
            try:
                if remote.poll(CLOSE_TIMEOUT_S):
                    remote.recv()
                else:
                    self._unsent.add(w)  # stuck: the next command reports it
            except (EOFError, OSError):
                pass
        self._pending.clear()
        self._local_reply = None
        self.waiting = False

    def _receive_all(self, workers) -> list:
        """The replies of `workers`, in order; every reply is read before an error is raised,
        so no stale reply is left in a pipe."""
        replies, error = [], None
        for w in workers:
            if w in self._unsent:  # the command never reached it: no reply to read
                self._unsent.discard(w)
                status, out = "exited", None
            else:
                try:
                    status, out = self._recv(w)
                except (EOFError, ConnectionResetError):
                    status, out = "exited", None
            if status != "ok" and error is None:
                where = "the in-process block" if self.remotes[w] is None else f"worker {w}"
                what = "exited" if status == "exited" else f"raised:\n{out}"
                kind = WorkerAttributeError if status == "attribute_error" else WorkerError
                error = kind(f"{where} (envs {self._envs_of(w)}) {what}")
            replies.append(out)
        if error is not None:
            raise error
        return replies

    def _remote_first(self, workers) -> list[int]:
        """`workers` with the in-process block last: it runs while the worker processes do."""
        return sorted(workers, key=lambda w: self.remotes[w] is None)

    def _settle(self, cmd: str) -> None:
        """Before a new command: refuse it between `step_async` and `step_wait` (the step's
        replies would be read as its own), and drop the replies of a command interrupted while
        they were read (a Ctrl-C in `step_wait`), which would otherwise answer this one."""
        if self.waiting:
            raise RuntimeError(f"{cmd}: step_async was called; call step_wait first")
        if self._pending:
            self._drain()

    def _send_all(self, cmd: str, datas: Sequence) -> None:
        self._settle(cmd)
        for w in self._remote_first(range(len(self.remotes))):
            self._send(w, cmd, datas[w])

    def _call_all(self, cmd: str, datas: Sequence) -> list:
        if len(datas) != len(self.remotes):
            raise ValueError(f"{cmd}: {len(datas)} data for {len(self.remotes)} workers")
        self._send_all(cmd, datas)
        return self._receive_all(range(len(self.remotes)))

    def _envs_of(self, w: int) -> str:
        return f"{self._bounds[w]}..{self._bounds[w + 1] - 1}"

    def _by_worker(self, indices) -> dict[int, list[int]]:
        """Global env indices -> {worker: local indices}, in the order given."""
        out: dict[int, list[int]] = {}
        for i in self._get_indices(indices):
            if not -self.num_envs <= i < self.num_envs:
                raise IndexError(f"env index {i} out of range 0..{self.num_envs - 1}")
            i %= self.num_envs  # a negative index counts from the end, as in a list
            w = int(np.searchsorted(self._bounds, i, side="right")) - 1
            out.setdefault(w, []).append(i - self._bounds[w])
        return out

    def _gather(self, cmd: str, indices, make_data) -> list:
        """Send `make_data(local_indices)` to each worker holding some of `indices` and
        return the results in the order of `indices`."""
        groups = self._by_worker(indices)
        self._settle(cmd)
        idx = [i % self.num_envs for i in self._get_indices(indices)]
        for w in self._remote_first(groups):
            self._send(w, cmd, make_data(groups[w]))
        # worker w's k-th reply answers the k-th of `indices` in its block (an index given
        # twice is called twice and answered twice, as in a DummyVecEnv)
        replies = {w: iter(r) for w, r in zip(groups, self._receive_all(groups), strict=True)}
        return [next(replies[self._worker_of(i)]) for i in idx]

    def _worker_of(self, i: int) -> int:
        return int(np.searchsorted(self._bounds, i, side="right")) - 1

    # -- VecEnv -----------------------------------------------------------------------------------
    def step_async(self, actions: np.ndarray) -> None:
        self._send_all(
            "step", [actions[a:b] for a, b in zip(self._bounds[:-1], self._bounds[1:], strict=True)]
        )
        self.waiting = True

    def step_wait(self):
        self.waiting = False
        outs = self._receive_all(range(len(self.remotes)))
        obs = self._concat_obs([o[0] for o in outs])
        rews = np.concatenate([o[1] for o in outs])
        dones = np.concatenate([o[2] for o in outs])
        infos = [info for o in outs for info in o[3]]
        self.reset_infos = [ri for o in outs for ri in o[4]]
        return obs, rews, dones, infos

    def reset(self):
        datas = [
            (self._seeds[a:b], self._options[a:b])
            for a, b in zip(self._bounds[:-1], self._bounds[1:], strict=True)
        ]
        outs = self._call_all("reset", datas)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [ri for o in outs for ri in o[1]]
        return self._concat_obs([o[0] for o in outs])

    def _concat_obs(self, parts: list) -> Any:
        if isinstance(self.observation_space, gym.spaces.Dict):
            return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        if isinstance(self.observation_space, gym.spaces.Tuple):
            return tuple(np.concatenate([p[i] for p in parts]) for i in range(len(parts[0])))
        return np.concatenate(parts)

    def close(self) -> None:
        if self.closed:
            return
        # one wait for all the workers, for a pending step's reply and the close's: a stuck one
        # (it ignores Ctrl-C, so nothing else would end it) is killed after it
        deadline = time.monotonic() + CLOSE_TIMEOUT_S

        def left() -> float:
            return max(0.0, deadline - time.monotonic())

        for w, remote in enumerate(self.remotes):
            if remote is None:
                continue
            try:
                if w in self._pending and remote.poll(left()):
                    remote.recv()  # a pending command's reply (a step's), dropped
                remote.send(("close", None))
                if remote.poll(left()):
                    remote.recv()
            except (EOFError, BrokenPipeError, OSError):
                pass
            finally:
                remote.close()  # this process's end of the pipe: no descriptor left open
        self._pending.clear()
        self._local_reply = None
        self.waiting = False
        for p in self.processes:
            if p is not None:
                p.join(timeout=left())
                if p.is_alive():  # stuck (SIGKILL: SIGTERM would wait on a stopped one)
                    p.kill()
                    p.join(timeout=CLOSE_TIMEOUT_S)
        if self._local is not None:
            self._local.close()
        unpin({pid: c for pid, c in self._pinned.items() if pid == 0})  # the workers have ended
        self._pinned = {}
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        parts = self._call_all("render", [None] * len(self.remotes))
        return [img for part in parts for img in part]

    def get_attr(self, attr_name: str, indices=None) -> list:
        return self._gather("get_attr", indices, lambda local: (attr_name, local))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self._gather("set_attr", indices, lambda local: (attr_name, value, local))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        return self._gather(
            "env_method", indices, lambda local: (method_name, method_args, method_kwargs, local)
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self._gather("is_wrapped", indices, lambda local: (wrapper_class, local))
