"""Walks through a task's exact model under a given decision rule: the greedy path and rollout, the
lockstep walk that decides many rollouts at once, the tree of every outcome, and the true
distribution a critic estimates.

Everything here takes plain values and a decision function, never an agent or a cache:

- ``decide(state, accrued [d], t) -> action`` for one decision point;
- ``decide_batch(states, accrued [B, d], t [B]) -> actions`` for many at once;
- a memo (any mutable mapping) from :func:`point_key` to an action, where walks that meet share
  their decisions.

Stochastic transitions on a path follow their most probable successor (:func:`most_probable`,
ties: the first), as the oracle's trajectory does.
"""
from __future__ import annotations

from collections.abc import Callable, Hashable, MutableMapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..core import Support, project_points
from ..envs import Task
from ..envs.task import State, Transition

Decide = Callable[[State, np.ndarray, int], int]
DecideBatch = Callable[[list, np.ndarray, np.ndarray], Sequence[int]]

#: Accrued returns are compared after rounding to this many decimals (float noise of discounting).
DECIMALS = 9


def accrued_key(accrued, decimals: int = DECIMALS) -> tuple[float, ...]:
    """A return vector (a sequence or 1-d array) as a hashable key: rounded, and -0.0 made 0.0."""
    return tuple(round(float(x), decimals) + 0.0 for x in accrued)


def point_key(state, accrued, t: int) -> tuple:
    """A decision point ``(state, accrued, t)`` as a hashable key."""
    return (tuple(int(x) for x in state), accrued_key(accrued), int(t))


def most_probable(outcomes: Sequence[Transition]) -> Transition:
    """The successor a path follows: the most probable outcome (ties: the first). Any tuples whose first
    entry is the probability will do (the model's transitions, the oracle's edges)."""
    return max(outcomes, key=lambda o: o[0])


@dataclass(frozen=True)
class PathStep:
    """One decision on a path: where, with what accrued return, which action, what came of it."""

    state: State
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


@dataclass(frozen=True)
class Walk:
    """A path through the model: its steps, the state it ends in and the episode's return there."""

    steps: tuple[PathStep, ...]
    final_state: State
    final_return: np.ndarray      # float64 [d]: accrued + the discounted rewards of the steps

    def to_json(self) -> dict:
        """``{"steps": [{"state", "action", "reward", "accrued", "t"}], "return", "final_state"}``."""
        return {"steps": [{"state": list(s.state), "action": s.action, "reward": list(s.reward),
                           "accrued": list(s.accrued), "t": s.t} for s in self.steps],
                "return": self.final_return.tolist(), "final_state": list(self.final_state)}


def walk(task: Task, decide: Decide, state=None, accrued=None, t: int = 0) -> Walk:
    """The path that ``decide`` takes from ``(state, accrued, t)`` (default: the start, 0, 0) through the
    model, following the most probable successor, until the episode ends (a terminal transition or
    state, or the horizon)."""
    gamma = np.asarray(task.gamma, dtype=np.float64)
    state = task.initial_state() if state is None else tuple(int(x) for x in state)
    acc = np.zeros(task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64).copy()
    terminal = task.graph().terminal
    steps: list[PathStep] = []
    while t < task.horizon and state not in terminal:
        a = int(decide(state, acc, t))
        prob, nxt, reward, ended = most_probable(task.transitions(state, a))
        reward = np.asarray(reward, dtype=np.float64)
        steps.append(PathStep(state, np.asarray(task.observation(state)), tuple(acc.tolist()), t, a,
                              tuple(reward.tolist()), float(prob)))
        acc = acc + gamma ** t * reward
        state = nxt
        t += 1
        if ended:
            break
    return Walk(tuple(steps), state, acc)


def memoised(decide_batch: DecideBatch, memo: MutableMapping, prefix: tuple = ()) -> Decide:
    """``decide`` for one point that reads ``memo[prefix + point_key(...)]`` first and stores what it asks."""
    def decide(state, accrued, t):
        key = prefix + point_key(state, accrued, t)
        a = memo.get(key)
        if a is None:
            a = memo[key] = int(decide_batch([tuple(state)], np.asarray(accrued, dtype=np.float64)[None],
                                             np.array([t]))[0])
        return a
    return decide


