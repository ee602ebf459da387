"""Exact ESR oracle: expectimax over (state, accrued return, t), the yardstick of every learning test.

Under the Expected Scalarized Return the optimal action depends on what has been collected so far and
on the time step (READING-NOTES item 3), so the value is defined on the tree of (state, acc, t):

    V(s, acc, t) = u(acc)                                                   if the episode has ended
                 = max_a  sum_{s'} p(s' | s, a) V(s', acc + gamma^t r, t + 1)   otherwise

where the episode ends when a transition terminates or when t reaches the task's horizon (truncation),
gamma^t is taken per objective, and acc starts at 0, t at 0 (or at the values a query gives). The
same recursion with min gives the worst ESR over policies, for normalised scores.

Nodes are memoised on (state, acc rounded to `decimals`, t); ended episodes on the rounded acc alone
(their value is u(acc)), and their utilities are evaluated in one batch per query. The memo lives in
an `Oracle` object, one per (task, utility); the module functions build a fresh one per call.

Ties between actions (within a relative 1e-9) go to the lowest action index.
"""

from __future__ import annotations

import json
import math
from collections import OrderedDict, defaultdict
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..envs import Task
from .walks import accrued_key, most_probable

Utility = Callable[[torch.Tensor], torch.Tensor]  # u(returns [..., d]) -> [...], batched
_NodeKey = tuple[Hashable, tuple[float, ...], int]  # (state, rounded accrued return, t)
_Child = tuple[float, bool, Hashable, tuple[float, ...]]  # (prob, ends episode, node or leaf key, reward)


@dataclass(frozen=True)
class Step:
    """One step of a trajectory: in `state` at time `t`, having accrued `accrued` (discounted, before
    this step), take `action` and receive the (undiscounted) `reward` of the kept objectives."""

    state: Hashable
    action: int
    reward: tuple[float, ...]
    accrued: tuple[float, ...]
    t: int

    def to_json(self) -> dict:
        return {
            "state": list(self.state),
            "action": self.action,
            "reward": list(self.reward),
            "accrued": list(self.accrued),
            "t": self.t,
        }


@dataclass(frozen=True)
class Optimum:
    """The exact ESR optimum from a start (state, accrued, t)."""

    value: float  # max over policies of E[u(G)]
    first_action: int
    trajectory: tuple[Step, ...]  # an optimal trajectory; stochastic steps follow the most probable successor
    final_return: tuple[float, ...]  # the (discounted, accrued-inclusive) return at the end of `trajectory`
    worst: float  # min over policies of E[u(G)]

    def to_json(self) -> dict:
        return {
            "value": self.value,
            "first_action": self.first_action,
            "trajectory": [step.to_json() for step in self.trajectory],
            "final_return": list(self.final_return),
            "worst": self.worst,
        }


