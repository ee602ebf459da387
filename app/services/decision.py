"""The decision view: what the agent predicts at one (state, accrued, t), what its greedy policy then
does through the exact model, and what the exact oracle says is optimal from there.

The walks are `mocdqn.exact.walks`' with the agent deciding (`mocdqn.evaluation.decider`); this
module adds the memo tables that let requests share decisions, and the JSON the page reads.
Decisions are memoised per (agent, learner, utility, state, accrued, t): rollouts from different
states that meet share the rest of their walk.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

import mocdqn
from mocdqn.envs.task import state_id
from mocdqn.evaluation import decider, greedy_path, true_return_distribution
from mocdqn.exact.walks import (
    accrued_key,
    memoised,
    most_probable,
    policy_value,
    prefetch,
    shortest_path_conditions,
    total_variation,
    walk,
)
from mocdqn.learn.agent import UNDEFINED_ACTION, UndefinedGreedyAction, greedy_actions, translated_atoms
from mocdqn.learn.particles import binned
from mocdqn.utilities import UtilityError

from ..errors import from_library
from ..schemas.sweep import MAX_SWEEP_POINTS
from .caches import LRU, OracleCache, uncached_optimum, utility_key
from .errors import Invalid
from .registry import AgentEntry

PROB_DECIMALS = 10


@dataclass(frozen=True)
class Query:
    """A validated distribution query."""

    state: tuple            # ints (a modelled task's state) or floats (a flattened observation: no exact model)
    accrued: np.ndarray        # float64 [d]
    t: int
    utility: object            # spec as given, or None
    learner: int | None
    pair: tuple[int, int]
    include_probs: bool = False

    @property
    def acc_key(self) -> tuple[float, ...]:
        return accrued_key(self.accrued)


#: States listed for an agent whose task has no exact model: the visited ones its checkpoint keeps.
MAX_VISITED = 300


def visited_listing(agent: mocdqn.Agent) -> dict:
    """The states of a task without an exact model: the decision points the agent's training visited (kept
    with its checkpoint, `Trainer.visited_states`; the start alone if none), each with the accrued return
    and time it was visited at, and a 2-D embedding to click: the first two principal components of the
    network's encoding of the observations (``layout.kind == "embedding"``)."""
    task = agent.task
    visited = list(agent.metadata.get("visited") or [])[:MAX_VISITED]
    if not visited:
        visited = [{"obs": list(task.observation(task.initial_state())), "accrued": [0.0] * task.n_objectives, "t": 0}]
    rows = []
    for k, v in enumerate(visited):
        obs = [float(x) for x in v["obs"]]
        acc = [float(x) for x in v["accrued"]]
        t = int(min(int(v["t"]), task.horizon - 1))
        rows.append({"id": f"v{k}", "state": obs, "label": f"v{k}: {task.label(tuple(obs))}, t = {t}",
                     "accrued": acc, "t": t, "on_greedy_path": False, "terminal": False, "visited": True})
    enc = task.encode_batch(np.asarray([r["state"] for r in rows], dtype=np.float32)).astype(np.float64)
    centred = enc - enc.mean(0, keepdims=True)
    if len(rows) > 1 and np.abs(centred).max() > 0:
        _, sv, vt = np.linalg.svd(centred, full_matrices=False)
        xy = centred @ vt[:2].T
        explained = (sv[:2] ** 2 / max(float((sv ** 2).sum()), 1e-12)).tolist()
    else:
        xy, explained = np.zeros((len(rows), 2)), [0.0, 0.0]
    if xy.shape[1] < 2:
        xy = np.concatenate([xy, np.zeros((len(rows), 2 - xy.shape[1]))], axis=1)
        explained = explained + [0.0] * (2 - len(explained))
    layout = {"kind": "embedding", "method": "pca", "explained": [round(float(e), 4) for e in explained],
              "points": [{"id": r["id"], "x": round(float(p[0]), 5), "y": round(float(p[1]), 5), "t": r["t"]}
                         for r, p in zip(rows, xy)],
              "note": f"{task.name} has no exact model: the states listed are {len(rows)} the agent visited in training"}
    return {"layout": layout, "start": rows[0]["id"], "states": rows, "exact_model": False}


