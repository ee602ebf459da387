"""The distribution view: what the agent predicts at one (state, accrued, t), what its greedy policy
then does through the exact model, and what the exact oracle says is optimal from there.

Oracle results are cached: one `mocdqn.oracle.Oracle` per (task recipe, utility) keeps its memo
tables across queries, and finished `Optimum`s are memoised per (recipe, utility, state, accrued, t).
"""
from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import torch

import mocdqn
from mocdqn.agent import translated_atoms
from mocdqn.evaluation import exact_greedy_esr, total_variation, true_return_distribution
from mocdqn.oracle import Oracle
from mocdqn.utilities import UtilityError

from ..errors import ApiError, from_library
from ..schemas import MAX_SWEEP_POINTS
from .layout import recipe_dict, recipe_key, states_listing, terminal_states
from .registry import AgentEntry

PROB_DECIMALS = 10


class LRU:
    """A small thread-safe LRU map (functools.lru_cache cannot take unhashable numpy inputs or share a lock)."""

    def __init__(self, maxsize: int):
        self.maxsize = maxsize
        self._data: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, key):
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                self.hits += 1
                return self._data[key]
            self.misses += 1
            return None

    def put(self, key, value) -> None:
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()

    def __len__(self) -> int:
        return len(self._data)


@dataclass(frozen=True)
class Query:
    """A validated distribution query."""

    state: tuple[int, ...]
    accrued: np.ndarray        # float64 [d]
    t: int
    utility: object            # spec as given, or None
    learner: int | None
    pair: tuple[int, int]
    include_probs: bool = False

    @property
    def acc_key(self) -> tuple[float, ...]:
        return tuple(round(float(x), 9) + 0.0 for x in self.accrued)


class OracleCache:
    """Exact optima per (task recipe, utility json, state, accrued, t)."""

    def __init__(self, results: int = 4096, oracles: int = 32):
        self.results = LRU(results)
        self.oracles = LRU(oracles)
        self._locks: dict = {}
        self._guard = threading.Lock()

    def _oracle(self, recipe: tuple, ukey: str) -> tuple[Oracle, threading.Lock]:
        with self._guard:
            hit = self.oracles.get((recipe, ukey))
            if hit is None:
                task = mocdqn.make_task(**recipe_dict(recipe))   # its own Task: model caches are per thread
                u = mocdqn.utility(json.loads(ukey), n_objectives=task.n_objectives)
                hit = (Oracle(task, u), threading.Lock())
                self.oracles.put((recipe, ukey), hit)
            return hit

    def action_values(self, task: mocdqn.Task, utility: mocdqn.Utility, state, accrued, t: int) -> np.ndarray:
        """float64 [A]: the exact ESR of each action, then acting optimally (the oracle's memo is shared
        with `optimum`, so states the start's solve reached cost a look-up)."""
        oracle, lock = self._oracle(recipe_key(task), json.dumps(utility.to_json(), sort_keys=True))
        with lock:
            try:
                return oracle.action_values(tuple(state), list(map(float, accrued)), int(t))
            except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
                raise not_solvable(utility, e) from None

    def optimum(self, task: mocdqn.Task, utility: mocdqn.Utility, state, accrued, t: int) -> mocdqn.oracle.Optimum:
        recipe = recipe_key(task)
        ukey = json.dumps(utility.to_json(), sort_keys=True)
        key = (recipe, ukey, tuple(state), tuple(round(float(x), 9) + 0.0 for x in accrued), int(t))
        hit = self.results.get(key)
        if hit is not None:
            return hit
        oracle, lock = self._oracle(recipe, ukey)
        with lock:
            try:
                opt = oracle.optimum(tuple(state), list(map(float, accrued)), int(t))
            except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
                raise not_solvable(utility, e) from None
        if not math.isfinite(opt.value):
            raise not_solvable(utility, None)
        self.results.put(key, opt)
        return opt


def not_solvable(utility: mocdqn.Utility, error: Exception | None) -> ApiError:
    """A utility that is NaN (or infinite) on some reachable return has no exact ESR optimum to show."""
    why = f" ({type(error).__name__}: {error})" if error is not None else ""
    return ApiError(422, "utility", f"utility: {utility.spec} is not finite on every reachable return (NaN or "
                                    f"infinity, e.g. a division by zero or log of a negative number), so the "
                                    f"exact optimum is undefined{why}; use a utility finite on the support")


