r"""The training loop of MO-CDQN (Alg. 2-3) and Distributed MO-CDQN (Alg. 1), as one loop over M learners.

Per environment step every learner proposes an action from its own ESR softmax policy
(with some uniform exploration mixed in, READING-NOTES item 13); one proposal is taken
at random, and the transition goes once into the shared replay. Per gradient step one
batch is drawn for all learners, each learner's target is computed (:mod:`.targets`), and
the cross-entropy to ``Z_theta(s, a)`` is minimised. Episodes cut at the task's horizon end
there: the network sees the time step, so the horizon is part of the (time-augmented) MDP
and the last transition is terminal.

The trainer does not evaluate: whoever runs it passes an ``evaluate(agent)`` callback
(:func:`mocdqn.training.train_run` passes the clean-environment evaluation).
"""
from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..core import Support
from .agent import Agent, softmax_policy
from .config import Config
from .replay import Batch, PrioritizedReplayBuffer, ReplayBuffer
from .targets import categorical_targets, nstep_targets

Evaluate = Callable[[Agent], list[Any]]


@dataclass(frozen=True)
class UpdateStats:
    loss: np.ndarray          # [M] cross-entropy per learner
    grad_norm: np.ndarray     # [M] before clipping


class Trainer:
    """Owns everything training needs beyond the agent: target network, optimiser, replay, RNG, env."""

    def __init__(self, agent: Agent, seed: int = 0, evaluate: Evaluate | None = None):
        """``evaluate(agent)`` (optional) scores every learner at each evaluation step of :meth:`run`."""
        self.agent = agent
        self.evaluate = evaluate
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
            on_eval: Callable[[int, list[Any], Trainer], None] | None = None,
            on_episode: Callable[[int, dict], None] | None = None, start: int = 0,
            evaluate_at_end: bool = True) -> list[Any]:
        """Train for ``steps`` environment steps (counting from ``start``); every ``eval_every`` steps (and
        at the end) call the ``evaluate`` callback, if any, and ``on_eval`` with what it returned."""
        cfg = self.config
        self.total_steps = start + steps
        last: list[Any] = []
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
            if self.evaluate is not None and (step % cfg.eval_every == 0 or (final and evaluate_at_end)):
                last = self.evaluate(self.agent)
                if on_eval is not None:
                    on_eval(step, last, self)
        return last


def new_agent(task, utilities: Sequence, config: Config, support: Support | None = None, seed: int = 0,
              algorithm: str | None = None) -> Agent:
    if support is None:
        support = Support(**task.default_support())
    return Agent(task, support, list(utilities), config, seed=seed, algorithm=algorithm)
