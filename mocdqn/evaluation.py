"""Evaluation on a clean environment: ESR of the greedy and the softmax policy vs the exact optimum."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from .agent import Agent, softmax_policy
from .oracle import exact_optimum, fraction_of_optimum


@dataclass(frozen=True)
class PolicyScore:
    policy: str                  # "greedy" or "softmax"
    esr: float                   # mean utility of the episode returns
    mean_return: tuple[float, ...]
    episodes: int

    def to_json(self) -> dict:
        return {"policy": self.policy, "esr": self.esr, "mean_return": list(self.mean_return), "episodes": self.episodes}


@dataclass(frozen=True)
class Evaluation:
    learner: int
    utility: str                 # compact spec
    optimum: float
    greedy: PolicyScore
    softmax: PolicyScore

    @property
    def fraction_greedy(self) -> float:
        return fraction_of_optimum(self.greedy.esr, self.optimum)

    @property
    def fraction_softmax(self) -> float:
        return fraction_of_optimum(self.softmax.esr, self.optimum)

    def to_json(self) -> dict:
        return {"learner": self.learner, "utility": self.utility, "optimum": self.optimum,
                "greedy": self.greedy.to_json(), "softmax": self.softmax.to_json(),
                "fraction_greedy": self.fraction_greedy, "fraction_softmax": self.fraction_softmax}


def run_episodes(agent: Agent, learner: int, episodes: int, greedy: bool, seed: int) -> np.ndarray:
    """Discounted episode returns ``[episodes, d]`` of one learner's policy on a fresh environment."""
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
            q = agent.scores(np.asarray(obs)[None], acc[None], np.array([t]), utilities=None)[learner, 0]
            if greedy:
                a = int(torch.argmax(q))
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


def score_returns(agent: Agent, learner: int, returns: np.ndarray, policy: str) -> PolicyScore:
    u = agent.utilities[learner]
    values = u(torch.as_tensor(returns, dtype=torch.float64)).numpy()
    return PolicyScore(policy, float(values.mean()), tuple(float(x) for x in returns.mean(0)), len(returns))


@lru_cache(maxsize=256)
def cached_optimum(task, utility):
    """The exact optimum is a pure function of (task, utility): compute it once per pair."""
    return exact_optimum(task, utility)


def evaluate(agent: Agent, learner: int = 0, episodes: int = 10, seed: int = 10_000) -> Evaluation:
    """Greedy and softmax ESR of one learner, with the exact optimum of its utility."""
    opt = cached_optimum(agent.task, agent.utilities[learner])
    # a deterministic environment needs one greedy episode; the toy's stochastic branch needs many
    n_greedy = 1 if agent.task.deterministic else episodes
    greedy = score_returns(agent, learner, run_episodes(agent, learner, n_greedy, True, seed), "greedy")
    soft = score_returns(agent, learner, run_episodes(agent, learner, episodes, False, seed + 7919), "softmax")
    return Evaluation(learner, agent.utilities[learner].spec, float(opt.value), greedy, soft)


@dataclass(frozen=True)
class PathStep:
    """One decision on a greedy path: where, with what accrued return, which action, what came of it."""

    state: object
    obs: np.ndarray
    accrued: tuple[float, ...]
    t: int
    action: int
    reward: tuple[float, ...]
    probability: float          # probability of this successor (1 for deterministic steps)

    def to_json(self) -> dict:
        return {"state": _jsonable(self.state), "obs": np.asarray(self.obs).tolist(), "accrued": list(self.accrued),
                "t": self.t, "action": self.action, "reward": list(self.reward), "probability": self.probability}


def _jsonable(state):
    if isinstance(state, (tuple, list)):
        return [_jsonable(s) for s in state]
    if isinstance(state, (np.integer, np.floating)):
        return state.item()
    return state


def greedy_path(agent: Agent, utility=None, learner: int | None = None) -> list[PathStep]:
    """The ESR-greedy rollout from the start state through the task's exact model.

    Stochastic transitions follow their most probable successor (ties: the first), as
    the oracle's trajectory does; the accrued return and time along the path are the
    ones the agent conditions on.
    """
    task = agent.task
    gamma = np.asarray(task.gamma, dtype=np.float64)
    state = task.initial_state()
    acc = np.zeros(task.n_objectives)
    path: list[PathStep] = []
    for t in range(task.horizon):
        obs = np.asarray(task.observation(state))
        a = agent.return_distribution(obs, acc, t, utility=utility, learner=learner).greedy_action
        outcomes = task.transitions(state, a)
        prob, nxt, reward, terminated = max(outcomes, key=lambda o: o[0])
        reward = np.asarray(reward, dtype=np.float64)
        path.append(PathStep(state, obs, tuple(acc.tolist()), t, a, tuple(reward.tolist()), float(prob)))
        acc = acc + gamma ** t * reward
        state = nxt
        if terminated:
            break
    return path