def uncached_optimum(task, utility, state, accrued, t):
    """The straightforward alternative (benchmarks): a fresh oracle per query."""
    try:
        opt = mocdqn.exact_optimum(task, utility, state=tuple(state), accrued=list(map(float, accrued)), t=int(t))
    except (IndexError, ValueError, ArithmeticError, RuntimeError) as e:
        raise not_solvable(utility, e) from None
    if not math.isfinite(opt.value):
        raise not_solvable(utility, None)
    return opt


# ------------------------------------------------------------------------------------ validation
def state_form(task: mocdqn.Task) -> str:
    if task.name == "toy":
        return "[s] with s in 0..5 (the toy's states s0..s5)"
    if task.name == "deep-sea-treasure":
        return "[row, col] of a reachable sea or treasure cell, e.g. [0, 0]"
    return f"[row, index] of a tree node, row 0..{task.horizon}, index 0..2**row-1, e.g. [0, 0]"


def validate(entry: AgentEntry, state, accrued, t, utility, learner, objectives=None,
             include_probs: bool = False) -> Query:
    """Check a query against the agent's task; every refusal names the field and what is allowed."""
    task = entry.agent.task
    d = task.n_objectives
    s = tuple(int(x) for x in state)
    if s not in set(task.states()):
        raise ApiError(422, "state", f"state: {list(s)} is not a reachable state of {task.name}; expected "
                                     f"{state_form(task)} (GET /api/agents/{entry.id}/states lists them)")
    if accrued is None:
        acc = np.zeros(d)
    else:
        acc = np.asarray(accrued, dtype=float).reshape(-1)
        if acc.size != d:
            raise ApiError(422, "accrued", f"accrued: needs {d} values (one per objective: "
                                           f"{', '.join(task.objective_names)}), got {acc.size}")
        if not np.all(np.isfinite(acc)):
            raise ApiError(422, "accrued", "accrued: values must be finite numbers")
    if isinstance(t, bool) or not isinstance(t, int) or not 0 <= t < task.horizon:
        raise ApiError(422, "t", f"t: must be a whole number in 0..{task.horizon - 1} (the horizon is {task.horizon}), got {t!r}")
    if learner is not None and not 0 <= learner < entry.agent.n_learners:
        raise ApiError(422, "learner", f"learner: must be in 0..{entry.agent.n_learners - 1}, got {learner}")
    if utility is not None:
        try:
            mocdqn.utility(utility, n_objectives=d)
        except UtilityError as e:
            raise from_library(e, "utility") from None
    if d == 1:
        pair = (0, 0)
    else:
        objectives = [0, 1] if objectives is None else list(objectives)
        if len(objectives) != 2 or objectives[0] == objectives[1] or not all(0 <= o < d for o in objectives):
            raise ApiError(422, "objectives", f"objectives: two different indices in 0..{d - 1} "
                                              f"({', '.join(task.objective_names)}), got {objectives}")
        pair = (int(objectives[0]), int(objectives[1]))
    return Query(s, acc, int(t), utility, learner, pair, include_probs)


# ----------------------------------------------------------------------------------- computation
def rollout(entry: AgentEntry, q: Query, utility: mocdqn.Utility, learner: int, decisions: LRU | None = None) -> dict:
    """ESR-greedy rollout from (state, accrued, t) through the exact model (most probable successors),
    as `mocdqn.greedy_path` does from the start.

    Each step scores the actions as `Agent.return_distribution` does (same float32 network, same
    translated atoms, same argmax over legal actions) without building the full distribution
    object: an untrained DST agent can wander the whole 100-step horizon. ``decisions`` memoises
    the greedy action per (agent, learner, utility, state, accrued, t): rollouts from different
    states that meet share the rest of their walk.
    """
    task = entry.agent.task
    gamma = np.asarray(task.gamma, dtype=np.float64)
    terminal = terminal_states(task)
    state, acc = q.state, q.accrued.astype(np.float64)
    ukey = json.dumps(utility.to_json(), sort_keys=True)
    decisions = LRU(4096) if decisions is None else decisions   # the policy's value below asks again
    steps = []
    t = q.t
    while t < task.horizon and state not in terminal:
        a = greedy_decision(entry, utility, learner, ukey, state, acc, t, decisions)
        prob, nxt, reward, ended = max(task.transitions(state, a), key=lambda o: o[0])
        reward = np.asarray(reward, dtype=np.float64)
        steps.append({"state": list(state), "action": a, "reward": reward.tolist(), "accrued": acc.tolist(), "t": t})
        acc = acc + gamma ** t * reward
        state = nxt
        t += 1
        if ended:
            break
    value = _finite(utility(torch.as_tensor(acc, dtype=torch.float64)))
    return {"steps": steps, "return": acc.tolist(), "utility": value, "final_state": list(state),
            "policy_value": greedy_policy_value(entry, q, utility, learner, decisions)}