def states_listing(agent: mocdqn.Agent) -> dict:
    """Every reachable state of the agent's task, where the page draws it, and the (accrued, t) at which
    the distribution view opens it: along the agent's own greedy path (learner 0, its utility) where
    that path visits the state, otherwise along a shortest path from the start. A task without an exact
    model lists the states its training visited (`visited_listing`)."""
    task = agent.task
    if not task.has_exact_model:
        return visited_listing(agent)
    graph = task.graph()
    path = greedy_path(agent)
    on_path = {}
    for step in path:
        on_path.setdefault(tuple(step.state), (list(step.accrued), step.t))
    if path:   # the state the path ends in is on it too
        last = path[-1]
        gamma = np.asarray(task.gamma, dtype=float)
        nxt = most_probable(task.transitions(last.state, last.action))[1]
        acc = (np.asarray(last.accrued) + gamma ** last.t * np.asarray(last.reward)).tolist()
        on_path.setdefault(tuple(nxt), (acc, last.t + 1))
    shortest = shortest_path_conditions(task)
    rows = []
    for s in graph.states:
        acc, t = on_path.get(s, shortest[s])
        rows.append({"id": state_id(s), "state": list(s), "label": task.label(s), "accrued": acc,
                     "t": int(min(t, task.horizon - 1)), "on_greedy_path": s in on_path,
                     "terminal": s in graph.terminal})
    return {"layout": task.layout(), "start": state_id(graph.start), "states": rows, "exact_model": True}


def validate(entry: AgentEntry, state, accrued, t, utility, learner, objectives=None,
             include_probs: bool = False) -> Query:
    """Check a query against the agent's task; every refusal names the field and what is allowed."""
    task = entry.agent.task
    d = task.n_objectives
    if not task.has_exact_model:
        values = np.asarray(state, dtype=np.float64).reshape(-1)
        n_obs = task.encoding.n_obs
        if values.size != n_obs or not np.all(np.isfinite(values)):
            raise Invalid("state", f"state: {task.name} states are {task.state_form} (finite); got {len(values)} value(s) "
                                   f"(GET /api/agents/{entry.id}/states lists the visited ones)")
        s = tuple(float(x) for x in values)
    else:
        if any(float(x) != int(x) for x in state):
            raise Invalid("state", f"state: {list(state)} is not a reachable state of {task.name}; expected "
                                   f"{task.state_form} (whole numbers; GET /api/agents/{entry.id}/states lists them)")
        s = tuple(int(x) for x in state)
        if s not in set(task.states()):
            raise Invalid("state", f"state: {list(s)} is not a reachable state of {task.name}; expected "
                                   f"{task.state_form} (GET /api/agents/{entry.id}/states lists them)")
    if accrued is None:
        acc = np.zeros(d)
    else:
        acc = np.asarray(accrued, dtype=float).reshape(-1)
        if acc.size != d:
            raise Invalid("accrued", f"accrued: needs {d} values (one per objective: "
                                           f"{', '.join(task.objective_names)}), got {acc.size}")
        if not np.all(np.isfinite(acc)):
            raise Invalid("accrued", "accrued: values must be finite numbers")
    if isinstance(t, bool) or not isinstance(t, int) or not 0 <= t < task.horizon:
        raise Invalid("t", f"t: must be a whole number in 0..{task.horizon - 1} (the horizon is {task.horizon}), got {t!r}")
    if learner is not None and not 0 <= learner < entry.agent.n_learners:
        raise Invalid("learner", f"learner: must be in 0..{entry.agent.n_learners - 1}, got {learner}")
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
            raise Invalid("objectives", f"objectives: two different indices in 0..{d - 1} "
                                              f"({', '.join(task.objective_names)}), got {objectives}")
        pair = (int(objectives[0]), int(objectives[1]))
    return Query(s, acc, int(t), utility, learner, pair, include_probs)


# ----------------------------------------------------------------------------------- computation
def _prefix(entry: AgentEntry, learner: int, utility: mocdqn.Utility) -> tuple:
    """The memo key of one (agent, learner, utility): decisions under it are shared."""
    return (entry.token, learner, utility_key(utility))


def decide(entry: AgentEntry, utility: mocdqn.Utility, learner: int, decisions: LRU):
    """The learner's ESR-greedy action at a decision point, scored by ``utility``, memoised in ``decisions``."""
    return memoised(decider(entry.agent, utility, learner), decisions, _prefix(entry, learner, utility))


