"""The repository's own agents/ (when present): each loads, lists its states and answers at its start.

Skipped for agents not trained yet; the toy's answer is checked against the exact values.
"""
from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.settings import REPO, Settings

#: measured on the shipped checkpoints (deterministic: fixed weights, an exact walk per utility)
#: 0 of 80 (500k steps, one atom per treasure: a debt between two unit atoms, 19.5 against treasure 19.6, is
#: resolved exactly; the agent on unit atoms missed 6 of these 80, all such debts)
SHIPPED_DST_CONDITIONED_MISSES = 0
SHIPPED_FT_CONDITIONED_MISSES = 1      # weighted:w=0.55,0.45 at 0.984 of its optimum (150k steps)

SHIPPED = ["toy-product", "dst-deadlines", "fruit-tree-3-product", "fruit-tree-2-table1", "dst-conditioned",
           "fruit-tree-2-conditioned"]


@pytest.fixture(scope="module")
def shipped_client(tmp_path_factory):
    from app.main import create_app

    settings = Settings(agents_dir=REPO / "agents", checkpoints_dir=tmp_path_factory.mktemp("ckpt"))
    with TestClient(create_app(settings)) as c:
        yield c


@pytest.mark.parametrize("agent_id", SHIPPED)
def test_shipped_agent_answers(shipped_client, agent_id):
    if not (REPO / "agents" / agent_id / "config.json").is_file():
        pytest.skip(f"agents/{agent_id} is not there (yet)")
    entry = shipped_client.app.state.registry.get(agent_id)
    assert entry.source == "shipped"
    states = shipped_client.get(f"/api/agents/{agent_id}/states").json()
    start = next(s for s in states["states"] if s["id"] == states["start"])
    r = shipped_client.post(f"/api/agents/{agent_id}/distribution", json={"state": start["state"]})
    assert r.status_code == 200, r.text
    body = r.json()
    agent = entry.agent
    obs = np.asarray(agent.task.observation(tuple(start["state"])))
    assert body["greedy_action"] == agent.act(obs, None, 0)
    assert body["answered_by"] == ("conditioned" if agent.conditioning is not None else "learner")


def test_shipped_toy_learned_the_esr_values(shipped_client):
    if not (REPO / "agents" / "toy-product" / "config.json").is_file():
        pytest.skip("agents/toy-product is not there (yet)")
    body = shipped_client.post("/api/agents/toy-product/distribution", json={"state": [0]}).json()
    # exact: E[u] of a0 = 5 * 3 = 15, of a1 = 0.5 * 11 + 0.5 * 11 = 11; a0 is ESR-optimal
    assert [a["expected_utility"] for a in body["actions"]] == pytest.approx([15.0, 11.0], abs=0.5)
    assert body["greedy_action"] == 0 == body["optimum"]["first_action"]
    assert body["rollout"]["utility"] == pytest.approx(body["optimum"]["value"]) == pytest.approx(15.0)


@pytest.mark.parametrize("agent_id", ["fruit-tree-3-product", "fruit-tree-2-table1", "dst-deadlines"])
def test_shipped_agents_are_optimal_for_every_learner(shipped_client, agent_id):
    """Each learner's greedy rollout from the start attains the exact optimum of its utility."""
    if not (REPO / "agents" / agent_id / "config.json").is_file():
        pytest.skip(f"agents/{agent_id} is not there (yet)")
    info = next(a for a in shipped_client.get("/api/agents").json() if a["id"] == agent_id)
    for learner in info["learners"]:
        body = shipped_client.post(f"/api/agents/{agent_id}/distribution",
                                   json={"state": [0, 0], "learner": learner["index"]}).json()
        assert body["learner"] == learner["index"]
        assert body["answered_by"] == "learner"
        assert body["rollout"]["utility"] == pytest.approx(body["optimum"]["value"], rel=1e-6), learner


