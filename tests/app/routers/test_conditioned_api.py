"""A utility-conditioned agent through HTTP: listed with its ranges, answered for exactly the asked
parameters inside them (distribution, truth, sweep, policy map), said so outside them, and trained from the
run form."""
from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

import mocdqn

SPEC = "dst-debt:debt=5..23.7,deadline=10..25"


@pytest.fixture(scope="module")
def conditioned(tmp_path_factory):
    """An app whose agents folder holds one conditioned DST agent, trained briefly (a real network with
    thetas in its input; what it decides is compared with itself and the library, not with the oracle)."""
    from app.main import create_app
    from app.settings import Settings
    from mocdqn.training import train_run

    root = tmp_path_factory.mktemp("conditioned")
    task = mocdqn.make_task("deep-sea-treasure")
    cfg = mocdqn.default_config(task.name, eval_every=10**6, eval_episodes=1, learning_starts=200)
    train_run(task, [], steps=800, seed=0, config=cfg, out=root / "agents" / "dst-conditioned", conditioning=SPEC)
    (root / "checkpoints").mkdir()
    settings = Settings(agents_dir=root / "agents", checkpoints_dir=root / "checkpoints", max_concurrent_runs=1,
                        max_steps=100_000)
    with TestClient(create_app(settings)) as client:
        yield client, mocdqn.load(root / "agents" / "dst-conditioned")


def post(client, path, **body):
    r = client.post(f"/api/agents/dst-conditioned/{path}", json=body)
    assert r.status_code == 200, r.text
    return r.json()


def test_the_listing_names_the_family_and_its_ranges(conditioned):
    client, _ = conditioned
    (info,) = client.get("/api/agents").json()
    assert info["algorithm"] == "conditioned" and "conditioned on " + SPEC in info["title"]
    cond = info["conditioning"]
    assert cond["spec"] == SPEC and cond["dim"] == 2
    assert [(r["name"], r["kind"], r["lo"], r["hi"]) for r in cond["ranges"]] == [
        ("debt", "scalar", 5.0, 23.7), ("deadline", "scalar", 10.0, 25.0)]


def test_inside_the_ranges_the_answer_is_the_policy_for_exactly_the_asked_parameters(conditioned):
    client, agent = conditioned
    task = agent.task
    for deadline in (12.0, 14.5, 22.0):
        u = f"dst-debt:debt=20,deadline={deadline}"
        body = post(client, "distribution", state=[0, 0], utility=u, include_probs=True)
        assert body["answered_by"] == "conditioned" and body["caveat"] is None
        assert body["learner_utility"] == mocdqn.utility(u, 2).to_json()
        mine = agent.return_distribution(task.observation((0, 0)), utility=u)
        assert body["greedy_action"] == mine.greedy_action
        np.testing.assert_allclose([a["probs"] for a in body["actions"]], mine.probs, atol=1e-9)
        # the path is the greedy walk of the policy conditioned on u
        walk = mocdqn.evaluation.greedy_path(agent, utility=u)
        assert [s["action"] for s in body["rollout"]["steps"]] == [s.action for s in walk]


def test_truth_follows_the_policy_conditioned_on_the_asked_utility(conditioned):
    """Per action: take it, then the agent's greedy walk conditioned on the asked parameters (not the
    ranges' centre), as its targets bootstrap."""
    client, agent = conditioned
    u = "dst-debt:debt=12,deadline=21"
    body = post(client, "distribution", state=[1, 1], accrued=[0.0, -2.0], t=2, utility=u)
    for a, true in enumerate(body["truth"]["actions"]):
        (_, nxt, reward, ended), = agent.task.transitions((1, 1), a)
        acc = np.array([0.0, -2.0]) + np.asarray(reward, dtype=float)
        final = acc if ended else np.asarray(post(client, "distribution", state=list(nxt), accrued=acc.tolist(), t=3,
                                                  utility=u)["rollout"]["return"])
        assert true["points"] == [pytest.approx((final - np.array([0.0, -2.0])).tolist())]