def prefetch_decisions(entry: AgentEntry, utility: mocdqn.Utility, learner: int, starts, decisions: LRU,
                       batch: int = 256) -> int:
    """The greedy walks from many ``starts [(state, accrued, t)]`` at once, in lockstep (one network pass
    per step for all of them), into ``decisions``; returns the number of network rows."""
    return prefetch(entry.agent.task, decider(entry.agent, utility, learner), starts, decisions,
                    _prefix(entry, learner, utility), batch)


def rollout(entry: AgentEntry, q: Query, utility: mocdqn.Utility, learner: int, decisions: LRU | None = None) -> dict:
    """The ESR-greedy rollout from (state, accrued, t) through the exact model (`mocdqn.exact.walks.walk`:
    most probable successors), with its utility and the greedy policy's exact value from there."""
    decisions = LRU(4096) if decisions is None else decisions   # the policy's value below asks again
    how = decide(entry, utility, learner, decisions)
    try:
        out = walk(entry.agent.task, how, q.state, q.accrued, q.t).to_json()
    except UndefinedGreedyAction as e:
        # no rollout to claim as the greedy one: it has no action somewhere on its way
        return {"steps": [], "return": q.accrued.tolist(), "utility": None, "final_state": list(q.state),
                "policy_value": None, "undefined": str(e).removeprefix("utility: ")}
    out["utility"] = _finite(utility(torch.as_tensor(out["return"], dtype=torch.float64)))
    undefined = None
    try:
        out["policy_value"] = greedy_policy_value(entry, q, utility, learner, decisions)
    except UndefinedGreedyAction as e:   # on an outcome the drawn path does not take
        out["policy_value"], undefined = None, str(e).removeprefix("utility: ")
    return {"steps": out["steps"], "return": out["return"], "utility": out["utility"], "final_state": out["final_state"],
            "policy_value": out["policy_value"], "undefined": undefined}


def sampled_rollout(entry: AgentEntry, q: Query, utility: mocdqn.Utility, learner: int) -> dict:
    """The greedy policy's path on a task without an exact model: one real episode of the environment from
    its seeded reset (``reset(seed=0)``: the listed start) when ``q`` is that start at t = 0 with nothing
    accrued, the learner choosing by ``utility``. From any other state there is no way to put a generic
    environment there: no rollout (``note`` says so)."""
    agent, task = entry.agent, entry.agent.task
    start = np.asarray(task.observation(task.initial_state()), dtype=np.float64)
    at_start = (q.t == 0 and not np.any(q.accrued) and np.allclose(np.asarray(q.state, dtype=np.float64), start, atol=1e-6))
    empty = {"steps": [], "return": q.accrued.tolist(), "utility": None, "final_state": list(q.state),
             "policy_value": None, "undefined": None}
    if not at_start:
        return {**empty, "note": f"{task.name} has no exact model: the greedy path is drawn from the start only "
                                 f"(one real episode); from here it would need the environment put in this state"}
    env = task.make_env()
    obs, _ = env.reset(seed=0)
    gamma = np.asarray(task.gamma, dtype=np.float64)
    acc, steps, t, done = np.zeros(task.n_objectives), [], 0, False
    try:
        while not done:
            flat = np.asarray(obs, dtype=np.float32).reshape(-1)
            scores = agent.scores(flat[None], acc[None], np.array([t]), utilities=[utility], learner=learner)
            a = int(greedy_actions(scores)[0])
            if a == UNDEFINED_ACTION:
                return {**empty, "steps": steps, "return": acc.tolist(), "final_state": flat.tolist(),
                        "undefined": f"no action has a finite expected utility at t = {t} of the sampled episode"}
            obs, r, terminated, truncated, _ = env.step(a)
            r = np.asarray(r, dtype=np.float64).reshape(-1)
            steps.append({"state": [float(x) for x in flat], "action": a, "reward": r.tolist(), "accrued": acc.tolist(), "t": t})
            acc = acc + gamma ** t * r
            t += 1
            done = terminated or truncated
    finally:
        env.close()
    final = [float(x) for x in np.asarray(obs, dtype=np.float64).reshape(-1)]
    note = ("one sampled episode of the environment (reset seed 0); the policy's ESR is an average over many: "
            "`mocdqn evaluate`") if task.stochastic else "the environment's episode from its start (deterministic)"
    return {"steps": steps, "return": acc.tolist(), "utility": _finite(utility(torch.as_tensor(acc, dtype=torch.float64))),
            "final_state": final, "policy_value": None, "undefined": None, "sampled": True, "note": note}


