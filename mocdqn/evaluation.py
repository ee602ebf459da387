"""Evaluation on a clean environment: ESR of the greedy and the softmax policy vs the exact optimum;
and the exact walks of an agent's greedy policy (:mod:`mocdqn.exact.walks` with the agent deciding)."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from .exact.oracle import exact_optimum, fraction_of_optimum
from .exact.walks import Decide, DecideBatch, PathStep, future_distribution, policy_value, total_variation, walk
from .learn.agent import UNDEFINED_ACTION, Agent, UndefinedGreedyAction, greedy_actions, softmax_policy
from .utilities import utility as make_utility


@dataclass(frozen=True)
class PolicyScore:
    """A policy's ESR on a clean environment: the mean utility of its episode returns, with the Monte-Carlo
    interval ``esr +- ci95`` (1.96 standard errors over the episodes; 0 for one episode of a
    deterministic task, whose one greedy episode is its exact ESR)."""

    policy: str                  # "greedy" or "softmax"
    esr: float                   # mean utility of the episode returns
    mean_return: tuple[float, ...]
    episodes: int
    ci95: float = 0.0            # half-width of the 95 % interval of esr (nan where the utilities are not finite)

    def to_json(self) -> dict:
        return {"policy": self.policy, "esr": self.esr, "ci95": self.ci95, "mean_return": list(self.mean_return),
                "episodes": self.episodes}


@dataclass(frozen=True)
class Evaluation:
    """One learner's policy scored on a clean environment at one step of training, against the exact
    optimum of its utility where the task has an exact model (``optimum`` None where it has none: the
    fractions are then None too): what MO-CDQN and every baseline report alike."""

    learner: int                 # the learner (of a conditioned agent: the index of the probe utility scored)
    utility: str                 # compact spec
    optimum: float | None
    greedy: PolicyScore
    softmax: PolicyScore | None = None   # the baselines score their greedy policy only
    steps: int = 0

    @property
    def fraction_greedy(self) -> float | None:
        return None if self.optimum is None else fraction_of_optimum(self.greedy.esr, self.optimum)

    @property
    def fraction_softmax(self) -> float | None:
        if self.softmax is None or self.optimum is None:
            return None
        return fraction_of_optimum(self.softmax.esr, self.optimum)

    def describe(self) -> str:
        """One line: "greedy ESR x, softmax ESR y, optimum o, fraction f", or on a task without an exact model
        the Monte-Carlo ESRs with their 95 % intervals."""
        if self.optimum is None:
            def mc(score: PolicyScore) -> str:
                return f"{score.esr:.4f} +- {score.ci95:.4f} ({score.episodes} episodes)" if score.episodes > 1 else f"{score.esr:.4f}"
            soft = "" if self.softmax is None else f", softmax ESR {mc(self.softmax)}"
            return f"greedy ESR {mc(self.greedy)}{soft}; no exact model: Monte-Carlo"
        soft = "" if self.softmax is None else f", softmax ESR {self.softmax.esr:.4f}"
        return f"greedy ESR {self.greedy.esr:.4f}{soft}, optimum {self.optimum:.4f}, fraction {self.fraction_greedy:.4f}"

    def to_json(self) -> dict:
        return {"steps": self.steps, "learner": self.learner, "utility": self.utility, "optimum": self.optimum,
                "greedy": self.greedy.to_json(), "softmax": None if self.softmax is None else self.softmax.to_json(),
                "fraction_greedy": self.fraction_greedy, "fraction_softmax": self.fraction_softmax}

    def curve_row(self) -> dict:
        """The row of a learning curve: ``{"steps", "learner", "utility", "greedy_esr", "optimum", "fraction"}``."""
        return {"steps": self.steps, "learner": self.learner, "utility": self.utility, "greedy_esr": self.greedy.esr,
                "optimum": self.optimum, "fraction": self.fraction_greedy}


class Policy(Protocol):
    """A trained policy as evaluation sees it: an MO-CDQN agent or a baseline's policy."""

    n_learners: int

    def act(self, obs: Any, accrued: np.ndarray | None = None, t: int = 0, greedy: bool = True, *,
            learner: int = 0) -> int: ...


