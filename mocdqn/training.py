r"""Training MO-CDQN (Alg. 2-3) and Distributed MO-CDQN (Alg. 1) as one loop over M learners.

Per environment step every learner proposes an action from its own ESR softmax policy
(with some uniform exploration mixed in, READING-NOTES item 13); one proposal is taken
at random, and the transition goes once into the shared replay. Per gradient step one
batch is drawn for all learners and each learner bootstraps with its own greedy action

.. math:: a^* = \arg\max_a \mathbb{E}_{z \sim Z_{\theta'}(s', a)}\, u(G'_{acc} + \gamma^{t+1} z),
          \qquad G'_{acc} = G_{acc} + \gamma^t r

(READING-NOTES item 2), projects ``r + gamma * Z(s', a*)`` onto the grid and minimises the
cross-entropy to ``Z_theta(s, a)``. Episodes cut at the task's horizon end there: the
network sees the time step, so the horizon is part of the (time-augmented) MDP and the
last transition is terminal.
"""
from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .agent import Agent, mask_illegal, softmax_policy, translated_atoms
from .config import Config
from .evaluation import Evaluation, evaluate
from .projection import project
from .replay import Batch, PrioritizedReplayBuffer, ReplayBuffer
from .support import Support
from .utilities import evaluate_many


@dataclass(frozen=True)
class UpdateStats:
    loss: np.ndarray          # [M] cross-entropy per learner
    grad_norm: np.ndarray     # [M] before clipping


def bootstrap_choice(agent: Agent, p_select: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor,
                     legal: torch.Tensor | None, across_learners: bool) -> tuple[torch.Tensor, torch.Tensor]:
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
    """
    source, a_star, _ = _choices(agent, p_select, accrued, t, legal, across_learners)
    return source, a_star


def _choices(agent: Agent, p_select: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor,
             legal: torch.Tensor | None, across_learners: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`bootstrap_choice` and each learner's own greedy action ``[M, B]``, from one utility evaluation."""
    M, B, A, K = p_select.shape
    u = evaluate_many(agent.utilities, translated_atoms(agent.atoms, accrued, t, agent.gamma)).to(p_select.dtype)  # [M, B, K]
    if not across_learners:
        q = torch.einsum("mbak,mbk->mba", p_select, u)
        if legal is not None:
            q = mask_illegal(q, legal)
        greedy = q.argmax(-1)
        return torch.arange(M)[:, None].expand(M, B), greedy, greedy
    q = torch.einsum("jbak,mbk->mbja", p_select, u)                                       # [M, B, M_j, A]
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
                        legal_next: torch.Tensor | None = None, across_learners: bool = False
                        ) -> tuple[torch.Tensor, torch.Tensor]:
    """Alg. 3, lines 4-6, for every learner: bootstrap action and projected target.

    Args:
        p_next: ``[M, B, A, K]`` target-network distributions at s'.
        p_select: ``[M, B, A, K]`` distributions that choose a* (``p_next``, or the online
            network's for Double DQN).
        next_accrued: ``[B, d]`` ``G_acc + gamma^t r``; t_next: ``[B]`` ``t + 1``.
        rewards: ``[B, d]``; dones: ``[B]`` 1 where the episode ended.
        legal_next: ``[B, A]`` legal actions at s', or None (all legal).
    Returns:
        ``a_star [M, B]`` and ``target [M, B, K]``: ``Phi(r + gamma Z(s', a*))`` with
        ``a* = argmax_a E u_m(G'_acc + gamma^(t+1) z)``, ``z ~ p_select(s', a)``.
    """
    M, B, _, K = p_next.shape
    gamma = agent.gamma
    source, a_star = bootstrap_choice(agent, p_select, next_accrued, t_next, legal_next, across_learners)
    p_star = p_next[source, torch.arange(B)[None, :].expand(M, B), a_star]          # [M, B, K]
    discounts = (gamma[None, :] * (1.0 - dones.to(gamma.dtype))[:, None]).expand(B, -1)
    target = project(p_star, rewards, discounts, agent.support)                   # kernels shared by the M learners
    return a_star, target