def test_shipped_dst_agent_moves_to_the_oracle_treasure_when_the_deadline_moves(shipped_client):
    """The issue's example: deadline 19 -> treasure 23.7, deadline 17 -> treasure 22.4, as the oracle says."""
    if not (REPO / "agents" / "dst-deadlines" / "config.json").is_file():
        pytest.skip("agents/dst-deadlines is not there (yet)")
    reached = {}
    for deadline in (19, 17):
        body = shipped_client.post("/api/agents/dst-deadlines/distribution", json={
            "state": [0, 0], "utility": {"name": "dst-debt", "params": {"debt": 20, "deadline": deadline}}}).json()
        assert body["answered_by"] == "learner"
        reached[deadline] = round(body["rollout"]["return"][0], 4)
        assert reached[deadline] == round(body["optimum"]["final_return"][0], 4)
    assert reached == {19: 23.7, 17: 22.4}


def test_shipped_dst_agent_sweep_over_its_deadlines_attains_the_optimum_at_each(shipped_client):
    """The sweep over the family's own deadlines: at each the learner trained for it answers and
    its greedy rollout ends on the oracle's treasure (20.3, 22.4, 22.4, 22.4, 23.7)."""
    if not (REPO / "agents" / "dst-deadlines" / "config.json").is_file():
        pytest.skip("agents/dst-deadlines is not there (yet)")
    sweep = shipped_client.post("/api/agents/dst-deadlines/sweep", json={
        "state": [0, 0], "utility": "dst-debt:debt=20,deadline=19", "param": "deadline", "values": [15, 16, 17, 18, 19]}).json()
    assert [p["answered_by"] for p in sweep["points"]] == ["learner"] * 5
    assert [p["learner"] for p in sweep["points"]] == [0, 1, 2, 3, 4]
    assert all(p["attains"] for p in sweep["points"]), sweep["points"]
    assert [round(p["rollout_return"][0], 4) for p in sweep["points"]] == [20.3, 22.4, 22.4, 22.4, 23.7]
    assert all(p["caveats"] == [] for p in sweep["points"])


def _attained(client, agent_id: str, utility: str) -> bool:
    body = client.post(f"/api/agents/{agent_id}/distribution", json={"state": [0, 0], "utility": utility}).json()
    assert body["answered_by"] == "conditioned", body["answered_by"]
    return bool(body["attains"])


def test_shipped_conditioned_dst_agent_attains_the_optimum_across_its_ranges(shipped_client):
    """Held-out points of its ranges (debt 5.5..23.5 by 2, deadline 10.5..24.5 by 2: none drawn in training,
    which are random reals): the policy conditioned on each attains the exact optimum at nearly all
    (benchmarks/conditioned.py measures the full 0.25 grid)."""
    if not (REPO / "agents" / "dst-conditioned" / "config.json").is_file():
        pytest.skip("agents/dst-conditioned is not there (yet)")
    points = [f"dst-debt:debt={d},deadline={t}" for d in np.arange(5.5, 23.6, 2.0) for t in np.arange(10.5, 24.6, 2.0)]
    hits = [_attained(shipped_client, "dst-conditioned", u) for u in points]
    assert len(hits) == 80 and hits.count(False) <= SHIPPED_DST_CONDITIONED_MISSES, [u for u, ok in zip(points, hits) if not ok]


def test_shipped_conditioned_fruit_tree_agent_answers_both_families_at_every_weight(shipped_client):
    """weighted and ggi at 21 weight vectors each: the greedy path from the start at >= 0.99 of the exact optimum."""
    if not (REPO / "agents" / "fruit-tree-2-conditioned" / "config.json").is_file():
        pytest.skip("agents/fruit-tree-2-conditioned is not there (yet)")
    low = []
    for family in ("weighted", "ggi"):
        for k in range(21):
            u = f"{family}:w={k / 20:g},{1 - k / 20:g}"
            body = shipped_client.post("/api/agents/fruit-tree-2-conditioned/distribution", json={"state": [0, 0], "utility": u}).json()
            assert body["answered_by"] == "conditioned"
            value, best = body["rollout"]["policy_value"], body["optimum"]["value"]
            if value < 0.99 * best:
                low.append((u, value, best))
    assert len(low) <= SHIPPED_FT_CONDITIONED_MISSES, low