NO_OPTIMUM = {"value": None, "first_action": None, "trajectory": {"states": [], "actions": [], "final_state": None},
              "final_return": [], "worst": None, "no_exact_model": True}


def greedy_policy_value(entry: AgentEntry, q: Query, utility: mocdqn.Utility, learner: int, decisions: LRU) -> float | None:
    """E[u(G)] of the learner's greedy policy from (state, accrued, t), exactly, over every outcome of the
    model (the rollout follows only the most probable one). It is what the oracle's optimum is compared
    with: on a stochastic task one rollout's utility is one outcome's, not the policy's ESR. None when
    the outcome tree is too large.
    """
    task = entry.agent.task
    if q.state in task.graph().terminal:
        return _finite(utility(torch.as_tensor(q.accrued, dtype=torch.float64)))
    value = policy_value(task, decide(entry, utility, learner, decisions), utility, q.state, q.accrued, q.t)
    return None if value is None else _finite(value)


def true_returns(entry: AgentEntry, learner: int, decisions: LRU, queries, own: mocdqn.Utility | None = None) -> list:
    """`mocdqn.evaluation.true_return_distribution` at each ``(state, accrued, t, action)`` of
    ``queries`` for one learner (its own greedy policy after the action; ``own``: the utility that policy
    was learned for, default the learner's, a conditioned agent's the one of its answer): ``(points,
    probs)`` or None. The walks from every query's successors go first in lockstep
    (`prefetch_decisions`); the exact walks then read their decisions from the memo."""
    agent, task = entry.agent, entry.agent.task
    own = agent.utilities[learner] if own is None else own
    gamma = np.asarray(task.gamma, dtype=np.float64)
    starts = [(nxt, np.asarray(acc, dtype=np.float64) + gamma ** t * np.asarray(reward, dtype=np.float64), t + 1)
              for state, acc, t, a in queries for _, nxt, reward, ended in task.transitions(tuple(state), a) if not ended]
    prefetch_decisions(entry, own, learner, starts, decisions)
    how = decide(entry, own, learner, decisions)
    return [true_return_distribution(agent, tuple(state), a, acc, t, learner=learner, decide=how)
            for state, acc, t, a in queries]


def true_distributions(entry: AgentEntry, q: Query, dist: mocdqn.ReturnDistribution, decisions: LRU) -> dict:
    """Per legal action, what its learned distribution estimates, exactly (`true_returns`: take it,
    then the answering learner's own greedy policy): the return points and their probabilities, E[Z]
    and the total variation between the learned distribution and the truth projected on the same
    grid (the critic's error, 0..1); None for an illegal action or a tree too large.
    """
    legal = [a for a in range(dist.probs.shape[0]) if dist.legal[a]]
    found = dict(zip(legal, true_returns(entry, dist.learner, decisions, [(q.state, q.accrued, q.t, a) for a in legal],
                                         own=dist.learner_utility)))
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


#: The all-objectives view of a categorical agent: its atoms holding at least this probability, at most
#: POINTS_MAX of them (the most probable first).
POINTS_MIN_MASS = 1e-4
POINTS_MAX = 500


def return_points(dist: mocdqn.ReturnDistribution, action: int) -> dict:
    """Action's distribution as weighted points in the space of every objective (``ReturnPoints``): a particle
    agent's particles as they are, a categorical agent's atoms holding the most mass."""
    if dist.particles is not None:
        z = np.asarray(dist.particles[action], dtype=np.float64)
        return {"z": np.round(z, 6).tolist(), "w": [round(1.0 / len(z), 9)] * len(z), "kind": "particles",
                "shown_mass": 1.0}
    p = np.asarray(dist.probs[action], dtype=np.float64)
    keep = np.flatnonzero(p >= POINTS_MIN_MASS)
    keep = keep[np.argsort(-p[keep], kind="stable")[:POINTS_MAX]]
    return {"z": np.round(dist.support.atoms[keep], 6).tolist(), "w": np.round(p[keep], PROB_DECIMALS).tolist(),
            "kind": "atoms", "shown_mass": round(float(p[keep].sum()), 6)}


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


