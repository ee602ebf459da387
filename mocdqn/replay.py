"""Uniform replay holding, with every transition, the accumulated return and the time step.

ESR-optimal behaviour depends on what was already collected (READING-NOTES item 3), so
a transition is ``(obs, accrued, t, action, reward, next_obs, done)``. Distributed
MO-CDQN keeps each transition once and samples one batch for all learners
(READING-NOTES item 6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Batch:
    indices: np.ndarray      # [B] buffer rows sampled
    obs: np.ndarray          # [B, *obs_shape]
    accrued: np.ndarray      # [B, d] discounted return accumulated before the step
    t: np.ndarray            # [B] time step of the decision
    actions: np.ndarray      # [B]
    rewards: np.ndarray      # [B, d]
    next_obs: np.ndarray     # [B, *obs_shape]
    dones: np.ndarray        # [B] 1.0 where the episode ended (terminated or reached the horizon)


class ReplayBuffer:
    """Ring buffer; ``sample`` draws uniformly with the given generator."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], n_objectives: int):
        self.capacity = capacity
        self.obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.accrued = np.zeros((capacity, n_objectives), dtype=np.float32)
        self.t = np.zeros(capacity, dtype=np.int64)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros((capacity, n_objectives), dtype=np.float32)
        self.dones = np.zeros(capacity, dtype=np.float32)
        self.size = 0
        self.position = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, accrued, t: int, action: int, reward, next_obs, done: bool) -> None:
        i = self.position
        self.obs[i] = obs
        self.accrued[i] = accrued
        self.t[i] = t
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_obs[i] = next_obs
        self.dones[i] = float(done)
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        idx = rng.integers(0, self.size, size=batch_size)
        return Batch(idx, self.obs[idx], self.accrued[idx], self.t[idx], self.actions[idx], self.rewards[idx],
                     self.next_obs[idx], self.dones[idx])