class Oracle:
    """Exact ESR solver for one task and one utility; memo tables are shared by its queries only."""

    def __init__(self, task: Task, utility: Utility, *, decimals: int = 9):
        self.task = task
        self.utility = utility
        self.decimals = decimals
        self._discounts: dict[int, tuple[float, ...]] = {}
        self._acc: dict[_NodeKey, tuple[float, ...]] = {}
        self._edges: dict[_NodeKey, tuple[tuple[_Child, ...], ...]] = {}  # per action
        self._q_best = _Table(array=True)    # node -> float64 [n_actions]
        self._q_worst = _Table(array=True)
        self._v_best = _Table()              # node -> float
        self._v_worst = _Table()
        self._leaf_acc: dict[tuple[float, ...], tuple[float, ...]] = {}

    # ---- queries ---------------------------------------------------------------------------------

    def value(self, state: Any = None, accrued: Sequence[float] | None = None, t: int = 0) -> float:
        """Exact ESR optimum E[u(accrued + gamma^t Z)] from (state, accrued, t)."""
        root = self._solve(state, accrued, t)
        return self._v_best[root]

    def action_values(self, state: Any, accrued: Sequence[float] | None = None, t: int = 0) -> np.ndarray:
        """float64 [n_actions]: exact ESR of taking each action, then acting optimally."""
        return self._q_best[self._solve(state, accrued, t)].copy()

    def optimal_action(self, state: Any, accrued: Sequence[float] | None = None, t: int = 0) -> int:
        return _argmax(self._q_best[self._solve(state, accrued, t)])

    def optimum(self, state: Any = None, accrued: Sequence[float] | None = None, t: int = 0) -> Optimum:
        root = self._solve(state, accrued, t)
        steps, key = [], root
        while True:
            action = _argmax(self._q_best[key])
            children = self._edges[key][action]
            prob, ends, child, reward = most_probable(children)
            steps.append(Step(state=key[0], action=action, reward=reward, accrued=self._acc[key], t=key[2]))
            if ends:
                final = self._leaf_acc[child]
                break
            key = child
        return Optimum(
            value=self._v_best[root],
            first_action=steps[0].action,
            trajectory=tuple(steps),
            final_return=final,
            worst=self._v_worst[root],
        )

    def return_distribution(
        self, state: Any, action: int, accrued: Sequence[float] | None = None, t: int = 0
    ) -> list[tuple[float, tuple[float, ...]]]:
        """The exact distribution of the future return Z(state, action) = sum_k gamma^k r_{t+k} (discounted
        from t, as the critic learns it: the episode's return is accrued + gamma^t Z) when taking `action`
        and then following this utility's ESR-optimal policy given `accrued`.

        Returns [(probability, return vector), ...], duplicates merged, sorted by return vector.
        """
        root = self._solve(state, accrued, t)
        action = int(action)
        if not 0 <= action < self.task.n_actions:
            raise ValueError(f"action: must be in 0..{self.task.n_actions - 1}, got {action}")
        leaves: dict[tuple[float, ...], float] = defaultdict(float)
        layer: dict[_NodeKey, float] = defaultdict(float)
        for p, ends, child, _ in self._edges[root][action]:
            (leaves if ends else layer)[child] += p
        while layer:  # every node of a layer has the same t, so a layer's successors form the next one
            following: dict[_NodeKey, float] = defaultdict(float)
            for key, mass in layer.items():
                for p, ends, child, _ in self._edges[key][_argmax(self._q_best[key])]:
                    (leaves if ends else following)[child] += mass * p
            layer = following
        root_acc, discount = self._acc[root], self._discount(root[2])
        merged: dict[tuple[float, ...], list] = {}
        for leaf, mass in leaves.items():
            future = tuple((x - x0) / g for x, x0, g in zip(self._leaf_acc[leaf], root_acc, discount))
            merged.setdefault(self._round(future), [0.0, future])[0] += mass
        return sorted(((mass, future) for mass, future in merged.values()), key=lambda pf: pf[1])

    # ---- solver ----------------------------------------------------------------------------------

    def _round(self, acc: tuple[float, ...]) -> tuple[float, ...]:
        return accrued_key(acc, self.decimals)

    def _discount(self, t: int) -> tuple[float, ...]:
        if t not in self._discounts:
            self._discounts[t] = tuple(g**t for g in self.task.gamma)
        return self._discounts[t]

    def _root(self, state: Any, accrued: Sequence[float] | None, t: int) -> _NodeKey:
        task = self.task
        state = task.initial_state() if state is None else tuple(int(x) for x in np.asarray(state).reshape(-1))
        acc = (0.0,) * task.n_objectives if accrued is None else tuple(float(x) for x in np.asarray(accrued).reshape(-1))
        if len(acc) != task.n_objectives:
            raise ValueError(f"accrued: needs {task.n_objectives} values (one per objective), got {len(acc)}")
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t < task.horizon:
            raise ValueError(f"t: must be an integer in 0..{task.horizon - 1} (the episode ends at the horizon), got {t!r}")
        key = (state, self._round(acc), int(t))
        self._acc.setdefault(key, acc)
        return key

    def _solve(self, state: Any, accrued: Sequence[float] | None, t: int) -> _NodeKey:
        root = self._root(state, accrued, t)
        if root in self._v_best:
            return root
        graph = _graph(self.task, root, self._acc[root], self.decimals)
        # the utility-independent part is shared by every Oracle of this task; only the leaves'
        # utilities and the backward pass depend on the utility
        self._edges.update(graph.edges)
        self._acc.update(graph.acc)
        self._leaf_acc.update(graph.leaf_acc)
        leaf_values = np.asarray(self._utility(graph.leaf_tensor), dtype=np.float64) if graph.leaves else np.zeros(0)
        q_best, q_worst = graph.backward(leaf_values)
        index = graph.node_index
        self._q_best.add(index, q_best)
        self._q_worst.add(index, q_worst)
        self._v_best.add(index, q_best.max(1))
        self._v_worst.add(index, q_worst.min(1))
        return root

    def _utility(self, returns) -> list[float]:
        x = torch.as_tensor(returns, dtype=torch.float64)
        with torch.no_grad():
            try:
                out = self.utility(x)
            except RuntimeError:
                # float64 keeps the oracle exact, but a utility holding float32 weights may refuse it
                # (e.g. in a matmul); fall back to float32 rather than fail.
                out = self.utility(x.to(torch.float32))
        out = torch.as_tensor(out).reshape(-1)
        if out.numel() != len(returns):
            raise ValueError(
                f"utility: must map returns [N, {x.shape[1]}] to [N] values, got {out.numel()} values for N={len(returns)}"
            )
        out = out.to(torch.float64)
        bad = torch.isnan(out)
        if bool(bad.any()):
            example = [round(float(v), 6) for v in x[int(torch.nonzero(bad)[0, 0])]]
            raise ValueError(f"utility: is not a number (NaN) at the reachable return {example}; it must be "
                             f"defined on every return the episode can end with (check divisions and logs)")
        return out.tolist()