@dataclass
class TrainResult:
    """What a training run returns, for MO-CDQN and the baselines alike.

    ``policy`` is the trained :class:`~mocdqn.learn.agent.Agent` (MO-CDQN) or the baseline's policy;
    ``history`` every evaluation made during training, in order (each with its step).
    """

    policy: Policy
    history: list[Evaluation]
    interrupted: bool
    wall_clock_s: float
    directory: Path | None = None
    #: MO-CDQN: ``[d, 2]``, the fraction of the Bellman targets' mass that fell below / above the support per
    #: objective in the run's last 1000 steps (:meth:`~mocdqn.learn.trainer.Trainer.clipped_fraction`; early
    #: on, an untrained network's targets spread over the whole grid, so they clip on any support); None for
    #: a baseline
    clipped: np.ndarray | None = None

    def clipped_warning(self, names) -> str | None:
        """A sentence naming the objectives whose targets fell off the grid (more than 0.1 % of their mass), or None."""
        if self.clipped is None:
            return None
        parts = [f"{name}: {100 * self.clipped[j, 0]:.2g} % below v_min, {100 * self.clipped[j, 1]:.2g} % above v_max"
                 for j, name in enumerate(names) if self.clipped[j].max() > 1e-3]
        if not parts:
            return None
        return ("support: the Bellman targets fell off the grid (" + "; ".join(parts) +
                "); the support is too small for these returns: widen it with --v-min/--v-max")

    @property
    def agent(self) -> Agent:
        """The trained MO-CDQN agent (the policy of an MO-CDQN run)."""
        return self.policy

    @property
    def evaluations(self) -> list[Evaluation]:
        """The last evaluation of every learner."""
        if not self.history:
            return []
        last = self.history[-1].steps
        return [e for e in self.history if e.steps == last]


def run_episodes(agent: Agent, learner: int, episodes: int, greedy: bool, seed: int, utility=None) -> np.ndarray:
    """Discounted episode returns ``[episodes, d]`` of one learner's policy on a fresh environment (a
    conditioned agent's: the policy conditioned on ``utility``). The greedy policy raises
    `UndefinedGreedyAction` where no legal action has a finite expected utility (`greedy_actions`)."""
    us = None if utility is None else [utility]
    env = agent.task.make_env()
    rng = np.random.default_rng(seed)
    gamma = np.asarray(agent.task.gamma, dtype=np.float64)
    out = np.zeros((episodes, agent.task.n_objectives))
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        acc = np.zeros(agent.task.n_objectives)
        t = 0
        done = False
        while not done:
            if us is None:
                q = agent.scores(np.asarray(obs)[None], acc[None], np.array([t]), utilities=None)[learner, 0]
            else:
                q = agent.scores(np.asarray(obs)[None], acc[None], np.array([t]), utilities=us, learner=learner)[0]
            if greedy:
                a = int(greedy_actions(q))
                if a == UNDEFINED_ACTION:
                    raise UndefinedGreedyAction(f"utility: no legal action has a finite expected utility at t = {t} of "
                                                f"episode {ep}; the greedy policy is undefined there")
            else:
                pi = softmax_policy(q, agent.config.temperature, 0.0).double().numpy()
                a = int(rng.choice(len(pi), p=pi / pi.sum()))
            obs, r, terminated, truncated, _ = env.step(a)
            acc = acc + gamma ** t * np.asarray(r, dtype=np.float64)
            t += 1
            done = terminated or truncated
        out[ep] = acc
    env.close()
    return out


def score_returns(agent: Agent, learner: int, returns: np.ndarray, policy: str, utility=None) -> PolicyScore:
    u = agent.utilities[learner] if utility is None else utility
    return score_values(u, returns, policy)


def score_values(u, returns: np.ndarray, policy: str) -> PolicyScore:
    """The ESR of episode returns ``[n, d]`` under ``u``, with its 95 % Monte-Carlo interval."""
    values = u(torch.as_tensor(returns, dtype=torch.float64)).numpy()
    n = len(values)
    ci = 0.0
    if n > 1:
        ci = float(1.96 * values.std(ddof=1) / math.sqrt(n)) if np.all(np.isfinite(values)) else math.nan
    return PolicyScore(policy, float(values.mean()), tuple(float(x) for x in returns.mean(0)), n, ci)


@lru_cache(maxsize=256)
def cached_optimum(task, utility):
    """The exact optimum is a pure function of (task, utility): compute it once per pair (None: the task
    has no exact model)."""
    if not task.has_exact_model:
        return None
    return exact_optimum(task, utility)


def evaluate(agent: Agent, learner: int = 0, episodes: int = 10, seed: int = 10_000, utility=None,
             label: int | None = None) -> Evaluation:
    """Greedy and softmax ESR of one learner, with the exact optimum of its utility (or, with ``utility``,
    of the learner's policy for that utility: a conditioned agent's policy conditioned on it).
    ``label`` replaces the learner index in the result (a conditioned agent's probe index).

    A deterministic task (as it declares) needs one greedy episode; a stochastic one ``episodes`` of
    each policy. A task without an exact model gets no optimum: its scores are Monte-Carlo, with their
    95 % intervals (`PolicyScore.ci95`)."""
    u = agent.utilities[learner] if utility is None else make_utility(utility, agent.task.n_objectives)
    opt = cached_optimum(agent.task, u)
    given = None if utility is None else u
    n_greedy = 1 if agent.task.deterministic else episodes
    greedy = score_returns(agent, learner, run_episodes(agent, learner, n_greedy, True, seed, given), "greedy", u)
    soft = score_returns(agent, learner, run_episodes(agent, learner, episodes, False, seed + 7919, given), "softmax", u)
    return Evaluation(learner if label is None else label, u.spec, None if opt is None else float(opt.value), greedy,
                      soft, steps=agent.steps)