def greedy_decision(entry: AgentEntry, utility: mocdqn.Utility, learner: int, ukey: str, state, acc: np.ndarray, t: int,
                    decisions: LRU) -> int:
    """The learner's ESR-greedy action at (state, acc, t), memoised in ``decisions``."""
    key = decision_key(entry, learner, ukey, state, acc, t)
    a = decisions.get(key)
    if a is None:
        obs = np.asarray(entry.agent.task.observation(state))[None]
        # Agent.scores: the same scoring as return_distribution (illegal actions at -inf)
        scores = entry.agent.scores(obs, acc[None], np.array([t]), utilities=[utility], learner=learner)
        a = int(torch.argmax(scores[0]))
        decisions.put(key, a)
    return a


def _memo_decide(entry: AgentEntry, utility: mocdqn.Utility, learner: int, decisions: LRU):
    """`greedy_decision` as the ``decide`` hook of `mocdqn.evaluation`'s exact walks."""
    ukey = json.dumps(utility.to_json(), sort_keys=True)
    return lambda s, acc, k: greedy_decision(entry, utility, learner, ukey, tuple(s), acc, k, decisions)


def greedy_policy_value(entry: AgentEntry, q: Query, utility: mocdqn.Utility, learner: int, decisions: LRU) -> float | None:
    """E[u(G)] of the learner's greedy policy from (state, accrued, t), exactly, over every outcome of the
    model (`mocdqn.evaluation.exact_greedy_esr`; the rollout follows only the most probable one). It is
    what the oracle's optimum is compared with: on a stochastic task one rollout's utility is one
    outcome's, not the policy's ESR. None when the outcome tree is too large.
    """
    if q.state in terminal_states(entry.agent.task):
        return _finite(utility(torch.as_tensor(q.accrued, dtype=torch.float64)))
    value = exact_greedy_esr(entry.agent, q.state, q.accrued, q.t, utility=utility, learner=learner,
                             decide=_memo_decide(entry, utility, learner, decisions))
    return None if value is None else _finite(value)


def true_returns(entry: AgentEntry, learner: int, decisions: LRU, queries) -> list:
    """`mocdqn.evaluation.true_return_distribution` at each ``(state, accrued, t, action)`` of
    ``queries`` for one learner (its own greedy policy after the action): ``(points, probs)`` or None.
    The walks from every query's successors go first in lockstep (one network pass per step for all
    of them, `prefetch_decisions`); the exact walks then read their decisions from the memo."""
    agent, task = entry.agent, entry.agent.task
    own = agent.utilities[learner]
    gamma = np.asarray(task.gamma, dtype=np.float64)
    starts = [(nxt, np.asarray(acc, dtype=np.float64) + gamma ** t * np.asarray(reward, dtype=np.float64), t + 1)
              for state, acc, t, a in queries for _, nxt, reward, ended in task.transitions(tuple(state), a) if not ended]
    prefetch_decisions(entry, own, learner, starts, decisions)
    decide = _memo_decide(entry, own, learner, decisions)
    return [true_return_distribution(agent, tuple(state), a, acc, t, learner=learner, decide=decide) for state, acc, t, a in queries]


def true_distributions(entry: AgentEntry, q: Query, dist: mocdqn.ReturnDistribution, decisions: LRU) -> dict:
    """Per legal action, what its learned distribution estimates, exactly (`true_returns`: take it,
    then the answering learner's own greedy policy): the return points and their probabilities, E[Z]
    and the total variation between the learned distribution and the truth projected on the same
    grid (the critic's error, 0..1); None for an illegal action or a tree too large.
    """
    legal = [a for a in range(dist.probs.shape[0]) if dist.legal[a]]
    found = dict(zip(legal, true_returns(entry, dist.learner, decisions, [(q.state, q.accrued, q.t, a) for a in legal])))
    actions = []
    for a in range(dist.probs.shape[0]):
        truth = found.get(a)
        if truth is None:
            actions.append(None)
            continue
        points, mass = truth
        tv = total_variation(entry.agent.support, dist.probs[a], points, mass)
        actions.append({"points": points.tolist(), "probs": mass.tolist(), "expected_return": (mass @ points).tolist(),
                        "tv": round(tv, 6)})
    return {"learner": dist.learner, "learner_utility": dist.learner_utility.spec, "actions": actions}


