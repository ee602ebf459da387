r"""Distributional Bellman targets of MO-CDQN (Alg. 3) for every learner at once.

Learner m bootstraps with its own greedy action at the next decision point

.. math:: a^* = \arg\max_a \mathbb{E}_{z \sim Z_{\theta'}(s', a)}\, u_m(G'_{acc} + \gamma^{t+1} z),
          \qquad G'_{acc} = G_{acc} + \gamma^t r

(READING-NOTES item 2) and projects ``r + gamma * Z(s', a*)`` onto the grid; or, with
``bootstrap_from="all"``, from the best continuation of any learner under its own utility
(generalised policy improvement). Multi-step targets follow each learner's own greedy policy.
"""
from __future__ import annotations

import numpy as np
import torch

from ..core import clipped_mass, project
from . import particles
from .agent import Agent, expectation, mask_illegal
from .replay import Batch, ReplayBuffer

#: The targets' mass off the grid is counted on one batch in this many (an estimate of a diagnostic: counting
#: it costs about what the projection does, 0.3 to 0.6 ms per batch on this project's machine).
CLIPPED_EVERY = 8


def bootstrap_choice(agent: Agent, p_select: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor,
                     legal: torch.Tensor | None, across_learners: bool, theta=None) -> tuple[torch.Tensor, torch.Tensor]:
    """Every learner's bootstrap choice at the next states: ``(source [M, B], a_star [M, B])``.

    Own (the paper): learner m bootstraps from its own distributions, ``source = m``, with
    ``a* = argmax_a E u_m(G' + gamma^t' z)``, ``z ~ p_select[m](s', a)``.

    Across learners (generalised policy improvement, Barreto et al. 2017): every learner's
    distribution at s' is the return of that learner's policy, so learner m can score all
    of them under its own utility and bootstrap from the best pair ``(j, a)``:
    ``argmax_{j,a} E u_m(G' + gamma^t' z)``, ``z ~ p_select[j](s', a)``. The target is then the
    return of a policy at least as good for u_m as every learner's (own included), so a
    continuation one learner has found reaches the others at once instead of through their
    own slow bootstraps. Ties keep the learner's own continuation.

    A conditioned agent (``theta [B, dim]``) bootstraps each sample with its own theta's greedy action
    under its own ``u_theta``.
    """
    source, a_star, _ = _choices(agent, p_select, accrued, t, legal, across_learners, theta)
    return source, a_star


