"""An undefined expected utility (NaN or +-inf, an expression's division by zero or log of a non-positive
return) is explained by the API: per action, where u is not finite on the support and how much of the
action's distribution is there; and no greedy action, rollout or verdict is drawn from it."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn


def post(client, agent, **body):
    return client.post(f"/api/agents/{agent}/distribution", json=body)


def bad_mass(agent, state, accrued, t, spec):
    """Per action, the probability on atoms where u(accrued + gamma^t z) is not finite, from the library."""
    task = agent.task
    dist = agent.return_distribution(np.asarray(task.observation(tuple(state))), accrued, t, utility=spec)
    returns = np.asarray(accrued)[None] + np.asarray(task.gamma) ** t * agent.support.atoms
    u = dist.utility(torch.as_tensor(returns, dtype=torch.float64)).numpy()
    bad = ~np.isfinite(u)
    return bad, dist.probs @ bad


@pytest.mark.parametrize("agent_id, state, spec, where", [
    ("dst-deadlines", [0, 0], "expr:r0/r1", "r1 (time) = 0"),        # no time spent: r1 = 0
    ("toy-product", [0], "expr:log(r0 - 0.5)", "r0 = 0"),            # log of a negative number (not reachable)
])
def test_the_undefined_expected_utility_is_explained_per_action(client, agents, agent_id, state, spec, where):
    agent = agents[agent_id]
    r = post(client, agent_id, state=state, utility=spec)
    assert r.status_code == 200, r.text
    body = r.json()
    bad, mass = bad_mass(agent, state, np.zeros(agent.task.n_objectives), 0, spec)
    assert bad.any()
    for a, row in enumerate(body["actions"]):
        assert row["expected_utility"] is None
        explained = row["undefined"]
        assert explained["atoms"] == int(bad.sum())
        assert explained["mass"] == pytest.approx(mass[a], rel=1e-3, abs=1e-300)
        assert where in explained["where"]
        assert explained["where"] in explained["text"] and f"{explained['atoms']} atoms" in explained["text"]
        assert set(explained["values"]) <= {"nan", "+inf", "-inf"} and explained["values"]
    # no greedy action is picked from undefined scores, so no rollout and no verdict either
    assert body["greedy_action"] is None
    assert spec in body["greedy_undefined"]
    roll = body["rollout"]
    assert roll["steps"] == [] and roll["policy_value"] is None and roll["utility"] is None and roll["undefined"]
    assert body["attains"] is None
    # the oracle's optimum is over the exact returns, where the utility may well be defined: still given
    assert "optimum" in body


def test_the_region_is_exact_for_slices_and_a_box_otherwise():
    from app.services.decision import undefined_region

    task = mocdqn.make_task("toy")                                                       # objectives r0, r1
    returns = np.array([[x, y] for x in range(4) for y in range(3)], dtype=float)       # [12, 2]
    r0, r1 = returns[:, 0], returns[:, 1]
    assert undefined_region(returns, r1 == 0, task) == "r1 = 0"
    assert undefined_region(returns, r0 <= 1, task) == "r0 ≤ 1"
    assert undefined_region(returns, r0 >= 2, task) == "r0 ≥ 2"
    assert undefined_region(returns, (r0 == 0) | (r1 == 0), task) == "r0 = 0 or r1 = 0"
    assert undefined_region(returns, (r0 == 1) & (r1 >= 1), task) == "within r0 = 1 and r1 ≥ 1"
    assert undefined_region(returns, np.ones(12, dtype=bool), task) == "everywhere"


def test_a_defined_utility_has_no_explanation(client):
    body = post(client, "dst-deadlines", state=[0, 0], utility="dst-debt:debt=20,deadline=17").json()
    assert all(row["undefined"] is None for row in body["actions"])
    assert body["greedy_undefined"] is None and body["rollout"]["undefined"] is None
    assert isinstance(body["greedy_action"], int)


def test_the_sweep_and_the_policy_map_do_not_pick_an_action_either(client):
    sweep = client.post("/api/agents/dst-deadlines/sweep", json={
        "state": [0, 0], "utility": {"name": "expr", "params": {"expr": "r0 / (r1 * c)", "c": 1}}, "param": "c",
        "values": [1, 2]}).json()
    assert "points" in sweep, sweep
    assert all(p["greedy_action"] is None and p["attains"] is None for p in sweep["points"])
    r = client.post("/api/agents/dst-deadlines/policy", json={"utility": "expr:r0/r1"})
    assert r.status_code == 200, r.text
    rows = r.json()["states"]
    # at the start nothing is spent yet (r1 can be 0 on the support): undefined; every row says so consistently
    start = next(row for row in rows if row["state"] == [0, 0])
    assert start["greedy_action"] is None and start["regret"] is None and start["optimal"] is False
    assert all((row["greedy_action"] is None) == (row["regret"] is None) for row in rows)


def test_the_timeline_scores_an_undefined_utility_without_picking_an_action(client):
    r = client.get("/api/agents/toy-product/timeline", params={"objectives": "0,1", "learner": 0, "utility": "expr:log(r0 - 3)"})
    assert r.status_code == 200, r.text
    for snapshot in r.json()["snapshots"]:
        assert snapshot["greedy_action"] is None
        assert all(action["expected_utility"] is None for action in snapshot["actions"])