#: Cells of a d > 2 heatmap whose probability is below this get no conditional utility (null).
CONDITIONAL_MIN_MASS = 1e-9


def utility_map(dist: mocdqn.ReturnDistribution, task: mocdqn.Task, pair: tuple[int, int]) -> dict:
    """The utility over the heatmap's cells, u(G_acc + gamma^t z) at every atom pair of the shown objectives.

    With two objectives (or one) that is exact and the same for every action: ``{"kind": "exact",
    "grid": [n_i][n_j]}``. With more, a cell fixes only two of them: each action gets the conditional
    expected utility E[u(G_acc + gamma^t Z) | Z_i = z_i, Z_j = z_j] under its own distribution (null where
    it puts no mass), so that E[u] is the mass-weighted sum of its cells: ``{"kind": "conditional",
    "per_action": [A][n_i][n_j]}``. Non-finite values (an expression's) are null.
    """
    support = dist.support
    gamma = torch.as_tensor(np.asarray(task.gamma, dtype=np.float64)).reshape(-1).expand(support.n_objectives)
    returns = translated_atoms(torch.as_tensor(dist.atoms, dtype=torch.float64),
                               torch.as_tensor(dist.accrued, dtype=torch.float64)[None], torch.tensor([dist.t]), gamma)[0]
    u = dist.utility(returns).numpy().astype(np.float64)                               # [K]
    i, j = pair
    clean = lambda grid: [[_finite(round(float(x), 9)) if np.isfinite(x) else None for x in row] for row in grid]  # noqa: E731
    if support.n_objectives <= 2:
        grid = u.reshape(support.n_atoms)
        grid = grid[:, None] if support.n_objectives == 1 else np.transpose(grid, [i, j])
        return {"kind": "exact", "grid": clean(grid), "per_action": None}
    mass = support.marginal(dist.probs.astype(np.float64), [i, j])                     # [A, n_i, n_j]
    weighted = support.marginal(dist.probs.astype(np.float64) * u[None, :], [i, j])
    with np.errstate(invalid="ignore", divide="ignore"):
        cond = np.where(mass > CONDITIONAL_MIN_MASS, weighted / mass, np.nan)
    return {"kind": "conditional", "grid": None, "per_action": [clean(g) for g in cond]}


def threshold_odds(dist: mocdqn.ReturnDistribution, task: mocdqn.Task, truth: dict | None) -> list[dict]:
    """For each threshold of the scoring utility (the DST debt, the deadline): per action, the
    probability that the episode passes it, under the learned distribution and under the truth."""
    u = dist.utility
    thresholds = u.thresholds()
    if not thresholds:
        return []
    gamma_t = np.asarray(task.gamma, dtype=np.float64) ** dist.t
    acc = np.asarray(dist.accrued, dtype=np.float64)
    returns = acc[None] + gamma_t[None] * np.asarray(dist.atoms, dtype=np.float64)          # [K, d]
    out = []
    for name, value, th in thresholds:
        met = th.met(value, returns).astype(np.float64)                                     # [K]
        learned = [(_finite(round(float(dist.probs[a].astype(np.float64) @ met), 6)) if dist.legal[a] else None)
                   for a in range(dist.probs.shape[0])]
        true = [None if t_a is None else round(float(np.asarray(t_a["probs"]) @ th.met(
                    value, acc[None] + gamma_t[None] * np.asarray(t_a["points"], dtype=np.float64))), 6)
                for t_a in (truth["actions"] if truth else [None] * dist.probs.shape[0])]
        x = th.label or task.objective_names[th.objective]
        short = x.split(" (")[0]    # "steps taken (-time)" -> "steps taken"
        out.append({"param": name, "value": value, "passes": th.passes, "of": x,
                    "text": f"P({short} {'≥' if th.passes == 'at-least' else '≤'} {value:g})", "learned": learned, "true": true})
    return out


def attains_optimum(policy_value: float | None, optimum_value: float | None) -> bool | None:
    """The verdict the page, the sweep and the policy map show: an exact ESR (the greedy policy's, or
    an action's) equals the optimum's, to a relative 1e-6 (far below any utility difference the
    shipped tasks have)."""
    if policy_value is None or optimum_value is None:
        return None
    return abs(optimum_value - policy_value) <= 1e-6 * max(1.0, abs(optimum_value))


def decision_key(entry: AgentEntry, learner: int, ukey: str, state, acc, t: int) -> tuple:
    return (entry.token, learner, ukey, tuple(state), tuple(round(float(x), 9) + 0.0 for x in acc), int(t))


