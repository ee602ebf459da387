r"""MOCAC: Multi-Objective Categorical Actor-Critic (Reymond, Hayes, Steckelmacher, Roijers & Nowé, 2023).

An actor :math:`\pi_\theta(a \mid s, G_{acc}, t)` and a distributional critic :math:`Z_\phi(s, G_{acc}, t, a)`
over MO-CDQN's multivariate categorical grid (:class:`mocdqn.Support`), the distribution of the
future return :math:`\sum_{k \ge t} \gamma^{k-t} r_k`. On every on-policy transition
:math:`(s, G_{acc}, t, a, r, s')` with :math:`G'_{acc} = G_{acc} + \gamma^t r`:

Critic (categorical TD, the actor's own next action in expectation)

.. math:: \bar Z(s') = \sum_{a'} \pi_\theta(a' \mid s', G'_{acc}, t+1)\, Z_{\phi}(s', G'_{acc}, t+1, a'),
          \qquad L_\phi = -\sum_k \Phi\big(r + \gamma \bar Z(s')\big)_k \log Z_\phi(s, G_{acc}, t, a)_k,

with :math:`\Phi` the exact projection :func:`mocdqn.project` and discount 0 on terminal steps.

Actor (advantage of the taken action in expected utility of the episode return)

.. math:: Q_u(a) = \mathbb{E}_{z \sim Z_\phi(s, a)}\, u(G_{acc} + \gamma^t z), \qquad
          A = Q_u(a_t) - \sum_{a} \pi_\theta(a)\, Q_u(a), \qquad
          L_\theta = -A \log \pi_\theta(a_t) - \beta\, \mathcal{H}[\pi_\theta].

Updates are 1-step on-policy, on batches of ``rollout_steps`` consecutive transitions.
The critic's bootstrap uses a soft-updated copy of the critic (``tau``; 1 = the critic itself).
"""
from __future__ import annotations

import copy

import numpy as np
import torch
from pydantic import Field, InstanceOf

from ..core import Support, project
from ..envs import Task
from ..learn.agent import translated_atoms
from ..learn.hyperparameters import Real, Whole, hyperparameters
from ..utilities import Utility
from .common import (
    ActorPolicy,
    features,
    mlp,
    n_inputs,
    return_scale,
    sample_action,
)


@hyperparameters(prefix="MOCACConfig.")
class MOCACConfig:
    """MOCAC hyper-parameters."""

    actor_hidden: tuple[Whole(1, 4096), ...] = Field((64,), min_length=1)
    """Hidden layer widths of the actor (ReLU MLP)."""
    critic_hidden: tuple[Whole(1, 4096), ...] = Field((64,), min_length=1)
    """Hidden layer widths of the distributional critic (ReLU MLP, A * K outputs)."""
    actor_learning_rate: Real(0.0, 1.0, lo_open=True) = 3e-3
    """Adam step size of the actor."""
    critic_learning_rate: Real(0.0, 1.0, lo_open=True) = 3e-3
    """Adam step size of the critic."""
    rollout_steps: Whole(1) = 8
    """On-policy transitions per update (1-step targets; the batch spans episode boundaries)."""
    entropy_coef: Real(0.0, 1e3) = 0.01
    """Weight beta of the actor's entropy bonus."""
    tau: Real(0.0, 1.0, lo_open=True) = 0.1
    """Soft update rate of the critic copy that bootstraps the target (1 = bootstrap from the critic itself)."""
    max_grad_norm: Real(0.0, 1e9, lo_open=True) = 10.0
    """Gradient-norm clip (actor and critic separately)."""
    support: InstanceOf[Support] | None = None
    """The critic's grid; None: the task's default support."""



def critic_target(p_next: torch.Tensor, pi_next: torch.Tensor, rewards: torch.Tensor, dones: torch.Tensor,
                  gamma: torch.Tensor, support: Support) -> torch.Tensor:
    """``Phi(r + gamma * sum_a' pi(a') Z(s', a'))``.

    Args:
        p_next: ``[B, A, K]`` critic distributions at s'; pi_next: ``[B, A]`` actor probabilities at s'.
        rewards: ``[B, d]``; dones: ``[B]`` 1 where s' is terminal; gamma: ``[d]``.
    Returns:
        ``[B, K]`` projected target distributions.
    """
    mixture = torch.einsum("ba,bak->bk", pi_next.to(p_next.dtype), p_next)
    discounts = gamma[None, :].to(p_next.dtype) * (1.0 - dones.to(p_next.dtype))[:, None]
    return project(mixture, rewards.to(p_next.dtype), discounts.expand(len(mixture), -1), support)


def expected_utility(probs: torch.Tensor, atoms: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor,
                     gamma: torch.Tensor, utility: Utility) -> torch.Tensor:
    """``Q_u [B, A] = sum_k probs[b, a, k] u(accrued_b + gamma^t_b atoms_k)``.

    Args:
        probs: ``[B, A, K]``; atoms: ``[K, d]``; accrued: ``[B, d]``; t: ``[B]``; gamma: ``[d]``.
    """
    returns = translated_atoms(atoms.to(probs.dtype), accrued.to(probs.dtype), t, gamma.to(probs.dtype))  # [B, K, d]
    u = utility(returns).to(probs.dtype)                                                            # [B, K]
    return torch.einsum("bak,bk->ba", probs, u)


