r"""NSW-Q-learning (Fan, Peng, Tambe & Cheng, 2022): tabular vector Q-learning under Nash social welfare.

A table of expected future return vectors :math:`Q(s, t, a) \in \mathbb{R}^d` (t is part of the
key unless ``condition_on_time`` is off). Actions maximise the Nash social welfare of the
accrued return plus the *expected* future return,

.. math:: \mathrm{NSW}(a) = \sum_j \log \max\big(G_{acc,j} + \gamma_j^t Q_j(s, t, a),\ \varepsilon\big),

(epsilon-greedy while training), and the table learns by vector TD:

.. math:: Q(s, t, a) \leftarrow Q(s, t, a) + \alpha\big(r + \gamma \odot Q(s', t+1, a'^*) - Q(s, t, a)\big),
          \qquad a'^* = \arg\max_{a'} \mathrm{NSW}(a' \mid s', G_{acc} + \gamma^t r, t+1),

with no bootstrap on terminal steps. Scalarising an expected vector is what separates this from
ESR: on the toy MO-MDP it prefers the gamble a1 (NSW of E[G] = (6, 6): log 36) to the ESR-optimal
a0 (log 15), the failure the paper reports.
"""
from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from ..envs import Task
from ..learn.hyperparameters import Real, hyperparameters
from ..utilities import Utility


@hyperparameters(prefix="NSWQConfig.")
class NSWQConfig:
    """NSW-Q-learning hyper-parameters."""

    learning_rate: Real(0.0, 1.0, lo_open=True) = 0.1
    """TD step size alpha."""
    epsilon_start: Real(0.0, 1.0) = 1.0
    """Initial probability of a uniformly random legal action."""
    epsilon_end: Real(0.0, 1.0) = 0.1
    """Final probability of a random action."""
    exploration_fraction: Real(0.0, 1.0) = 0.5
    """Fraction of the training budget over which epsilon decays linearly."""
    log_floor: Real(0.0, 1e6, lo_open=True) = 1e-6
    """Epsilon inside the logarithm: each objective's welfare term is log(max(x, log_floor))."""
    condition_on_time: Annotated[bool, Field(strict=True)] = True
    """Key the table by (state, t) rather than by state alone."""



def nash_welfare(q: np.ndarray, accrued: np.ndarray, t: int, gamma: np.ndarray, log_floor: float) -> np.ndarray:
    """``[A]``: ``sum_j log(max(accrued_j + gamma_j^t q[a, j], log_floor))`` for ``q [A, d]``, ``accrued [d]``, ``gamma [d]``."""
    total = accrued[None, :] + gamma[None, :] ** t * q
    return np.log(np.maximum(total, log_floor)).sum(-1)


def nsw_greedy(q: np.ndarray, accrued: np.ndarray, t: int, gamma: np.ndarray, log_floor: float,
               legal: np.ndarray) -> int:
    """The legal action (``legal`` bool ``[A]``) of highest :func:`nash_welfare`; ties: the first."""
    w = np.where(legal, nash_welfare(q, accrued, t, gamma, log_floor), -math.inf)
    return int(np.argmax(w))


def td_update(q_sa: np.ndarray, reward: np.ndarray, q_next: np.ndarray | None, gamma: np.ndarray,
              alpha: float) -> np.ndarray:
    """The new ``Q(s, a) [d]``: ``q_sa + alpha (reward + gamma * q_next - q_sa)`` (``q_next`` None: terminal)."""
    target = reward if q_next is None else reward + gamma * q_next
    return q_sa + alpha * (target - q_sa)


