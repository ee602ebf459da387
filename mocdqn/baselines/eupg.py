r"""EUPG: Expected Utility Policy Gradient (Roijers, Steckelmacher & Nowé, 2018).

A REINFORCE policy :math:`\pi_\theta(a \mid s_t, G_{acc,t}, t)` conditioned on the accrued
return, whose learning signal at step t is the utility of the whole episode's return,

.. math:: \Psi_t = u\big(G_{acc,t} + F_t\big), \qquad G_{acc,t} = \sum_{k<t} \gamma^k r_k,
          \qquad F_t = \sum_{k \ge t} \gamma^k r_k,

(so :math:`G_{acc,t} + F_t = G` for every t: under ESR the utility is applied to the return
of the episode, never to a sum of per-step utilities), and the loss over a batch of N episodes

.. math:: L(\theta) = -\frac{1}{N} \sum_{n} \sum_t \log \pi_\theta(a_t^n \mid s_t^n, G^n_{acc,t}, t)\,
          (\Psi^n_t - b) \;-\; \beta\, \frac{1}{N}\sum_n \sum_t \mathcal{H}[\pi_\theta(\cdot \mid \dots)]

with an optional running-mean baseline b of past episode utilities (a constant baseline
leaves the gradient unbiased) and an optional entropy bonus :math:`\beta`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from pydantic import Field

from ..envs import Task
from ..learn.hyperparameters import Real, Whole, hyperparameters
from ..utilities import Utility
from .common import ActorPolicy, sample_action


@hyperparameters(prefix="EUPGConfig.")
class EUPGConfig:
    """EUPG hyper-parameters."""

    hidden: tuple[Whole(1, 4096), ...] = Field((64,), min_length=1)
    """Hidden layer widths of the policy network (ReLU MLP)."""
    learning_rate: Real(0.0, 1.0, lo_open=True) = 1e-2
    """Adam step size."""
    episodes_per_update: Whole(1) = 1
    """Whole episodes collected per gradient step."""
    baseline_decay: Real(0.0, 1.0) = 0.9
    """The baseline b is a running mean of episode utilities, b <- decay * b + (1 - decay) * u(G); 1 disables it (b = 0)."""
    entropy_coef: Real(0.0, 1e3) = 0.0
    """Weight beta of the entropy bonus."""
    max_grad_norm: Real(0.0, 1e9, lo_open=True) = 10.0
    """Gradient-norm clip."""



def accrued_and_future(rewards: torch.Tensor, gamma: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Accrued and future discounted returns of one episode.

    Args:
        rewards: ``[T, d]`` rewards r_0..r_{T-1}; gamma: ``[d]``.
    Returns:
        ``accrued [T, d]`` with ``accrued_t = sum_{k<t} gamma^k r_k`` and ``future [T, d]`` with
        ``future_t = sum_{k>=t} gamma^k r_k`` (both discounted from the episode's start).
    """
    T = rewards.shape[0]
    discounted = gamma[None, :] ** torch.arange(T, dtype=rewards.dtype)[:, None] * rewards    # [T, d]
    inclusive = discounted.cumsum(0)
    accrued = inclusive - discounted
    future = discounted.flip(0).cumsum(0).flip(0)
    return accrued, future


def learning_signal(rewards: torch.Tensor, gamma: torch.Tensor, utility: Utility) -> torch.Tensor:
    """``[T]``: ``Psi_t = u(accrued_t + future_t)`` for one episode's ``rewards [T, d]``."""
    accrued, future = accrued_and_future(rewards, gamma)
    return utility(accrued + future)


def reinforce_loss(log_probs: torch.Tensor, signal: torch.Tensor, baseline: float, n_episodes: int,
                   entropy: torch.Tensor | None = None, entropy_coef: float = 0.0) -> torch.Tensor:
    """The EUPG loss.

    Args:
        log_probs: ``[N_steps]`` ``log pi(a_t | ...)`` of the taken actions over a batch of episodes.
        signal: ``[N_steps]`` ``Psi_t`` (no gradient flows through it).
        baseline: b; n_episodes: N; entropy: ``[N_steps]`` policy entropies, or None.
    Returns:
        scalar ``-(1/N) sum (log_probs * (signal - b)) - entropy_coef (1/N) sum entropy``.
    """
    loss = -(log_probs * (signal.detach().to(log_probs.dtype) - baseline)).sum() / n_episodes
    if entropy is not None and entropy_coef > 0:
        loss = loss - entropy_coef * entropy.sum() / n_episodes
    return loss