def nstep_targets(agent: Agent, target_net, select_net, replay: ReplayBuffer, batch: Batch, n: int,
                  across_learners: bool = False) -> torch.Tensor:
    r"""Multi-step categorical targets ``[M, B, K]``, each learner's cut at its own greedy policy.

    From the sampled transition ``(s_0, a_0, r_0, s_1)`` the chain follows the stored
    transitions of the same episode, ``(s_k, a_k, r_k, s_{k+1})``, carrying the (possibly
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
        idx = (batch.indices + k) % cap
        alive = alive & torch.as_tensor(k <= newer)                               # and its transition is stored
        alive = alive & ~torch.as_tensor(replay.cut[(batch.indices + k - 1) % cap])  # and continues the stream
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
    x = agent.features(obs_all, acc_all.numpy(), t_all.numpy())
    p_all = torch.softmax(target_net(x), dim=-1)                                 # [M, nB, A, K]
    p_sel = torch.softmax(select_net(x), dim=-1) if select_net is not None else p_all
    legal_all = agent.legal(obs_all) if agent.task.has_action_mask else None
    source_all, a_all, greedy = _choices(agent, p_sel, acc_all, t_all, legal_all, across_learners)  # [M, nB]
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
    return project(p_star.reshape(M * B, K), R.reshape(M * B, -1), disc.reshape(M * B, -1),
                   agent.support).reshape(M, B, K)


class Trainer:
    """Owns everything training needs beyond the agent: target network, optimiser, replay, RNG, env."""

    def __init__(self, agent: Agent, seed: int = 0):
        self.agent = agent
        self.config: Config = agent.config
        self.seed = seed
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.target = copy.deepcopy(agent.network)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self._params = list(agent.network.parameters())
        self._target_params = list(self.target.parameters())
        self.optimizer = torch.optim.Adam(self._params, lr=self.config.learning_rate, fused=True)
        self.env = agent.task.make_env()
        obs, _ = self.env.reset(seed=seed)
        self.obs_shape = np.asarray(obs).shape
        if self.config.prioritized_replay > 0:
            self.replay = PrioritizedReplayBuffer(self.config.buffer_size, self.obs_shape, agent.task.n_objectives,
                                                  agent.task.horizon, alpha=self.config.prioritized_replay)
        else:
            self.replay = ReplayBuffer(self.config.buffer_size, self.obs_shape, agent.task.n_objectives, agent.task.horizon)
        self.gamma_np = np.asarray(agent.task.gamma, dtype=np.float64)
        self._obs = obs
        self._accrued = np.zeros(agent.task.n_objectives)
        self._t = 0
        self._repeat_action, self._repeat_left = 0, 0   # an ongoing temporally-extended exploration
        self.episodes = 0
        self.gradient_steps = 0
        self.total_steps = 1  # set by run(); used by the exploration schedule
        self.last_stats: UpdateStats | None = None
        # The loss needs only the taken actions' logits. With several learners and more than two
        # actions the output layer runs for those alone; otherwise grouping the batch by action
        # costs more than it saves (benchmarks/update_cost.py: DST family 1.13x, DST with one
        # learner 0.95x, Fruit-Tree 0.9x).
        self.taken_action_logits = agent.task.n_actions > 2 and agent.n_learners > 1

    # ------------------------------------------------------------- behaviour
    def epsilon(self, step: int) -> float:
        c = self.config
        span = c.exploration_fraction * self.total_steps
        if span <= 0:
            return c.epsilon_end
        frac = min(1.0, step / span)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def behaviour_action(self, step: int) -> tuple[int, int | None]:
        """Each learner proposes an action from its ESR softmax policy mixed with epsilon-uniform
        exploration; one proposal is picked at random (Alg. 1, lines 10-15).

        Returns ``(action, learner whose proposal it is)`` (learner None for an exploratory
        action). Picking a random learner's ``(1 - eps) softmax_m + eps uniform`` proposal is
        the same draw as "with probability eps explore uniformly, else pick a learner m
        uniformly and sample from softmax_m", which is how it is computed: the proposals of
        the learners that are not picked never influence the step, so they are not computed
        (one learner's forward pass and utility per step instead of M). With
        ``exploration_duration > 1`` an exploratory action is repeated for a zeta-distributed
        number of steps (temporally-extended epsilon, Dabney et al. 2021), which reaches far
        corners of grid worlds that a random walk does not.
        """
        agent = self.agent
        obs = np.asarray(self._obs)[None]
        legal = np.flatnonzero(agent.task.legal_actions(obs)[0])
        if self._repeat_left > 0 and self._repeat_action in legal:
            self._repeat_left -= 1
            return self._repeat_action, None
        self._repeat_left = 0
        if self.rng.random() < self.epsilon(step):
            a = int(self.rng.choice(legal))
            if self.config.exploration_duration > 1.0:
                n = int(min(self.rng.zipf(self.config.exploration_duration), agent.task.horizon))
                self._repeat_action, self._repeat_left = a, n - 1
            return a, None
        m = int(self.rng.integers(agent.n_learners))
        q = agent.scores(obs, self._accrued[None], np.array([self._t]), learner=m)[0]          # [A]
        pi = softmax_policy(q.double(), self.config.temperature, 0.0).numpy()
        a = int(min((pi.cumsum() < self.rng.random()).sum(), agent.task.n_actions - 1))
        return a, m

    def env_step(self, step: int) -> dict | None:
        """One environment step; returns episode info when an episode ends."""
        a, _ = self.behaviour_action(step)
        next_obs, r, terminated, truncated, _ = self.env.step(a)
        r = np.asarray(r, dtype=np.float64)
        done = bool(terminated or truncated)
        self.replay.add(self._obs, self._accrued, self._t, a, r, next_obs, done, terminated=bool(terminated))
        self._accrued = self._accrued + self.gamma_np ** self._t * r
        self._t += 1
        info = None
        if done:
            self.episodes += 1
            info = {"episode": self.episodes, "return": self._accrued.copy(), "length": self._t}
            self._obs, _ = self.env.reset()
            self._accrued = np.zeros_like(self._accrued)
            self._t = 0
            self._repeat_left = 0
        else:
            self._obs = next_obs
        return info

    # --------------------------------------------------------------- update
    def update(self, batch: Batch) -> UpdateStats:
        """Algorithm 3 for all M learners at once on one shared batch."""
        agent, cfg = self.agent, self.config
        x = agent.features(batch.obs, batch.accrued, batch.t)
        with torch.no_grad():
            if cfg.n_step > 1:
                target = nstep_targets(agent, self.target, agent.network if cfg.double_dqn else None,
                                       self.replay, batch, cfg.n_step, cfg.bootstrap_from == "all")
            else:
                gamma = agent.gamma
                t = torch.as_tensor(batch.t)
                rewards = torch.as_tensor(batch.rewards)
                dones = torch.as_tensor(batch.dones)
                next_accrued = torch.as_tensor(batch.accrued) + gamma[None, :] ** t.float()[:, None] * rewards
                x_next = agent.features(batch.next_obs, next_accrued.numpy(), batch.t + 1)
                p_next = torch.softmax(self.target(x_next), dim=-1)                 # [M, B, A, K]
                p_select = torch.softmax(agent.network(x_next), dim=-1) if cfg.double_dqn else p_next
                legal = agent.legal(batch.next_obs) if agent.task.has_action_mask else None
                _, target = categorical_targets(agent, p_next, p_select, next_accrued, t + 1, rewards, dones, legal,
                                                across_learners=cfg.bootstrap_from == "all")
        a = torch.as_tensor(batch.actions)
        if self.taken_action_logits:
            logits_a = agent.network.forward_actions(x, a)                            # [M, B, K]
        else:
            logits = agent.network(x)                                                 # [M, B, A, K]
            logits_a = logits.gather(2, a[None, :, None, None].expand(*logits.shape[:2], 1, logits.shape[-1]))[:, :, 0]
        ce = -(target * torch.log_softmax(logits_a, dim=-1)).sum(-1)                 # [M, B]
        if batch.weights is not None:
            loss_per = (ce * torch.as_tensor(batch.weights)).mean(-1)                 # [M]
            self.replay.update_priorities(batch.indices, ce.detach().mean(0).numpy())
        else:
            loss_per = ce.mean(-1)                                                    # [M]
        self.optimizer.zero_grad(set_to_none=True)
        # summing keeps each learner's gradient its own mean loss: learners share nothing
        loss_per.sum().backward()
        norms = self._clip_per_learner(cfg.max_grad_norm)
        self.optimizer.step()
        self._soft_update(cfg.tau)
        self.gradient_steps += 1
        return UpdateStats(loss_per.detach().numpy(), norms)

    def sample(self, step: int) -> Batch:
        """One shared batch: uniform, or prioritised with the importance exponent annealed to 1."""
        cfg = self.config
        if isinstance(self.replay, PrioritizedReplayBuffer):
            frac = min(1.0, step / max(1, self.total_steps))
            beta = cfg.priority_correction + frac * (1.0 - cfg.priority_correction)
            idx, weights = self.replay.draw(cfg.batch_size, self.rng, beta)
            return self.replay.sample(cfg.batch_size, self.rng, cfg.relabel_fraction, idx=idx, weights=weights)
        return self.replay.sample(cfg.batch_size, self.rng, cfg.relabel_fraction)

    def _set_learning_rate(self, step: int) -> None:
        cfg = self.config
        if cfg.learning_rate_end is None:
            return
        frac = min(1.0, step / max(1, self.total_steps))
        lr = cfg.learning_rate + frac * (cfg.learning_rate_end - cfg.learning_rate)
        for group in self.optimizer.param_groups:
            group["lr"] = lr

    def _clip_per_learner(self, max_norm: float) -> np.ndarray:
        """Clip each learner's gradient norm on its own (a global norm would couple the learners)."""
        grads = [p.grad for p in self._params]
        sq = torch.stack([g.reshape(g.shape[0], -1).pow(2).sum(1) for g in grads]).sum(0)  # [M]
        norms = sq.sqrt()
        if bool((norms > max_norm).any()):
            scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
            for g in grads:
                g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
        return norms.numpy()

    def _soft_update(self, tau: float) -> None:
        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._params, tau)

    # ------------------------------------------------------------- resuming
    def state(self) -> tuple[dict[str, torch.Tensor], dict]:
        """Everything beyond the agent and target network that training needs to go on:
        optimiser moments, replay rows, random-number generators and counters.

        Returns tensors (for safetensors) and JSON. The episode in progress is not kept: a
        resumed run starts a new episode, and the replay marks the seam (:meth:`ReplayBuffer.mark_cut`)
        so that multi-step targets do not run across it.
        """
        opt = self.optimizer.state_dict()
        tensors: dict[str, torch.Tensor] = {}
        for i, st in opt["state"].items():
            for name, value in st.items():
                tensors[f"optimizer.{i}.{name}"] = torch.as_tensor(value).detach().clone().contiguous()
        arrays, replay_meta = self.replay.state()
        tensors.update({k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in arrays.items()})
        tensors["torch_rng"] = torch.get_rng_state()
        meta = {
            "optimizer_param_groups": [{k: v for k, v in g.items() if k != "params"} for g in opt["param_groups"]],
            "optimizer_state_keys": {str(i): sorted(st) for i, st in opt["state"].items()},
            "replay": replay_meta,
            "replay_kind": type(self.replay).__name__,
            "numpy_rng": self.rng.bit_generator.state,
            "episodes": self.episodes,
            "gradient_steps": self.gradient_steps,
        }
        return tensors, meta

    def load_state(self, tensors: dict[str, torch.Tensor], meta: dict, step: int) -> None:
        """Restore :meth:`state` (saved at ``step``); the next episode starts afresh."""
        if meta.get("replay_kind") != type(self.replay).__name__:
            raise ValueError(f"trainer state: its replay is a {meta.get('replay_kind')!r}, this run's a "
                             f"{type(self.replay).__name__!r} (prioritized_replay changed?)")
        opt = self.optimizer.state_dict()
        keys = meta.get("optimizer_state_keys", {})
        state = {}
        for i in range(len(self._params)):
            names = keys.get(str(i))
            if names is None:
                continue
            state[i] = {}
            for name in names:
                value = tensors.get(f"optimizer.{i}.{name}")
                if value is None:
                    raise ValueError(f"trainer state: optimizer.{i}.{name} is missing")
                if name != "step" and value.shape != self._params[i].shape:
                    raise ValueError(f"trainer state: optimizer.{i}.{name} has shape {tuple(value.shape)}, "
                                     f"the network's parameter {tuple(self._params[i].shape)}")
                state[i][name] = value.clone()
        groups = meta.get("optimizer_param_groups", [])
        if len(groups) != len(opt["param_groups"]):
            raise ValueError("trainer state: optimizer parameter groups do not match this network")
        param_groups = [{**g, "params": own["params"]} for g, own in zip(groups, opt["param_groups"])]
        self.optimizer.load_state_dict({"state": state, "param_groups": param_groups})
        self.replay.load_state({k: v.numpy() for k, v in tensors.items() if k.startswith("replay.")}, meta["replay"])
        self.replay.mark_cut()
        rng = tensors.get("torch_rng")
        if rng is not None:
            torch.set_rng_state(rng)
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = meta["numpy_rng"]
        self.episodes = int(meta.get("episodes", 0))
        self.gradient_steps = int(meta.get("gradient_steps", 0))
        # a new episode, from an environment seeded by the step so that a resume is reproducible
        self._obs, _ = self.env.reset(seed=self.seed + 1_000_003 * (step + 1))
        self._accrued = np.zeros(self.agent.task.n_objectives)
        self._t = 0
        self._repeat_action, self._repeat_left = 0, 0

    # ----------------------------------------------------------------- loop
    def run(self, steps: int, *, on_step: Callable[[int, Trainer], None] | None = None,
            on_eval: Callable[[int, list[Evaluation], Trainer], None] | None = None,
            on_episode: Callable[[int, dict], None] | None = None, start: int = 0,
            evaluate_at_end: bool = True) -> list[Evaluation]:
        """Train for ``steps`` environment steps (counting from ``start``)."""
        cfg = self.config
        self.total_steps = start + steps
        last: list[Evaluation] = []
        for step in range(start + 1, start + steps + 1):
            info = self.env_step(step)
            if info is not None and on_episode is not None:
                on_episode(step, info)
            if step > cfg.learning_starts and step % cfg.train_frequency == 0:
                self._set_learning_rate(step)
                for _ in range(cfg.gradient_steps):
                    self.last_stats = self.update(self.sample(step))
            self.agent.steps = step
            if on_step is not None:
                on_step(step, self)
            final = step == start + steps
            if step % cfg.eval_every == 0 or (final and evaluate_at_end):
                last = self.evaluate_all()
                if on_eval is not None:
                    on_eval(step, last, self)
        return last

    def evaluate_all(self) -> list[Evaluation]:
        return [evaluate(self.agent, m, self.config.eval_episodes, seed=10_000 + self.seed)
                for m in range(self.agent.n_learners)]


