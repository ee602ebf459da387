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
import dataclasses
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..core import Support
from ..core.runtime import tune_allocator
from . import particles, target_worker
from .agent import Agent, softmax_policy
from .config import Config
from .replay import Batch, PrioritizedReplayBuffer, ReplayBuffer
from .targets import CLIPPED_EVERY, nstep_targets, one_step_targets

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
        tune_allocator()
        self.n_envs = self.config.n_envs
        self.envs = [agent.task.make_env() for _ in range(self.n_envs)]
        first = [self.envs[i].reset(seed=seed + 7_919 * i)[0] for i in range(self.n_envs)]
        self.obs_shape = np.asarray(first[0]).shape
        #: a conditioned agent's ranges: each episode's behaviour follows one theta drawn from them
        self.conditioning = agent.conditioning
        theta_dim = 0 if self.conditioning is None else self.conditioning.dim
        if self.config.prioritized_replay > 0:
            self.replay = PrioritizedReplayBuffer(self.config.buffer_size, self.obs_shape, agent.task.n_objectives,
                                                  agent.task.horizon, alpha=self.config.prioritized_replay,
                                                  theta_dim=theta_dim)
        else:
            self.replay = ReplayBuffer(self.config.buffer_size, self.obs_shape, agent.task.n_objectives, agent.task.horizon,
                                       theta_dim=theta_dim)
        self.gamma_np = np.asarray(agent.task.gamma, dtype=np.float64)
        d = agent.task.n_objectives
        # the state of every environment's episode in progress
        self._obs = np.stack([np.asarray(o, dtype=np.float32) for o in first])        # [N, *obs_shape]
        self._accrued = np.zeros((self.n_envs, d))                                    # [N, d]
        self._t = np.zeros(self.n_envs, dtype=np.int64)                               # [N]
        # an ongoing temporally-extended exploration per environment
        self._repeat_action = np.zeros(self.n_envs, dtype=np.int64)
        self._repeat_left = np.zeros(self.n_envs, dtype=np.int64)
        # every environment's episode's theta (a conditioned agent's behaviour utility)
        self._theta = self.conditioning.sample(self.rng, self.n_envs) if self.conditioning is not None else None
        self.episodes = 0
        self.gradient_steps = 0
        self.total_steps = 1  # set by run(); used by the exploration schedule
        self.last_stats: UpdateStats | None = None
        #: target mass off the grid per objective (below, above), summed since the last clipped_fraction()
        self.clipped = torch.zeros(agent.task.n_objectives, 2, dtype=torch.float64)
        self.clipped_rows = 0
        self._target_batches = 0          # batches whose targets were computed (one in CLIPPED_EVERY is counted)
        self._pool: ThreadPoolExecutor | None = None        # the second thread of update_overlapped
        self._ahead: tuple[Batch, torch.Tensor, torch.Tensor] | None = None
        self._worker = None                                  # the targets' process (start_target_process)
        self._worker_failed = False
        self._worker_checked = False
        # The loss needs only the taken actions' logits: with more than two actions the output layer
        # runs for those alone; with two, grouping the batch by action costs about what it saves
        # (forward and backward of the network, ms: Fruit-Tree 1.83 taken / 1.76 all, Table 1's five
        # learners 2.00 / 1.77, DST 2.11 / 2.69, the DST family 7.87 / 11.63)
        self.taken_action_logits = agent.task.n_actions > 2

    # ------------------------------------------------------------- behaviour
    def epsilon(self, step: int) -> float:
        c = self.config
        span = c.exploration_fraction * self.total_steps
        if span <= 0:
            return c.epsilon_end
        frac = min(1.0, step / span)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    @property
    def env(self):
        """The first environment (of :attr:`envs`)."""
        return self.envs[0]

    def behaviour_actions(self, step: int, count: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The behaviour actions of the first ``count`` environments (default: all), one batched
        forward pass for them all.

        Per environment, each learner proposes an action from its ESR softmax policy mixed with
        epsilon-uniform exploration; one proposal is picked at random (Alg. 1, lines 10-15).
        Picking a random learner's ``(1 - eps) softmax_m + eps uniform`` proposal is the same draw
        as "with probability eps explore uniformly, else pick a learner m uniformly and sample from
        softmax_m", which is how it is computed: the proposals of the learners that are not picked
        never influence the step, so only the picked learner's expected utilities are used. With
        ``exploration_duration > 1`` an exploratory action is repeated for a zeta-distributed number
        of steps (temporally-extended epsilon, Dabney et al. 2021), which reaches far corners of
        grid worlds that a random walk does not.

        Returns ``(actions [count], learner [count])``, learner -1 for an exploratory action.
        """
        agent, cfg = self.agent, self.config
        n = self.n_envs if count is None else count
        obs = self._obs[:n]
        legal = agent.task.legal_actions(obs)                                           # [n, A] bool
        actions = np.zeros(n, dtype=np.int64)
        learners = np.full(n, -1, dtype=np.int64)
        eps = self.epsilon(step)
        greedy_rows = []
        for i in range(n):
            ok = np.flatnonzero(legal[i])
            if self._repeat_left[i] > 0 and self._repeat_action[i] in ok:
                self._repeat_left[i] -= 1
                actions[i] = self._repeat_action[i]
                continue
            self._repeat_left[i] = 0
            if self.rng.random() < eps:
                a = int(self.rng.choice(ok))
                if cfg.exploration_duration > 1.0:
                    k = int(min(self.rng.zipf(cfg.exploration_duration), agent.task.horizon))
                    self._repeat_action[i], self._repeat_left[i] = a, k - 1
                actions[i] = a
                continue
            learners[i] = int(self.rng.integers(agent.n_learners))
            greedy_rows.append(i)
        if greedy_rows:
            rows = np.asarray(greedy_rows)
            theta = None if self._theta is None else self._theta[rows]
            q = agent.scores(obs[rows], self._accrued[rows], self._t[rows], theta=theta)    # [M, g, A]
            q = q[torch.as_tensor(learners[rows]), torch.arange(len(rows))]                 # [g, A]
            pi = softmax_policy(q.double(), cfg.temperature, 0.0).numpy()
            draws = self.rng.random(len(rows))
            chosen = np.minimum((pi.cumsum(1) < draws[:, None]).sum(1), agent.task.n_actions - 1)
            actions[rows] = chosen
        return actions, learners

    def behaviour_action(self, step: int) -> tuple[int, int | None]:
        """The first environment's behaviour action and the learner whose proposal it is (None: exploratory)."""
        actions, learners = self.behaviour_actions(step, 1)
        return int(actions[0]), (None if learners[0] < 0 else int(learners[0]))

    def env_step(self, step: int, count: int | None = None) -> list[dict]:
        """One step of the first ``count`` environments (default: all), in lockstep; their transitions go
        into the replay in environment order. Returns the info of every episode that ended."""
        n = self.n_envs if count is None else count
        actions, _ = self.behaviour_actions(step, n)
        d = self.agent.task.n_objectives
        next_obs = np.empty((n, *self.obs_shape), dtype=np.float32)
        rewards = np.empty((n, d))
        terminated = np.zeros(n, dtype=bool)
        dones = np.zeros(n, dtype=bool)
        for i in range(n):
            o, r, term, trunc, _ = self.envs[i].step(int(actions[i]))
            next_obs[i] = o
            rewards[i] = r
            terminated[i] = bool(term)
            dones[i] = bool(term or trunc)
        self.replay.add_batch(self._obs[:n], self._accrued[:n], self._t[:n], actions, rewards, next_obs, dones,
                              terminated, np.arange(n), None if self._theta is None else self._theta[:n])
        self._accrued[:n] += self.gamma_np[None, :] ** self._t[:n, None] * rewards
        self._t[:n] += 1
        self._obs[:n] = next_obs
        infos = []
        for i in np.flatnonzero(dones).tolist():
            self.episodes += 1
            infos.append({"episode": self.episodes, "return": self._accrued[i].copy(), "length": int(self._t[i]),
                          "env": i})
            self._obs[i] = np.asarray(self.envs[i].reset()[0], dtype=np.float32)
            self._accrued[i] = 0.0
            self._t[i] = 0
            self._repeat_left[i] = 0
            if self._theta is not None:
                self._theta[i] = self.conditioning.sample(self.rng, 1)[0]
        return infos

    # --------------------------------------------------------------- update
    def targets(self, batch: Batch) -> torch.Tensor:
        """The projected Bellman targets ``[M, B, K]`` of a batch (Alg. 3, lines 4-6), from the target network;
        the target mass that falls off the grid goes into :attr:`clipped`."""
        agent, cfg = self.agent, self.config
        self._target_batches += 1
        clipped = None
        if self._target_batches % CLIPPED_EVERY == 1 and not agent.particle_based:   # one batch in CLIPPED_EVERY
            clipped = self.clipped
            self.clipped_rows += agent.n_learners * len(batch.t)
        with torch.no_grad():
            if cfg.n_step > 1:
                return nstep_targets(agent, self.target, agent.network if cfg.double_dqn else None,
                                     self.replay, batch, cfg.n_step, cfg.bootstrap_from == "all", clipped=clipped)
            return one_step_targets(agent, self.target, batch, cfg.bootstrap_from == "all",
                                    select_net=agent.network if cfg.double_dqn else None, clipped=clipped)

    def visited_states(self, n: int = 300) -> list[dict]:
        """Up to ``n`` decision points the behaviour visited, ``{"obs", "accrued", "t"}``: rows spread evenly over
        the replay (duplicates dropped; the start first). What the dashboard lists for a task without an exact
        model, whose states it cannot enumerate."""
        size = len(self.replay)
        task = self.agent.task
        start = np.asarray(task.observation(task.initial_state()), dtype=np.float32).reshape(-1)
        out = [{"obs": start.tolist(), "accrued": [0.0] * task.n_objectives, "t": 0}]
        seen = {(tuple(np.round(start, 6)), (0.0,) * task.n_objectives, 0)}
        if size:
            rows = np.unique(np.linspace(0, size - 1, num=min(size, 4 * n)).astype(np.int64))
            for i in rows:
                obs = self.replay.obs[i].reshape(-1)
                acc = self.replay.accrued[i].astype(np.float64)
                key = (tuple(np.round(obs, 6)), tuple(np.round(acc, 6)), int(self.replay.t[i]))
                if key in seen:
                    continue
                seen.add(key)
                out.append({"obs": [float(x) for x in obs], "accrued": [round(float(x), 6) for x in acc],
                            "t": int(self.replay.t[i])})
        if len(out) > n:            # evenly thinned, the start kept
            keep = np.unique(np.linspace(0, len(out) - 1, num=n).astype(np.int64))
            out = [out[k] for k in keep]
        return out

    def clipped_fraction(self, reset: bool = True) -> np.ndarray:
        """``[d, 2]``: the fraction of the Bellman targets' mass that fell below / above the support, per
        objective, over the targets counted since the last reset (one batch in `CLIPPED_EVERY`; 0 with none):
        the support is too small for the returns where it is not 0."""
        out = self.clipped.numpy() / max(self.clipped_rows, 1)
        if reset:
            self.clipped.zero_()
            self.clipped_rows = 0
        return out.copy()

    @property
    def overlapping(self) -> bool:
        """Whether :meth:`run` computes the next batch's targets in a second thread during a gradient step
        (``config.overlap_targets``, and targets that read neither the online network nor later replay rows)."""
        cfg = self.config
        return cfg.overlap_targets and cfg.n_step == 1 and not cfg.double_dqn

    def update_overlapped(self, step: int) -> UpdateStats:
        """One gradient step of :meth:`run` with the next one's targets computed meanwhile in a second thread.

        The batch of the next gradient step is drawn now and its targets computed from the target
        network as it is now, while this step's forward, backward and Adam run on the online network
        (which the targets do not read); the soft target update waits for them. So each gradient step
        uses a batch drawn, and a target network soft-updated, one gradient step earlier than
        :meth:`update` would: the same numbers on any machine and any number of cores, the two halves
        of a step on two cores.
        """
        if self._ahead is None:
            first = self.sample(step)
            self._ahead = (first, *self._prepare(first))
        batch, target, x = self._ahead
        following = self.sample(step)
        worker = self._worker if self._worker is not None and self._worker_ready() else None
        if worker is not None:
            try:
                worker.submit(following)
            except RuntimeError as e:
                self._worker_lost(e)
                worker = None
        if worker is not None:
            try:
                stats = self._learn(batch, target, soft_update=False, x=x)
            finally:
                self._ahead = (following, *self._worker_result(following))
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mocdqn-targets")
            future = self._pool.submit(self._prepare, following)
            try:
                stats = self._learn(batch, target, soft_update=False, x=x)
            finally:
                self._ahead = (following, *future.result())
        self._soft_update(self.config.tau)
        return stats

    # ------------------------------------------------- the targets' process
    @property
    def overlap_mode(self) -> str:
        """Where the next step's targets are computed: "process", "thread" or "off" (not overlapped)."""
        if not self.overlapping:
            return "off"
        return "process" if self._worker is not None else "thread"

    def start_target_process(self, steps: int | None = None, wait: bool = False) -> bool:
        """Start the process that computes overlapped targets (:mod:`.target_worker`) if
        ``config.targets_process`` asks for it: "on" always, "auto" for a run of at least
        :data:`~.target_worker.AUTO_MIN_STEPS` steps where a process can start. Until it is ready
        (about 2 s) the thread computes them; ``wait``: wait for it. Returns whether one runs."""
        mode = self.config.targets_process
        if self._worker is not None or not self.overlapping or mode == "off" or self._worker_failed:
            return self._worker is not None
        if mode == "auto" and (steps is None or steps < target_worker.AUTO_MIN_STEPS):
            return False
        if any(u.is_python for u in self.agent.utilities):
            # another interpreter cannot rebuild a utility given as a Python function from its description
            if mode == "on":
                raise RuntimeError("targets_process='on': a utility given as a Python function cannot be rebuilt in "
                                   "another process; use targets_process 'auto' or 'off'")
            return False
        try:
            self._worker = target_worker.TargetProcess(self.agent, self.target, self.config.batch_size)
        except Exception as e:                                    # e.g. inside a daemonic process
            if mode == "on":
                raise RuntimeError(f"targets_process='on': cannot start the targets' process ({e})") from e
            self._worker_failed = True
            return False
        self._worker_checked = False
        if wait:
            try:
                self._worker.ready(wait=True)
            except RuntimeError as e:
                self._worker_lost(e)
        return self._worker is not None

    def _worker_ready(self) -> bool:
        try:
            return self._worker.ready()
        except RuntimeError as e:
            self._worker_lost(e)
            return False

    def _worker_lost(self, error: RuntimeError) -> None:
        """The process failed or exited: "on" says so, "auto" goes on with the thread."""
        self._drop_worker()
        if self.config.targets_process == "on":
            raise error

    def _worker_result(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """The process's targets of ``batch``; the first are checked against this process's own."""
        try:
            target, x = self._worker.result()
        except RuntimeError as e:
            self._worker_lost(e)
            return self._prepare(batch)
        if self._worker_checked:
            if self._worker.last_clipped is not None:            # the process counts one batch in CLIPPED_EVERY
                self.clipped += torch.as_tensor(self._worker.last_clipped, dtype=torch.float64)
                self.clipped_rows += self.agent.n_learners * len(batch.t)
            return target, x
        own_target, own_x = self._prepare(batch)
        if torch.equal(own_target, target) and torch.equal(own_x, x):
            self._worker_checked = True
            return target, x
        self._drop_worker()                           # it rebuilt a different agent: keep the thread
        if self.config.targets_process == "on":
            raise RuntimeError("targets_process='on': the targets' process computes other targets than the trainer "
                               "(an agent that its JSON description does not rebuild)")
        return own_target, own_x

    def _drop_worker(self) -> None:
        if self._worker is not None:
            self._worker.close()
        self._worker, self._worker_failed = None, True

    def close(self) -> None:
        """Stop the targets' process and thread, if any (the trainer can go on: it then uses a thread)."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def _prepare(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """What a gradient step needs before it touches the online network: targets and input features."""
        return self.targets(batch), self.agent.features(batch.obs, batch.accrued, batch.t, batch.theta)

    def update(self, batch: Batch) -> UpdateStats:
        """Algorithm 3 for all M learners at once on one shared batch."""
        return self._learn(batch, self.targets(batch))

    def _learn(self, batch: Batch, target: torch.Tensor, soft_update: bool = True,
               x: torch.Tensor | None = None) -> UpdateStats:
        """The cross-entropy step towards ``target`` (and, unless told not to, the soft target update);
        ``x``: the batch's network input, if already computed. A particle agent takes the MMD step instead."""
        agent = self.agent
        if x is None:
            x = agent.features(batch.obs, batch.accrued, batch.t, batch.theta)
        a = torch.as_tensor(batch.actions)
        if agent.particle_based:
            return self._learn_particles(batch, target, x, a, soft_update)
        if self.taken_action_logits:
            logits_a = agent.network.forward_actions(x, a)                            # [M, B, K]
        else:
            logits = agent.network(x)                                                 # [M, B, A, K]
            M, B, A, K = logits.shape
            # rows b * A + a_b of the [M, B * A, K] logits (index_select: its gradient is a row-wise add)
            logits_a = logits.reshape(M, B * A, K).index_select(1, torch.arange(B) * A + a)
        ce = -(target * torch.log_softmax(logits_a, dim=-1)).sum(-1)                 # [M, B]
        return self._step(batch, ce, soft_update)

    def _learn_particles(self, batch: Batch, target: torch.Tensor, x: torch.Tensor, a: torch.Tensor,
                         soft_update: bool) -> UpdateStats:
        """The MMD step of a particle agent: its taken actions' points towards the target points, both on the
        support's scale (:func:`~mocdqn.learn.particles.mmd_loss`)."""
        agent = self.agent
        if self.taken_action_logits:
            raw = agent.network.forward_actions(x, a)                                 # [M, B, N d]
        else:
            out = agent.network(x)                                                    # [M, B, A, N d]
            M, B, A, W = out.shape
            raw = out.reshape(M, B * A, W).index_select(1, torch.arange(B) * A + a)
        N, d = agent.n_particles, agent.task.n_objectives
        pred = raw.reshape(*raw.shape[:2], N, d)                                      # outputs: returns / scale
        goal = target.reshape(*target.shape[:2], N, d) / agent.return_scale
        loss = particles.mmd_loss(pred, goal, self.config.particle_kernel)           # [M, B]
        return self._step(batch, loss, soft_update)

    def _step(self, batch: Batch, ce: torch.Tensor, soft_update: bool) -> UpdateStats:
        """Minimise the per-sample losses ``ce [M, B]`` (importance-weighted with prioritised replay)."""
        cfg = self.config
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
        if soft_update:
            self._soft_update(cfg.tau)
        self.gradient_steps += 1
        return UpdateStats(loss_per.detach().numpy(), norms)

    def sample(self, step: int) -> Batch:
        """One shared batch: uniform, or prioritised with the importance exponent annealed to 1.

        For a conditioned agent a fraction ``theta_relabel_fraction`` of the batch takes a fresh theta
        drawn from the ranges (the dynamics do not depend on theta, so every transition is one of every
        theta-greedy policy's MDP); the rest keep their episode's behaviour theta."""
        cfg = self.config
        if isinstance(self.replay, PrioritizedReplayBuffer):
            frac = min(1.0, step / max(1, self.total_steps))
            beta = cfg.priority_correction + frac * (1.0 - cfg.priority_correction)
            idx, weights = self.replay.draw(cfg.batch_size, self.rng, beta)
            batch = self.replay.sample(cfg.batch_size, self.rng, cfg.relabel_fraction, idx=idx, weights=weights)
        else:
            batch = self.replay.sample(cfg.batch_size, self.rng, cfg.relabel_fraction)
        if self.conditioning is not None and cfg.theta_relabel_fraction > 0:
            fresh = self.rng.random(len(batch.actions)) < cfg.theta_relabel_fraction
            theta = np.where(fresh[:, None], self.conditioning.sample(self.rng, len(batch.actions)), batch.theta)
            batch = dataclasses.replace(batch, theta=theta)
        return batch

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
        M = grads[0].shape[0]
        # one fused reduction per parameter (no squared copy of the gradient); one call for one learner
        if M == 1:
            norms = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads)))[None]
        else:
            norms = torch.linalg.vector_norm(
                torch.stack([torch.linalg.vector_norm(g.reshape(M, -1), dim=1) for g in grads]), dim=0)  # [M]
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
        # new episodes, from environments seeded by the step so that a resume is reproducible
        for i, env in enumerate(self.envs):
            self._obs[i] = np.asarray(env.reset(seed=self.seed + 1_000_003 * (step + 1) + 7_919 * i)[0], dtype=np.float32)
        self._accrued[:] = 0.0
        self._t[:] = 0
        self._repeat_action[:], self._repeat_left[:] = 0, 0
        if self._theta is not None:
            self._theta = self.conditioning.sample(self.rng, self.n_envs)

    # ----------------------------------------------------------------- loop
    def run(self, steps: int, *, on_step: Callable[[int, Trainer], None] | None = None,
            on_eval: Callable[[int, list[Any], Trainer], None] | None = None,
            on_episode: Callable[[int, dict], None] | None = None, start: int = 0,
            evaluate_at_end: bool = True) -> list[Any]:
        """Train for ``steps`` environment steps (counting from ``start``); every ``eval_every`` steps (and
        at the end) call the ``evaluate`` callback, if any, and ``on_eval`` with what it returned.

        The ``n_envs`` environments step in lockstep, so one pass of the loop is up to ``n_envs``
        environment steps (fewer where that lands exactly on an evaluation or the end); after it,
        one gradient step per ``train_frequency`` environment steps that passed (``gradient_steps``
        each time), as with one environment. ``on_step(step, trainer)`` is called after every pass
        with the environment steps so far.
        """
        cfg = self.config
        self.total_steps = start + steps
        end = start + steps
        self.start_target_process(steps)          # started now, it is ready by the first gradient steps
        last: list[Any] = []
        step = start
        while step < end:
            # up to n_envs steps, stopping at the next evaluation and at the end
            next_eval = (step // cfg.eval_every + 1) * cfg.eval_every
            count = min(self.n_envs, end - step, next_eval - step) if self.evaluate is not None else min(self.n_envs, end - step)
            infos = self.env_step(step + 1, count)
            before, step = step, step + count
            if on_episode is not None:
                for info in infos:
                    on_episode(step, info)
            updates = _multiples(max(before, cfg.learning_starts), step, cfg.train_frequency)
            if updates:
                self._set_learning_rate(step)
                for _ in range(updates * cfg.gradient_steps):
                    self.last_stats = self.update_overlapped(step) if self.overlapping else self.update(self.sample(step))
            self.agent.steps = step
            if on_step is not None:
                on_step(step, self)
            final = step == end
            if self.evaluate is not None and (step % cfg.eval_every == 0 or (final and evaluate_at_end)):
                last = self.evaluate(self.agent)
                if on_eval is not None:
                    on_eval(step, last, self)
        return last


def _multiples(after: int, upto: int, every: int) -> int:
    """How many multiples of ``every`` lie in ``(after, upto]``."""
    return max(0, upto // every - after // every)


def new_agent(task, utilities: Sequence, config: Config, support: Support | None = None, seed: int = 0,
              algorithm: str | None = None, conditioning=None) -> Agent:
    """A fresh agent: one learner per utility, or with ``conditioning`` (a
    :class:`~mocdqn.utilities.Conditioning` or its spec) one network conditioned on its ranges."""
    if support is None:
        base = task.default_support()
        support = Support(**(particles.support_box(base) if config.representation == "particles" else base))
    return Agent(task, support, list(utilities), config, seed=seed, algorithm=algorithm, conditioning=conditioning)