def _values_text(name: str, values: np.ndarray, hit: np.ndarray) -> str:
    """``hit`` (some of the sorted ``values`` an objective takes on the support) in words."""
    lo, hi = float(hit.min()), float(hit.max())
    if hit.size == 1:
        return f"{name} = {lo:g}"
    if hit.size == np.count_nonzero(values <= hi):
        return f"{name} ≤ {hi:g}"
    if hit.size == np.count_nonzero(values >= lo):
        return f"{name} ≥ {lo:g}"
    return f"{name} in [{lo:g}, {hi:g}]"


def undefined_region(returns: np.ndarray, bad: np.ndarray, task: mocdqn.Task) -> str:
    """Where on the support the utility is not finite, in words. Exactly, when the bad atoms are whole
    slices of objectives (a division by r1, the log of r0 - c): ``r1 (time) = 0``, ``r0 (x) ≤ 3``,
    ``r0 (x) = 0 or r1 (y) = 0``; otherwise the box around them, per objective whose values they do not
    all cover, joined by "and" ("everywhere" when they cover the support). ``returns [K, d]``, ``bad [K]``."""
    grid = np.round(returns, 9)
    names = [f"r{k}" if name == f"r{k}" else f"r{k} ({name})" for k, name in enumerate(task.objective_names)]
    slices, covered = [], np.zeros_like(bad)
    for k in range(grid.shape[1]):
        values = np.unique(grid[:, k])
        full = np.array([v for v in values if bad[grid[:, k] == v].all()])
        if 0 < full.size < values.size:
            slices.append(_values_text(names[k], values, full))
            covered |= np.isin(grid[:, k], full)
    if slices and np.array_equal(covered, bad):
        return " or ".join(slices)
    box = []
    for k in range(grid.shape[1]):
        values, hit = np.unique(grid[:, k]), np.unique(grid[bad, k])
        if hit.size < values.size:
            box.append(_values_text(names[k], values, hit))
    return "within " + " and ".join(box) if box else "everywhere"


def undefined_utility(dist: mocdqn.ReturnDistribution, task: mocdqn.Task) -> list[dict | None]:
    """Per action, why its expected utility is undefined (None where it is finite, or the action illegal).

    E[u] = sum_k p_k u(G_acc + gamma^t z_k) is not finite when u is not finite (NaN or +-inf: a division
    by zero, the log of a non-positive return) at an atom the action's distribution reaches, even with
    little mass there: ``{"atoms": atoms where u is not finite, "mass": the action's probability on them,
    "where": the region (`undefined_region`), "values": which of "nan", "+inf", "-inf" occur, "text": the
    sentence the page shows}``. With every atom finite, the sum itself overflowed (atoms 0)."""
    if np.isfinite(dist.expected_utility[dist.legal]).all():
        return [None] * dist.probs.shape[0]   # the common case: nothing to explain, no utility pass
    support = dist.support
    gamma = torch.as_tensor(np.asarray(task.gamma, dtype=np.float64)).reshape(-1).expand(support.n_objectives)
    returns_t = translated_atoms(torch.as_tensor(dist.atoms, dtype=torch.float64),
                                 torch.as_tensor(dist.accrued, dtype=torch.float64)[None], torch.tensor([dist.t]), gamma)[0]
    u = dist.utility(returns_t).numpy().astype(np.float64)                            # [K]
    returns = returns_t.numpy()
    bad = ~np.isfinite(u)
    kinds = [name for name, hit in (("nan", np.isnan(u)), ("+inf", u == np.inf), ("-inf", u == -np.inf)) if hit.any()]
    where = undefined_region(returns, bad, task) if bad.any() else None
    out = []
    for a in range(dist.probs.shape[0]):
        if not dist.legal[a] or np.isfinite(dist.expected_utility[a]):
            out.append(None)
            continue
        n = int(bad.sum())
        mass = float(dist.probs[a].astype(np.float64) @ bad)
        if n:
            text = (f"u is not finite ({', '.join(kinds)}) where {where}: {n} atom{'s' if n != 1 else ''} holding "
                    f"p = {mass:.3g} of this action's distribution")
        else:
            text = "u is finite at every atom but E[u] overflows"
        out.append({"atoms": n, "mass": float(f"{mass:.4g}"), "where": where, "values": kinds, "text": text})
    return out


