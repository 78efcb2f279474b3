"""A sideways lean of the upper body, started from what the robot senses: the hip strategy as a
rule on top of a policy with the torso residual.

`LeanLatch` watches the lateral CoM velocity error of the observation (`com_vel_meas` minus
`com_vel_plan`, y, in the stance-sole frame [m/s]). When its magnitude first exceeds
`trigger_ms`, the rule latches: it plays `policies.lean.LeanProfile` (a half-cosine rise over
0.1 s, a 1 s hold, a half-cosine return over 0.6 s), rolling the upper body toward the error
(a push to the left, +y, rolls it left) by `lean_rad` min(1, e / `full_ms`), e the largest
error toward the trigger's side seen in the first `window_s` after the trigger (the amplitude
grows while it is read), added to the policy's own torso roll
action and clipped to the action's range. It re-triggers only after the profile has ended.
Nothing privileged: it reads the observation only (the privileged lean of `training.distill`
knows the push's start, direction and impulse; this one sees it when the velocity error passes
the trigger: 5-8 policy steps, 0.10-0.16 s, after the start of the protocol's weakest sideways
pushes).

Why a rule: the lean toward a sideways push raises the impulse a policy survives at its weakest
phases (`benchmarks/timing_rule.py --lean-rad`, docs/EXPERIMENTS.md), and the students taught it
lost elsewhere more than they gained. The trigger, 0.15 m/s, is above the largest error of
20 s of unpushed walking at 0.2 m/s (0.12 m/s; `lean` v3).

`LatchedLeanPolicy(policy, env)`: the policy plus the rule, for the env it acts in (its
observation layout, torso scale and policy rate). Evaluation specs: `latched:NAME_OR_FOLDER`.
Its state is reset by `predict(..., episode_start=True)` and whenever the observation shows the
state before the first lift-off (gait phase exactly 0), i.e. at every `reset`, as the classic
stabilizer's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mahru_gym.errors import ConfigError
from mahru_gym.policies.checks import checked_observation, env_layout
from mahru_gym.policies.lean import LeanProfile


@dataclass(frozen=True)
class LeanLatch:
    """The rule's settings: trigger and full-lean errors [m/s], largest lean [rad], the window
    in which the amplitude is read [s]."""

    trigger_ms: float = 0.15
    lean_rad: float = 0.15
    full_ms: float = 0.25
    window_s: float = 0.1

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("trigger_ms", 0.0, 2.0),
            ("lean_rad", 0.0, 0.4),
            ("full_ms", 1e-3, 5.0),
            ("window_s", 0.0, 1.0),
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(f"LeanLatch.{name}: expected a number in [{lo}, {hi}], got {v!r}")


class LatchRule:
    """The rule's state for one env (module doc): `roll_rad(obs)` once per policy step. Times
    are counted in whole policy steps of `dt`: the amplitude window is the trigger's step and
    the `round(window_s / dt)` after it, and the rule re-arms once the profile has run out
    (`round((rise_s + hold_s + fall_s) / dt)` steps after the trigger)."""

    def __init__(self, layout, latch: LeanLatch, dt: float) -> None:
        self.latch = latch
        self.profile = LeanProfile(lean_rad=latch.lean_rad)
        self._v_meas = layout.slices["com_vel_meas"].start + 1  # y
        self._v_plan = layout.slices["com_vel_plan"].start + 1
        self._phase = layout.slices["gait_phase"]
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

    def roll_rad(self, obs: np.ndarray) -> float:
        """Advance the rule by one policy step on `obs`; the lean's roll [rad] for the coming
        step (> 0 to the right), 0 when not latched."""
        ph = obs[self._phase]
        if ph[0] == 0.0 and ph[1] == 1.0:  # before the first lift-off (every episode's start)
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
        return -self.sign * amp * self.profile.value((self.since + 1) * self.dt)


def torso_roll_index(env, who: str) -> int:
    """The env's `torso_roll` action index; `ConfigError` naming `who` without the residual."""
    names = list(env_layout(env, who).action_names)
    if "torso_roll" not in names:
        raise ConfigError(f"{who}: the env has no torso residual (torso_residual: true)")
    return names.index("torso_roll")


class LatchedLeanPolicy:
    """`policy` (anything with `predict`, its action with the torso residual) plus `LeanLatch`'s
    roll (module doc). Deterministic actions. Every other attribute is the wrapped policy's."""

    stateful = True  # one call per policy step (`MirroredPolicy` refuses to wrap it)
    has_latch = True  # (forwarded by the wrappers around it: a second latch is refused)

    def __init__(self, policy, env, latch: LeanLatch | None = None) -> None:
        self._roll = torso_roll_index(env, "LatchedLeanPolicy")
        layout = env_layout(env, "LatchedLeanPolicy")
        u = env.unwrapped
        if getattr(policy, "has_latch", False):
            raise ConfigError(
                "LatchedLeanPolicy: the policy has the latch already (a policy.json with "
                '"latched": true, e.g. the shipped lean): a second one would lean twice'
            )
        self.policy = policy
        self._layout, self._latch = layout, latch or LeanLatch()
        self._dt = 1.0 / float(u.config.policy_hz)
        self.rule = self._new_rule()  # a single observation's (rows: a batch's, one per row)
        self._rows: dict[int, LatchRule] = {}
        self._size = layout.size
        self._scale = float(u.config.torso_scale_rad)

    def __getattr__(self, name: str):
        if name == "policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    def _new_rule(self) -> LatchRule:
        return LatchRule(self._layout, self._latch, self._dt)

    @property
    def triggers(self) -> int:
        """How often the rule has triggered since this policy was made (single observations)."""
        return self.rule.triggers

    def reset(self) -> None:
        """Forget every latch (single and batched)."""
        self.rule.reset()
        self._rows.clear()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action for one observation (n,), or a batch (b, n) with one latch per row (a
        vector env's sub-envs, in a fixed order); `episode_start` resets the rows it marks."""
        obs = checked_observation(observation, self._size)
        a, _ = self.policy.predict(obs, deterministic=True)
        a = np.array(a, np.float64)
        x = np.asarray(obs, np.float64)
        if obs.ndim == 1:
            if episode_start is not None and bool(np.ravel(episode_start)[0]):
                self.rule.reset()
            a[self._roll] += self.rule.roll_rad(x) / self._scale
            return np.clip(a, -1.0, 1.0).astype(np.float32), state
        starts = np.zeros(len(x), bool) if episode_start is None else np.ravel(episode_start)
        if len(starts) != len(x):
            raise ConfigError(
                f"LatchedLeanPolicy: episode_start has {len(starts)} entries for a batch of "
                f"{len(x)} observations; expected one per row"
            )
        for b, o in enumerate(x):
            rule = self._rows.setdefault(b, self._new_rule())
            if bool(starts[b]):
                rule.reset()
            a[b, self._roll] += rule.roll_rad(o) / self._scale
        return np.clip(a, -1.0, 1.0).astype(np.float32), state
