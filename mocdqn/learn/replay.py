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
    relabelled: np.ndarray   # [B] bool: accrued return and time taken from another transition
    weights: np.ndarray | None = None  # [B] importance weights of a prioritised draw (None: uniform)
    theta: np.ndarray | None = None    # [B, dim] a conditioned agent's utility parameters per sample (None: not conditioned)


class ReplayBuffer:
    """Ring buffer; ``sample`` draws uniformly with the given generator.

    Conditioning relabelling (``relabel_fraction > 0``): the environments' dynamics and
    rewards do not depend on the accumulated return or the time step, so a transition
    ``(s, a, r, s')`` observed with one ``(G_acc, t)`` is equally a transition of the
    time-augmented MDP from ``(s, G_acc', t')``. A fraction of each batch takes
    ``(G_acc', t')`` from another random row; the episode then ends at ``s'`` if the
    environment terminated there or ``t' + 1`` reaches the horizon. Every transition thus
    also teaches what to do at ``s`` earlier or later, or richer or poorer, than when it was
    seen: the early, on-time visits that a deadline utility rewards are the rarest ones.
    """

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], n_objectives: int, horizon: int | None = None,
                 theta_dim: int = 0):
        self.capacity = capacity
        #: a conditioned agent's behaviour parameters theta of each row's episode (``theta_dim`` > 0)
        self.theta_dim = theta_dim
        self.theta = np.zeros((capacity, theta_dim), dtype=np.float64)
        self.horizon = horizon
        self.obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.accrued = np.zeros((capacity, n_objectives), dtype=np.float32)
        self.t = np.zeros(capacity, dtype=np.int64)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros((capacity, n_objectives), dtype=np.float32)
        self.dones = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        # the stream of stored transitions does not continue after row i although the episode did
        # not end there (a resumed run starts a new episode): multi-step chains stop at such rows
        self.cut = np.zeros(capacity, dtype=bool)
        # rows from row i to the next transition of its stream (its environment's next step), 0 while
        # none is stored: several environments stepped in lockstep interleave their rows
        self.next_offset = np.zeros(capacity, dtype=np.int64)
        self._pending: dict[int, int] = {}   # stream -> its last row, while its episode goes on
        self.size = 0
        self.position = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, accrued, t: int, action: int, reward, next_obs, done: bool, terminated: bool | None = None,
            stream: int = 0) -> None:
        """One transition of ``stream`` (an environment's index when several are stepped together)."""
        self.add_batch(np.asarray(obs)[None], np.asarray(accrued)[None], [t], [action], np.asarray(reward)[None],
                       np.asarray(next_obs)[None], [bool(done)], [bool(done if terminated is None else terminated)],
                       [stream])

    def add_batch(self, obs, accrued, t, actions, rewards, next_obs, dones, terminated, streams, theta=None) -> None:
        """Transitions of several streams at once, in the given order (one row each)."""
        n = len(actions)
        rows = (self.position + np.arange(n)) % self.capacity
        if self.theta_dim:
            self.theta[rows] = theta
        self.obs[rows] = obs
        self.accrued[rows] = accrued
        self.t[rows] = t
        self.actions[rows] = actions
        self.rewards[rows] = rewards
        self.next_obs[rows] = next_obs
        self.dones[rows] = np.asarray(dones, dtype=np.float32)
        self.terminated[rows] = terminated
        self._link(rows, streams, [bool(x) for x in dones])
        self.position = int((self.position + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def _link(self, rows: np.ndarray, streams, dones) -> None:
        self.cut[rows] = False
        self.next_offset[rows] = 0
        for row, stream, done in zip(rows.tolist(), streams, dones):
            prev = self._pending.pop(int(stream), None)
            if prev is not None:
                self.next_offset[prev] = (row - prev) % self.capacity
            if not done:
                self._pending[int(stream)] = row

    def mark_cut(self) -> None:
        """The next rows added do not continue the episodes in progress (see :attr:`cut`)."""
        for row in self._pending.values():
            self.cut[row] = True
        if not self._pending and self.size:
            self.cut[(self.position - 1) % self.capacity] = True
        self._pending.clear()

    _ARRAYS = ("obs", "next_obs", "accrued", "t", "actions", "rewards", "dones", "terminated", "cut", "next_offset")

    def _stored(self) -> tuple[str, ...]:
        """The arrays :meth:`state` keeps: every row's, and a conditioned run's thetas."""
        return self._ARRAYS + (("theta",) if self.theta_dim else ())

    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        """The stored rows (arrays, for safetensors) and the counters (JSON), for resuming."""
        n = self.size
        return ({f"replay.{k}": getattr(self, k)[:n].copy() for k in self._stored()},
                {"capacity": self.capacity, "size": self.size, "position": self.position})

    def load_state(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Restore :meth:`state`; the buffer must have the same capacity and row shapes."""
        if int(meta.get("capacity", -1)) != self.capacity:
            raise ValueError(f"replay: stored capacity {meta.get('capacity')!r} differs from this buffer's {self.capacity}")
        n, position = int(meta["size"]), int(meta["position"])
        if not (0 <= n <= self.capacity and 0 <= position < max(1, self.capacity) and (n == self.capacity or position == n)):
            raise ValueError(f"replay: inconsistent stored size {n} / position {position} for capacity {self.capacity}")
        for k in self._stored():
            a = arrays.get(f"replay.{k}")
            own = getattr(self, k)
            if a is None or a.shape != (n, *own.shape[1:]):
                raise ValueError(f"replay.{k}: expected shape {(n, *own.shape[1:])}, got {None if a is None else a.shape}")
            own[:n] = a
        if np.any(self.next_offset[:n] < 0) or np.any(self.next_offset[:n] >= max(1, self.capacity)):
            raise ValueError(f"replay.next_offset: offsets must be in 0..{self.capacity - 1}")
        self.size, self.position = n, position
        self._pending.clear()

    def sample(self, batch_size: int, rng: np.random.Generator, relabel_fraction: float = 0.0,
               idx: np.ndarray | None = None, weights: np.ndarray | None = None) -> Batch:
        if idx is None:
            idx = rng.integers(0, self.size, size=batch_size)
        accrued, t, dones = self.accrued[idx], self.t[idx], self.dones[idx]
        relabelled = np.zeros(batch_size, dtype=bool)
        if relabel_fraction > 0.0:
            if self.horizon is None:
                raise ValueError("relabel_fraction: needs the buffer's horizon to end relabelled episodes")
            relabelled = rng.random(batch_size) < relabel_fraction
            other = rng.integers(0, self.size, size=batch_size)
            accrued = np.where(relabelled[:, None], self.accrued[other], accrued)
            t = np.where(relabelled, self.t[other], t)
            ended = self.terminated[idx] | (t + 1 >= self.horizon)
            dones = np.where(relabelled, ended.astype(np.float32), dones)
        return Batch(idx, self.obs[idx], accrued, t, self.actions[idx], self.rewards[idx],
                     self.next_obs[idx], dones, relabelled, weights, self.theta[idx] if self.theta_dim else None)


class PrioritizedReplayBuffer(ReplayBuffer):
    """Proportional prioritised replay (Schaul et al. 2016): row i is drawn with probability
    ``p_i^alpha / sum_j p_j^alpha`` and weighted by ``(N P(i))^-beta`` (normalised by the
    batch's largest weight) to correct the bias. New rows get the largest priority seen, so
    each is replayed soon; after a gradient step the trainer sets the drawn rows' priorities
    to their cross-entropy (mean over learners). Rare transitions that are still badly fitted,
    such as the deep, early visits of Deep-Sea-Treasure, are replayed more often.

    The priorities live in a sum tree (a binary tree of partial sums over a power-of-two
    number of leaves); drawing a batch and updating its priorities are vectorised over the
    batch, one numpy operation per tree level.
    """

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], n_objectives: int, horizon: int | None = None,
                 alpha: float = 0.6, epsilon: float = 1e-3, theta_dim: int = 0):
        super().__init__(capacity, obs_shape, n_objectives, horizon, theta_dim)
        self.alpha, self.epsilon = float(alpha), float(epsilon)
        self.leaves = 1 << max(0, int(capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.leaves, dtype=np.float64)
        self.max_priority = 1.0

    def _set(self, idx: np.ndarray, values: np.ndarray) -> None:
        nodes = np.asarray(idx, dtype=np.int64) + self.leaves
        self.tree[nodes] = values
        while nodes[0] > 1:
            nodes = np.unique(nodes // 2)
            self.tree[nodes] = self.tree[2 * nodes] + self.tree[2 * nodes + 1]

    def add_batch(self, obs, accrued, t, actions, rewards, next_obs, dones, terminated, streams, theta=None) -> None:
        start = self.position
        super().add_batch(obs, accrued, t, actions, rewards, next_obs, dones, terminated, streams, theta)
        rows = np.unique((start + np.arange(len(actions))) % self.capacity)
        self._set(rows, np.full(len(rows), self.max_priority ** self.alpha))

    def draw(self, batch_size: int, rng: np.random.Generator, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows (one per equal slice of the total priority) and their importance weights."""
        total = self.tree[1]
        u = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        nodes = np.ones(batch_size, dtype=np.int64)
        while nodes[0] < self.leaves:
            left = 2 * nodes
            right = u > self.tree[left]
            u = np.where(right, u - self.tree[left], u)
            nodes = left + right
        idx = np.minimum(nodes - self.leaves, self.size - 1)
        prob = self.tree[idx + self.leaves] / total
        weights = (self.size * np.maximum(prob, 1e-12)) ** (-beta)
        return idx, (weights / weights.max()).astype(np.float32)

    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays, meta = super().state()
        arrays["replay.priorities"] = self.tree[self.leaves:self.leaves + self.size].copy()
        meta["max_priority"] = self.max_priority
        return arrays, meta

    def load_state(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        super().load_state(arrays, meta)
        pri = arrays.get("replay.priorities")
        if pri is None or pri.shape != (self.size,) or not np.all(np.isfinite(pri)) or np.any(pri < 0):
            raise ValueError(f"replay.priorities: expected {self.size} finite priorities >= 0")
        self.tree[:] = 0.0
        if self.size:
            self._set(np.arange(self.size), pri)
        self.max_priority = float(meta["max_priority"])

    def update_priorities(self, idx: np.ndarray, priorities: np.ndarray) -> None:
        p = np.asarray(priorities, dtype=np.float64) + self.epsilon
        self.max_priority = max(self.max_priority, float(p.max()))
        self._set(idx, p ** self.alpha)
