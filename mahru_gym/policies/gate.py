"""A residual that acts only when the robot is disturbed: the policy behind a gate opened by
what the robot senses.

`DisturbanceGate` watches the observation's CoM velocity error (`com_vel_meas` minus
`com_vel_plan` in the stance-sole frame [m/s], its horizontal norm). The gate is closed at
the start of an episode: the action is the zero residual, and the robot walks the nominal
gait exactly. The first policy step at which the error exceeds `trigger_ms` opens it: from
that step on the action is the policy's. It stays open while the error keeps passing
`trigger_ms`, and `hold_s` after its last pass it closes again over `fade_s` (the action
scaled down linearly to the zero residual; an error passing `trigger_ms` again during the fade
opens it fully at once, a step from the fade's weight to 1, which the env's action filter
smooths). Nothing privileged: the observation only.

Why: the residual policies that raise the push impulses the robot survives also move the CoM
on flat ground (`lean`'s flat CoM RMS error is 0.27-0.45 cm against the nominal gait's
0.02-0.03), so a policy that gains under pushes loses the no-degradation target. Behind the
gate an undisturbed walk is the nominal gait's, bit for bit, and a push or a bump that drives
the CoM off its plan hands the robot to the policy. The price: the walk before a push is the
nominal gait's, not the policy's, and a push is seen only once the error passes `trigger_ms`
(0.15 m/s by default: the nominal gait's largest error in unpushed flat walks, sensor noise
included, is 0.132 m/s; docs/EXPERIMENTS.md), so the policy's first reaction is that much later
than ungated (2-5 policy steps into a 0.1 s push at the nominal gait's thresholds).

`GatedPolicy(policy, env, gate)`: evaluation spec `gated:NAME_OR_FOLDER` (a policy gated already,
at any depth, is refused: two gates would square the fade). The gate belongs outermost: a
wrapper around it (`latched:gated:X`, `stabilized:gated:X`) acts while it is closed. Its state
is reset by `predict(..., episode_start=True)` and by the observation of a `reset` (the gait
phase before the first lift-off, exactly 0, with the plan at rest), also after an episode that
ended in its first second. The wrapped policy is called at every step, the
gate open or not, so a stateful policy inside (a latch) keeps its own time.

`GatedEnv(env, gate)`: the gate in the loop, for training a residual that acts behind it
(`training`'s `gated`): the same rule on the same observations, so a network trained in it acts
the same wrapped by `GatedPolicy` (its run's `policy.json` says `"gated": true`).
"""

from __future__ import annotations

import copy
import math
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from mahru_gym.config import finite_float
from mahru_gym.errors import ConfigError
from mahru_gym.policies.checks import at_reset, checked_observation, env_layout
from mahru_gym.policies.rows import RowRules, RuleEnv, RuleWrapper, batch_starts, wrapper_chain


@dataclass(frozen=True)
class DisturbanceGate:
    """The gate's settings: the CoM velocity error [m/s] that opens it, how long [s] it stays
    open after the error's last pass, and how long [s] it takes to close."""

    trigger_ms: float = 0.15
    hold_s: float = 3.0
    fade_s: float = 1.0

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("trigger_ms", 0.0, 2.0),
            ("hold_s", 0.0, 60.0),
            ("fade_s", 0.0, 60.0),
        ):
            v = getattr(self, name)
            x = finite_float(v)  # a real number, not a bool, finite
            if x is None or not lo <= x <= hi:
                raise ConfigError(
                    f"DisturbanceGate.{name}: expected a number in [{lo}, {hi}], got {v!r}"
                )


GATE = DisturbanceGate()


class GateRule:
    """The gate's state for one env: `weight(obs)` once per policy step, the share [0, 1] of the
    policy's action in the coming step. Times are whole policy steps of `dt`."""

    def __init__(self, layout, gate: DisturbanceGate, dt: float) -> None:
        self.gate = gate
        self._v_meas = layout.slices["com_vel_meas"]
        self._v_plan = layout.slices["com_vel_plan"]
        self._phase = layout.slices["gait_phase"]
        self._hold = round(gate.hold_s / dt)
        self._fade = round(gate.fade_s / dt)
        self.opened = 0  # how often the gate has opened (since this rule was made)
        self.reset()

    def reset(self) -> None:
        """Close the gate (a new episode)."""
        self.since: int | None = None  # policy steps since the error's last pass; None: closed

    def weight(self, obs: np.ndarray) -> float:
        """Advance the gate by one policy step on `obs`; the policy's share of the action."""
        vm, vp = obs[self._v_meas], obs[self._v_plan]
        if at_reset(obs[self._phase], vp):  # a new episode (`checks.at_reset`)
            self.reset()
        e = math.hypot(float(vm[0] - vp[0]), float(vm[1] - vp[1]))
        if e > self.gate.trigger_ms:
            if self.since is None:
                self.opened += 1
            self.since = 0
        elif self.since is not None:
            self.since += 1
            if self.since > self._hold + self._fade:
                self.since = None
        if self.since is None:
            return 0.0
        if self.since <= self._hold:
            return 1.0
        return 1.0 - (self.since - self._hold) / (self._fade + 1)