def greedy_undefined(dist: mocdqn.ReturnDistribution, terminal: bool, roll: dict) -> str | None:
    """Why there is no greedy action or greedy policy to show (None when there is): no legal action has a
    finite E[u] here, or the greedy policy has none at a later state of the rollout or its outcomes."""
    if terminal:
        return None
    if dist.greedy_action is None:
        return f"no legal action has a finite expected utility under {dist.utility.spec} here"
    return roll.get("undefined")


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


def optimum_json(opt, q: Query, utility: mocdqn.Utility, task: mocdqn.Task | None = None) -> dict:
    if opt is None:   # a terminal state: nothing left to decide
        value = _finite(utility(torch.as_tensor(q.accrued, dtype=torch.float64)))
        return {"value": value, "first_action": None, "trajectory": {"states": [], "actions": [], "final_state": list(q.state)},
                "final_return": q.accrued.tolist(), "worst": value}
    last = opt.trajectory[-1]
    # the oracle's trajectory follows the most probable successor; so does its last move
    final_state = most_probable(task.transitions(last.state, last.action))[1] if task is not None else None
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
        self.listings = LRU(64)        # agent token -> its states listing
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
        ukey = utility_key(u)
        rkey = (entry.token, idx, ukey, q.state, q.acc_key, q.t)
        roll = self.rollouts.get(rkey) if cached else None
        if not task.has_exact_model:
            if roll is None:
                with entry.lock, torch.inference_mode():
                    roll = sampled_rollout(entry, q, u, idx)
                self.rollouts.put(rkey, roll)
            return roll
        pkey = (entry.token, idx, ukey)
        if roll is None and cached and prefetch and self.prefetched.get(pkey) is None and self._second_state(pkey, rkey):
            # a second state under this (agent, learner, utility): the user is browsing states, not
            # dragging a slider (every drag step is a new utility, seen once: it walks only its own
            # rollout). Walk from every listed state at once
            starts = [(tuple(r["state"]), r["accrued"], r["t"]) for r in self.states(entry)["states"]
                      if not r["terminal"]] + [(q.state, q.accrued, q.t)]
            with entry.lock:
                try:
                    prefetch_decisions(entry, u, idx, starts, self.decisions)
                except UndefinedGreedyAction:
                    pass   # some walk has no greedy action: each rollout finds out for itself below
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
        undefined = undefined_utility(dist, task)
        actions = []
        for a in range(dist.probs.shape[0]):
            row = {"action": a, "name": task.action_names[a], "legal": bool(dist.legal[a]),
                   "expected_return": dist.expected_return[a].tolist(),
                   "expected_utility": _finite(dist.expected_utility[a]),
                   "undefined": undefined[a],
                   "joint": joints[a].tolist(), "marginals": [m[a].tolist() for m in marginals]}
            if q.include_probs:
                row["probs"] = np.round(dist.probs[a], PROB_DECIMALS).tolist()
            row["points"] = return_points(dist, a) if dist.legal[a] else None
            actions.append(row)
        exact = task.has_exact_model
        terminal = exact and q.state in task.graph().terminal
        roll = self.greedy_rollout(entry, q, u, idx, cached=cached, prefetch=True)
        if not exact:
            optimum, truth = dict(NO_OPTIMUM), None
        else:
            if terminal:
                opt = None
            elif cached:
                opt = self.oracles.optimum(task, u, q.state, q.accrued, q.t)
            else:
                opt = uncached_optimum(mocdqn.make_task(**task.to_json()), u, q.state, q.accrued, q.t)
            optimum = optimum_json(opt, q, u, task)
            with entry.lock, torch.inference_mode():
                try:
                    truth = None if terminal else true_distributions(entry, q, dist, self.decisions if cached else LRU(4096))
                except UndefinedGreedyAction:   # the answering learner's own utility is undefined after some action
                    truth = None
        return {
            "agent": entry.id, "learner": idx, "learner_utility": dist.learner_utility.to_json(),
            "utility": u.to_json(), "utility_spec": u.spec, "answered_by": dist.answered_by,
            "state": list(q.state), "accrued": q.accrued.tolist(), "t": q.t,
            "objective_names": list(task.objective_names), "action_names": list(task.action_names),
            "support": support.to_json(), "pair": [i, j],
            "axes": [support.axis(i).tolist(), support.axis(j).tolist() if i != j else [0.0]],
            "actions": actions, "greedy_action": dist.greedy_action, "rollout": roll,
            "greedy_undefined": greedy_undefined(dist, terminal, roll),
            "optimum": optimum, "attains": attains_optimum(roll["policy_value"], optimum["value"]), "terminal": terminal,
            "exact_model": exact,
            "utility_map": utility_map(dist, task, q.pair), "truth": truth,
            "thresholds": threshold_odds(dist, task, truth),
            "caveats": support_caveats(task, support, u, q) + ([dist.caveat] if dist.caveat else []),
            "caveat": dist.caveat,
        }

    def states(self, entry: AgentEntry) -> dict:
        """The ``GET /api/agents/{id}/states`` payload, once per loaded agent (see `states_listing`)."""
        hit = self.listings.get(entry.token)
        if hit is None:
            with entry.lock:
                hit = states_listing(entry.agent)
            self.listings.put(entry.token, hit)
        return hit