def advantage(q: torch.Tensor, pi: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """``[B]``: ``q[b, a_b] - sum_a pi[b, a] q[b, a]`` (actions with ``pi = 0`` take no part).

    Args:
        q: ``[B, A]`` expected utilities; pi: ``[B, A]`` actor probabilities; actions: ``[B]`` long.
    """
    value = torch.where(pi > 0, pi * q, torch.zeros_like(q)).sum(-1)
    return q.gather(1, actions[:, None])[:, 0] - value


class MOCAC:
    """MOCAC training state: actor, critic (and its bootstrap copy), optimisers, env, rollout."""

    def __init__(self, task: Task, utility: Utility, config: MOCACConfig, seed: int = 0):
        self.task, self.utility, self.config = task, utility, config
        self.support = config.support or Support(**task.default_support())
        if self.support.n_objectives != task.n_objectives:
            raise ValueError(f"MOCACConfig.support: has {self.support.n_objectives} objectives, "
                             f"the task has {task.n_objectives}")
        gen = torch.Generator().manual_seed(seed)
        self.policy = ActorPolicy(task, config.actor_hidden, gen)
        self.K = self.support.n_total
        self.critic = mlp(n_inputs(task), config.critic_hidden, task.n_actions * self.K, gen)
        self.critic_bootstrap = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.policy.network.parameters(), lr=config.actor_learning_rate)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_learning_rate)
        self.atoms = self.support.atoms_tensor(torch.float32)
        self.gamma = torch.tensor(task.gamma, dtype=torch.float32)
        self.gamma_np = np.asarray(task.gamma, dtype=np.float64)
        self.scale = return_scale(task)
        self.rng = np.random.default_rng(seed)
        self.env = task.make_env()
        self.updates = 0
        self._obs, _ = self.env.reset(seed=seed)
        self._acc = np.zeros(task.n_objectives)
        self._t = 0
        self._rollout: list[tuple] = []

    def critic_probs(self, network: torch.nn.Module, obs: np.ndarray, accrued: np.ndarray, t: np.ndarray) -> torch.Tensor:
        """``[B, A, K]`` future-return distributions of ``network`` (the critic or its copy)."""
        x = features(self.task, obs, accrued, t, self.scale)
        return torch.softmax(network(x).reshape(len(x), self.task.n_actions, self.K), -1)

    def env_step(self) -> dict | None:
        """Act once with the actor; every ``rollout_steps`` steps, update. Returns episode info at an episode's end."""
        p = self.policy.probs(self._obs, self._acc, self._t)
        a = sample_action(torch.as_tensor(p), self.rng)
        next_obs, r, terminated, truncated, _ = self.env.step(a)
        r = np.asarray(r, dtype=np.float64)
        next_acc = self._acc + self.gamma_np ** self._t * r
        # the horizon is part of the time-augmented MDP: a truncated step is terminal too
        done = bool(terminated or truncated)
        self._rollout.append((np.asarray(self._obs), self._acc.copy(), self._t, a, r, np.asarray(next_obs), next_acc, done))
        info = None
        if done:
            info = {"return": next_acc.copy(), "length": self._t + 1}
            self._obs, _ = self.env.reset()
            self._acc, self._t = np.zeros(self.task.n_objectives), 0
        else:
            self._obs, self._acc, self._t = next_obs, next_acc, self._t + 1
        if len(self._rollout) >= self.config.rollout_steps:
            self.update(self._rollout)
            self._rollout = []
        return info

    def update(self, rollout: list[tuple]) -> dict:
        """One critic and one actor gradient step on the transitions of ``rollout``; returns the losses."""
        cfg = self.config
        obs, acc, t, actions, rewards, next_obs, next_acc, dones = (np.stack(x) for x in zip(*rollout))
        a = torch.as_tensor(actions, dtype=torch.long)
        B = len(a)
        with torch.no_grad():
            pi_next = torch.softmax(self.policy.logits(next_obs, next_acc, t + 1), -1)
            p_next = self.critic_probs(self.critic_bootstrap, next_obs, next_acc, t + 1)
            target = critic_target(p_next, pi_next, torch.as_tensor(rewards, dtype=torch.float32),
                                   torch.as_tensor(dones, dtype=torch.float32), self.gamma, self.support)
        x = features(self.task, obs, acc, t, self.scale)
        logits = self.critic(x).reshape(B, self.task.n_actions, self.K)
        logp_a = torch.log_softmax(logits, -1)[torch.arange(B), a]                     # [B, K]
        critic_loss = -(target * logp_a).sum(-1).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
        self.critic_opt.step()
        with torch.no_grad():
            for p_t, p in zip(self.critic_bootstrap.parameters(), self.critic.parameters()):
                p_t.lerp_(p, cfg.tau)

        logp_all = torch.log_softmax(self.policy.logits(obs, acc, t), -1)               # [B, A]
        pi = logp_all.exp()
        with torch.no_grad():
            # the critic just updated: its new estimate scores the actions
            q = expected_utility(self.critic_probs(self.critic, obs, acc, t), self.atoms,
                                 torch.as_tensor(acc, dtype=torch.float32), torch.as_tensor(t), self.gamma, self.utility)
            adv = advantage(q, pi.detach(), a)
        entropy = -(pi * logp_all.masked_fill(pi == 0, 0.0)).sum(-1)
        actor_loss = -(adv * logp_all[torch.arange(B), a]).mean() - cfg.entropy_coef * entropy.mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.network.parameters(), cfg.max_grad_norm)
        self.actor_opt.step()
        self.updates += 1
        return {"critic_loss": float(critic_loss.detach()), "actor_loss": float(actor_loss.detach())}