def _argmax(q: np.ndarray) -> int:
    """First action within a relative 1e-9 of the best, so float noise does not break ties at random."""
    best = float(q.max())
    return int(np.flatnonzero(q >= best - 1e-9 * max(1.0, abs(best)))[0])


# ---- the utility-independent expansion, shared by every Oracle of a task ---------------------------


_MODELS: dict[str, dict] = {}
_GRAPHS: OrderedDict[tuple, _Graph] = OrderedDict()
_GRAPH_CACHE_SIZE = 64


def _task_key(task: Task) -> str:
    return json.dumps(task.to_json(), sort_keys=True)


class _Graph:
    """The tree of (state, rounded accrued, t) nodes below one root, with its edges as arrays.

    Expanding it (the environment model and the accrued-return arithmetic) is the costly,
    utility-independent part of a query; :meth:`backward` does the rest for one utility in a
    few numpy operations per time layer, so editing a utility's parameters re-solves fast.
    """

    def __init__(self, task: Task, root: _NodeKey, root_acc: tuple[float, ...], decimals: int):
        model = _MODELS.setdefault(_task_key(task), {})
        horizon, n_actions = task.horizon, task.n_actions
        gammas = task.gamma

        def outcomes(state, action):
            key = (state, action)
            if key not in model:
                model[key] = tuple((p, s2, tuple(float(x) for x in r), term)
                                   for p, s2, r, term in task.transitions(state, action))
            return model[key]

        self.acc: dict[_NodeKey, tuple[float, ...]] = {root: root_acc}
        self.edges: dict[_NodeKey, tuple[tuple[_Child, ...], ...]] = {}
        self.leaf_acc: dict[tuple[float, ...], tuple[float, ...]] = {}
        leaf_index: dict[tuple[float, ...], int] = {}
        node_index: dict[_NodeKey, int] = {}
        nodes: list[_NodeKey] = []
        stack = [root]
        while stack:
            key = stack.pop()
            if key in node_index:
                continue
            node_index[key] = len(nodes)
            nodes.append(key)
            state_, _, t_ = key
            acc = self.acc[key]
            discount = tuple(g ** t_ for g in gammas)
            per_action = []
            for action in range(n_actions):
                children = []
                for p, next_state, reward, terminated in outcomes(state_, action):
                    acc2 = tuple(x + g * r for x, g, r in zip(acc, discount, reward))
                    acc_key = accrued_key(acc2, decimals)
                    if terminated or t_ + 1 >= horizon:
                        if acc_key not in leaf_index:
                            leaf_index[acc_key] = len(leaf_index)
                            self.leaf_acc[acc_key] = acc2
                        children.append((p, True, acc_key, reward))
                    else:
                        child = (next_state, acc_key, t_ + 1)
                        self.acc.setdefault(child, acc2)
                        if child not in node_index:
                            stack.append(child)
                        children.append((p, False, child, reward))
                per_action.append(tuple(children))
            self.edges[key] = tuple(per_action)
        self.nodes = nodes
        self.leaves = list(leaf_index)
        self.leaf_tensor = torch.tensor([self.leaf_acc[k] for k in self.leaves], dtype=torch.float64)
        self.node_index = node_index
        self.n_actions = n_actions
        # edges as arrays, grouped by the time layer of their parent (children live at t + 1)
        rows = [(node_index[key], a, p, ends, leaf_index[c] if ends else node_index[c], key[2])
                for key in nodes for a, children in enumerate(self.edges[key]) for p, ends, c, _ in children]
        e = np.array(rows, dtype=np.float64).reshape(-1, 6)
        node_t = np.array([key[2] for key in nodes])
        self._layers = []
        for t_ in sorted(set(node_t.tolist()), reverse=True):
            sel = e[e[:, 5] == t_]
            node = sel[:, 0].astype(np.int64)
            self._layers.append((node, sel[:, 1].astype(np.int64), sel[:, 2], sel[:, 3].astype(bool),
                                 sel[:, 4].astype(np.int64), np.unique(node)))

    def backward(self, leaf_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q of every node and action under the best and under the worst policy, ``[N, A]`` each."""
        n = len(self.nodes)
        q_best = np.zeros((n, self.n_actions))
        q_worst = np.zeros((n, self.n_actions))
        v_best = np.zeros(n)
        v_worst = np.zeros(n)
        for node, action, prob, ends, target, layer in self._layers:
            leaf_v = leaf_values[np.where(ends, target, 0)] if len(leaf_values) else 0.0
            hi = prob * np.where(ends, leaf_v, v_best[np.where(ends, 0, target)])
            lo = prob * np.where(ends, leaf_v, v_worst[np.where(ends, 0, target)])
            np.add.at(q_best, (node, action), hi)
            np.add.at(q_worst, (node, action), lo)
            v_best[layer] = q_best[layer].max(1)
            v_worst[layer] = q_worst[layer].min(1)
        return q_best, q_worst


class _Table:
    """Read-only node -> value lookups over the solved graphs of one Oracle (no per-node dicts)."""

    def __init__(self, array: bool = False):
        self._parts: list[tuple[dict, np.ndarray]] = []
        self._array = array

    def add(self, index: dict, values: np.ndarray) -> None:
        self._parts.insert(0, (index, values))

    def __contains__(self, key) -> bool:
        return any(key in index for index, _ in self._parts)

    def __getitem__(self, key):
        for index, values in self._parts:
            i = index.get(key)
            if i is not None:
                return values[i] if self._array else float(values[i])
        raise KeyError(key)


def _graph(task: Task, root: _NodeKey, root_acc: tuple[float, ...], decimals: int) -> _Graph:
    key = (_task_key(task), root, decimals)
    graph = _GRAPHS.get(key)
    if graph is None:
        graph = _GRAPHS[key] = _Graph(task, root, root_acc, decimals)
        while len(_GRAPHS) > _GRAPH_CACHE_SIZE:
            _GRAPHS.popitem(last=False)
    else:
        _GRAPHS.move_to_end(key)
    return graph


# ---- module-level API: a fresh Oracle (fresh memo tables) per call ----------------------------------


def exact_optimum(
    task: Task, utility: Utility, *, state: Any = None, accrued: Sequence[float] | None = None, t: int = 0
) -> Optimum:
    """The exact ESR optimum, an optimal trajectory and the worst ESR, from the initial state by default."""
    return Oracle(task, utility).optimum(state, accrued, t)


def action_values(task: Task, utility: Utility, state: Any, accrued: Sequence[float] | None, t: int) -> np.ndarray:
    """float64 [n_actions]: the exact ESR of taking each action in (state, accrued, t), then acting optimally."""
    return Oracle(task, utility).action_values(state, accrued, t)


def optimal_action(task: Task, utility: Utility, state: Any, accrued: Sequence[float] | None, t: int) -> int:
    return Oracle(task, utility).optimal_action(state, accrued, t)


def return_distribution(
    task: Task,
    state: Any,
    action: int,
    *,
    utility: Utility,
    accrued: Sequence[float] | None = None,
    t: int = 0,
) -> list[tuple[float, tuple[float, ...]]]:
    """See `Oracle.return_distribution`: [(probability, future return vector)], probabilities summing to 1."""
    return Oracle(task, utility).return_distribution(state, action, accrued, t)


def fraction_of_optimum(esr: float, optimum: float) -> float:
    """A learned policy's ESR as a fraction of the optimum: 1 is optimal, lower is worse.

    optimum > 0: esr / optimum (negative when the policy scores below zero, e.g. the DST
    penalty, so that the number still orders policies).
    optimum < 0: optimum / esr when esr < 0, a magnitude ratio (esr -> -inf gives 0); an
    esr at or above zero would beat the optimum and can only be evaluation noise: 1.
    optimum == 0: nan (no ratio exists); `normalised_score` (which needs the worst ESR)
    is defined in every case.
    """
    esr, optimum = float(esr), float(optimum)
    if optimum > 0:
        return esr / optimum
    if optimum < 0:
        return optimum / esr if esr < 0 else 1.0
    return math.nan


def normalised_score(esr: float, optimum: float, worst: float) -> float:
    """(esr - worst) / (optimum - worst): 1 optimal, 0 as bad as any policy can be; nan if optimum == worst.

    Unlike `fraction_of_optimum` it is defined whatever the signs, e.g. for the DST debt utility whose
    failures score a large negative penalty.
    """
    esr, optimum, worst = float(esr), float(optimum), float(worst)
    return (esr - worst) / (optimum - worst) if optimum != worst else math.nan


__all__ = [
    "Optimum",
    "Oracle",
    "Step",
    "Utility",
    "action_values",
    "exact_optimum",
    "fraction_of_optimum",
    "normalised_score",
    "optimal_action",
    "return_distribution",
]