def prefetch_decisions(entry: AgentEntry, utility: mocdqn.Utility, learner: int, starts, decisions: LRU,
                       batch: int = 256) -> int:
    """Greedy decisions of whole rollouts from many ``starts [(state, accrued, t)]`` at once, in lockstep.

    Every step evaluates the network once for all walks still going (in chunks of ``batch`` rows)
    instead of once per walk and step, and stores each decision in ``decisions``: the rollouts of
    the states the front end lists then cost dictionary look-ups. Returns the number of network rows.
    """
    agent, task = entry.agent, entry.agent.task
    gamma = np.asarray(task.gamma, dtype=np.float64)
    terminal = terminal_states(task)
    ukey = json.dumps(utility.to_json(), sort_keys=True)
    walks = {}
    for state, acc, t in starts:
        acc = np.asarray(acc, dtype=np.float64)
        walks.setdefault(decision_key(entry, learner, ukey, state, acc, t), (tuple(state), acc, int(t)))
    rows = 0
    while walks:
        walks = {k: w for k, w in walks.items() if w[2] < task.horizon and w[0] not in terminal}
        need = [(k, w) for k, w in walks.items() if decisions.get(k) is None]
        for lo in range(0, len(need), batch):
            chunk = need[lo:lo + batch]
            obs = np.stack([np.asarray(task.observation(w[0])) for _, w in chunk])
            acc = np.stack([w[1] for _, w in chunk])
            ts = np.array([w[2] for _, w in chunk])
            scores = agent.scores(obs, acc, ts, utilities=[utility], learner=learner)                # [B, A]
            for (k, _), a in zip(chunk, torch.argmax(scores, dim=1).tolist()):
                decisions.put(k, int(a))
            rows += len(chunk)
        following = {}
        for k, (state, acc, t) in walks.items():
            a = decisions.get(k)
            prob, nxt, reward, ended = max(task.transitions(state, a), key=lambda o: o[0])
            if ended:
                continue
            acc2 = acc + gamma ** t * np.asarray(reward, dtype=np.float64)
            following.setdefault(decision_key(entry, learner, ukey, nxt, acc2, t + 1), (nxt, acc2, t + 1))
        walks = following
    return rows


def optimum_json(opt, q: Query, utility: mocdqn.Utility, task: mocdqn.Task | None = None) -> dict:
    if opt is None:   # a terminal state: nothing left to decide
        value = _finite(utility(torch.as_tensor(q.accrued, dtype=torch.float64)))
        return {"value": value, "first_action": None, "trajectory": {"states": [], "actions": [], "final_state": list(q.state)},
                "final_return": q.accrued.tolist(), "worst": value}
    last = opt.trajectory[-1]
    # the oracle's trajectory follows the most probable successor; so does its last move
    final_state = max(task.transitions(last.state, last.action), key=lambda o: o[0])[1] if task is not None else None
    return {"value": _finite(opt.value), "first_action": int(opt.first_action),
            "trajectory": {"states": [list(s.state) for s in opt.trajectory], "actions": [s.action for s in opt.trajectory],
                           "rewards": [list(s.reward) for s in opt.trajectory],
                           "final_state": None if final_state is None else list(final_state)},
            "final_return": list(opt.final_return), "worst": _finite(opt.worst)}