def gated(weight: float, action: np.ndarray) -> np.ndarray:
    """The action (float64 in) the gate lets through at `weight`, as float32: the zero residual
    itself (not -0.0 entries) when closed."""
    if weight == 0.0:
        return np.zeros_like(action, np.float32)
    return (weight * action).astype(np.float32)


def is_gated(policy) -> bool:
    """Whether a `GatedPolicy` acts anywhere down `policy`'s wrapper chain (`.policy`), an
    ensemble's members included."""
    return any(isinstance(p, GatedPolicy) for p in wrapper_chain(policy, members=True))


class GatedPolicy(RuleWrapper):
    """`policy` (anything with `predict`) behind a `DisturbanceGate` (module doc; default
    `GATE`). Deterministic actions. Every other attribute is the wrapped policy's; `reset()`
    closes every gate and resets the wrapped policy."""

    def __init__(self, policy, env, gate: DisturbanceGate | None = None) -> None:
        layout = env_layout(env, "GatedPolicy", policy)
        if is_gated(policy):
            raise ConfigError(
                "GatedPolicy: the policy is gated already (a gated: prefix inside, or a "
                'policy.json with "gated": true, e.g. the shipped default): a second gate would '
                "square the fade"
            )
        u = env.unwrapped
        self.policy = policy
        self._layout, self._gate = layout, gate or GATE
        self._dt = 1.0 / float(u.config.policy_hz)
        self._rules = RowRules(self._new_rule, "GatedPolicy")
        self.rule = self._rules.single  # a single observation's (a batch has one per row)
        self._size = layout.size

    def _new_rule(self) -> GateRule:
        return GateRule(self._layout, self._gate, self._dt)

    @property
    def gate(self) -> DisturbanceGate:
        """The gate's settings."""
        return self._gate

    @property
    def opened(self) -> int:
        """How often the gate has opened since this policy was made (single observations)."""
        return self.rule.opened

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action for one observation (n,), or a batch (b, n) with one gate per row;
        `episode_start` resets the rows it marks. One call per policy step: each call advances
        the gate's hold and fade (and the inner policy's latches) by a step."""
        obs = checked_observation(observation, self._size)
        if episode_start is not None:  # checked before the inner policy (its error names it)
            batch_starts("GatedPolicy", episode_start, 1 if obs.ndim == 1 else len(obs))
        a, _ = self.policy.predict(obs, episode_start=episode_start, deterministic=True)
        a = np.array(a, np.float64)
        if obs.ndim == 1:
            return gated(self._rules.for_single(episode_start).weight(obs), a), state
        rules = self._rules.for_rows(len(obs), episode_start)
        rows = [gated(rule.weight(o), x) for o, rule, x in zip(obs, rules, a, strict=True)]
        return np.asarray(rows, np.float32).reshape(a.shape), state


class GatedEnv(RuleEnv):
    """`env` with a `DisturbanceGate` in the loop (module doc): each step's action is scaled by
    the gate's weight for the last observation, and is the zero residual while it is closed,
    as `GatedPolicy` acts (the same rule and arithmetic, the action cast to float32 as the
    policy returns it). The observation, reward and info are the env's for that action; the
    gate closes at every reset. The innermost of the training wrappers: the gate scales the
    stabilizer's and the latches' actions too, as it does outermost around the policy."""

    def __init__(self, env: gym.Env, gate: DisturbanceGate | None = None) -> None:
        layout = env_layout(env, "GatedEnv")  # first: it names GatedEnv for another env
        dt = 1.0 / float(env.unwrapped.config.policy_hz)
        super().__init__(env, GateRule(layout, gate or GATE, dt))

    def _act(self, action: np.ndarray) -> np.ndarray:
        return gated(self.rule.weight(self._obs), action)


def _gate_inside(env: gym.Env) -> GatedEnv:
    """The `GatedEnv` down `env`'s wrapper chain (`.env`); `ConfigError` if there is none."""
    e = env
    while isinstance(e, gym.Wrapper):
        if isinstance(e, GatedEnv):
            return e
        e = e.env
    raise ConfigError("OpenGateEnv: the env has no GatedEnv inside (the gate it steps past)")