@dataclass(frozen=True)
class Episode:
    """One finished episode: ``obs [T, ...]``, ``accrued [T, d]``, ``t [T]``, ``actions [T]``, ``rewards [T, d]``."""

    obs: np.ndarray
    accrued: np.ndarray
    t: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray


class EUPG:
    """EUPG training state: the policy, its optimiser, the env, the episode being collected."""

    def __init__(self, task: Task, utility: Utility, config: EUPGConfig, seed: int = 0):
        self.task, self.utility, self.config = task, utility, config
        self.policy = ActorPolicy(task, config.hidden, torch.Generator().manual_seed(seed))
        self.optimizer = torch.optim.Adam(self.policy.network.parameters(), lr=config.learning_rate)
        self.rng = np.random.default_rng(seed)
        self.gamma = torch.tensor(task.gamma, dtype=torch.float64)
        self.gamma_np = np.asarray(task.gamma, dtype=np.float64)
        self.env = task.make_env()
        self.baseline = 0.0
        self.updates = 0
        self._episodes: list[Episode] = []
        self._start_episode(seed)

    def _start_episode(self, seed: int | None = None) -> None:
        self._obs, _ = self.env.reset(seed=seed)
        self._acc = np.zeros(self.task.n_objectives)
        self._t = 0
        self._steps: list[tuple] = []

    def env_step(self) -> dict | None:
        """Act once with the sampling policy; at an episode's end, maybe update. Returns episode info then."""
        p = self.policy.probs(self._obs, self._acc, self._t)
        a = sample_action(torch.as_tensor(p), self.rng)
        next_obs, r, terminated, truncated, _ = self.env.step(a)
        r = np.asarray(r, dtype=np.float64)
        self._steps.append((np.asarray(self._obs), self._acc.copy(), self._t, a, r))
        self._acc = self._acc + self.gamma_np ** self._t * r
        self._t += 1
        self._obs = next_obs
        if not (terminated or truncated):
            return None
        obs, acc, t, acts, rews = zip(*self._steps)
        self._episodes.append(Episode(np.stack(obs), np.stack(acc), np.array(t), np.array(acts), np.stack(rews)))
        info = {"return": self._acc.copy(), "length": self._t}
        if len(self._episodes) >= self.config.episodes_per_update:
            info["loss"] = self.update(self._episodes)
            self._episodes = []
        self._start_episode()
        return info

    def update(self, episodes: list[Episode]) -> float:
        """One gradient step of :func:`reinforce_loss` on whole episodes; returns the loss."""
        cfg = self.config
        signals = [learning_signal(torch.as_tensor(e.rewards), self.gamma, self.utility) for e in episodes]
        logits = self.policy.logits(np.concatenate([e.obs for e in episodes]),
                                    np.concatenate([e.accrued for e in episodes]),
                                    np.concatenate([e.t for e in episodes]))
        logp_all = torch.log_softmax(logits, -1)
        actions = torch.as_tensor(np.concatenate([e.actions for e in episodes]))
        logp = logp_all.gather(1, actions[:, None])[:, 0]
        p_all = logp_all.exp()
        entropy = -(p_all * logp_all.masked_fill(p_all == 0, 0.0)).sum(-1)
        loss = reinforce_loss(logp, torch.cat(signals), self.baseline, len(episodes), entropy, cfg.entropy_coef)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.network.parameters(), cfg.max_grad_norm)
        self.optimizer.step()
        if cfg.baseline_decay < 1.0:
            for s in signals:
                # s[0] = u(G) of that episode
                self.baseline = cfg.baseline_decay * self.baseline + (1 - cfg.baseline_decay) * float(s[0])
        self.updates += 1
        return float(loss.detach())
