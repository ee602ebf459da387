"""POST /api/agents/{id}/distribution: agrees with mocdqn, and refuses bad input with 4xx naming the field."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn

EDITED = {"name": "dst-debt", "params": {"debt": 20, "deadline": 17.5}}


def post(client, agent, **body):
    return client.post(f"/api/agents/{agent}/distribution", json=body)


def test_toy_start_matches_the_agent(client, agents):
    agent = agents["toy-product"]
    r = post(client, "toy-product", state=[0])
    assert r.status_code == 200, r.text
    body = r.json()
    dist = agent.return_distribution(np.int64(0), None, 0)
    assert body["greedy_action"] == agent.act(np.int64(0), None, 0) == dist.greedy_action
    assert [a["expected_utility"] for a in body["actions"]] == pytest.approx(dist.expected_utility.tolist(), abs=1e-9)
    assert np.allclose([a["expected_return"] for a in body["actions"]], dist.expected_return)
    assert body["answered_by"] == "learner" and body["learner"] == 0
    assert body["pair"] == [0, 1] and body["axes"] == [list(map(float, range(12)))] * 2
    for a, row in enumerate(body["actions"]):
        joint = np.asarray(row["joint"])
        assert joint.shape == (12, 12)
        assert np.allclose(joint, dist.probs[a].reshape(12, 12))      # d = 2: the joint is the distribution
        assert np.allclose(row["marginals"][0], joint.sum(1)) and np.allclose(row["marginals"][1], joint.sum(0))
        assert "probs" not in row
    # the toy's exact optimum under product: a0, value 15
    assert body["optimum"]["value"] == pytest.approx(15.0)
    assert body["optimum"]["first_action"] == 0
    assert body["optimum"]["trajectory"]["states"] == [[0], [1]]
    assert body["optimum"]["trajectory"]["final_state"] == [3]      # s0 -a0-> s1 -a0-> s3
    assert body["optimum"]["final_return"] == pytest.approx([5.0, 3.0])
    roll = body["rollout"]
    assert roll["steps"][0]["action"] == body["greedy_action"] and roll["steps"][0]["state"] == [0]
    assert len(roll["steps"]) == 2
    assert roll["final_state"] == ([3] if body["greedy_action"] == 0 else roll["final_state"])
    assert roll["utility"] == pytest.approx(float(np.prod(roll["return"])))


# The toy by hand: after the first action everything is forced (s1 and s2 have one action), so the
# greedy policy from s0 is worth exactly its first action's value: a0 -> (5, 3); a1 -> (11, 1) or
# (1, 11), probability 0.5 each.
TOY_HAND = {
    "product": (15.0, 11.0),
    "expr:r0": (5.0, 6.0),
    "expr:r1": (3.0, 6.0),
    "expr:r0 * r0": (25.0, 61.0),
    "expr:-r0": (-5.0, -6.0),
}


@pytest.mark.parametrize("spec", sorted(TOY_HAND))
def test_verdict_is_the_greedy_policys_exact_esr_not_one_outcome(client, spec):
    """On the stochastic toy, `attains` compares the greedy policy's E[u] over both outcomes of the
    gamble with the optimum; the most probable path's utility is one outcome's."""
    body = post(client, "toy-product", state=[0], utility=spec).json()
    hand = TOY_HAND[spec]
    greedy = body["greedy_action"]
    assert body["rollout"]["policy_value"] == pytest.approx(hand[greedy])
    assert body["optimum"]["value"] == pytest.approx(max(hand))
    assert body["attains"] is (hand[greedy] == max(hand))
    if greedy == 1 and spec != "product":
        # the path drawn ends on one side of the gamble: its utility is not the policy's
        assert body["rollout"]["utility"] != pytest.approx(body["rollout"]["policy_value"])


def test_verdict_on_a_deterministic_task_is_the_rollout(client):
    for deadline in (15, 17, 19):
        body = post(client, "dst-deadlines", state=[0, 0], utility=f"dst-debt:debt=20,deadline={deadline}").json()
        roll = body["rollout"]
        assert roll["policy_value"] == pytest.approx(roll["utility"])
        assert body["attains"] is (abs(roll["utility"] - body["optimum"]["value"]) <= 1e-6 * max(1, abs(body["optimum"]["value"])))


@pytest.mark.parametrize("pair", [[0, 1], [1, 0]])
def test_utility_map_is_the_utility_at_every_cell(client, pair):
    """Two objectives: the map is u(accrued + gamma^t z) at each cell (rows = the pair's first), and
    each action's E[u] is its joint heatmap weighted by it."""
    utility = "dst-debt:debt=20,deadline=17"
    body = post(client, "dst-deadlines", state=[1, 1], accrued=[0.0, -2.0], t=2, utility=utility, objectives=pair).json()
    umap = body["utility_map"]
    assert umap["kind"] == "exact" and umap["per_action"] is None
    u = mocdqn.utility(utility, n_objectives=2)
    ys, xs = body["axes"]
    want = np.empty((len(ys), len(xs)))
    for r, y in enumerate(ys):
        for c, x in enumerate(xs):
            z = np.zeros(2)
            z[pair[0]], z[pair[1]] = y, x
            want[r, c] = float(u(torch.as_tensor(np.array([0.0, -2.0]) + z, dtype=torch.float64)))   # gamma = 1
    assert np.allclose(umap["grid"], want)
    for action in body["actions"]:
        if action["legal"]:
            assert float(np.sum(np.asarray(action["joint"]) * want)) == pytest.approx(action["expected_utility"], abs=1e-3)


def test_utility_map_with_three_objectives_is_conditional_per_action(client):
    """Three objectives: per action E[u | the cell's two returns]; null where the action has no mass;
    summing mass x conditional utility gives back the action's E[u]."""
    body = post(client, "fruit-tree-3-product", state=[0, 0], objectives=[0, 2]).json()
    umap = body["utility_map"]
    assert umap["kind"] == "conditional" and umap["grid"] is None
    assert len(umap["per_action"]) == len(body["actions"])
    for action, cond in zip(body["actions"], umap["per_action"]):
        joint = np.asarray(action["joint"])
        cond = np.asarray([[np.nan if x is None else x for x in row] for row in cond])
        assert cond.shape == joint.shape
        assert np.all(np.isnan(cond[joint == 0]))
        total = float(np.nansum(np.where(np.isnan(cond), 0.0, cond) * joint))
        assert total == pytest.approx(action["expected_utility"], rel=1e-3, abs=1e-4)


def test_truth_on_the_toy_is_the_hand_distribution_and_tv_the_critics_error(client):
    """At s0 the truth is by hand: a0 -> (5, 3); a1 -> (11, 1) or (1, 11), 0.5 each. The points lie on
    the toy's integer grid, so the total variation is 0.5 sum |learned - truth| over the atoms."""
    body = post(client, "toy-product", state=[0], include_probs=True).json()
    truth = body["truth"]
    assert truth["learner"] == body["learner"] and truth["learner_utility"] == "product"
    hand = [{(5.0, 3.0): 1.0}, {(1.0, 11.0): 0.5, (11.0, 1.0): 0.5}]
    for action, true, want in zip(body["actions"], truth["actions"], hand):
        assert {tuple(z): p for z, p in zip(true["points"], true["probs"])} == want
        assert true["expected_return"] == pytest.approx(np.sum([p * np.asarray(z) for z, p in want.items()], axis=0))
        grid = np.zeros(144)
        for (z0, z1), p in want.items():
            grid[int(z0) * 12 + int(z1)] = p                          # atoms: objective 0 slowest
        assert true["tv"] == pytest.approx(0.5 * np.abs(np.asarray(action["probs"]) - grid).sum(), abs=1e-6)


def test_truth_on_dst_is_each_action_then_the_learners_own_greedy_walk(client, agents):
    """Deterministic DST: per action one point, z = the return of taking it and then walking the
    answering learner's greedy policy under its own utility (its rollout from the successor)."""
    body = post(client, "dst-deadlines", state=[1, 1], accrued=[0.0, -2.0], t=2, utility="dst-debt:debt=20,deadline=17.5").json()
    truth = body["truth"]
    assert body["answered_by"] == "nearest-learner" and truth["learner"] == body["learner"]
    task = agents["dst-deadlines"].task
    for a, true in enumerate(truth["actions"]):
        (prob, nxt, reward, ended), = task.transitions((1, 1), a)
        acc = np.array([0.0, -2.0]) + np.asarray(reward, dtype=float)
        if ended:
            final = acc
        else:
            after = post(client, "dst-deadlines", state=list(nxt), accrued=acc.tolist(), t=3,
                         utility=truth["learner_utility"], learner=truth["learner"]).json()
            final = np.asarray(after["rollout"]["return"])
        assert true["probs"] == [1.0]
        assert true["points"] == [pytest.approx((final - np.array([0.0, -2.0])).tolist())]
        assert 0.0 <= true["tv"] <= 1.0


def test_threshold_odds_are_the_mass_beyond_each_threshold(client, agents):
    """dst-debt: per action, P(treasure >= debt) and P(steps <= deadline) of the episode return
    accrued + z, under the learned distribution (from its atoms) and under the truth."""
    accrued = [0.0, -2.0]
    body = post(client, "dst-deadlines", state=[1, 1], accrued=accrued, t=2, include_probs=True,
                utility="dst-debt:debt=20.3,deadline=16").json()
    odds = {o["param"]: o for o in body["thresholds"]}
    assert set(odds) == {"debt", "deadline"} and odds["deadline"]["of"] == "steps taken (-time)"
    assert odds["debt"]["text"] == "P(treasure ≥ 20.3)" and odds["deadline"]["text"] == "P(steps taken ≤ 16)"
    atoms = agents["dst-deadlines"].support.atoms + np.asarray(accrued)            # gamma = 1
    paid = atoms[:, 0] >= 20.3 - 1e-5
    on_time = -atoms[:, 1] <= 16 + 1e-5
    for a, action in enumerate(body["actions"]):
        probs = np.asarray(action["probs"])
        assert odds["debt"]["learned"][a] == pytest.approx(probs[paid].sum(), abs=1e-5)
        assert odds["deadline"]["learned"][a] == pytest.approx(probs[on_time].sum(), abs=1e-5)
        (z,) = body["truth"]["actions"][a]["points"]
        g = np.asarray(z) + np.asarray(accrued)
        assert odds["debt"]["true"][a] == float(g[0] >= 20.3 - 1e-5)
        assert odds["deadline"]["true"][a] == float(-g[1] <= 16 + 1e-5)
    assert post(client, "toy-product", state=[0]).json()["thresholds"] == []


def test_include_probs(client, agents):
    body = post(client, "toy-product", state=[0], include_probs=True).json()
    dist = agents["toy-product"].return_distribution(np.int64(0), None, 0)
    assert np.allclose([a["probs"] for a in body["actions"]], dist.probs)


def test_dst_family_edited_deadline(client, agents):
    """An edited deadline no learner was trained for: the nearest learner answers, the oracle is exact."""
    agent = agents["dst-deadlines"]
    acc, t, state = [0.0, -3.0], 3, [0, 1]
    r = post(client, "dst-deadlines", state=state, accrued=acc, t=t, utility=EDITED)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["answered_by"] == "nearest-learner"
    assert body["learner"] in (2, 3)             # deadlines 17 and 18 are the nearest to 17.5
    assert body["learner_utility"]["params"]["deadline"] in (17, 18)
    assert body["utility"]["params"]["deadline"] == 17.5
    u = mocdqn.utility(EDITED, n_objectives=2)
    dist = agent.return_distribution(np.array(state, dtype=np.int32), acc, t, utility=u)
    assert body["greedy_action"] == dist.greedy_action
    assert [a["expected_utility"] for a in body["actions"]] == pytest.approx(dist.expected_utility.tolist(), abs=1e-6)
    opt = mocdqn.exact_optimum(agent.task, u, state=tuple(state), accrued=acc, t=t)
    assert body["optimum"]["value"] == pytest.approx(opt.value)
    assert body["optimum"]["first_action"] == opt.first_action
    assert body["optimum"]["trajectory"]["actions"] == [s.action for s in opt.trajectory]
    assert body["optimum"]["final_return"] == pytest.approx(list(opt.final_return))
    # the rollout starts where asked and follows the exact model
    first = body["rollout"]["steps"][0]
    assert first["state"] == state and first["t"] == t and first["accrued"] == acc
    assert first["action"] == body["greedy_action"]
    # and the same query again comes from the caches, unchanged
    assert post(client, "dst-deadlines", state=state, accrued=acc, t=t, utility=EDITED).json() == body


def test_dst_compact_spec_and_learner(client):
    body = post(client, "dst-deadlines", state=[0, 0], utility="dst-debt:debt=20,deadline=16").json()
    assert (body["answered_by"], body["learner"]) == ("learner", 1)
    body = post(client, "dst-deadlines", state=[0, 0], learner=4).json()
    assert (body["answered_by"], body["learner"]) == ("learner", 4)
    body = post(client, "dst-deadlines", state=[0, 0], utility="product").json()
    assert body["answered_by"] == "rescalarised"


def test_fruit_tree_pair_is_marginalised(client, agents):
    agent = agents["fruit-tree-3-product"]
    body = post(client, "fruit-tree-3-product", state=[0, 0], objectives=[2, 0]).json()
    dist = agent.return_distribution(np.array([0, 0], dtype=np.int32), None, 0)
    assert body["pair"] == [2, 0]
    for a, row in enumerate(body["actions"]):
        grid = dist.probs[a].reshape(11, 11, 11)
        assert np.allclose(row["joint"], grid.sum(axis=1).T)          # rows = objective 2, columns = objective 0
        assert len(row["marginals"]) == 3
        assert np.allclose(row["marginals"][1], grid.sum(axis=(0, 2)))
    opt = mocdqn.exact_optimum(agent.task, agent.utility)
    assert body["optimum"]["value"] == pytest.approx(opt.value)
    assert len(body["rollout"]["steps"]) == 7


def test_terminal_state_has_no_decision_left(client):
    body = post(client, "toy-product", state=[4], accrued=[11, 1], t=1).json()
    assert body["terminal"] is True
    assert body["rollout"]["steps"] == [] and body["rollout"]["utility"] == pytest.approx(11.0)
    assert body["optimum"]["first_action"] is None and body["optimum"]["value"] == pytest.approx(11.0)
    assert body["rollout"]["policy_value"] == pytest.approx(11.0) and body["attains"] is True
    assert body["truth"] is None


# --------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("body,field,words", [
    ({"state": [11, 0]}, "state", "reachable"),
    ({"state": [2, 0]}, "state", "[row, col]"),                      # a rock
    ({"state": [0]}, "state", "reachable"),
    ({"state": "0,0"}, "state", ""),
    ({"state": [0, 0.5]}, "state", ""),
    ({}, "state", "required"),
    ({"state": [0, 0], "accrued": [0.0]}, "accrued", "needs 2 values"),
    ({"state": [0, 0], "accrued": [0.0, 0.0, 0.0]}, "accrued", "needs 2 values"),
    ({"state": [0, 0], "accrued": ["x", 0]}, "accrued.0", ""),
    ({"state": [0, 0], "t": -1}, "t", ""),
    ({"state": [0, 0], "t": 100}, "t", "0..99"),
    ({"state": [0, 0], "t": 1.5}, "t", ""),
    ({"state": [0, 0], "utility": "nope"}, "utility.name", "allowed"),
    ({"state": [0, 0], "utility": {"name": "dst-debt", "params": {"deadlin": 3}}}, "utility", "unknown parameter"),
    ({"state": [0, 0], "utility": {"name": "dst-debt", "params": {"deadline": "soon"}}}, "utility.params.deadline", ""),
    ({"state": [0, 0], "utility": "dst-debt:deadline=1e999"}, "utility.params.deadline", "finite"),
    ({"state": [0, 0], "utility": 3}, "utility", ""),
    ({"state": [0, 0], "learner": 5}, "learner", "0..4"),
    ({"state": [0, 0], "objectives": [0, 0]}, "objectives", "two different"),
    ({"state": [0, 0], "objectives": [0, 2]}, "objectives", "0..1"),
    ({"state": [0, 0], "colour": "red"}, "colour", "unknown field"),
    ({"state": [0, 0], "utility": {"name": "expr", "params": {"expr": "r0 / 0"}}}, "utility", "not finite"),
    ({"state": [0, 0], "utility": {"name": "expr", "params": {"expr": "log(r0 - 100)"}}}, "utility", "not finite"),
    ({"state": [0, 0], "utility": {"name": "expr", "params": {"expr": "__import__('os')"}}}, "utility", ""),
    ({"state": [0, 0], "utility": {"name": "weighted", "params": {"w": [1, 2, 3]}}}, "utility", ""),
    ({"state": [0, 0], "utility": {}}, "utility", ""),
    ({"state": [10**30, 0]}, "state", ""),
])
def test_bad_input_is_4xx_naming_the_field(client, client_error, body, field, words):
    r = post(client, "dst-deadlines", **body)
    got = client_error(r, field, (400, 422))
    assert words in got["detail"]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_accrued(client, client_error, literal):
    raw = f'{{"state": [0, 0], "accrued": [{literal}, 0]}}'
    r = client.post("/api/agents/dst-deadlines/distribution", content=raw, headers={"content-type": "application/json"})
    client_error(r, "accrued", 422)