class OpenGateEnv(gym.Wrapper):
    """A gated training env (a `GatedEnv` inside, at any depth) whose agent sees only the steps
    in which the gate lets its action through (the `training` option `gate_open_only`).

    In `GatedEnv` a closed gate's steps still reach the agent: their actions are scaled to the
    zero residual, so they carry no signal for the policy, but PPO counts them (in its batch,
    its KL limit and an anchor's loss). Here each step the gate would close (its weight for the
    last observation 0, read from a copy of the rule, so its clock runs once a step) is taken
    inside with the zero action, through the whole chain (the latches outside the gate keep
    their time); their rewards are added to the reward of the agent's step before them, and
    those after a reset are dropped (they follow from the nominal gait, not from an action). A
    reset returns the first observation at which the gate is open: an episode that ends with
    the gate closed all along is reset again (no seed: the env's random stream goes on), up to
    `max_resets` times, after which the closed observation is returned and the agent acts into
    a closed gate as in `GatedEnv`. The policy trained here acts the same behind
    `GatedPolicy`: what the agent saw is what the gate would let it act in.

    A step's info is the last env step's (its `sim_time`, `failure`, `reward_terms`), plus
    `pushes_passed`: the push records (`info["push"]`'s) of the closed steps taken inside it, so
    that a push that ends before the gate opens, or that never opens it, is still seen by the
    trainer's push statistics. What the trainer logs per episode (the fall rate, the pushes
    survived, Monitor's episode return and length) covers the episodes handed to the agent: the
    episodes reset past are counted in `episodes_passed` (and in a reset's info), not logged;
    they are episodes the zero residual walked to their end without opening the gate. The
    closed steps' rewards are summed, not discounted: a closed run after the gate's fade ends an
    episode's useful signal anyway (in the 6 s episodes of `configs/train/gated_open.yaml` the
    gate holds to the end once open)."""

    def __init__(self, env: gym.Env, max_resets: int = 50) -> None:
        super().__init__(env)
        self._gate = _gate_inside(env)
        self._zero = np.zeros(env.action_space.shape, env.action_space.dtype)
        self._max_resets = int(max_resets)
        self.skipped = 0  # closed-gate steps taken inside (since this wrapper was made)
        self.episodes_passed = 0  # episodes reset past, their gate closed to the end
        self._warned = False

    def _closed(self) -> bool:
        g = self._gate
        return g._obs is not None and copy.copy(g.rule).weight(g._obs) == 0.0

    def _pass_closed(self, out: tuple) -> tuple:
        """Step with the zero action while the gate is closed and the episode goes on; `out`
        (obs, reward, terminated, truncated, info) with the rewards summed and the closed
        steps' push records in `info["pushes_passed"]` (each once, in time order)."""
        obs, reward, terminated, truncated, info = out
        total = float(reward)
        pushes: list = []
        while not (terminated or truncated) and self._closed():
            obs, reward, terminated, truncated, info = self.env.step(self._zero)
            total += float(reward)
            self.skipped += 1
            push = info.get("push")
            if push is not None and (not pushes or pushes[-1]["start_s"] != push["start_s"]):
                pushes.append(dict(push))
        return obs, total, terminated, truncated, {**info, "pushes_passed": pushes}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        for passed in range(self._max_resets + 1):  # `passed` episodes reset past so far
            if not self._closed():
                break
            if passed == self._max_resets:  # the cap: the agent gets the closed observation
                if passed > 0 and not self._warned:
                    self._warned = True
                    warnings.warn(
                        f"OpenGateEnv: the gate stayed closed through {passed} episodes in a "
                        "row (max_resets); the agent is handed a closed gate's observation "
                        "(does this env push at all?)",
                        stacklevel=2,
                    )
                break
            obs, _, terminated, truncated, info = self._pass_closed((obs, 0.0, False, False, info))
            if not (terminated or truncated):
                break
            self.episodes_passed += 1
            obs, info = self.env.reset()  # no seed: the env's random stream goes on
        return obs, {**info, "episodes_passed": passed}

    def step(self, action):
        return self._pass_closed(self.env.step(action))
