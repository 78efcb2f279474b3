"""`BatchedSubprocVecEnv` steps, resets and seeds exactly as `DummyVecEnv`, and the env's results
do not depend on the BLAS thread count (which its workers change)."""

import os
import signal
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import mahru_gym  # noqa: F401
from mahru_gym.threads import PIN_ENV, allowed_cpus, children_ignore_sigint
from mahru_gym.vec_env import (
    BatchedSubprocVecEnv,
    WorkerError,
    split_counts,
)

# short episodes with pushes, bumps and randomization: auto-resets within a few dozen steps
ROUGH = {
    "episode_s": 0.6,
    "terrain_amplitude_m": 0.02,
    "push_impulse_max_ns": 30.0,
    "push_interval_min_s": 0.2,
    "push_interval_max_s": 0.4,
}


def _make_rough():
    return gym.make("MahruWalkRobust-v0", **ROUGH)


def test_split_counts_are_contiguous_and_balanced():
    assert split_counts(5, 2) == [3, 2]
    assert split_counts(8, 2) == [4, 4]
    assert split_counts(3, 3) == [1, 1, 1]
    for n in range(1, 9):
        for w in range(1, n + 1):
            c = split_counts(n, w)
            assert sum(c) == n and max(c) - min(c) <= 1 and len(c) == w


@pytest.mark.parametrize("in_main", [False, True], ids=["workers", "first-block-in-main"])
def test_batched_workers_step_and_reset_bit_for_bit_as_dummy(in_main):
    fns = [_make_rough] * 3
    ref, batched = DummyVecEnv(fns), BatchedSubprocVecEnv(fns, n_workers=2, in_main=in_main)
    try:
        assert batched.counts == [2, 1]
        # with in_main the first block is stepped by this process: one worker process only
        assert sum(p is not None for p in batched.processes) == (1 if in_main else 2)
        for v in (ref, batched):
            v.seed(11)
        assert np.array_equal(ref.reset(), batched.reset())
        rng = np.random.default_rng(0)
        resets = 0
        for _ in range(60):
            act = rng.uniform(-1, 1, (3, 6)).astype(np.float32)
            (o1, r1, d1, i1), (o2, r2, d2, i2) = ref.step(act), batched.step(act)
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
            for a, b in zip(i1, i2, strict=True):
                assert a.keys() == b.keys() and a["sim_time"] == b["sim_time"]
                if "terminal_observation" in a:
                    assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
            resets += int(d1.sum())
        assert resets >= 3  # every env ended at least one episode (auto-reset covered)
        assert [ri.keys() for ri in ref.reset_infos] == [ri.keys() for ri in batched.reset_infos]
        # a reseed reaches the envs in the workers
        for v in (ref, batched):
            v.seed(12)
        assert np.array_equal(ref.reset(), batched.reset())
    finally:
        batched.close()


@pytest.mark.parametrize("in_main", [False, True], ids=["workers", "first-block-in-main"])
def test_env_methods_and_attributes_reach_the_right_env(in_main):
    fns = [lambda: gym.make("MahruWalk-v0", episode_s=2.0)] * 3
    v = BatchedSubprocVecEnv(fns, n_workers=2, in_main=in_main)
    try:
        v.env_method("set_config", episode_s=5.0, indices=[2])  # env 2: the second worker's
        assert [c.episode_s for c in v.get_attr("config")] == [2.0, 2.0, 5.0]
        assert [c.episode_s for c in v.get_attr("config", indices=[2, 0])] == [5.0, 2.0]
        v.set_attr("flag_for_test", 7, indices=1)
        assert v.get_attr("flag_for_test", indices=[1]) == [7]
        assert v.env_is_wrapped(gym.wrappers.OrderEnforcing) == [True, True, True]
        where = "the in-process block" if in_main else "worker 0"
        first = rf"(?s){where} \(envs 0\.\.1\) raised.*no_such_method"
        with pytest.raises(WorkerError, match=first):
            v.env_method("no_such_method")
        v.reset()
        # a wrong action shape fails inside the env; the worker's error names it, and the
        # pool keeps working
        with pytest.raises(WorkerError, match="action: expected shape"):
            v.step(np.zeros((3, 4), np.float32))
        obs, *_ = v.step(np.zeros((3, 6), np.float32))
        assert obs.shape == (3, v.observation_space.shape[0])
    finally:
        v.close()
    v.close()  # closing twice is harmless