def prefetch(task: Task, decide_batch: DecideBatch, starts, memo: MutableMapping, prefix: tuple = (),
             batch: int = 256) -> int:
    """Decide whole walks from many ``starts [(state, accrued, t)]`` at once, in lockstep, into ``memo``.

    Every step asks ``decide_batch`` once for all walks still going that the memo does not know yet
    (in chunks of ``batch`` rows) instead of once per walk and step, so that the walks of every state a
    page lists then cost look-ups. Walks follow :func:`most_probable`, as :func:`walk` does. Returns the
    number of rows decided.
    """
    gamma = np.asarray(task.gamma, dtype=np.float64)
    terminal = task.graph().terminal
    walks: dict[tuple, tuple] = {}
    for state, acc, t in starts:
        acc = np.asarray(acc, dtype=np.float64)
        walks.setdefault(prefix + point_key(state, acc, t), (tuple(state), acc, int(t)))
    rows = 0
    while walks:
        walks = {k: w for k, w in walks.items() if w[2] < task.horizon and w[0] not in terminal}
        need = [(k, w) for k, w in walks.items() if memo.get(k) is None]
        for lo in range(0, len(need), batch):
            chunk = need[lo:lo + batch]
            actions = decide_batch([w[0] for _, w in chunk], np.stack([w[1] for _, w in chunk]),
                                   np.array([w[2] for _, w in chunk]))
            for (k, _), a in zip(chunk, actions):
                memo[k] = int(a)
            rows += len(chunk)
        following: dict[tuple, tuple] = {}
        for k, (state, acc, t) in walks.items():
            _, nxt, reward, ended = most_probable(task.transitions(state, memo[k]))
            if ended:
                continue
            acc2 = acc + gamma ** t * np.asarray(reward, dtype=np.float64)
            following.setdefault(prefix + point_key(nxt, acc2, t + 1), (nxt, acc2, t + 1))
        walks = following
    return rows


def shortest_path_conditions(task: Task) -> dict[Hashable, tuple[list[float], int]]:
    """state -> ``(accrued, t)`` along a shortest path from the start (the model graph's first paths)."""
    graph = task.graph()
    gamma = np.asarray(task.gamma, dtype=float)
    out = {}
    for s in graph.states:
        chain = []
        cur = s
        while graph.parent.get(cur) is not None:
            prev, _, r = graph.parent[cur]
            chain.append(r)
            cur = prev
        chain.reverse()
        acc = np.zeros(task.n_objectives)
        for t, r in enumerate(chain):
            acc = acc + gamma ** t * r
        out[s] = (acc.tolist(), len(chain))
    return out


#: Outcome nodes `outcomes` walks at most before it gives up (None): the shipped tasks need one path
#: (deterministic DST and Fruit-Tree) or a handful of nodes (the toy).
MAX_OUTCOME_NODES = 20_000


def outcomes(task: Task, decide: Decide, state, accrued=None, t: int = 0, *, first_action: int | None = None,
             max_nodes: int = MAX_OUTCOME_NODES) -> tuple[np.ndarray, np.ndarray] | None:
    """Every outcome of the policy ``decide`` from a non-terminal (state, accrued, t), through the model:
    ``(probabilities [N], episode returns [N, d])``, ``first_action`` taken first if given. None when
    the outcome tree exceeds ``max_nodes``."""
    gamma = np.asarray(task.gamma, dtype=np.float64)
    acc0 = np.zeros(task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64)
    frontier = [(1.0, state, acc0, int(t))]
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


def policy_value(task: Task, decide: Decide, utility, state, accrued=None, t: int = 0) -> float | None:
    """E[u(G)] of the policy ``decide`` from (state, accrued, t), exactly, over every outcome of the model;
    None when the outcome tree is too large."""
    found = outcomes(task, decide, state, accrued, t)
    if found is None:
        return None
    probs, returns = found
    return float(np.dot(probs, utility(torch.as_tensor(returns, dtype=torch.float64)).numpy()))


def future_distribution(task: Task, decide: Decide, state, action: int, accrued=None, t: int = 0
                        ) -> tuple[np.ndarray, np.ndarray] | None:
    """The exact distribution of the future return Z(s, a) under ``decide`` after ``action``:
    ``(points [N, d] future returns z, probabilities [N])``, duplicates merged; the episode's return
    is accrued + gamma^t z. None when the outcome tree is too large."""
    acc = np.zeros(task.n_objectives) if accrued is None else np.asarray(accrued, dtype=np.float64)
    found = outcomes(task, decide, state, acc, t, first_action=action)
    if found is None:
        return None
    probs, returns = found
    future = (returns - acc[None]) / (np.asarray(task.gamma, dtype=np.float64) ** t)[None]
    merged: dict = {}
    for p, z in zip(probs, future):
        key = accrued_key(z)
        merged[key] = merged.get(key, 0.0) + float(p)
    return np.asarray(list(merged), dtype=np.float64), np.asarray(list(merged.values()), dtype=np.float64)


def total_variation(support: Support, learned: np.ndarray, points: np.ndarray, probs: np.ndarray) -> float:
    """0.5 sum |learned - truth| over the grid: ``learned [K]`` against the point set (``points [N, d]``,
    ``probs [N]``) projected on the same support (multilinear split, as the targets are): 0 when the
    critic is exact, 1 when the two share no mass."""
    truth = project_points(torch.as_tensor(points), torch.as_tensor(probs), support).numpy()
    return 0.5 * float(np.abs(truth - np.asarray(learned, dtype=np.float64)).sum())