def policy_map(service: DistributionService, entry: AgentEntry, utility, learner: int | None) -> dict:
    """The greedy action at every non-terminal listed state (with the listing's accrued and t), next to
    the oracle's exact action values there: which states the agent decides optimally under ``utility``,
    and how much each other decision loses (regret = max_a Q*(a) - Q*(greedy), Q* the exact ESR of
    taking the action and acting optimally after), and how far the critic's distribution of the greedy
    action is from the truth it estimates (total variation). One network pass for all states."""
    agent, task = entry.agent, entry.agent.task
    listing = service.states(entry)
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
        x = agent.features(obs, acc.astype(np.float32), ts, agent.theta_for(u))
        # a particle agent's points, binned per greedy row below (the whole [B, A, K] of a 6-objective grid
        # would be hundreds of MiB); a categorical agent's probabilities
        probs = (agent.points(x, idx) if agent.particle_based else agent.probs(x, idx)).double().numpy()
    greedy = greedy_actions(scores).tolist()     # UNDEFINED_ACTION where no legal action has a finite E[u]
    legal = agent.legal(obs).numpy()
    if not task.has_exact_model:      # no oracle to judge the decisions by: the greedy actions alone
        out = [{"id": r["id"], "state": r["state"], "accrued": r["accrued"], "t": r["t"],
                "greedy_action": None if a == UNDEFINED_ACTION else int(a), "optimal_actions": None,
                "action_values": None, "expected_utility": [_finite(x) for x in s.tolist()], "regret": None,
                "optimal": None, "critic_tv": None} for r, a, s in zip(rows, greedy, scores)]
        return {"agent": entry.id, "learner": idx, "answered_by": dist.answered_by, "utility_spec": u.spec,
                "action_names": list(task.action_names), "states": out, "exact_model": False,
                "summary": {"states": len(out), "optimal": None, "worst_regret": None, "worst_state": None,
                            "median_critic_tv": None, "worst_critic_tv": None, "worst_critic_state": None}}
    # the critic's error on each greedy action: its learned distribution against the truth (the action,
    # then the learner's own greedy policy); none where the greedy action is undefined
    defined = [k for k, a in enumerate(greedy) if a != UNDEFINED_ACTION]
    with entry.lock, torch.inference_mode():
        try:
            found = true_returns(entry, idx, service.decisions, [(rows[k]["state"], rows[k]["accrued"], rows[k]["t"], greedy[k])
                                                                 for k in defined], own=dist.learner_utility)
        except UndefinedGreedyAction:   # the learner's own utility is undefined somewhere after: no truth to compare
            found = [None] * len(defined)
    truths = [None] * len(rows)
    for k, truth in zip(defined, found):
        truths[k] = truth
    def learned(p, a):   # the greedy action's distribution on the grid: [K]
        return binned(p[a], agent.support) if agent.particle_based else p[a]

    critic = [None if truth is None else round(total_variation(agent.support, learned(p, a), *truth), 6)
              for truth, a, p in zip(truths, greedy, probs)]
    # solve once from the start: the listed states' nodes are then in the oracle's memo
    service.oracles.optimum(task, u, task.initial_state(), np.zeros(task.n_objectives), 0)
    out = []
    for r, a, ok, tv in zip(rows, greedy, legal, critic):
        q = service.oracles.action_values(task, u, tuple(r["state"]), r["accrued"], r["t"])
        q = np.where(ok, q, -np.inf)
        best = float(q.max())
        optimal = [b for b in range(len(q)) if ok[b] and attains_optimum(float(q[b]), best)]
        undefined = a == UNDEFINED_ACTION      # no legal action has a finite learned E[u]: no decision to judge
        out.append({"id": r["id"], "state": r["state"], "accrued": r["accrued"], "t": r["t"],
                    "greedy_action": None if undefined else int(a), "optimal_actions": optimal,
                    "action_values": [_finite(x) for x in q],
                    "regret": None if undefined else 0.0 if a in optimal else best - float(q[a]),
                    "optimal": not undefined and a in optimal, "critic_tv": tv})
    worst = max((x for x in out if x["regret"] is not None), key=lambda x: x["regret"], default=None)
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