class NSWPolicy:
    """The NSW-greedy policy of a Q table (missing entries read as zero vectors)."""

    n_learners = 1

    def __init__(self, task: Task, config: NSWQConfig):
        self.task, self.config = task, config
        self.gamma = np.asarray(task.gamma, dtype=np.float64)
        self.table: dict[Hashable, np.ndarray] = {}

    def key(self, obs: Any, t: int) -> Hashable:
        state = self.task.state_of(obs)
        return (state, t) if self.config.condition_on_time else state

    def q(self, obs: Any, t: int) -> np.ndarray:
        """float64 ``[A, d]``: a copy of the entry (zeros if never updated)."""
        row = self.table.get(self.key(obs, t))
        return np.zeros((self.task.n_actions, self.task.n_objectives)) if row is None else row.copy()

    def row(self, obs: Any, t: int) -> np.ndarray:
        """The table's own ``[A, d]`` entry, created as zeros if missing (writes update the table)."""
        return self.table.setdefault(self.key(obs, t), np.zeros((self.task.n_actions, self.task.n_objectives)))

    def legal(self, obs: Any) -> np.ndarray:
        return self.task.legal_actions(np.asarray(obs)[None])[0]

    def act(self, obs: Any, accrued: np.ndarray | None = None, t: int = 0, greedy: bool = True,
            rng: np.random.Generator | None = None, epsilon: float = 0.0, *, learner: int = 0) -> int:
        """NSW-greedy action; with ``greedy=False``, epsilon-greedy with ``rng`` (``learner``: always 0)."""
        acc = np.zeros(self.task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64)
        legal = self.legal(obs)
        if not greedy:
            if rng is None:
                raise ValueError("rng: a numpy Generator is needed to explore (greedy=False)")
            if rng.random() < epsilon:
                return int(rng.choice(np.flatnonzero(legal)))
        return nsw_greedy(self.q(obs, t), acc, t, self.gamma, self.config.log_floor, legal)


class NSWQ:
    """NSW-Q-learning training state: the table (in the policy), the env, the schedule."""

    def __init__(self, task: Task, utility: Utility, config: NSWQConfig, seed: int = 0, total_steps: int = 1):
        # NSW-Q optimises Nash welfare whatever the utility: `utility` is kept only for reports.
        self.task, self.utility, self.config = task, utility, config
        self.policy = NSWPolicy(task, config)
        self.rng = np.random.default_rng(seed)
        self.gamma = self.policy.gamma
        self.total_steps = max(1, int(total_steps))
        self.step_count = 0
        self.env = task.make_env()
        self._obs, _ = self.env.reset(seed=seed)
        self._acc = np.zeros(task.n_objectives)
        self._t = 0

    def epsilon(self) -> float:
        c = self.config
        span = c.exploration_fraction * self.total_steps
        frac = 1.0 if span <= 0 else min(1.0, self.step_count / span)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def env_step(self) -> dict | None:
        """One epsilon-greedy step and its TD update; returns episode info at an episode's end."""
        a = self.policy.act(self._obs, self._acc, self._t, greedy=False, rng=self.rng, epsilon=self.epsilon())
        next_obs, r, terminated, truncated, _ = self.env.step(a)
        r = np.asarray(r, dtype=np.float64)
        next_acc = self._acc + self.gamma ** self._t * r
        done = bool(terminated or truncated)   # the horizon ends the time-augmented MDP
        self.update(self._obs, self._acc, self._t, a, r, next_obs, done)
        self.step_count += 1
        if done:
            info = {"return": next_acc, "length": self._t + 1}
            self._obs, _ = self.env.reset()
            self._acc, self._t = np.zeros(self.task.n_objectives), 0
            return info
        self._obs, self._acc, self._t = next_obs, next_acc, self._t + 1
        return None

    def update(self, obs: Any, accrued: np.ndarray, t: int, action: int, reward: np.ndarray, next_obs: Any,
               done: bool) -> np.ndarray:
        """Apply :func:`td_update` to ``Q(obs, t, action)``; returns the new vector ``[d]``."""
        q_next = None
        if not done:
            next_acc = accrued + self.gamma ** t * reward
            a_star = self.policy.act(next_obs, next_acc, t + 1, greedy=True)
            q_next = self.policy.q(next_obs, t + 1)[a_star]
        row = self.policy.row(obs, t)
        row[action] = td_update(row[action], reward, q_next, self.gamma, self.config.learning_rate)
        return row[action].copy()