def _choices(agent: Agent, p_select: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor,
             legal: torch.Tensor | None, across_learners: bool, theta=None
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`bootstrap_choice` and each learner's own greedy action ``[M, B]``, from one utility evaluation."""
    M, B, A, K = p_select.shape
    u = agent.atom_utilities(accrued, t, theta).to(p_select.dtype)                                # [M, B, K]
    if not across_learners:
        return _pick(expectation(p_select, u), legal)
    return _pick(torch.einsum("jbak,mbk->mbja", p_select, u), legal)                      # [M, B, M_j, A]


def _pick(q: torch.Tensor, legal: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(source, a_star, own greedy)`` ``[M, B]`` each from expected utilities: ``q [M, B, A]`` (each learner's
    own distributions) or ``q [M, B, M_j, A]`` (learner m's utility of learner j's distributions)."""
    M, B = q.shape[:2]
    if q.dim() == 3:
        if legal is not None:
            q = mask_illegal(q, legal)
        greedy = q.argmax(-1)
        return torch.arange(M)[:, None].expand(M, B), greedy, greedy
    A = q.shape[-1]
    if legal is not None:
        q = q.masked_fill(~legal[None, :, None, :], float("-inf"))
    own = q[torch.arange(M), :, torch.arange(M)]                                           # [M, B, A]
    own_best, own_a = own.max(-1)
    best, flat = q.reshape(M, B, M * A).max(-1)
    keep = best <= own_best                                                                # ties: own continuation
    source = torch.where(keep, torch.arange(M)[:, None].expand(M, B), flat // A)
    a_star = torch.where(keep, own_a, flat % A)
    return source, a_star, own_a


def categorical_targets(agent: Agent, p_next: torch.Tensor, p_select: torch.Tensor, next_accrued: torch.Tensor,
                        t_next: torch.Tensor, rewards: torch.Tensor, dones: torch.Tensor,
                        legal_next: torch.Tensor | None = None, across_learners: bool = False, theta=None,
                        clipped: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Alg. 3, lines 4-6, for every learner: bootstrap action and projected target.

    Args:
        p_next: ``[M, B, A, K]`` target-network distributions at s'.
        p_select: ``[M, B, A, K]`` distributions that choose a* (``p_next``, or the online
            network's for Double DQN).
        next_accrued: ``[B, d]`` ``G_acc + gamma^t r``; t_next: ``[B]`` ``t + 1``.
        rewards: ``[B, d]``; dones: ``[B]`` 1 where the episode ended.
        legal_next: ``[B, A]`` legal actions at s', or None (all legal).
        theta: ``[B, dim]`` a conditioned agent's utility parameters per sample, or None.
        clipped: ``[d, 2]`` float64, or None: the target mass that falls below / above the grid, per
            objective, is added to it (:func:`~mocdqn.core.clipped_mass`).
    Returns:
        ``a_star [M, B]`` and ``target [M, B, K]``: ``Phi(r + gamma Z(s', a*))`` with
        ``a* = argmax_a E u_m(G'_acc + gamma^(t+1) z)``, ``z ~ p_select(s', a)``.
    """
    M, B, _, K = p_next.shape
    gamma = agent.gamma
    source, a_star = bootstrap_choice(agent, p_select, next_accrued, t_next, legal_next, across_learners, theta)
    p_star = p_next[source, torch.arange(B)[None, :].expand(M, B), a_star]          # [M, B, K]
    discounts = (gamma[None, :] * (1.0 - dones.to(gamma.dtype))[:, None]).expand(B, -1)
    target = project(p_star, rewards, discounts, agent.support)                   # kernels shared by the M learners
    if clipped is not None:
        clipped += clipped_mass(p_star, rewards, discounts, agent.support)
    return a_star, target


def one_step_targets(agent: Agent, target_net, batch: Batch, across_learners: bool = False,
                     select_net=None, clipped: torch.Tensor | None = None) -> torch.Tensor:
    """The projected one-step Bellman targets ``[M, B, K]`` of a batch (Alg. 3, lines 4-6) from ``target_net``;
    ``select_net`` (Double DQN) chooses the bootstrap action, else the target network does. A particle agent's
    targets are points, ``[M, B, N * d]`` (:func:`particle_targets`)."""
    if agent.particle_based:
        return particle_targets(agent, target_net, batch, across_learners, select_net)
    gamma = agent.gamma
    t = torch.as_tensor(batch.t)
    rewards = torch.as_tensor(batch.rewards)
    dones = torch.as_tensor(batch.dones)
    next_accrued = torch.as_tensor(batch.accrued) + gamma[None, :] ** t.float()[:, None] * rewards
    x_next = agent.features(batch.next_obs, next_accrued.numpy(), batch.t + 1, batch.theta)
    p_next = torch.softmax(target_net(x_next), dim=-1)                                  # [M, B, A, K]
    p_select = torch.softmax(select_net(x_next), dim=-1) if select_net is not None else p_next
    legal = agent.legal(batch.next_obs) if agent.task.has_action_mask else None
    _, target = categorical_targets(agent, p_next, p_select, next_accrued, t + 1, rewards, dones, legal,
                                    across_learners=across_learners, theta=batch.theta, clipped=clipped)
    return target


def nstep_targets(agent: Agent, target_net, select_net, replay: ReplayBuffer, batch: Batch, n: int,
                  across_learners: bool = False, clipped: torch.Tensor | None = None) -> torch.Tensor:
    r"""Multi-step categorical targets ``[M, B, K]``, each learner's cut at its own greedy policy.

    From the sampled transition ``(s_0, a_0, r_0, s_1)`` the chain follows the stored
    transitions of the same episode (row to row by :attr:`ReplayBuffer.next_offset`, since the
    environments stepped together interleave their rows), ``(s_k, a_k, r_k, s_{k+1})``, carrying the (possibly
    relabelled) conditioning along: ``G_k = G_{k-1} + gamma^(t_{k-1}) r_{k-1}``,
    ``t_k = t_0 + k``, the episode ending where the environment terminated or ``t_k + 1``
    reaches the horizon. For learner m the chain stops at the first ``k >= 1`` where the
    stored ``a_k`` is not m's greedy action at ``(s_k, G_k, t_k)`` (or after ``n`` rewards,
    or at the episode's end); with ``h`` rewards kept the target is

    .. math:: \Phi\Big(\sum_{k<h} \gamma^k r_k + \gamma^h Z(s_h, a^*_m)\Big),

    ``a*_m`` m's greedy action at ``s_h`` (no bootstrap if the episode ended). Every kept
    action is m's own choice, so the target is a sample of m's greedy policy's return, as
    the one-step target is, whichever learner's proposal or exploration generated the data.
    """
    gamma = agent.gamma                                                          # [d]
    M, B, K = agent.n_learners, len(batch.actions), agent.support.n_total
    cap = replay.capacity
    # rows written after row i (the chain must not run into older or unwritten rows)
    newer = (replay.position - 1 - batch.indices) % cap
    row = np.asarray(batch.indices, dtype=np.int64)
    travelled = np.zeros(B, dtype=np.int64)                                      # rows from row i to s_k's row
    obs_seq, acc_seq, t_seq, a_seq, avail_seq = [], [], [], [], []
    acc = torch.as_tensor(batch.accrued, dtype=torch.float32)
    t = torch.as_tensor(batch.t)
    alive = torch.ones(B, dtype=torch.bool)
    done = torch.as_tensor(batch.dones) > 0.5
    reward = torch.as_tensor(batch.rewards)
    r_seq, done_seq = [reward], [done]                                           # step 0, then 1 .. n-1
    next_obs = batch.next_obs
    for k in range(1, n + 1):
        acc = acc + gamma[None, :] ** t.float()[:, None] * reward                # G_k
        t = t + 1
        alive = alive & ~done                                                     # s_k exists in this episode
        obs_seq.append(next_obs)
        acc_seq.append(acc)
        t_seq.append(t)
        if k == n:
            break
        # the next transition of the same environment's stream (several streams interleave their rows)
        step_to = replay.next_offset[row]
        travelled = travelled + step_to
        alive = alive & torch.as_tensor((step_to > 0) & (travelled <= newer))     # and its transition is stored
        alive = alive & ~torch.as_tensor(replay.cut[row])                         # and continues the stream
        row = np.where(step_to > 0, (row + step_to) % cap, row)
        idx = row
        avail_seq.append(alive)
        a_seq.append(torch.as_tensor(replay.actions[idx]))
        reward = torch.as_tensor(replay.rewards[idx])
        r_seq.append(reward)
        done = torch.as_tensor(replay.terminated[idx]) | (t + 1 >= replay.horizon)
        done_seq.append(done)
        next_obs = replay.next_obs[idx]
    # every learner's greedy action at s_1 .. s_n: one forward pass over the n states
    obs_all = np.concatenate(obs_seq)
    acc_all = torch.cat(acc_seq)
    t_all = torch.cat(t_seq)
    theta_all = None if batch.theta is None else np.tile(batch.theta, (n, 1))           # each sample's own theta
    x = agent.features(obs_all, acc_all.numpy(), t_all.numpy(), theta_all)
    p_all = torch.softmax(target_net(x), dim=-1)                                 # [M, nB, A, K]
    p_sel = torch.softmax(select_net(x), dim=-1) if select_net is not None else p_all
    legal_all = agent.legal(obs_all) if agent.task.has_action_mask else None
    source_all, a_all, greedy = _choices(agent, p_sel, acc_all, t_all, legal_all, across_learners,
                                         theta_all)                                         # [M, nB]
    greedy = greedy.view(M, n, B)                                                # [M, n, B]: each learner's own
    # h = rewards kept per learner: 1 + the leading run of k >= 1 whose stored action is greedy
    keep = torch.ones(M, B, dtype=torch.bool)
    h = torch.ones(M, B, dtype=torch.long)
    for k in range(1, n):
        follows = avail_seq[k - 1][None, :] & (a_seq[k - 1][None, :] == greedy[:, k - 1])
        keep = keep & follows
        h = h + keep.long()
    # discounted reward sums and the episode end after h rewards
    R = torch.zeros(M, B, gamma.shape[0])
    ended = torch.zeros(M, B, dtype=torch.bool)
    for k in range(n):
        take = (h > k)[:, :, None].to(R.dtype)                                   # [M, B, 1]
        R = R + take * (gamma ** k)[None, None, :] * r_seq[k][None].to(R.dtype)
        ended = ended | ((h == k + 1) & done_seq[k][None, :])
    # bootstrap from s_h with m's greedy action there
    flat = ((h - 1) * B + torch.arange(B)[None, :])                              # [M, B] rows of the nB states
    # (with bootstrap_from all the choice at s_h may be another learner's continuation; the chain
    # above is m's own either way)
    source, a_star = source_all.gather(1, flat), a_all.gather(1, flat)           # [M, B]
    p_star = p_all[source, flat, a_star]                                           # [M, B, K]
    disc = (gamma[None, None, :] ** h[:, :, None].to(gamma.dtype)) * (~ended)[:, :, None].to(gamma.dtype)
    if clipped is not None:
        clipped += clipped_mass(p_star.reshape(M * B, K), R.reshape(M * B, -1), disc.reshape(M * B, -1), agent.support)
    return project(p_star.reshape(M * B, K), R.reshape(M * B, -1), disc.reshape(M * B, -1),
                   agent.support).reshape(M, B, K)


def particle_targets(agent: Agent, target_net, batch: Batch, across_learners: bool = False,
                     select_net=None) -> torch.Tensor:
    r"""One-step targets of a particle agent: the points ``r + gamma z'_n``, ``z'_n`` the target network's
    points at s' for each learner's bootstrap action (chosen as :func:`bootstrap_choice` chooses it, by the mean
    utility of the translated points), ``r`` alone where the episode ended. ``[M, B, N * d]`` (future returns,
    not scaled); nothing is projected or clipped."""
    gamma = agent.gamma
    t = torch.as_tensor(batch.t)
    rewards = torch.as_tensor(batch.rewards, dtype=torch.float32)
    dones = torch.as_tensor(batch.dones)
    next_accrued = torch.as_tensor(batch.accrued, dtype=torch.float32) + gamma[None, :] ** t.float()[:, None] * rewards
    x_next = agent.features(batch.next_obs, next_accrued.numpy(), batch.t + 1, batch.theta)
    z_next = agent.points(x_next, network=target_net)                                  # [M, B, A, N, d]
    z_sel = agent.points(x_next, network=select_net) if select_net is not None else z_next
    M, B = z_next.shape[:2]
    legal = agent.legal(batch.next_obs) if agent.task.has_action_mask else None
    if batch.theta is not None and agent.conditioning is not None:
        q = particles.scores(z_sel, next_accrued, t + 1, gamma, conditioning=agent.conditioning, theta=batch.theta)
    else:
        q = particles.scores(z_sel, next_accrued, t + 1, gamma, agent.utility_stack,
                             across=across_learners and M > 1)
    source, a_star, _ = _pick(q, legal)
    z_star = z_next[source, torch.arange(B)[None, :].expand(M, B), a_star]            # [M, B, N, d]
    discounts = gamma[None, :] * (1.0 - dones.to(gamma.dtype))[:, None]                # [B, d]
    target = rewards[None, :, None, :] + discounts[None, :, None, :] * z_star
    return target.reshape(M, B, -1)