def sweep(service: DistributionService, entry: AgentEntry, q: Query, param: str, values, param2: str | None = None,
          values2=None) -> dict:
    """The POST /sweep payload: `sweep_point` at every value (or pair of values) of the parameter(s)."""
    grid = sweep_utilities(entry, q, param, values, param2, values2)
    task = entry.agent.task
    return {"agent": entry.id, "param": param, "param2": param2, "values": values, "values2": values2,
            "state": list(q.state), "accrued": q.accrued.tolist(), "t": q.t,
            "objective_names": list(task.objective_names), "action_names": list(task.action_names),
            "points": [sweep_point(service, entry, q, u, v, w) for u, v, w in grid]}


def sweep_point(service: DistributionService, entry: AgentEntry, q: Query, u: mocdqn.Utility, value: float,
                value2: float | None = None) -> dict:
    """One point of a parameter sweep: what the agent and the oracle do at ``q`` under ``u``."""
    agent, task = entry.agent, entry.agent.task
    uq = Query(q.state, q.accrued, q.t, u.to_json(), q.learner, q.pair)
    dist = service.learned(entry, uq)
    terminal = task.has_exact_model and q.state in task.graph().terminal
    roll = service.greedy_rollout(entry, uq, dist.utility, dist.learner)
    if task.has_exact_model:
        opt = None if terminal else service.oracles.optimum(task, dist.utility, q.state, q.accrued, q.t)
        optimum = optimum_json(opt, uq, dist.utility, task)
    else:
        optimum = dict(NO_OPTIMUM)
    value_opt, value_roll = optimum["value"], roll["utility"]
    attains = attains_optimum(roll["policy_value"], value_opt)
    return {
        "value": float(value), "value2": value2, "utility_spec": dist.utility.spec, "learner": dist.learner,
        "answered_by": dist.answered_by, "greedy_action": None if terminal else dist.greedy_action,
        "expected_utility": [_finite(x) if legal else None for x, legal in zip(dist.expected_utility, dist.legal)],
        "rollout_return": roll["return"], "rollout_utility": value_roll, "rollout_final_state": roll["final_state"],
        "policy_value": roll["policy_value"],
        "optimum_value": value_opt, "optimum_first_action": optimum["first_action"],
        "optimum_return": list(optimum["final_return"]), "attains": attains,
        "caveats": support_caveats(task, agent.support, dist.utility, q) + ([dist.caveat] if dist.caveat else []),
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
            raise Invalid(field, f"{field}: {name!r} is not a scalar parameter of {base.name}; allowed: {allowed}")
    if param2 is not None and param2 == param:
        raise Invalid("param2", f"param2: must differ from param ({param!r})")
    if param2 is not None and values2 is None:
        raise Invalid("values2", f"values2: a map over {param2!r} needs its values")
    if param2 is None and values2 is not None:
        raise Invalid("param2", "param2: values2 was given without param2 (a map needs both)")
    if param2 is not None:
        if len(values) * len(values2) > MAX_SWEEP_POINTS:
            raise Invalid("values2", f"values2: a map of {len(values)} x {len(values2)} = "
                                           f"{len(values) * len(values2)} points is more than {MAX_SWEEP_POINTS}")
    def each(field: str, name: str, vals) -> list[mocdqn.Utility]:
        out = []
        for i, value in enumerate(vals):
            try:
                out.append(base.with_params(**{name: float(value)}))
            except UtilityError as e:
                raise Invalid(f"{field}[{i}]", f"{field}[{i}]: {e}") from None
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
