"""Wrappers for multi-objective environments."""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box


class KeepObjectives(gym.RewardWrapper, gym.utils.RecordConstructorArgs):
    """Keep a subset of the reward vector's objectives, in the given order, and shrink `reward_space`.

    MO-Gymnasium has no such wrapper (READING-NOTES item 8). The wrapper sets its own `reward_space`
    and `reward_dim` (read them with `env.get_wrapper_attr("reward_space")`: Gymnasium 1.x does not
    forward attributes) and also sets `env.unwrapped.reward_space` and `env.unwrapped.reward_dim` to the
    kept ones, since libraries such as morl-baselines size their networks and buffers from
    `env.unwrapped.reward_space`. The wrapped env's own (full) space stays available as the wrapper's
    `full_reward_space` and `full_reward_dim`.

    The unwrapped env is changed in place, so wrap a fresh env (as `Task.make_env` does) rather than one
    that is also used unwrapped. While the wrapped env runs its own `reset`, `step` and `render` it sees
    its original `reward_space` and `reward_dim` again (some MO-Gymnasium envs, e.g. `mo-mountaincar-v0`,
    build their reward vector from `self.reward_dim`); they are put back to the kept ones afterwards.

    Example:
        >>> import mo_gymnasium as mo_gym
        >>> env = KeepObjectives(mo_gym.make("fruit-tree-v0", depth=7), k=3)
        >>> env.get_wrapper_attr("reward_space").shape, env.unwrapped.reward_space.shape, env.unwrapped.reward_dim
        ((3,), (3,), 3)
        >>> env.full_reward_space.shape
        (6,)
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
        #: The reward space of the wrapped env, all its objectives (`reward_space` is the kept ones').
        self.full_reward_space = space
        self.full_reward_dim = d
        self.reward_space = Box(low=space.low[self._index], high=space.high[self._index], dtype=space.dtype)
        self.reward_dim = len(self.objectives)
        base = env.unwrapped
        # What the unwrapped env itself holds, restored around its own reset/step/render.
        self._base_spaces = (getattr(base, "reward_space", _MISSING), getattr(base, "reward_dim", _MISSING))
        self._kept_spaces = (self.reward_space, self.reward_dim)
        _set_spaces(base, self._kept_spaces)

    def reward(self, reward):
        return np.asarray(reward)[self._index]

    def reset(self, *, seed=None, options=None):
        with self._base_view():
            return self.env.reset(seed=seed, options=options)

    def step(self, action):
        with self._base_view():
            obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, self.reward(reward), terminated, truncated, info

    def render(self):
        with self._base_view():
            return self.env.render()

    @contextmanager
    def _base_view(self):
        base = self.env.unwrapped
        _set_spaces(base, self._base_spaces)
        try:
            yield
        finally:
            _set_spaces(base, self._kept_spaces)

    def __setstate__(self, state):
        # A pickled or deep-copied env rebuilds its unwrapped env from its constructor (EzPickle), full spaces and all.
        self.__dict__.update(state)
        _set_spaces(self.env.unwrapped, self._kept_spaces)


_MISSING = object()


def _set_spaces(env: gym.Env, spaces: tuple) -> None:
    for name, value in zip(("reward_space", "reward_dim"), spaces):
        if value is _MISSING:
            if name in vars(env):
                delattr(env, name)
        else:
            setattr(env, name, value)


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