def learner_evaluations(episodes: int, seed: int) -> Callable[[Agent], list[Evaluation]]:
    """The trainer's ``evaluate`` callback: every learner, ``episodes`` episodes, seeds from ``10_000 + seed``;
    a conditioned agent at each of its conditioning's probe utilities (:meth:`Conditioning.probes`)."""
    def run(agent: Agent) -> list[Evaluation]:
        if agent.conditioning is not None:
            return [evaluate(agent, 0, episodes, seed=10_000 + seed, utility=u, label=j)
                    for j, u in enumerate(agent.conditioning.probes())]
        return [evaluate(agent, m, episodes, seed=10_000 + seed) for m in range(agent.n_learners)]
    return run


# ---- the agent's greedy policy through the exact model ------------------------------------------


def decider(agent: Agent, utility=None, learner: int = 0) -> DecideBatch:
    """``decide_batch(states, accrued [B, d], t [B]) -> actions``: learner ``learner``'s ESR-greedy actions
    scored by ``utility`` (default: its own), exactly as :meth:`Agent.return_distribution` picks them
    (same float32 network and translated atoms, the first best legal action of finite E[u]: `greedy_actions`).
    Raises `UndefinedGreedyAction`, naming the state, where no legal action has a finite E[u]: a walk of the
    greedy policy does not go on with an arbitrary action."""
    task = agent.task
    us = [agent.utilities[learner] if utility is None else utility]

    def decide_batch(states, accrued, t):
        obs = np.stack([np.asarray(task.observation(s)) for s in states])
        actions = greedy_actions(agent.scores(obs, accrued, np.asarray(t), utilities=us, learner=learner)).tolist()
        if UNDEFINED_ACTION in actions:
            k = actions.index(UNDEFINED_ACTION)
            raise UndefinedGreedyAction(
                f"utility: {us[0].spec} has no finite expected utility for any legal action at state "
                f"{task.label(tuple(states[k]))} (t = {int(np.asarray(t)[k])}): the greedy policy is undefined there")
        return actions
    return decide_batch


def one_by_one(decide_batch: DecideBatch) -> Decide:
    """A one-point ``decide`` from a ``decide_batch``."""
    return lambda s, acc, k: int(decide_batch([s], np.asarray(acc, dtype=np.float64)[None], np.array([k]))[0])


def greedy_path(agent: Agent, utility=None, learner: int | None = None) -> list[PathStep]:
    """The ESR-greedy rollout from the start state through the task's exact model.

    The learner answering for ``utility`` (:meth:`Agent.resolve`) decides; stochastic transitions follow
    their most probable successor (ties: the first), as the oracle's trajectory does; the accrued
    return and time along the path are the ones the agent conditions on.
    """
    idx, u, _ = agent.resolve(utility, learner)
    return list(walk(agent.task, one_by_one(decider(agent, u, idx))).steps)


def exact_greedy_esr(agent: Agent, state, accrued=None, t: int = 0, *, utility=None, learner: int = 0,
                     decide: Decide | None = None) -> float | None:
    """E[u(G)] of the learner's greedy policy from (state, accrued, t), exactly, over every outcome of the
    model (``utility`` both scores the actions and the returns; default: the learner's). Compare it with
    `Oracle.value` at the same point. ``decide`` replaces the greedy choice (say, a memoised one). None
    when the outcome tree is too large."""
    u = agent.utilities[learner] if utility is None else utility
    decide = decide or one_by_one(decider(agent, u, learner))
    return policy_value(agent.task, decide, u, state, accrued, t)


def true_return_distribution(agent: Agent, state, action: int, accrued=None, t: int = 0, *, learner: int = 0,
                             decide: Decide | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The exact distribution of the future return Z(s, a) that the learner's critic estimates: take
    ``action``, then follow the learner's own greedy policy (under the utility it was trained for, as
    its targets do). ``(points [N, d] future returns z, probabilities [N])``, duplicates merged; the
    episode's return is accrued + gamma^t z. None when the outcome tree is too large."""
    decide = decide or one_by_one(decider(agent, None, learner))
    return future_distribution(agent.task, decide, state, action, accrued, t)


__all__ = ["Evaluation", "PathStep", "Policy", "PolicyScore", "TrainResult", "decider", "evaluate", "exact_greedy_esr", "greedy_path",
           "learner_evaluations", "one_by_one", "total_variation", "true_return_distribution"]
