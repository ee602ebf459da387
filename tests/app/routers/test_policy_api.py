"""POST /api/agents/{id}/policy: the greedy action at every listed state against the exact oracle's
action values there; refusals name the field."""
from __future__ import annotations

import numpy as np
import pytest

import mocdqn
from mocdqn.exact.oracle import Oracle


def post(client, agent, **body):
    return client.post(f"/api/agents/{agent}/policy", json=body)


@pytest.mark.parametrize("agent, utility", [
    ("dst-deadlines", "dst-debt:debt=20,deadline=17"),
    ("dst-deadlines", None),
    ("toy-product", "expr:r0"),
    ("fruit-tree-3-product", None),
])
def test_every_listed_state_is_what_distribution_and_a_fresh_oracle_say(client, agents, agent, utility):
    r = post(client, agent, utility=utility)
    assert r.status_code == 200, r.text
    body = r.json()
    listing = client.get(f"/api/agents/{agent}/states").json()
    listed = [s for s in listing["states"] if not s["terminal"]]
    assert [s["id"] for s in body["states"]] == [s["id"] for s in listed]
    task = agents[agent].task
    u = mocdqn.utility(body["utility_spec"], n_objectives=task.n_objectives)
    oracle = Oracle(task, u)
    # every state for the small tasks, a spread of them on DST
    for row in body["states"][:: max(1, len(body["states"]) // 12)]:
        one = client.post(f"/api/agents/{agent}/distribution", json={
            "state": row["state"], "accrued": row["accrued"], "t": row["t"], "utility": utility}).json()
        assert row["greedy_action"] == one["greedy_action"]
        # the critic's error on the greedy action: /distribution's truth for it
        assert row["critic_tv"] == pytest.approx(one["truth"]["actions"][row["greedy_action"]]["tv"], abs=2e-6)
        q = oracle.action_values(tuple(row["state"]), row["accrued"], row["t"])
        legal = [a["legal"] for a in one["actions"]]
        best = max(v for v, ok in zip(q, legal) if ok)
        assert row["action_values"] == [pytest.approx(v) if ok else None for v, ok in zip(q, legal)]
        assert row["optimal"] is bool(q[row["greedy_action"]] >= best - 1e-6 * max(1, abs(best)))
        assert row["regret"] == pytest.approx(0.0 if row["optimal"] else best - q[row["greedy_action"]])
        assert set(row["optimal_actions"]) == {a for a, (v, ok) in enumerate(zip(q, legal)) if ok and v >= best - 1e-6 * max(1, abs(best))}
    summary = body["summary"]
    assert summary["states"] == len(body["states"]) and summary["optimal"] == sum(s["optimal"] for s in body["states"])
    assert summary["worst_regret"] == pytest.approx(max(s["regret"] for s in body["states"]))
    assert (summary["worst_state"] is None) is (summary["worst_regret"] == 0)
    tvs = [s["critic_tv"] for s in body["states"]]
    assert summary["median_critic_tv"] == pytest.approx(float(np.median(tvs)))
    assert summary["worst_critic_tv"] == max(tvs)
    assert next(s for s in body["states"] if s["id"] == summary["worst_critic_state"])["critic_tv"] == max(tvs)


def test_toy_start_against_the_hand_values(client):
    """s0 of the toy under u = r0: a0 is worth 5, a1 (the gamble) 6 (see TOY_HAND in the distribution tests)."""
    body = post(client, "toy-product", utility="expr:r0").json()
    s0 = next(s for s in body["states"] if s["id"] == "0")
    assert s0["action_values"] == [pytest.approx(5.0), pytest.approx(6.0)]
    assert s0["optimal_actions"] == [1]
    assert s0["optimal"] is (s0["greedy_action"] == 1)
    assert s0["regret"] == pytest.approx(0.0 if s0["optimal"] else 1.0)
    # s1 and s2 have one legal action: it is the greedy and the optimal one, the other is null
    for sid in ("1", "2"):
        row = next(s for s in body["states"] if s["id"] == sid)
        assert row["action_values"][1] is None and row["optimal"] and row["greedy_action"] == 0


def test_the_learner_answering_is_named(client):
    body = post(client, "dst-deadlines", utility="dst-debt:debt=20,deadline=17.5").json()
    assert body["answered_by"] == "nearest-learner"
    fixed = post(client, "dst-deadlines", utility="dst-debt:debt=20,deadline=16", learner=4).json()
    assert fixed["learner"] == 4 and fixed["answered_by"] == "rescalarised"
    assert np.all([s["greedy_action"] in range(4) for s in fixed["states"]])


@pytest.mark.parametrize("body, field", [
    ({"utility": "nope"}, "utility.name"),
    ({"learner": 9}, "learner"),
    ({"utility": "dst-debt:deadline=1e999"}, "utility.params.deadline"),
    ({"colour": 1}, "colour"),
])
def test_refusals_name_the_field(client, client_error, body, field):
    client_error(post(client, "dst-deadlines", **body), field, 422)