def new_agent(task, utilities: Sequence, config: Config, support: Support | None = None, seed: int = 0,
              algorithm: str | None = None) -> Agent:
    if support is None:
        support = Support(**task.default_support())
    return Agent(task, support, list(utilities), config, seed=seed, algorithm=algorithm)


@dataclass
class TrainResult:
    agent: Agent
    evaluations: list[Evaluation]
    interrupted: bool
    wall_clock_s: float
    directory: Path | None


class _Stop(Exception):
    pass


class ResumeError(ValueError):
    """A run cannot be resumed as asked; the message names the argument and what the checkpoint holds."""


def _resumed(fresh: Agent, out, steps: int):
    """The agent, trainer and timeline of the checkpoint in ``out``, which must be ``fresh``'s run."""
    from .checkpoint import CheckpointError, load_timeline, load_trainer_state, load_with_target

    agent, target = load_with_target(out)
    what = {"task": (agent.task.to_json(), fresh.task.to_json()),
            "utilities": ([u.to_json() for u in agent.utilities], [u.to_json() for u in fresh.utilities]),
            "support": (agent.support.to_json(), fresh.support.to_json()),
            "config": (agent.config.to_json(), fresh.config.to_json()),
            "seed": (agent.seed, fresh.seed), "algorithm": (agent.algorithm, fresh.algorithm)}
    for name, (stored, given) in what.items():
        if stored != given:
            raise ResumeError(f"resume: {out} holds a run with another {name} ({stored!r}, asked for {given!r}); "
                             f"resume with the same arguments, or train into a new directory")
    if agent.steps >= steps:
        raise ResumeError(f"steps: the run in {out} is already at {agent.steps} steps; give a larger budget to continue")
    tensors, meta = load_trainer_state(out)
    if target is None:
        raise CheckpointError(f"{out}: the checkpoint has no target network to resume from")
    trainer = Trainer(agent, seed=agent.seed)
    trainer.target.load_state_dict(target.state_dict())
    try:
        trainer.load_state(tensors, meta, agent.steps)
    except (ValueError, KeyError, TypeError, RuntimeError) as e:
        raise CheckpointError(f"{out}: trainer state cannot be restored: {e}") from None
    return agent, trainer, load_timeline(out)