@pytest.mark.parametrize("in_main", [False, True], ids=["workers", "first-block-in-main"])
def test_an_env_that_fails_to_build_is_reported_with_its_field(in_main):
    fns = [lambda: gym.make("MahruWalk-v0", episode_s=-1.0)] * 2
    where = "the in-process block" if in_main else "worker 0"
    with pytest.raises(WorkerError, match=rf"(?s){where} \(envs 0\.\.0\) raised.*episode_s"):
        BatchedSubprocVecEnv(fns, n_workers=2, in_main=in_main)


def test_workers_outlive_a_ctrl_c_which_is_the_main_process_s(python_sigint):
    """A terminal's Ctrl-C reaches every process of the group; the trainer defers it to the next
    env step, so a worker that died of it would fail that step. Sent to the workers: they go on
    stepping, and the calling process's handler is its own again after the start."""
    fns = [lambda: gym.make("MahruWalk-v0", episode_s=2.0)] * 2
    v = BatchedSubprocVecEnv(fns, n_workers=2)
    try:
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        v.reset()
        for p in v.processes:
            os.kill(p.pid, signal.SIGINT)
        for _ in range(3):
            v.step(np.zeros((2, 6), np.float32))
        assert all(p.is_alive() for p in v.processes)
    finally:
        v.close()
    assert not any(p.is_alive() for p in v.processes)  # closed, they end


def test_processes_started_for_the_workers_inherit_an_ignored_sigint(python_sigint):
    """What keeps a worker alive through a Ctrl-C during its imports, before `_worker` runs: a
    process started inside the block (fork and exec, as "spawn" starts one) begins with SIGINT
    ignored; the caller's handler is back after the block."""
    code = "import signal; h = signal.getsignal(signal.SIGINT); print(h is signal.SIG_IGN, h)"
    with children_ignore_sigint():
        inside = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    after = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert inside.stdout.startswith("True"), inside.stdout + inside.stderr
    assert after.stdout.startswith("False <built-in function default_int_handler>"), after.stdout


def test_close_ends_a_stuck_worker(monkeypatch):
    """Workers ignore Ctrl-C, so a stuck one (here stopped) would hang `close` for good; it is
    killed after `CLOSE_TIMEOUT_S`."""
    import mahru_gym.vec_env as vec_env

    monkeypatch.setattr(vec_env, "CLOSE_TIMEOUT_S", 0.5)
    for pending_step in (False, True):  # closing between steps, and with a step's reply due
        v = BatchedSubprocVecEnv([lambda: gym.make("MahruWalk-v0", episode_s=2.0)] * 2, 2)
        v.reset()
        os.kill(v.processes[1].pid, signal.SIGSTOP)
        if pending_step:
            v.step_async(np.zeros((2, 6), np.float32))
        v.close()
        assert not any(p.is_alive() for p in v.processes)


def test_bad_worker_counts_are_refused():
    with pytest.raises(ValueError, match=r"n_workers: expected 1\.\.2"):
        BatchedSubprocVecEnv([_make_rough] * 2, n_workers=3)
    with pytest.raises(ValueError, match="env_fns"):
        BatchedSubprocVecEnv([])


WALK = """
import hashlib, numpy as np, gymnasium as gym, mahru_gym
env = gym.make("MahruWalkRobust-v0", episode_s=1.0, terrain_amplitude_m=0.02,
               push_impulse_max_ns=30.0, push_interval_min_s=0.3, push_interval_max_s=0.6)
obs, _ = env.reset(seed=5)
h = hashlib.sha256(obs.tobytes())
rng = np.random.default_rng(0)
for _ in range(45):
    obs, *_ = env.step(rng.uniform(-1, 1, (3, 6))[0])
    h.update(obs.tobytes())
print(h.hexdigest())
"""


def _outputs_under_threads(code: str) -> set[str]:
    """The printed outputs of `code` run in subprocesses with 1 and with 2 BLAS threads."""
    outs = set()
    for n in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": n, "OMP_NUM_THREADS": n}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        outs.add(out.stdout.strip())
    return outs


def test_a_seeded_walk_does_not_depend_on_the_blas_thread_count():
    # the pattern's KKT inverse was a multi-column solve that OpenBLAS threads at some sizes:
    # the walk then differed in its last bits between 1 and 2 threads (a batched worker and
    # the main process, or machines with other core counts)
    assert len(_outputs_under_threads(WALK)) == 1


def test_the_kkt_inverse_does_not_depend_on_the_blas_thread_count():
    code = (
        "import hashlib, numpy as np; from mahru_gym.walking import wls;"
        "op = wls.kkt_operator(3.885, (0.2, 0.8, 0.2, 0.8, 0.2), (1.0,) * 5);"
        "print(hashlib.sha256(np.ascontiguousarray(op.inverse).tobytes()).hexdigest(),"
        " op.inverse.shape)"
    )
    outs = _outputs_under_threads(code)
    assert len(outs) == 1, outs
    assert "(33, 33)" in outs.pop()


