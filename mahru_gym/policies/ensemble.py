"""Several trained residual policies of one env acting as their mean.

`EnsemblePolicy(members)` acts `mean_i a_i(o)` over the members' deterministic actions. No
training: policies trained on the same env by the same recipe (other seeds, another stage of
the recipe) make errors that partly differ, and their mean keeps what they share. Evaluation
specs: `mean:A+B+C` (`training.evaluate --policy mean:runs/a+runs/b`), each member a run
folder or shipped name of the same env (`env_id` and `env_kwargs` equal, spaces equal).
A member's rules (a shipped policy's gate or latches) act inside that member only, so in a mean
of N their share is 1/N: `mean:default+lean` with `default`'s gate closed acts half of `lean`'s
action. Put a rule around the mean (`gated:mean:A+B`) to apply it to the whole ensemble (a rule
already inside a member is refused there: one gate per chain, one latch per axis).
"""

from __future__ import annotations

import numpy as np

from mahru_gym.policies.loading import PolicyError

PREFIX = "mean:"
SEPARATOR = "+"


class EnsemblePolicy:
    """The mean of `members`' deterministic actions (float64 sum, float32 result). Every other
    attribute is the first member's (`env_id`, `env_kwargs`, `make_env`, `check_env`, the
    spaces)."""

    def __init__(self, members) -> None:
        members = list(members)
        if len(members) < 2:
            raise PolicyError(f"mean: expected at least 2 policies, got {len(members)}")
        first = members[0]
        for m in members[1:]:
            if m.env_id != first.env_id or m.env_kwargs != first.env_kwargs:
                raise PolicyError(
                    f"{PREFIX}: {getattr(m, 'folder', m)} was trained on {m.env_id} "
                    f"{m.env_kwargs}, not on the first policy's {first.env_id} "
                    f"{first.env_kwargs}; an ensemble's policies must share their env"
                )
            for space in ("observation_space", "action_space"):
                if getattr(m, space).shape != getattr(first, space).shape:
                    raise PolicyError(
                        f"{PREFIX}: {getattr(m, 'folder', m)}'s {space} "
                        f"{getattr(m, space).shape} differs from the first policy's "
                        f"{getattr(first, space).shape}"
                    )
        self.members = members

    @property
    def stateful(self) -> bool:
        """Whether a member keeps a state over the steps (`MirroredPolicy` refuses it)."""
        return any(getattr(m, "stateful", False) for m in self.members)

    @property
    def has_latch(self) -> bool:
        """Whether a member has a latch of `policies.latch`."""
        return bool(self.latch_axes)

    @property
    def latch_axes(self) -> tuple:
        """The axes of the members' latches (a second latch on one of them is refused)."""
        axes: list = []
        for m in self.members:
            axes += [a for a in getattr(m, "latch_axes", ()) if a not in axes]
        return tuple(axes)

    def reset(self) -> None:
        """Forget every member's state (their gates, latches, stabilizers), not only the first
        member's, which `__getattr__` would hand out."""
        for m in self.members:
            inner = getattr(m, "reset", None)
            if callable(inner):
                inner()

    def __getattr__(self, name: str):
        if name == "members":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.members[0], name)

    @property
    def spec(self) -> str:
        """The evaluation spec that rebuilds it from its members' folders."""
        return PREFIX + SEPARATOR.join(str(m.folder) for m in self.members)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        total = None
        for m in self.members:
            a, _ = m.predict(observation, episode_start=episode_start, deterministic=True)
            total = a.astype(np.float64) if total is None else total + a
        return (total / len(self.members)).astype(np.float32), state


def member_names(spec: str) -> list[str] | None:
    """The member policy names of an ensemble spec `mean:A+B+...` (stripped, in order), or
    None for a spec that is no ensemble's."""
    if not spec.startswith(PREFIX):
        return None
    return [n.strip() for n in spec.removeprefix(PREFIX).split(SEPARATOR)]


def load_ensemble(spec: str) -> EnsemblePolicy:
    """`mean:A+B+...` as an `EnsemblePolicy` of `load_policy(A)`, `load_policy(B)`, ...
    Raises `PolicyError`."""
    from mahru_gym.policies.loading import load_policy

    names = member_names(spec)
    if names is None:
        raise PolicyError(f"{spec!r}: an ensemble spec starts with {PREFIX!r}")
    if any(not n for n in names):
        raise PolicyError(f"{spec!r}: an empty policy name between {SEPARATOR!r}")
    if len(names) < 2:
        raise PolicyError(f"{spec!r}: expected at least 2 policies joined by {SEPARATOR!r}, got 1")
    return EnsemblePolicy(load_policy(n) for n in names)