class DistributionService:
    def __init__(self):
        self.oracles = OracleCache()
        self.rollouts = LRU(4096)
        self.decisions = LRU(200_000)
        self.prefetched = LRU(1024)
        self.first_query = LRU(1024)   # (agent, learner, utility) -> the rollout key of its first query
        self.caching = True     # False: the straightforward path (fresh oracle and rollout per query), for benchmarks

    def _second_state(self, pkey: tuple, rkey: tuple) -> bool:
        """True once a utility is asked about at a second (state, accrued, t): time to prefetch."""
        first = self.first_query.get(pkey)
        if first is None:
            self.first_query.put(pkey, rkey)
            return False
        return first != rkey

    def learned(self, entry: AgentEntry, q: Query) -> mocdqn.ReturnDistribution:
        agent = entry.agent
        obs = np.asarray(agent.task.observation(q.state))
        with entry.lock, torch.inference_mode():
            return agent.return_distribution(obs, q.accrued, q.t, utility=q.utility, learner=q.learner)

    def greedy_rollout(self, entry: AgentEntry, q: Query, u: mocdqn.Utility, idx: int, *, cached: bool = True,
                       prefetch: bool = False) -> dict:
        """Learner ``idx``'s greedy rollout from ``q`` under ``u``, memoised (see `rollout`).

        With ``prefetch``, the second state asked about under one (agent, learner, utility) walks
        the rollouts of every listed state at once and solves the oracle from the start.
        """
        task = entry.agent.task
        ukey = json.dumps(u.to_json(), sort_keys=True)
        rkey = (entry.token, idx, ukey, q.state, q.acc_key, q.t)
        roll = self.rollouts.get(rkey) if cached else None
        pkey = (entry.token, idx, ukey)
        if roll is None and cached and prefetch and self.prefetched.get(pkey) is None and self._second_state(pkey, rkey):
            # a second state under this (agent, learner, utility): the user is browsing states, not
            # dragging a slider (every drag step is a new utility, seen once: it walks only its own
            # rollout). Walk from every listed state at once
            starts = [(tuple(r["state"]), r["accrued"], r["t"]) for r in states_listing(entry)["states"]
                      if not r["terminal"]] + [(q.state, q.accrued, q.t)]
            with entry.lock:
                prefetch_decisions(entry, u, idx, starts, self.decisions)
            # and solve the oracle from the start: its memo then holds every (state, accrued, t) that
            # the listing reaches from the start, so later first visits only trace an optimum
            self.oracles.optimum(task, u, task.initial_state(), np.zeros(task.n_objectives), 0)
            self.prefetched.put(pkey, True)
        if roll is None:
            with entry.lock, torch.inference_mode():
                roll = rollout(entry, q, u, idx, self.decisions if cached else None)
            self.rollouts.put(rkey, roll)
        return roll

    def compute(self, entry: AgentEntry, q: Query, *, cached: bool = True) -> dict:
        cached = cached and self.caching
        agent = entry.agent
        task = agent.task
        dist = self.learned(entry, q)
        u, idx = dist.utility, dist.learner
        support = agent.support
        i, j = q.pair
        if i == j:
            joints = support.marginal(dist.probs, [i])[:, :, None]
        else:
            joints = support.marginal(dist.probs, [i, j])                       # [A, n_i, n_j]
        marginals = [support.marginal(dist.probs, [k]) for k in range(task.n_objectives)]  # each [A, n_k]
        # probabilities to 1e-10: far below what a float32 network resolves, and half the JSON
        joints = np.round(joints, PROB_DECIMALS)
        marginals = [np.round(m, PROB_DECIMALS) for m in marginals]
        actions = []
        for a in range(dist.probs.shape[0]):
            row = {"action": a, "name": task.action_names[a], "legal": bool(dist.legal[a]),
                   "expected_return": dist.expected_return[a].tolist(),
                   "expected_utility": _finite(dist.expected_utility[a]),
                   "joint": joints[a].tolist(), "marginals": [m[a].tolist() for m in marginals]}
            if q.include_probs:
                row["probs"] = np.round(dist.probs[a], PROB_DECIMALS).tolist()
            actions.append(row)
        terminal = q.state in terminal_states(task)
        roll = self.greedy_rollout(entry, q, u, idx, cached=cached, prefetch=True)
        if terminal:
            opt = None
        elif cached:
            opt = self.oracles.optimum(task, u, q.state, q.accrued, q.t)
        else:
            opt = uncached_optimum(mocdqn.make_task(**task.to_json()), u, q.state, q.accrued, q.t)
        optimum = optimum_json(opt, q, u, task)
        with entry.lock, torch.inference_mode():
            truth = None if terminal else true_distributions(entry, q, dist, self.decisions if cached else LRU(4096))
        return {
            "agent": entry.id, "learner": idx, "learner_utility": dist.learner_utility.to_json(),
            "utility": u.to_json(), "utility_spec": u.spec, "answered_by": dist.answered_by,
            "state": list(q.state), "accrued": q.accrued.tolist(), "t": q.t,
            "objective_names": list(task.objective_names), "action_names": list(task.action_names),
            "support": support.to_json(), "pair": [i, j],
            "axes": [support.axis(i).tolist(), support.axis(j).tolist() if i != j else [0.0]],
            "actions": actions, "greedy_action": int(dist.greedy_action), "rollout": roll,
            "optimum": optimum, "attains": attains_optimum(roll["policy_value"], optimum["value"]), "terminal": terminal,
            "utility_map": utility_map(dist, task, q.pair), "truth": truth,
            "thresholds": threshold_odds(dist, task, truth),
            "caveats": support_caveats(task, support, u, q),
        }