class _LambdaInfo(gym.Wrapper):
    """An env whose step info holds a lambda (no pickle can send it back from a worker)."""

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return obs, r, term, trunc, {**info, "f": lambda: 0}


def _make_lambda_info():
    return _LambdaInfo(gym.make("MahruWalk-v0", episode_s=2.0))


def test_a_dead_worker_or_an_unsendable_reply_is_a_worker_error_and_leaves_no_stale_reply():
    """A worker killed between steps made the next `step` raise a bare BrokenPipeError and
    left the other workers' replies in their pipes (the next `get_attr` read a step's reply);
    a reply that cannot be pickled ended its worker without a reason."""
    v = BatchedSubprocVecEnv([lambda: gym.make("MahruWalk-v0", episode_s=2.0)] * 3, 2)
    try:
        v.reset()
        v.processes[1].kill()
        v.processes[1].join(timeout=10)
        with pytest.raises(WorkerError, match=r"worker 1 \(envs 2..2\) exited"):
            v.step(np.zeros((3, 6), np.float32))
        assert v.get_attr("spec", [0, 1])[1].id == "MahruWalk-v0"  # worker 0's own reply
    finally:
        v.close()
    v = BatchedSubprocVecEnv(
        [lambda: gym.make("MahruWalk-v0", episode_s=2.0), _make_lambda_info], 2
    )
    try:
        v.reset()
        with pytest.raises(WorkerError, match="the reply could not be sent"):
            v.step(np.zeros((2, 6), np.float32))
        assert v.processes[1].is_alive()
        assert len(v.env_method("reset")) == 2  # it serves on
    finally:
        v.close()


class _InterruptOnce(gym.Wrapper):
    """An env whose first `step` raises KeyboardInterrupt (a second Ctrl-C inside a step)."""

    def __init__(self, env):
        super().__init__(env)
        self.fired = False

    def step(self, action):
        if not self.fired:
            self.fired = True
            raise KeyboardInterrupt
        return self.env.step(action)


def _make_interrupting():
    return _InterruptOnce(gym.make("MahruWalk-v0", episode_s=2.0))


def _make_flat():
    return gym.make("MahruWalk-v0", episode_s=2.0)


def _make_rendering():
    return gym.make("MahruWalk-v0", episode_s=2.0, render_mode="rgb_array")


@pytest.mark.parametrize("in_main", [False, True], ids=["workers", "first-block-in-main"])
def test_attributes_as_sb3_expects_them_missing_negative_and_closed_pipes(in_main):
    """A missing attribute is an AttributeError (SB3's `has_attr` answers False, as with
    `DummyVecEnv`; it was a bare WorkerError), a negative index counts from the end as in
    `DummyVecEnv`, and `close` closes this process's ends of the pipes."""
    v = BatchedSubprocVecEnv([_make_flat] * 3, n_workers=2, in_main=in_main)
    try:
        assert v.has_attr("config") and not v.has_attr("no_such_attribute")
        with pytest.raises(AttributeError, match="no_such_attribute"):
            v.get_attr("no_such_attribute", indices=[2])
        v.env_method("set_config", episode_s=5.0, indices=-1)
        assert [c.episode_s for c in v.get_attr("config", indices=[-1, 0, -3])] == [5.0, 2.0, 2.0]
        with pytest.raises(IndexError, match="out of range"):
            v.get_attr("config", indices=-4)
    finally:
        v.close()
    assert all(r.closed for r in v.remotes if r is not None)


def test_a_ctrl_c_inside_the_in_process_block_leaves_no_reply_for_the_next_command():
    """A KeyboardInterrupt inside the block this process steps used to leave the workers'
    step replies in their pipes: the next `reset` returned step observations and rewards."""
    v = BatchedSubprocVecEnv([_make_interrupting, _make_flat, _make_flat], 2, in_main=True)
    ref = DummyVecEnv([_make_flat] * 3)
    try:
        for e in (v, ref):
            e.seed(3)
        v.reset()
        with pytest.raises(KeyboardInterrupt):
            v.step(np.zeros((3, 6), np.float32))
        for e in (v, ref):
            e.seed(3)
        assert np.array_equal(v.reset(), ref.reset())  # a reset's replies, not a step's
        for a, b in zip(v.reset_infos, ref.reset_infos, strict=True):
            assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
        act = np.zeros((3, 6), np.float32)
        (o1, r1, *_), (o2, r2, *_) = v.step(act), ref.step(act)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    finally:
        v.close()