def test_non_finite_utility_param(client, client_error):
    raw = '{"state": [0, 0], "utility": {"name": "dst-debt", "params": {"deadline": NaN}}}'
    r = client.post("/api/agents/dst-deadlines/distribution", content=raw, headers={"content-type": "application/json"})
    client_error(r, "utility", 422)


def test_unknown_agent(client, client_error):
    client_error(post(client, "no-such-agent", state=[0, 0]), "agent", 404)


def test_error_detail_lists_allowed_form(client):
    detail = post(client, "toy-product", state=[7]).json()["detail"]
    assert "s in 0..5" in detail
    detail = post(client, "fruit-tree-3-product", state=[3, 9]).json()["detail"]
    assert "row 0..7" in detail


@pytest.mark.parametrize("agent,body", [("toy-product", {"state": [0], "include_probs": True}),
                                        ("dst-deadlines", {"state": [0, 1], "t": 1, "accrued": [0, -1], "utility": EDITED}),
                                        ("fruit-tree-3-product", {"state": [1, 1], "t": 1, "accrued": [0, 0, 0]}),
                                        ("toy-product", {"state": [3], "t": 1, "accrued": [5, 3]})])
def test_response_matches_the_documented_schema(client, agent, body):
    """The OpenAPI schema of the endpoint (schemas.DistributionResponse) describes what it sends."""
    from app.schemas import DistributionResponse

    got = post(client, agent, **body).json()
    model = DistributionResponse.model_validate(got)
    assert model.rollout.return_ == got["rollout"]["return"]


