"""A particle agent of six objectives through HTTP: the joint heatmap of any pair of objectives (its points
binned on the support's axes), every action's expected utility as the library computes it from the points,
an edited utility re-scoring them, the policy map and the training timeline (whose snapshots hold points)."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from fastapi.testclient import TestClient

import mocdqn
from mocdqn.io.checkpoint import load_timeline
from mocdqn.learn.particles import binned

GGI = "ggi:w=6,5,4,3,2,1"


@pytest.fixture(scope="module")
def six(tmp_path_factory):
    """An app whose agents folder holds one 6-objective Fruit-Tree particle agent, trained briefly (what it
    shows is compared with the library's own answers, not with the oracle: the learning tests do that)."""
    from app.main import create_app
    from app.settings import Settings
    from mocdqn.training import train_run

    root = tmp_path_factory.mktemp("particles")
    task = mocdqn.make_task("fruit-tree", objectives="0,1,2,3,4,5")
    cfg = mocdqn.default_config(task.name, representation="particles", n_particles=16, eval_every=10**6,
                                eval_episodes=1, learning_starts=200, hidden=(64,))
    train_run(task, [GGI], steps=800, seed=0, config=cfg, out=root / "agents" / "ft6")
    (root / "checkpoints").mkdir()
    settings = Settings(agents_dir=root / "agents", checkpoints_dir=root / "checkpoints", max_concurrent_runs=1,
                        max_steps=100_000, warm_up=False)
    with TestClient(create_app(settings)) as client:
        yield client, mocdqn.load(root / "agents" / "ft6"), root / "agents" / "ft6"


def post(client, path, **body):
    r = client.post(f"/api/agents/ft6/{path}", json=body)
    assert r.status_code == 200, r.text
    return r.json()


def test_any_pair_of_six_objectives_is_a_heatmap_of_the_binned_points_with_the_librarys_expected_utilities(six):
    client, agent, _ = six
    task = agent.task
    (info,) = client.get("/api/agents").json()
    assert len(info["objectives"]) == 6
    state = list(task.initial_state())
    mine = agent.return_distribution(task.observation(task.initial_state()))
    for pair in ([2, 5], [0, 1], [4, 3]):
        body = post(client, "distribution", state=state, objectives=pair)
        sub = agent.support
        for a, row in enumerate(body["actions"]):
            joint = np.asarray(row["joint"])
            assert joint.shape == (sub.n_atoms[pair[0]], sub.n_atoms[pair[1]])
            assert np.allclose(joint, mine.marginal(a, pair), atol=1e-9) and joint.sum() == pytest.approx(1.0)
            assert len(row["marginals"]) == 6
            assert row["expected_utility"] == pytest.approx(float(mine.expected_utility[a]), rel=1e-6)
            assert np.allclose(row["expected_return"], mine.particles[a].mean(0), atol=1e-5)
        assert body["greedy_action"] == mine.greedy_action
    # an edited utility re-scores the same points: u averaged over G_acc + gamma^t z
    edited = "ggi:w=1,2,3,4,5,6"
    body = post(client, "distribution", state=state, utility=edited, objectives=[0, 1])
    u = mocdqn.utility(edited, 6)
    for a, row in enumerate(body["actions"]):
        expect = float(u(torch.as_tensor(mine.particles[a])).mean())
        assert row["expected_utility"] == pytest.approx(expect, rel=1e-5)
    assert body["optimum"]["value"] == pytest.approx(mocdqn.exact_optimum(task, u).value)


def test_the_policy_map_and_the_timeline_of_a_six_objective_particle_agent(six):
    client, agent, directory = six
    task = agent.task
    body = post(client, "policy")
    assert body["summary"]["states"] == len(body["states"]) > 60
    obs = np.stack([task.observation(tuple(s["state"])) for s in body["states"]])
    acc = np.asarray([s["accrued"] for s in body["states"]])
    scores = agent.scores(obs, acc, np.asarray([s["t"] for s in body["states"]]), learner=0).numpy()
    assert [s["greedy_action"] for s in body["states"]] == scores.argmax(1).tolist()
    # the critic's error at a state: the greedy action's points binned on the grid, against the exact distribution
    row = next(s for s in body["states"] if s["critic_tv"] is not None)
    dist = agent.return_distribution(task.observation(tuple(row["state"])), np.asarray(row["accrued"]), row["t"])
    truth = mocdqn.true_return_distribution(agent, tuple(row["state"]), row["greedy_action"], np.asarray(row["accrued"]),
                                            row["t"])
    assert row["critic_tv"] == pytest.approx(mocdqn.total_variation(agent.support, dist.probs[row["greedy_action"]], *truth),
                                             abs=1e-5)
    r = client.get("/api/agents/ft6/timeline", params={"objectives": "1,4"})
    assert r.status_code == 200, r.text
    tl = r.json()
    assert tl["steps"] == [0, 800] and tl["pair"] == [1, 4]
    held = load_timeline(directory)
    last = binned(held.particles[-1, 0].astype(np.float64), agent.support)        # [A, K]
    for a, cell in enumerate(tl["snapshots"][-1]["actions"]):
        grid = np.zeros(agent.support.n_atoms[1] * agent.support.n_atoms[4])
        grid[cell["mass"]["index"]] = cell["mass"]["p"]
        assert np.allclose(grid, agent.support.marginal(last[a], [1, 4]).reshape(-1), atol=1e-6)
