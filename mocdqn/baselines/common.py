r"""What the three ESR baselines share: input features, a seeded MLP, masking, clean evaluation.

Conventions are MO-CDQN's (``mocdqn.evaluation``): at time t the accrued return is
:math:`G_{acc,t} = \sum_{k<t} \gamma^k r_k`, the episode return is :math:`G = G_{acc,T}`, and
the ESR of a policy is the mean of :math:`u(G)` over episodes on a fresh environment.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import torch

from ..envs import Task
from ..evaluation import Policy
from ..utilities import Utility

#: ``act(obs, accrued float64 [d], t) -> action``: a policy as evaluation sees it.
ActFn = Callable[[Any, np.ndarray, int], int]


class Learner(Protocol):
    """A baseline being trained: one environment step (and whatever updates it triggers) per call."""

    policy: Policy

    def env_step(self) -> dict | None: ...


# ---------------------------------------------------------------------------------------- validation
def check_int(owner: str, name: str, value: Any, lo: int = 1) -> None:
    """Raise ValueError unless ``value`` is a whole number ``>= lo``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ValueError(f"{owner}.{name}: must be a whole number >= {lo}, got {value!r}")


# ------------------------------------------------------------------------------------------ features
def return_scale(task: Task) -> torch.Tensor:
    """float32 ``[d]``: the magnitude of the task's default grid per objective (accrued returns enter
    networks divided by it, as in :class:`mocdqn.Agent`)."""
    s = task.default_support()
    return torch.tensor([max(abs(lo), abs(hi), 1e-6) for lo, hi in zip(s["v_min"], s["v_max"])], dtype=torch.float32)


def n_inputs(task: Task) -> int:
    """Width of :func:`features`: one-hot state, accrued return, t / horizon."""
    return task.n_features + task.n_objectives + 1


def features(task: Task, obs: np.ndarray, accrued: np.ndarray, t: np.ndarray, scale: torch.Tensor) -> torch.Tensor:
    """Network input ``[B, n_features + d + 1]`` from ``obs [B, ...]``, ``accrued [B, d]``, ``t [B]``."""
    enc = torch.as_tensor(task.encode_batch(np.asarray(obs)), dtype=torch.float32)
    acc = torch.as_tensor(np.asarray(accrued, dtype=np.float32)).reshape(len(enc), -1) / scale
    tt = torch.as_tensor(np.asarray(t, dtype=np.float32)).reshape(-1, 1) / float(task.horizon)
    return torch.cat([enc, acc, tt], dim=1)


def legal_mask(task: Task, obs: np.ndarray) -> torch.Tensor | None:
    """bool ``[B, A]`` legal actions at ``obs [B, ...]``, or None when the task has no action mask."""
    return torch.as_tensor(task.legal_actions(np.asarray(obs))) if task.has_action_mask else None


def masked_logits(logits: torch.Tensor, legal: torch.Tensor | None) -> torch.Tensor:
    """``logits [B, A]`` with ``-inf`` at illegal actions (``legal [B, A]``; None: all legal)."""
    return logits if legal is None else logits.masked_fill(~legal, float("-inf"))


def mlp(n_in: int, hidden: Sequence[int], n_out: int, generator: torch.Generator) -> torch.nn.Sequential:
    """ReLU MLP whose weights are drawn from ``generator`` (PyTorch's default uniform(+-1/sqrt(fan_in)))."""
    layers: list[torch.nn.Module] = []
    widths = [n_in, *hidden, n_out]
    for i, (a, b) in enumerate(itertools.pairwise(widths)):
        lin = torch.nn.Linear(a, b)
        bound = 1.0 / math.sqrt(a)
        with torch.no_grad():
            lin.weight.copy_((torch.rand(b, a, generator=generator) * 2 - 1) * bound)
            lin.bias.copy_((torch.rand(b, generator=generator) * 2 - 1) * bound)
        layers.append(lin)
        if i < len(widths) - 2:
            layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


def sample_action(probs: torch.Tensor, rng: np.random.Generator) -> int:
    """One draw from ``probs [A]`` (inverse CDF with a numpy generator, so seeds stay explicit)."""
    cdf = probs.double().cumsum(0).numpy()
    return int(min(np.searchsorted(cdf, rng.random() * cdf[-1], side="right"), len(cdf) - 1))


# ---------------------------------------------------------------------------------------- evaluation
def run_policy(task: Task, act: ActFn, episodes: int, seed: int) -> np.ndarray:
    """Discounted episode returns ``[episodes, d]`` of ``act`` on a fresh environment
    (``acc += gamma**t * r``, as :func:`mocdqn.evaluation.run_episodes`)."""
    env = task.make_env()
    gamma = np.asarray(task.gamma, dtype=np.float64)
    out = np.zeros((episodes, task.n_objectives))
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        acc = np.zeros(task.n_objectives)
        t, done = 0, False
        while not done:
            a = int(act(obs, acc.copy(), t))
            obs, r, terminated, truncated, _ = env.step(a)
            acc = acc + gamma ** t * np.asarray(r, dtype=np.float64)
            t += 1
            done = bool(terminated or truncated)
        out[ep] = acc
    env.close()
    return out


def evaluate_policy(task: Task, act: ActFn, utility: Utility, episodes: int, seed: int) -> tuple[float, tuple[float, ...]]:
    """``(ESR, mean return)``: the mean of ``u(G)`` and of ``G`` over ``episodes`` clean episodes."""
    returns = run_policy(task, act, episodes, seed)
    esr = float(utility(torch.as_tensor(returns, dtype=torch.float64)).mean())
    return esr, tuple(float(x) for x in returns.mean(0))


class ActorPolicy:
    """A softmax policy network ``pi(a | s, G_acc, t)`` over the task's legal actions (EUPG's and MOCAC's actor)."""

    n_learners = 1

    def __init__(self, task: Task, hidden: Sequence[int], generator: torch.Generator):
        self.task = task
        self.scale = return_scale(task)
        self.network = mlp(n_inputs(task), hidden, task.n_actions, generator)

    def logits(self, obs: np.ndarray, accrued: np.ndarray, t: np.ndarray) -> torch.Tensor:
        """Masked logits ``[B, A]`` (illegal actions ``-inf``) at ``obs [B, ...]``, ``accrued [B, d]``, ``t [B]``."""
        x = features(self.task, obs, accrued, t, self.scale)
        return masked_logits(self.network(x), legal_mask(self.task, obs))

    def probs(self, obs: Any, accrued: np.ndarray | None = None, t: int = 0) -> np.ndarray:
        """float64 ``[A]``: the action probabilities at one decision point."""
        acc = np.zeros(self.task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64)
        with torch.no_grad():
            return torch.softmax(self.logits(np.asarray(obs)[None], acc[None], np.array([t])), -1)[0].double().numpy()

    def act(self, obs: Any, accrued: np.ndarray | None = None, t: int = 0, greedy: bool = True,
            rng: np.random.Generator | None = None, *, learner: int = 0) -> int:
        """The most probable action (ties: the first), or a draw from ``rng`` when ``greedy`` is False
        (``learner``: always 0, a baseline is one policy, as `mocdqn.evaluation.Policy` says)."""
        p = self.probs(obs, accrued, t)
        if greedy:
            return int(np.argmax(p))
        if rng is None:
            raise ValueError("rng: a numpy Generator is needed to sample (greedy=False)")
        return sample_action(torch.as_tensor(p), rng)