#: Outcome nodes `greedy_outcomes` walks at most before it gives up (None): the shipped tasks need
#: one path (deterministic DST and Fruit-Tree) or a handful of nodes (the toy).
MAX_OUTCOME_NODES = 20_000


def greedy_outcomes(agent: Agent, state, accrued=None, t: int = 0, *, utility=None, learner: int = 0,
                    first_action: int | None = None, decide: Callable | None = None,
                    max_nodes: int = MAX_OUTCOME_NODES) -> tuple[np.ndarray, np.ndarray] | None:
    """Every outcome of a learner's ESR-greedy policy from a non-terminal (state, accrued, t), through the
    task's exact model: ``(probabilities [N], episode returns [N, d])``, ``first_action`` taken first if given.

    ``utility`` scores the actions (default: the learner's own). ``decide(state, accrued, t) -> action``
    replaces the greedy choice (say, a memoised one); by default it is `Agent.scores`' argmax, the
    action `return_distribution` calls greedy. None when the outcome tree exceeds ``max_nodes``.
    """
    task = agent.task
    gamma = np.asarray(task.gamma, dtype=np.float64)
    u = agent.utilities[learner] if utility is None else utility
    if decide is None:
        def decide(s, acc, k):
            obs = np.asarray(task.observation(s))[None]
            return int(torch.argmax(agent.scores(obs, acc[None], np.array([k]), utilities=[u], learner=learner)[0]))
    frontier = [(1.0, state, np.zeros(task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64), int(t))]
    leaves_p, leaves_g = [], []
    nodes, root = 0, True
    while frontier:
        nodes += len(frontier)
        if nodes > max_nodes:
            return None
        following = []
        for p, s, acc, k in frontier:
            if k >= task.horizon:      # the time limit ends it (a terminal state is only reached by an ended move)
                leaves_p.append(p)
                leaves_g.append(acc)
                continue
            a = int(first_action) if root and first_action is not None else decide(s, acc, k)
            for prob, nxt, reward, ended in task.transitions(s, a):
                nacc = acc + gamma ** k * np.asarray(reward, dtype=np.float64)
                if ended:
                    leaves_p.append(p * prob)
                    leaves_g.append(nacc)
                else:
                    following.append((p * prob, nxt, nacc, k + 1))
        frontier = following
        root = False
    return np.asarray(leaves_p, dtype=np.float64), np.stack(leaves_g)


def exact_greedy_esr(agent: Agent, state, accrued=None, t: int = 0, *, utility=None, learner: int = 0,
                     decide: Callable | None = None) -> float | None:
    """E[u(G)] of the learner's greedy policy from (state, accrued, t), exactly, over every outcome of the
    model (``utility`` both scores the actions and the returns; default: the learner's). Compare it with
    `Oracle.value` at the same point. None when the outcome tree is too large."""
    u = agent.utilities[learner] if utility is None else utility
    outcomes = greedy_outcomes(agent, state, accrued, t, utility=u, learner=learner, decide=decide)
    if outcomes is None:
        return None
    probs, returns = outcomes
    return float(np.dot(probs, u(torch.as_tensor(returns, dtype=torch.float64)).numpy()))


def true_return_distribution(agent: Agent, state, action: int, accrued=None, t: int = 0, *, learner: int = 0,
                             decide: Callable | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The exact distribution of the future return Z(s, a) that the learner's critic estimates: take
    ``action``, then follow the learner's own greedy policy (under the utility it was trained for, as
    its targets do). ``(points [N, d] future returns z, probabilities [N])``, duplicates merged; the
    episode's return is accrued + gamma^t z. None when the outcome tree is too large."""
    task = agent.task
    acc = np.zeros(task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64)
    outcomes = greedy_outcomes(agent, state, acc, t, learner=learner, first_action=action, decide=decide)
    if outcomes is None:
        return None
    probs, returns = outcomes
    future = (returns - acc[None]) / (np.asarray(task.gamma, dtype=np.float64) ** t)[None]
    merged: dict = {}
    for p, z in zip(probs, future):
        key = tuple(round(float(x), 9) + 0.0 for x in z)
        merged[key] = merged.get(key, 0.0) + float(p)
    return np.asarray(list(merged), dtype=np.float64), np.asarray(list(merged.values()), dtype=np.float64)


def total_variation(support, learned: np.ndarray, points: np.ndarray, probs: np.ndarray) -> float:
    """0.5 sum |learned - truth| over the grid: ``learned [K]`` against the point set (``points [N, d]``,
    ``probs [N]``) projected on the same support (multilinear split, as the targets are): 0 when the
    critic is exact, 1 when the two share no mass."""
    from .projection import project_points

    truth = project_points(torch.as_tensor(points), torch.as_tensor(probs), support).numpy()
    return 0.5 * float(np.abs(truth - np.asarray(learned, dtype=np.float64)).sum())