def train_run(task, utilities: Sequence, *, steps: int, seed: int = 0, config: Config | None = None,
              support: Support | None = None, out: str | Path | None = None, tensorboard: bool = False,
              progress: bool = False, algorithm: str | None = None, should_stop: Callable[[], bool] | None = None,
              on_eval: Callable[[int, list[Evaluation]], None] | None = None, resumable: bool = False,
              resume: bool = False) -> TrainResult:
    """Train, log and checkpoint: the CLI's and the dashboard's entry point.

    With ``out``, metrics go to ``out/metrics.jsonl`` and ``out/eval.csv`` and a checkpoint
    is written at every evaluation and at the end (atomically). ``should_stop`` is polled
    after every step; when it returns True the run saves a checkpoint and returns with
    ``interrupted=True``.

    ``resumable``: every checkpoint also holds the trainer's state (:meth:`Trainer.state`).
    ``resume``: if ``out`` holds such a checkpoint of the same run (task, utilities, support,
    hyper-parameters, seed), training continues from its step to ``steps`` (the whole
    budget, which the step-size and exploration schedules span), its logs truncated to that
    step and continued; without a checkpoint in ``out`` the run starts from the beginning.
    A resumed run starts a new episode, so it is not bit-identical to an uninterrupted one.
    """
    from .checkpoint import CONFIG_NAME, save, save_timeline, timeline_snapshot
    from .config import default_config
    from .metrics import MetricsLogger, truncate_logs
    from .utilities import utility as make_utility

    if isinstance(steps, bool) or not isinstance(steps, int) or steps <= 0:
        raise ValueError(f"steps: must be a whole number > 0, got {steps!r}")
    config = config or default_config(task.name)
    utilities = [make_utility(u, n_objectives=task.n_objectives) for u in utilities]
    agent = new_agent(task, utilities, config, support, seed=seed, algorithm=algorithm)
    trainer = Trainer(agent, seed=seed)
    start, wall_offset, earlier_timeline = 0, 0.0, None
    if resume:
        if out is None:
            raise ResumeError("resume: needs out, the directory of the run to continue")
        if (Path(out) / CONFIG_NAME).is_file():
            agent, trainer, earlier_timeline = _resumed(agent, out, steps)
            start = agent.steps
            wall_offset = truncate_logs(out, start)
        resumable = True
    logger = (MetricsLogger(out, task.objective_names, tensorboard=tensorboard, append=start > 0,
                            wall_clock_offset=wall_offset) if out is not None else None)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, initial=start, unit="step", dynamic_ncols=True, desc=f"{agent.algorithm} {task.name}")
    state = {"last_eval": "", "loss": float("nan")}
    t0 = time.perf_counter()

    def on_step(step: int, tr: Trainer) -> None:
        if bar is not None:
            bar.update(1)
            if step % 100 == 0:
                if tr.last_stats is not None:
                    state["loss"] = float(tr.last_stats.loss.mean())
                bar.set_postfix_str(f"ep {tr.episodes} loss {state['loss']:.3f} eps {tr.epsilon(step):.2f}{state['last_eval']}")
        if logger is not None and step % 1000 == 0 and tr.last_stats is not None:
            logger.log(step, {"losses/cross_entropy": float(tr.last_stats.loss.mean()),
                              "losses/grad_norm": float(tr.last_stats.grad_norm.mean()),
                              "charts/epsilon": tr.epsilon(step), "charts/episodes": tr.episodes,
                              "charts/steps_per_second": (step - start) / max(time.perf_counter() - t0, 1e-9)})
        if should_stop is not None and should_stop():
            raise _Stop

    timeline: dict[str, list] = {"steps": [], "probs": []}
    if earlier_timeline is not None:
        keep = earlier_timeline.steps <= start
        timeline["steps"] = [int(x) for x in earlier_timeline.steps[keep]]
        timeline["probs"] = [p.astype(np.float32) for p in earlier_timeline.probs[keep]]

    def snapshot(step: int) -> None:
        timeline["steps"].append(step)
        timeline["probs"].append(timeline_snapshot(agent))
        save_timeline(out, timeline["steps"], timeline["probs"], task.initial_state())

    if out is not None and not timeline["steps"]:
        snapshot(0)

    def eval_hook(step: int, evals: list[Evaluation], tr: Trainer) -> None:
        fr = [e.fraction_greedy for e in evals]
        state["last_eval"] = f" | ESR/opt {min(fr):.3f}" if len(fr) > 1 else f" | ESR {evals[0].greedy.esr:.3f}/{evals[0].optimum:.3f}"
        if logger is not None:
            logger.log_eval(step, evals)
        if out is not None:
            if not timeline["steps"] or timeline["steps"][-1] != step:
                snapshot(step)
            save(agent, out, target=tr.target, extra={"episodes": tr.episodes,
                                                      "evaluations": [e.to_json() for e in evals]},
                 trainer_state=tr.state() if resumable else None)
        if on_eval is not None:
            on_eval(step, evals)

    interrupted = False
    evaluations: list[Evaluation] = []
    try:
        evaluations = trainer.run(steps - start, on_step=on_step, on_eval=eval_hook, start=start)
    except _Stop:
        interrupted = True
        evaluations = trainer.evaluate_all()
        eval_hook(agent.steps, evaluations, trainer)
    finally:
        if bar is not None:
            bar.close()
        if logger is not None:
            logger.close()
    return TrainResult(agent, evaluations, interrupted, time.perf_counter() - t0, Path(out) if out else None)
