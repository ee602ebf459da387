"""app.services.decision and app.services.caches: the oracle cache returns what a fresh oracle computes, and is reused."""
from __future__ import annotations

import json

import pytest

import mocdqn
from app.services.caches import LRU, OracleCache, uncached_optimum


def test_oracle_cache_matches_a_fresh_oracle():
    task = mocdqn.make_task("deep-sea-treasure")
    u = mocdqn.utility("dst-debt:debt=20,deadline=18.5", n_objectives=2)
    cache = OracleCache()
    for state, acc, t in [((0, 0), [0, 0], 0), ((1, 1), [0, -2], 2), ((0, 1), [0, -5], 5)]:
        got = cache.optimum(task, u, state, acc, t)
        want = uncached_optimum(task, u, state, acc, t)
        assert got.value == pytest.approx(want.value) and got.trajectory == want.trajectory
    hits = cache.results.hits
    assert cache.optimum(task, u, (0, 0), [0.0, 0.0], 0) is cache.optimum(task, u, (0, 0), [0, 0], 0)
    assert cache.results.hits == hits + 2
    # another utility is another entry
    other = cache.optimum(task, mocdqn.utility("dst-debt:debt=20,deadline=15", n_objectives=2), (0, 0), [0, 0], 0)
    assert other.value != cache.optimum(task, u, (0, 0), [0, 0], 0).value


def test_lru_evicts_least_recent():
    lru = LRU(2)
    lru.put("a", 1)
    lru.put("b", 2)
    assert lru.get("a") == 1
    lru.put("c", 3)
    assert lru.get("b") is None and lru.get("a") == 1 and lru.get("c") == 3


def test_rollout_follows_the_agents_greedy_actions(app):
    """The lean rollout picks, at every step, the action `Agent.return_distribution` calls greedy."""
    import numpy as np

    from app.services.decision import rollout, validate

    entry = app.state.registry.get("dst-deadlines")
    agent = entry.agent
    u = mocdqn.utility("dst-debt:debt=20,deadline=16.5", n_objectives=2)
    q = validate(entry, [0, 1], [0.0, -1.0], 1, u.to_json(), None)
    steps = rollout(entry, q, u, 1)["steps"]
    assert steps and steps[0]["state"] == [0, 1] and steps[0]["t"] == 1
    for s in steps:
        obs = np.asarray(agent.task.observation(tuple(s["state"])))
        want = agent.return_distribution(obs, s["accrued"], s["t"], utility=u, learner=1).greedy_action
        assert s["action"] == want
    assert len(steps) <= agent.task.horizon - 1


def test_policy_value_is_the_librarys_exact_greedy_esr(app):
    """The service's policy value is `mocdqn.evaluation.exact_greedy_esr` with memoised decisions."""
    from app.services.caches import LRU
    from app.services.decision import greedy_policy_value, validate
    from mocdqn.evaluation import exact_greedy_esr

    entry = app.state.registry.get("toy-product")
    for spec in ("product", "expr:r0"):
        u = mocdqn.utility(spec, n_objectives=2)
        q = validate(entry, [0], None, 0, u.to_json(), None)
        assert greedy_policy_value(entry, q, u, 0, LRU(16)) == pytest.approx(exact_greedy_esr(entry.agent, (0,), None, 0, utility=u))


def test_prefetched_decisions_equal_sequential_rollouts(app):
    """Walking all listed states in lockstep (batched) decides what one walk at a time decides."""
    from app.services.caches import LRU
    from app.services.decision import prefetch_decisions, rollout, states_listing, validate

    entry = app.state.registry.get("dst-deadlines")
    u = mocdqn.utility("dst-debt:debt=20,deadline=18.5", n_objectives=2)
    rows = [r for r in states_listing(entry.agent)["states"] if not r["terminal"]][:20]
    decisions = LRU(100_000)
    n = prefetch_decisions(entry, u, 3, [(tuple(r["state"]), r["accrued"], r["t"]) for r in rows], decisions)
    assert n > 0
    before = decisions.misses
    for r in rows:
        q = validate(entry, r["state"], r["accrued"], r["t"], u.to_json(), 3)
        assert rollout(entry, q, u, 3, decisions) == rollout(entry, q, u, 3, None)
    assert decisions.misses == before          # every decision of those walks was already there


def test_prefetch_waits_for_a_second_state_under_the_same_utility(app):
    """A slider drag asks each new utility once, at one state: only that rollout is walked. Browsing
    a second state under the same utility walks every listed state at once; answers are unchanged."""
    from app.services.decision import DistributionService, validate

    entry = app.state.registry.get("dst-deadlines")
    service = DistributionService()
    u = mocdqn.utility("dst-debt:debt=20,deadline=17.25", n_objectives=2)
    first = validate(entry, [0, 0], [0.0, 0.0], 0, u.to_json(), None)
    got = service.compute(entry, first)
    walked = len(service.decisions)
    # one rollout's decisions, and the truth's walks (each action, then the learner's own policy)
    assert 0 < walked <= (1 + entry.agent.task.n_actions) * entry.agent.task.horizon
    pkey = (entry.token, got["learner"], json.dumps(u.to_json(), sort_keys=True))
    assert service.prefetched.get(pkey) is None
    assert service.compute(entry, first) == got     # the same state again: still no prefetch
    assert len(service.decisions) == walked and service.prefetched.get(pkey) is None
    second = validate(entry, [1, 1], [0.0, -2.0], 2, u.to_json(), None)
    other = service.compute(entry, second)
    assert service.prefetched.get(pkey) is True     # now the listed states were walked together
    assert len(service.decisions) > walked
    fresh = DistributionService()
    fresh.caching = False
    assert other["rollout"] == fresh.compute(entry, second)["rollout"]
    assert got["rollout"] == fresh.compute(entry, first)["rollout"]