def test_workers_are_ended_when_sb3_refuses_the_envs():
    """SB3's `VecEnv.__init__` refuses envs of different render modes; the workers started
    for them used to stay alive until the interpreter exited."""
    import multiprocessing as mp

    before = set(mp.active_children())
    with pytest.raises(AssertionError, match="render_mode"):
        BatchedSubprocVecEnv([_make_rendering, _make_flat], n_workers=2)
    assert not [p for p in mp.active_children() if p not in before and p.is_alive()]


@pytest.mark.skipif(len(allowed_cpus()) < 2, reason="needs two CPUs and an affinity call")
@pytest.mark.parametrize("in_main", [False, True], ids=["workers", "first-block-in-main"])
def test_pinned_blocks_run_on_a_cpu_each_and_this_process_gets_its_cpus_back(in_main, monkeypatch):
    monkeypatch.delenv(PIN_ENV, raising=False)
    cpus = allowed_cpus()
    fns = [lambda: gym.make("MahruWalk-v0", episode_s=2.0)] * 2
    mine = os.sched_getaffinity(0)
    venv = BatchedSubprocVecEnv(fns, n_workers=2, in_main=in_main, pin_cpus=True)
    try:
        procs = [0 if p is None else p.pid for p in venv.processes]
        assert [os.sched_getaffinity(pid) for pid in procs] == [{cpus[0]}, {cpus[1]}]
        venv.reset()
        venv.step(np.zeros((2, 6), np.float32))
    finally:
        venv.close()
    assert os.sched_getaffinity(0) == mine


class _Probe(gym.Wrapper):
    """An env whose steps can be slowed (`delay_s`) and whose `tick` counts its calls."""

    delay_s = 0.0
    calls = 0

    def step(self, action):
        import time

        time.sleep(self.delay_s)
        return self.env.step(action)

    def tick(self):
        self.calls += 1
        return self.calls


def _make_probe():
    return _Probe(gym.make("MahruWalk-v1", episode_s=1.0))


def test_a_ctrl_c_while_step_wait_reads_a_worker_leaves_no_reply_for_the_next_command():
    import threading
    import time

    fns = [_make_probe] * 3
    ref, batched = DummyVecEnv(fns), BatchedSubprocVecEnv(fns, n_workers=2)
    try:
        act = np.zeros((3, *ref.action_space.shape), np.float32)
        batched.reset()
        batched.set_attr("delay_s", 1.0, indices=[0])
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            batched.step(act)  # interrupted while it waits for worker 0's reply
        time.sleep(1.2)  # the interrupted step's replies have arrived by now
        batched.set_attr("delay_s", 0.0)
        for v in (ref, batched):
            v.seed(3)
        assert np.array_equal(ref.reset(), batched.reset())
        assert all(isinstance(ri, dict) for ri in batched.reset_infos)
        assert np.array_equal(ref.step(act)[0], batched.step(act)[0])
    finally:
        batched.close()


def test_a_command_between_step_async_and_step_wait_is_refused_not_answered_by_the_step():
    batched = BatchedSubprocVecEnv([_make_probe] * 2, n_workers=2)
    try:
        batched.reset()
        batched.step_async(np.zeros((2, *batched.action_space.shape), np.float32))
        with pytest.raises(RuntimeError, match="step_wait"):
            batched.get_attr("delay_s")
        obs, *_ = batched.step_wait()
        assert obs.shape[0] == 2
        assert batched.get_attr("delay_s") == [0.0, 0.0]
    finally:
        batched.close()


def test_an_index_given_twice_gets_each_call_s_own_result_as_in_dummy():
    fns = [_make_probe] * 3
    ref, batched = DummyVecEnv(fns), BatchedSubprocVecEnv(fns, n_workers=2)
    try:
        for idx in ([1, 1], [2, 0, 2, 1, 0]):
            assert ref.env_method("tick", indices=idx) == batched.env_method("tick", indices=idx)
    finally:
        batched.close()


def test_the_default_worker_count_is_one_per_cpu_this_process_may_use(monkeypatch):
    """One CPU allowed (`taskset -c 0`): one worker, not one per CPU of the machine."""
    import mahru_gym.threads as th

    monkeypatch.setattr(th.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    venv = BatchedSubprocVecEnv([_make_rough] * 2)
    try:
        assert venv.counts == [2]
    finally:
        venv.close()
