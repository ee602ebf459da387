"""Wrappers for multi-objective environments."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box


class KeepObjectives(gym.RewardWrapper, gym.utils.RecordConstructorArgs):
    """Keep a subset of the reward vector's objectives, in the given order, and shrink `reward_space`.

    MO-Gymnasium has no such wrapper (READING-NOTES item 8). The wrapper sets its own `reward_space`
    and `reward_dim`; since Gymnasium 1.x does not forward attributes, read them with
    `env.get_wrapper_attr("reward_space")` (`env.unwrapped.reward_space` is the full space).

    Example:
        >>> import mo_gymnasium as mo_gym
        >>> env = KeepObjectives(mo_gym.make("fruit-tree-v0", depth=7), k=3)
        >>> env.get_wrapper_attr("reward_space").shape
        (3,)
    """

    def __init__(self, env: gym.Env, objectives: Sequence[int] | None = None, k: int | None = None):
        """Keep `objectives` (indices into the wrapped reward vector) or the first `k` objectives.

        Args:
            env: a multi-objective env with a `Box` `reward_space` of shape (d,).
            objectives: distinct indices in 0..d-1, at least one.
            k: keep objectives 0..k-1; 1 <= k <= d. Give exactly one of `objectives` and `k`.
        """
        gym.utils.RecordConstructorArgs.__init__(self, objectives=objectives, k=k)
        gym.RewardWrapper.__init__(self, env)
        space = env.get_wrapper_attr("reward_space")
        d = int(space.shape[0])
        self.objectives = _check_selection(objectives, k, d)
        self._index = np.array(self.objectives, dtype=np.intp)
        self.reward_space = Box(low=space.low[self._index], high=space.high[self._index], dtype=space.dtype)
        self.reward_dim = len(self.objectives)

    def reward(self, reward):
        return np.asarray(reward)[self._index]


def _check_selection(objectives: Sequence[int] | None, k: int | None, d: int) -> tuple[int, ...]:
    if (objectives is None) == (k is None):
        raise ValueError(f"objectives/k: give exactly one of them, got objectives={objectives!r}, k={k!r}")
    if k is not None:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= d:
            raise ValueError(f"k: must be an integer in 1..{d}, got {k!r}")
        return tuple(range(int(k)))
    if isinstance(objectives, (str, bytes)) or not isinstance(objectives, Sequence | np.ndarray):
        raise ValueError(f"objectives: must be a sequence of integers, got {objectives!r}")
    kept = []
    for i in objectives:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise ValueError(f"objectives: indices must be integers, got {i!r}")
        if not 0 <= i < d:
            raise ValueError(f"objectives: index {int(i)} out of range ({d} objectives: 0..{d - 1})")
        if int(i) in kept:
            raise ValueError(f"objectives: duplicate index {int(i)} in {tuple(int(j) for j in objectives)}")
        kept.append(int(i))
    if not kept:
        raise ValueError("objectives: must keep at least one objective, got an empty selection")
    return tuple(kept)