def policy_map(service: DistributionService, entry: AgentEntry, utility, learner: int | None) -> dict:
    """The greedy action at every non-terminal listed state (with the listing's accrued and t), next to
    the oracle's exact action values there: which states the agent decides optimally under ``utility``,
    and how much each other decision loses (regret = max_a Q*(a) - Q*(greedy), Q* the exact ESR of
    taking the action and acting optimally after), and how far the critic's distribution of the greedy
    action is from the truth it estimates (total variation). One network pass for all states."""
    agent, task = entry.agent, entry.agent.task
    listing = states_listing(entry)
    rows = [r for r in listing["states"] if not r["terminal"]]
    # who answers (the trained, the nearest or a re-scalarised learner), resolved as /distribution does,
    # at the start (or, were it terminal, the first state with a decision)
    first = next((r for r in rows if r["id"] == listing["start"]), rows[0] if rows else listing["states"][0])
    dist = service.learned(entry, Query(tuple(first["state"]), np.asarray(first["accrued"], dtype=np.float64),
                                        int(first["t"]), utility, learner, (0, 0)))
    u, idx = dist.utility, dist.learner
    if not rows:
        return {"agent": entry.id, "learner": idx, "answered_by": dist.answered_by, "utility_spec": u.spec,
                "action_names": list(task.action_names), "states": [],
                "summary": {"states": 0, "optimal": 0, "worst_regret": 0.0, "worst_state": None,
                            "median_critic_tv": None, "worst_critic_tv": None, "worst_critic_state": None}}
    obs = np.stack([np.asarray(task.observation(tuple(r["state"]))) for r in rows])
    acc = np.asarray([r["accrued"] for r in rows], dtype=np.float64)
    ts = np.asarray([r["t"] for r in rows])
    with entry.lock, torch.inference_mode():
        scores = agent.scores(obs, acc, ts, utilities=[u], learner=idx)                  # [B, A], illegal -inf
        probs = agent.probs(agent.features(obs, acc.astype(np.float32), ts), idx).double().numpy()   # [B, A, K]
    greedy = torch.argmax(scores, dim=1).tolist()
    legal = torch.isfinite(scores).numpy()
    # the critic's error on each greedy action: its learned distribution against the truth (the action,
    # then the learner's own greedy policy)
    with entry.lock, torch.inference_mode():
        truths = true_returns(entry, idx, service.decisions, [(r["state"], r["accrued"], r["t"], a) for r, a in zip(rows, greedy)])
    critic = [None if truth is None else round(total_variation(agent.support, p[a], *truth), 6)
              for truth, a, p in zip(truths, greedy, probs)]
    # solve once from the start: the listed states' nodes are then in the oracle's memo
    service.oracles.optimum(task, u, task.initial_state(), np.zeros(task.n_objectives), 0)
    out = []
    for r, a, ok, tv in zip(rows, greedy, legal, critic):
        q = service.oracles.action_values(task, u, tuple(r["state"]), r["accrued"], r["t"])
        q = np.where(ok, q, -np.inf)
        best = float(q.max())
        optimal = [b for b in range(len(q)) if ok[b] and attains_optimum(float(q[b]), best)]
        out.append({"id": r["id"], "state": r["state"], "accrued": r["accrued"], "t": r["t"], "greedy_action": int(a),
                    "optimal_actions": optimal, "action_values": [_finite(x) for x in q],
                    "regret": 0.0 if a in optimal else best - float(q[a]), "optimal": a in optimal, "critic_tv": tv})
    worst = max(out, key=lambda x: x["regret"], default=None)
    tvs = [x["critic_tv"] for x in out if x["critic_tv"] is not None]
    worst_tv = max((x for x in out if x["critic_tv"] is not None), key=lambda x: x["critic_tv"], default=None)
    return {"agent": entry.id, "learner": idx, "answered_by": dist.answered_by, "utility_spec": u.spec,
            "action_names": list(task.action_names), "states": out,
            "summary": {"states": len(out), "optimal": sum(x["optimal"] for x in out),
                        "worst_regret": worst["regret"] if worst else 0.0,
                        "worst_state": worst["id"] if worst and worst["regret"] > 0 else None,
                        "median_critic_tv": float(np.median(tvs)) if tvs else None,
                        "worst_critic_tv": worst_tv["critic_tv"] if worst_tv else None,
                        "worst_critic_state": worst_tv["id"] if worst_tv else None}}


