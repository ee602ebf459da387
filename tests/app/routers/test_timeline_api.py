"""GET /api/agents/{id}/timeline: the snapshots written during training, re-scored here."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn


def test_timeline_of_a_trained_agent(client, agents, app):
    entry = app.state.registry.get("toy-product")
    tl = mocdqn.load_timeline(entry.directory)
    r = client.get("/api/agents/toy-product/timeline?objectives=0,1&learner=0")
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["steps"] == tl.steps.tolist() and len(body["snapshots"]) == len(tl.steps) >= 2
    assert body["state"] == [0] and body["pair"] == [0, 1]
    agent = agents["toy-product"]
    last = body["snapshots"][-1]
    probs = tl.probs[-1, 0].astype(np.float64)                 # [A, K]
    u = agent.utility(torch.as_tensor(agent.support.atoms)).numpy()
    assert [a["expected_utility"] for a in last["actions"]] == pytest.approx((probs @ u).tolist(), rel=1e-6)
    # each action's joint as its cells holding mass, row-major over the pair's axes, at 6 decimals
    assert [len(axis) for axis in body["axes"]] == [12, 12]
    mass = last["actions"][1]["mass"]
    joint = np.zeros(144)
    joint[mass["index"]] = mass["p"]
    assert np.allclose(joint.reshape(12, 12), probs[1].reshape(12, 12), rtol=0, atol=5e-7)
    assert all(p > 0 for p in mass["p"]) and mass["index"] == sorted(mass["index"])
    assert last["greedy_action"] == 0 or probs[0] @ u <= probs[1] @ u   # s0: both legal, the better one


def test_timeline_learner_and_pair_checked(client, client_error):
    client_error(client.get("/api/agents/dst-deadlines/timeline?learner=9"), "learner", 422)
    client_error(client.get("/api/agents/dst-deadlines/timeline?objectives=0,0"), "objectives", 422)
    client_error(client.get("/api/agents/dst-deadlines/timeline?objectives=a,b"), "objectives", 422)
    client_error(client.get("/api/agents/dst-deadlines/timeline?learner=-1"), "learner", 422)
    body = client.get("/api/agents/dst-deadlines/timeline?learner=3").json()
    assert len(body["snapshots"][0]["actions"]) == 4


def test_no_timeline_is_404(client, client_error, layout_root):
    import shutil

    src = layout_root / "agents" / "toy-product"
    dst = layout_root / "checkpoints" / "user" / "no-timeline"
    shutil.copytree(src, dst)
    (dst / "timeline.safetensors").unlink()
    info = client.post("/api/agents/load", json={"path": "user/no-timeline"}).json()
    assert info["has_timeline"] is False
    client_error(client.get(f"/api/agents/{info['id']}/timeline"), "agent", 404)


def test_timeline_scored_with_a_given_utility(client, agents, app, client_error):
    """?utility= re-scores every snapshot with that utility (the page passes the one it shows): E[u] and
    the greedy action follow it, and the answer says which utility scored it."""
    entry = app.state.registry.get("dst-deadlines")
    tl = mocdqn.load_timeline(entry.directory)
    agent = agents["dst-deadlines"]
    own = client.get("/api/agents/dst-deadlines/timeline?learner=0").json()
    assert own["scored_by"] == "learner" and own["utility_spec"] == agent.utilities[0].spec
    same = client.get("/api/agents/dst-deadlines/timeline", params={"learner": 0, "utility": agent.utilities[0].spec})
    assert same.json()["scored_by"] == "learner" and same.json()["snapshots"] == own["snapshots"]
    spec = "dst-debt:debt=20,deadline=19"        # learner 4's; learner 0 is trained for deadline 15
    body = client.get("/api/agents/dst-deadlines/timeline", params={"learner": 0, "utility": spec}).json()
    assert body["scored_by"] == "given" and body["utility_spec"] == mocdqn.utility(spec, n_objectives=2).spec
    u = mocdqn.utility(spec, n_objectives=2)(torch.as_tensor(agent.support.atoms)).double().numpy()
    for s, snap in enumerate(body["snapshots"]):
        probs = tl.probs[s, 0].astype(np.float64)
        assert [a["expected_utility"] for a in snap["actions"]] == pytest.approx((probs @ u).tolist(), rel=1e-6, abs=1e-9)
    assert [a["expected_utility"] for a in body["snapshots"][-1]["actions"]] != \
        [a["expected_utility"] for a in own["snapshots"][-1]["actions"]]
    client_error(client.get("/api/agents/dst-deadlines/timeline", params={"utility": "produkt"}), "utility", 422)