def test_outside_the_ranges_the_page_is_told_and_the_nearest_parameters_answer(conditioned):
    client, agent = conditioned
    body = post(client, "distribution", state=[0, 0], utility="dst-debt:debt=20,deadline=8")
    assert body["answered_by"] == "nearest-conditioned"
    assert "deadline=8 is outside the trained range 10..25" in body["caveat"]
    assert body["caveat"] in body["caveats"]
    assert body["learner_utility"]["params"]["deadline"] == 10.0
    assert post(client, "distribution", state=[0, 0], utility="product")["answered_by"] == "rescalarised"


def test_sweep_and_policy_map_answer_each_value_with_its_own_policy(conditioned):
    client, agent = conditioned
    sweep = post(client, "sweep", state=[0, 0], utility="dst-debt:debt=20,deadline=19", param="deadline",
                 values=[9, 12, 14.5, 16, 17.5, 22])
    assert [p["answered_by"] for p in sweep["points"]] == ["nearest-conditioned"] + ["conditioned"] * 5
    assert any("outside the trained range" in c for c in sweep["points"][0]["caveats"])
    for p in sweep["points"]:
        assert p["greedy_action"] == agent.return_distribution(agent.task.observation((0, 0)), utility=p["utility_spec"]).greedy_action
    pm = post(client, "policy", utility="dst-debt:debt=20,deadline=14.5")
    assert pm["answered_by"] == "conditioned"
    u = mocdqn.utility("dst-debt:debt=20,deadline=14.5", 2)
    for row in pm["states"][:10]:
        obs = agent.task.observation(tuple(row["state"]))
        q = agent.scores(obs[None], np.asarray(row["accrued"])[None], np.array([row["t"]]), utilities=[u], learner=0)[0]
        assert row["greedy_action"] == int(q.argmax())


def test_a_conditioned_run_from_the_form(conditioned, client_error):
    client, _ = conditioned
    client_error(client.post("/api/runs", json={"env": "toy", "steps": 300, "utility": "product",
                                                "condition": "expr:r0 * r1 + c * r0; c=0..8"}), "condition", 422)
    got = client_error(client.post("/api/runs", json={"env": "toy", "steps": 300, "condition": "expr:r0 + c; c=0..8/2"}),
                       "condition", 422)
    assert "sweep" in got["detail"]
    client_error(client.post("/api/runs", json={"env": "toy", "steps": 300, "algo": "conditioned", "utility": "product"}),
                 "algo", 422)
    r = client.post("/api/runs", json={"env": "toy", "steps": 300, "condition": "expr:r0 * r1 + c * r0; c=0..8"})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    deadline = time.monotonic() + 120
    while (info := client.get(f"/api/runs/{run_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, info
        time.sleep(0.2)
    assert info["status"] == "finished", info
    agents = {a["id"]: a for a in client.get("/api/agents").json()}
    made = agents[info["agent_id"]]
    assert made["algorithm"] == "conditioned" and made["conditioning"]["spec"] == "expr:r0 * r1 + c * r0; c=0..8"
    # training evaluated the conditioning's probe utilities
    assert [e["utility"] for e in info["evaluations"][-1]["learners"]] == [
        f"expr:r0 * r1 + c * r0; c={c}" for c in ("0.4", "4", "7.6")]
    r = client.post(f"/api/agents/{info['agent_id']}/distribution", json={"state": [0], "utility": "expr:r0 * r1 + c * r0; c=3"})
    assert r.status_code == 200 and r.json()["answered_by"] == "conditioned"


def test_exports_and_the_timeline_of_a_conditioned_agent(conditioned):
    client, agent = conditioned
    body = {"state": [0, 0], "utility": "dst-debt:debt=20,deadline=8"}
    r = client.post("/api/agents/dst-conditioned/export?format=csv", json=body)
    assert r.status_code == 200 and "deadline=8 is outside the trained range" in r.text
    js = client.post("/api/agents/dst-conditioned/export?format=json", json={**body, "utility": "dst-debt:debt=20,deadline=16"}).json()
    assert js["answered_by"] == "conditioned" and js["learner_utility"]["params"]["deadline"] == 16.0
    tl = client.get("/api/agents/dst-conditioned/timeline")
    assert tl.status_code == 200 and tl.json()["steps"][-1] == agent.steps