def sweep_point(service: DistributionService, entry: AgentEntry, q: Query, u: mocdqn.Utility, value: float,
                value2: float | None = None) -> dict:
    """One point of a parameter sweep: what the agent and the oracle do at ``q`` under ``u``."""
    agent, task = entry.agent, entry.agent.task
    uq = Query(q.state, q.accrued, q.t, u.to_json(), q.learner, q.pair)
    dist = service.learned(entry, uq)
    terminal = q.state in terminal_states(task)
    roll = service.greedy_rollout(entry, uq, dist.utility, dist.learner)
    opt = None if terminal else service.oracles.optimum(task, dist.utility, q.state, q.accrued, q.t)
    optimum = optimum_json(opt, uq, dist.utility, task)
    value_opt, value_roll = optimum["value"], roll["utility"]
    attains = attains_optimum(roll["policy_value"], value_opt)
    return {
        "value": float(value), "value2": value2, "utility_spec": dist.utility.spec, "learner": dist.learner,
        "answered_by": dist.answered_by, "greedy_action": None if terminal else int(dist.greedy_action),
        "expected_utility": [_finite(x) if legal else None for x, legal in zip(dist.expected_utility, dist.legal)],
        "rollout_return": roll["return"], "rollout_utility": value_roll, "rollout_final_state": roll["final_state"],
        "policy_value": roll["policy_value"],
        "optimum_value": value_opt, "optimum_first_action": optimum["first_action"],
        "optimum_return": list(optimum["final_return"]), "attains": attains,
        "caveats": support_caveats(task, agent.support, dist.utility, q),
    }


def support_caveats(task: mocdqn.Task, support, utility: mocdqn.Utility, q: Query) -> list[str]:
    """Threshold parameters of ``utility`` that the agent's support cannot resolve at (accrued, t).

    The utility sees accrued + gamma^t Z, so the represented returns are the support shifted and
    scaled the same way (see `Utility.support_caveats`).
    """
    scale = np.asarray(task.gamma, dtype=np.float64) ** q.t
    lo = q.accrued + scale * np.asarray(support.v_min, dtype=np.float64)
    hi = q.accrued + scale * np.asarray(support.v_max, dtype=np.float64)
    return utility.support_caveats(lo.tolist(), hi.tolist(), list(task.objective_names))


def sweep_utilities(entry: AgentEntry, q: Query, param: str, values, param2: str | None = None,
                    values2=None) -> list[tuple[mocdqn.Utility, float, float | None]]:
    """The utility of ``q`` (or, without one, the learner's) with ``param`` set to each value, or
    with ``param`` and ``param2`` set to each pair (``param2`` varying slowest: row by row of a map).

    Only scalar parameters can be swept (every value is validated as the utility would be);
    refusals name ``param``, ``param2``, ``values[i]`` or ``values2[j]`` and say what is allowed.
    """
    agent = entry.agent
    _, base, _ = agent.resolve(q.utility, q.learner)
    scalars = [row["name"] for row in base.schema() if row["kind"] == "scalar"]
    allowed = ", ".join(scalars) if scalars else "none: it has no scalar parameter"
    for field, name in (("param", param), ("param2", param2)):
        if name is not None and name not in scalars:
            raise ApiError(422, field, f"{field}: {name!r} is not a scalar parameter of {base.name}; allowed: {allowed}")
    if param2 is not None and param2 == param:
        raise ApiError(422, "param2", f"param2: must differ from param ({param!r})")
    if param2 is not None and values2 is None:
        raise ApiError(422, "values2", f"values2: a map over {param2!r} needs its values")
    if param2 is None and values2 is not None:
        raise ApiError(422, "param2", "param2: values2 was given without param2 (a map needs both)")
    if param2 is not None:
        if len(values) * len(values2) > MAX_SWEEP_POINTS:
            raise ApiError(422, "values2", f"values2: a map of {len(values)} x {len(values2)} = "
                                           f"{len(values) * len(values2)} points is more than {MAX_SWEEP_POINTS}")
    def each(field: str, name: str, vals) -> list[mocdqn.Utility]:
        out = []
        for i, value in enumerate(vals):
            try:
                out.append(base.with_params(**{name: float(value)}))
            except UtilityError as e:
                raise ApiError(422, f"{field}[{i}]", f"{field}[{i}]: {e}") from None
        return out

    first = each("values", param, values)
    if param2 is None:
        return [(u, float(v), None) for u, v in zip(first, values)]
    each("values2", param2, values2)          # every value of param2 alone, so that a refusal names values2[j]
    return [(u.with_params(**{param2: float(w)}), float(v), float(w)) for w in values2 for u, v in zip(first, values)]


def _finite(x) -> float | None:
    """JSON has no NaN or infinity (a user expression may produce them): those become null."""
    x = float(x)
    return x if math.isfinite(x) else None
