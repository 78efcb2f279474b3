"""The state of a stateful policy wrapper per env: one rule for single observations and one per
row of a batch (a vector env's sub-envs, in a fixed order), the wrapper's base class, and the
base of the same rule in a training loop (`RuleEnv`), shared by the latches (`policies.latch`)
and the disturbance gate (`policies.gate`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import gymnasium as gym
import numpy as np

from mahru_gym.errors import ConfigError


def batch_starts(who: str, episode_start, n: int) -> np.ndarray:
    """`episode_start` of a batch of `n` observations as one flag per row (all False for
    None); `ConfigError` naming `who` for another number of entries."""
    starts = np.zeros(n, bool) if episode_start is None else np.ravel(episode_start)
    if len(starts) != n:
        raise ConfigError(
            f"{who}: episode_start has {len(starts)} entries for a batch of {n} "
            "observations; expected one per row"
        )
    return starts


class RowRules:
    """Rules made by `new_rule()` (anything with `reset()`): `single` for one observation,
    `for_rows(n, episode_start)` for a batch; `who` names the wrapper in errors."""

    def __init__(self, new_rule: Callable, who: str) -> None:
        self._new_rule, self._who = new_rule, who
        self.single = new_rule()
        self.rows: dict = {}  # a batch's rules, by row

    def reset(self) -> None:
        """Forget every rule's state, single and batched."""
        self.single.reset()
        self.rows.clear()

    def for_single(self, episode_start) -> object:
        """The single observations' rule, reset if `episode_start` (None, or one flag) marks a
        new episode; `ConfigError` naming the wrapper for another number of flags."""
        if episode_start is not None and bool(batch_starts(self._who, episode_start, 1)[0]):
            self.single.reset()
        return self.single

    def for_rows(self, n: int, episode_start) -> list:
        """One rule per row of a batch of `n`, the rows that `episode_start` marks reset."""
        starts = batch_starts(self._who, episode_start, n)
        out = []
        for b in range(n):
            if b not in self.rows:  # (not setdefault: that would build a rule every step)
                self.rows[b] = self._new_rule()
            rule = self.rows[b]
            if bool(starts[b]):
                rule.reset()
            out.append(rule)
        return out


class RuleWrapper:
    """Base of a stateful wrapper of `self.policy` whose rules are `self._rules` (a `RowRules`):
    every attribute it lacks is the wrapped policy's."""

    # one call per policy step (`MirroredPolicy` refuses to wrap it): every `predict` advances
    # the rules' clocks and profiles, so a loop that calls it twice on one observation (to peek
    # or log) runs them twice as fast
    stateful = True

    def __getattr__(self, name: str):
        if name == "policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    @property
    def _rows(self) -> dict:
        """A batch's rules, by row."""
        return self._rules.rows

    def reset(self) -> None:
        """Forget every rule's state (single and batched), and the wrapped policy's (a nested
        wrapper's, a latch inside a gate)."""
        self._rules.reset()
        inner = getattr(self.policy, "reset", None)
        if callable(inner):
            inner()


class RuleEnv(gym.Wrapper):
    """`env` with a rule in the loop (`self.rule`, anything with `reset()`): each step's action
    is `self._act(action)` (float64 in) for the last observation (`self._obs`), as the rule's
    policy wrapper acts; the observation, reward and info are the env's for that action, and
    the rule is reset with the env."""

    def __init__(self, env: gym.Env, rule) -> None:
        super().__init__(env)
        self.rule = rule
        self._obs: np.ndarray | None = None

    def _act(self, action: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.rule.reset()
        self._obs = np.asarray(obs, np.float64)
        return obs, info

    def step(self, action):
        if self._obs is None:  # the env's own error (step before reset)
            return self.env.step(action)
        obs, reward, terminated, truncated, info = self.env.step(
            self._act(np.array(action, np.float64))
        )
        self._obs = np.asarray(obs, np.float64)
        return obs, reward, terminated, truncated, info


def wrapper_chain(policy, members: bool = False) -> Iterator:
    """`policy` and every policy it wraps (`.policy`, to any depth), each once; with `members`,
    an ensemble's members (`.members`) and theirs too. Read from each layer's own `__dict__`,
    not through the wrappers' delegating `__getattr__`."""
    todo, seen = [policy], set()
    while todo:
        p = todo.pop()
        if p is None or id(p) in seen:
            continue
        seen.add(id(p))
        yield p
        own = getattr(p, "__dict__", {})
        todo.append(own.get("policy"))
        if members:
            todo.extend(own.get("members", ()))