def test_caveats_name_thresholds_beyond_the_support_at_the_queried_accrued_and_t(client, agents):
    """A debt or deadline the agent's support cannot resolve is flagged; the span moves with accrued."""
    support = agents["dst-deadlines"].support
    lo_t, hi_t = -support.v_max[1], -support.v_min[1]          # steps the support represents from here
    inside = {"debt": (support.v_min[0] + support.v_max[0]) / 2, "deadline": (lo_t + hi_t) / 2}
    assert post(client, "dst-deadlines", state=[0, 0], utility={"name": "dst-debt", "params": inside}).json()["caveats"] == []
    body = post(client, "dst-deadlines", state=[0, 0],
                utility={"name": "dst-debt", "params": {**inside, "debt": support.v_max[0] + 1}}).json()
    assert len(body["caveats"]) == 1 and body["caveats"][0].startswith(f"debt={support.v_max[0] + 1:g} is outside")
    # a deadline just past the support from the start is inside it three steps later (accrued time -3)
    late = {**inside, "deadline": hi_t + 1}
    assert "deadline=" in post(client, "dst-deadlines", state=[0, 0], utility={"name": "dst-debt", "params": late}).json()["caveats"][0]
    assert post(client, "dst-deadlines", state=[2, 1], accrued=[0, -3], t=3,
                utility={"name": "dst-debt", "params": late}).json()["caveats"] == []
    # utilities without thresholds never carry caveats
    assert post(client, "dst-deadlines", state=[0, 0], utility="product").json()["caveats"] == []
