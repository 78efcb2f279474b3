"""A lean of the upper body, started from what the robot senses: the hip strategy as a rule on
top of a policy with the torso residual, sideways (`LeanLatch()`, `LATERAL`) or fore and aft
(`SAGITTAL`).

`LeanLatch` watches one component of the observation's CoM velocity error (`com_vel_meas` minus
`com_vel_plan` in the stance-sole frame [m/s]: y for `axis="lateral"`, x for `"sagittal"`).
When its magnitude first exceeds `trigger_ms`, the rule latches: it plays
`policies.lean.LeanProfile` (a half-cosine rise over 0.1 s, a 1 s hold, a half-cosine return
over 0.6 s), leaning the upper body toward the error (a push to the left, +y, rolls it left; a
push forward, +x, pitches it forward) by `lean_rad` min(1, e / `full_ms`), e the largest
error toward the trigger's side seen in the first `window_s` after the trigger (the amplitude
grows while it is read), added to the policy's own torso roll (pitch) action and clipped to
the action's range. It re-triggers only after the profile has ended.
Nothing privileged: it reads the observation only (the privileged lean of `training.distill`
knows the push's start, direction and impulse; this one sees it when the velocity error passes
the trigger: 5-8 policy steps, 0.10-0.16 s, after the start of the protocol's weakest sideways
pushes).

Why a rule: the lean toward a sideways push raises the impulse a policy survives at its weakest
phases (`benchmarks/timing_rule.py --lean-rad`, docs/EXPERIMENTS.md), and the students taught it
lost elsewhere more than they gained. The trigger, 0.15 m/s, is above the largest error of
20 s of unpushed walking at 0.2 m/s (0.12 m/s; `lean` v3). The sagittal rule (`SAGITTAL`,
`lean` v5) triggers at 0.18 m/s, above that walk's largest fore-and-aft error (0.134 m/s;
`lean` v4; it does trigger once on the flat turning walk of the evaluation's nominal commands,
0.1 m/s and 0.2 rad/s), and leans fully from 0.3 m/s; its lean is the lateral one's, 0.15 rad.

`LatchedLeanPolicy(policy, env, latch=LATERAL)`: the policy plus one rule, for the env it acts
in (its observation layout, torso scale and policy rate); one latch per axis (a second on the
same axis is refused; the two axes nest, the sagittal around the lateral). Evaluation specs:
`latched:NAME_OR_FOLDER` (lateral) and `latched-sagittal:NAME_OR_FOLDER`.
Its state is reset by `predict(..., episode_start=True)` and by the observation of a `reset`
(`policies.checks.at_reset`: the gait phase before the first lift-off with the plan at rest), as
the disturbance gate's. (Until this release it reset at every step before the first lift-off,
the first second of walking: a push there re-triggered it at every step and its profile never
played. Pushes after the first lift-off, those of every evaluation protocol, are unchanged.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from mahru_gym.errors import ConfigError
from mahru_gym.policies.checks import at_reset, checked_observation, env_layout
from mahru_gym.policies.lean import LeanProfile
from mahru_gym.policies.rows import RowRules, RuleEnv, RuleWrapper

AXES = ("lateral", "sagittal")


@dataclass(frozen=True)
class LeanLatch:
    """The rule's settings: the axis it watches and leans about (`AXES`: "lateral", the y error
    and the torso roll; "sagittal", the x error and the torso pitch), trigger and full-lean
    errors [m/s], largest lean [rad], the window in which the amplitude is read [s]. The
    defaults are the lateral rule's (`LATERAL`)."""

    trigger_ms: float = 0.15
    lean_rad: float = 0.15
    full_ms: float = 0.25
    window_s: float = 0.1
    axis: str = "lateral"

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ConfigError(f"LeanLatch.axis: expected one of {AXES}, got {self.axis!r}")
        for name, lo, hi in (
            ("trigger_ms", 0.0, 2.0),
            ("lean_rad", 0.0, 0.4),
            ("full_ms", 1e-3, 5.0),
            ("window_s", 0.0, 1.0),
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(f"LeanLatch.{name}: expected a number in [{lo}, {hi}], got {v!r}")

    @property
    def action_name(self) -> str:
        """The torso residual's action this rule adds to."""
        return "torso_roll" if self.axis == "lateral" else "torso_pitch"

    @property
    def flag(self) -> str:
        """Its `policy.json` flag and training config key: "latched" or "latched_sagittal"."""
        return "latched" if self.axis == "lateral" else "latched_sagittal"

    @property
    def spec_prefix(self) -> str:
        """Its evaluation spec prefix: "latched:" or "latched-sagittal:"."""
        return self.flag.replace("_", "-") + ":"


LATERAL = LeanLatch()  # `lean` v4's rule
SAGITTAL = LeanLatch(trigger_ms=0.18, full_ms=0.30, axis="sagittal")  # added in `lean` v5
#: the shipped rules in their nesting order (innermost first): one per flag, prefix and option
LATCHES = (LATERAL, SAGITTAL)


class LatchRule:
    """The rule's state for one env (module doc): `lean_rad(obs)` once per policy step. Times
    are counted in whole policy steps of `dt`: the amplitude window is the trigger's step and
    the `round(window_s / dt)` after it, and the rule re-arms once the profile has run out
    (`round((rise_s + hold_s + fall_s) / dt)` steps after the trigger)."""

    def __init__(self, layout, latch: LeanLatch, dt: float) -> None:
        self.latch = latch
        self.profile = LeanProfile(lean_rad=latch.lean_rad)
        k = 1 if latch.axis == "lateral" else 0  # y or x of the stance-sole frame
        self._v_meas = layout.slices["com_vel_meas"].start + k
        self._v_plan = layout.slices["com_vel_plan"].start + k
        # a lean toward +y is a negative roll, toward +x a positive pitch
        self._toward = -1.0 if latch.axis == "lateral" else 1.0
        self._phase = layout.slices["gait_phase"]
        self._vel_plan = layout.slices["com_vel_plan"]
        self.dt = float(dt)
        p = self.profile
        self._window = round(latch.window_s / self.dt)
        self._length = round((p.rise_s + p.hold_s + p.fall_s) / self.dt)
        self.triggers = 0
        self.reset()

    def reset(self) -> None:
        """Forget the latch (a new episode)."""
        self.since: int | None = None  # policy steps since the trigger; None: not latched
        self.peak = 0.0  # the largest error toward the trigger's side in the window [m/s]
        self.sign = 0.0  # the error's sign at the trigger

    def lean_rad(self, obs: np.ndarray) -> float:
        """Advance the rule by one policy step on `obs`; the lean [rad] for the coming step, 0
        when not latched: the torso roll (> 0 to the right) of a lateral rule, the torso pitch
        (> 0 forward) of a sagittal one."""
        if at_reset(obs[self._phase], obs[self._vel_plan]):  # a new episode (`checks.at_reset`)
            self.reset()
        e = float(obs[self._v_meas] - obs[self._v_plan])
        if self.since is not None:
            self.since += 1
            if self.since > self._length:  # the profile has run out: re-armed
                self.since = None
        if self.since is None:
            if abs(e) > self.latch.trigger_ms:
                self.since, self.peak, self.sign = 0, abs(e), math.copysign(1.0, e)
                self.triggers += 1
        elif self.since <= self._window and e * self.sign > self.peak:
            self.peak = e * self.sign
        if self.since is None:
            return 0.0
        amp = self.latch.lean_rad * min(1.0, self.peak / self.latch.full_ms)
        # the profile at the coming step's end (the env ramps to the action over the step)
        return self._toward * self.sign * amp * self.profile.value((self.since + 1) * self.dt)


def with_lean(action: np.ndarray, index: int, lean_rad: float, scale_rad: float) -> np.ndarray:
    """`action` (float64, modified) with `lean_rad` added to its torso entry `index` in action
    units (`scale_rad` per unit), clipped to [-1, 1], as float32: how `LatchedLeanPolicy` and
    `LatchedEnv` act, one arithmetic for both."""
    action[index] += lean_rad / scale_rad
    return np.clip(action, -1.0, 1.0).astype(np.float32)


def torso_action_index(env, who: str, name: str = "torso_roll") -> int:
    """The env's index of torso action `name`; `ConfigError` naming `who` without the
    residual."""
    names = list(env_layout(env, who).action_names)
    if name not in names:
        raise ConfigError(f"{who}: the env has no torso residual (torso_residual: true)")
    return names.index(name)


class LatchedLeanPolicy(RuleWrapper):
    """`policy` (anything with `predict`, its action with the torso residual) plus the lean of
    one `LeanLatch` (module doc; default `LATERAL`). Deterministic actions. Every other
    attribute is the wrapped policy's; `reset()` forgets every latch, the wrapped policy's too
    (a nested latch)."""

    def __init__(self, policy, env, latch: LeanLatch | None = None) -> None:
        latch = latch or LATERAL
        self._index = torso_action_index(env, "LatchedLeanPolicy", latch.action_name)
        layout = env_layout(env, "LatchedLeanPolicy", policy)
        u = env.unwrapped
        inner = tuple(getattr(policy, "latch_axes", ()))
        if latch.axis in inner:
            raise ConfigError(
                f"LatchedLeanPolicy: the policy has the {latch.axis} latch already (a "
                f'{latch.spec_prefix} spec prefix, or a policy.json with "{latch.flag}": true, '
                "e.g. the shipped lean): a second one would lean twice"
            )
        self.policy = policy
        self.latch_axes = (*inner, latch.axis)  # (forwarded by the wrappers around it)
        self._layout, self._latch = layout, latch
        self._dt = 1.0 / float(u.config.policy_hz)
        self._rules = RowRules(self._new_rule, "LatchedLeanPolicy")
        self.rule = self._rules.single  # a single observation's (a batch has one per row)
        self._size = layout.size
        self._env = u

    @property
    def _scale(self) -> float:
        """The torso action scale [rad per unit] of the env this wrapper was built with, read
        at each step (its `set_config` may change it). `load_policy` builds the wrappers with an
        env of the policy's own `env_kwargs`, which every env it steps must match
        (`check_env`): a `set_config(torso_scale_rad=...)` on another env after loading is not
        seen (the policy's network was trained at one scale)."""
        return float(self._env.config.torso_scale_rad)

    def _new_rule(self) -> LatchRule:
        return LatchRule(self._layout, self._latch, self._dt)

    @property
    def triggers(self) -> int:
        """How often the rule has triggered since this policy was made (single observations)."""
        return self.rule.triggers

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action for one observation (n,), or a batch (b, n) with one latch per row (a
        vector env's sub-envs, in a fixed order); `episode_start` resets the rows it marks."""
        obs = checked_observation(observation, self._size)
        # `episode_start` reaches a nested latch (or any policy with a state) as well
        a, _ = self.policy.predict(obs, episode_start=episode_start, deterministic=True)
        a = np.array(a, np.float64)
        x = np.asarray(obs, np.float64)
        if obs.ndim == 1:
            rule = self._rules.for_single(episode_start)
            return with_lean(a, self._index, rule.lean_rad(x), self._scale), state
        rules = self._rules.for_rows(len(x), episode_start)
        for b, (o, rule) in enumerate(zip(x, rules, strict=True)):
            a[b, self._index] += rule.lean_rad(o) / self._scale
        return np.clip(a, -1.0, 1.0).astype(np.float32), state


class LatchedEnv(RuleEnv):
    """`env` with a latch in the loop, for training a residual on top of the rule (`training`'s
    `latched` / `latched_sagittal`): each step's action gets the lean of `latch` for the last
    observation added to its torso entry and clipped, as `LatchedLeanPolicy` acts (the same
    arithmetic, so a network trained in it acts the same wrapped by `LatchedLeanPolicy`). The
    observation, reward and info are the env's for that action; the rule is reset with the
    env."""

    def __init__(self, env: gym.Env, latch: LeanLatch | None = None) -> None:
        latch = latch or LATERAL
        index = torso_action_index(env, "LatchedEnv", latch.action_name)
        u = env.unwrapped
        dt = 1.0 / float(u.config.policy_hz)
        super().__init__(env, LatchRule(env_layout(env, "LatchedEnv"), latch, dt))
        self._index = index

    def _act(self, action: np.ndarray) -> np.ndarray:
        scale = float(self.env.unwrapped.config.torso_scale_rad)  # now: `set_config` may change it
        return with_lean(action, self._index, self.rule.lean_rad(self._obs), scale)


def unlatched(policy):
    """`policy` without the `LatchedLeanPolicy` layers around it (the shipped `lean`'s
    network); any other policy as it is."""
    while isinstance(policy, LatchedLeanPolicy):
        policy = policy.policy
    return policy
