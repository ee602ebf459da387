"""POST /api/agents/{id}/sweep: one utility parameter over values, each point what /distribution
and the exact oracle say for that utility; refusals name the field."""
from __future__ import annotations

import pytest


def post(client, agent, **body):
    return client.post(f"/api/agents/{agent}/sweep", json=body)


def test_every_point_is_what_the_distribution_endpoint_says(client):
    body = {"state": [0, 1], "accrued": [0.0, -1.0], "t": 1, "utility": "dst-debt:debt=20,deadline=17"}
    values = [10, 14.5, 15, 16, 17, 19, 30]
    r = post(client, "dst-deadlines", **body, param="deadline", values=values)
    assert r.status_code == 200, r.text
    sweep = r.json()
    assert sweep["param"] == "deadline" and sweep["state"] == [0, 1] and sweep["t"] == 1
    assert [p["value"] for p in sweep["points"]] == values
    for v, point in zip(values, sweep["points"]):
        utility = {"name": "dst-debt", "params": {"debt": 20, "deadline": v}}
        one = client.post("/api/agents/dst-deadlines/distribution", json={**body, "utility": utility}).json()
        assert point["utility_spec"] == one["utility_spec"]
        assert (point["learner"], point["answered_by"]) == (one["learner"], one["answered_by"])
        assert point["greedy_action"] == one["greedy_action"]
        assert point["expected_utility"] == pytest.approx([a["expected_utility"] for a in one["actions"]])
        assert point["rollout_return"] == one["rollout"]["return"]
        assert point["rollout_utility"] == pytest.approx(one["rollout"]["utility"])
        assert point["optimum_value"] == pytest.approx(one["optimum"]["value"])
        assert point["optimum_first_action"] == one["optimum"]["first_action"]
        assert point["optimum_return"] == pytest.approx(one["optimum"]["final_return"])
        assert point["policy_value"] == pytest.approx(one["rollout"]["policy_value"])
        assert point["attains"] is one["attains"]
        assert point["caveats"] == one["caveats"]


def test_stochastic_task_points_are_judged_by_the_policys_exact_esr(client):
    """Toy, u = r0 + c r1: a0 is worth 5 + 3c, a1 (the gamble) 6 + 6c; each point's policy value is
    its greedy first action's, and it attains the optimum exactly when that action is the better one."""
    values = [-2.0, -0.5, 0.0, 1.0, 3.0]
    sweep = post(client, "toy-product", state=[0], utility="expr:r0 + c * r1; c=0", param="c", values=values).json()
    for c, point in zip(values, sweep["points"]):
        hand = (5 + 3 * c, 6 + 6 * c)
        assert point["policy_value"] == pytest.approx(hand[point["greedy_action"]])
        assert point["optimum_value"] == pytest.approx(max(hand))
        assert point["attains"] is (hand[point["greedy_action"]] == max(hand))


def test_a_fixed_learner_answers_every_point(client):
    sweep = post(client, "dst-deadlines", state=[0, 0], learner=2, param="debt", values=[5, 20, 60]).json()
    assert {p["learner"] for p in sweep["points"]} == {2}
    assert [p["utility_spec"].split(",")[0] for p in sweep["points"]] == ["dst-debt:debt=5", "dst-debt:debt=20", "dst-debt:debt=60"]


def test_expression_numbers_can_be_swept(client):
    sweep = post(client, "fruit-tree-3-product", state=[0, 0], utility="expr:r0 + c * r1; c=1",
                 param="c", values=[0, 1, 2]).json()
    assert [p["value"] for p in sweep["points"]] == [0, 1, 2]
    assert all(p["answered_by"] == "rescalarised" for p in sweep["points"])


@pytest.mark.parametrize("agent, body, field, words", [
    ("fruit-tree-3-product", {"param": "w", "utility": "ggi:w=0.5,0.3,0.2", "values": [1]}, "param", "allowed: none"),
    ("dst-deadlines", {"param": "fee2", "values": [1]}, "param", "allowed: debt, deadline, fee, penalty"),
    ("fruit-tree-3-product", {"param": "floor", "utility": "nash", "values": [0.1, -1]}, "values[1]", "must be > 0"),
    ("dst-deadlines", {"param": "debt", "values": []}, "values", "at least 1"),
    ("dst-deadlines", {"param": "debt", "values": [1] * 102}, "values", "at most 101"),
    ("dst-deadlines", {"param": "debt", "values": [1], "state": [5, 0]}, "state", "not a reachable state"),
])
def test_refusals_name_the_field(client, client_error, agent, body, field, words):
    r = post(client, agent, **{"state": [0, 0], **body})
    detail = client_error(r, field, 422)["detail"]
    assert words in detail, detail


def test_non_finite_values_are_refused(client, client_error):
    raw = '{"state": [0, 0], "param": "debt", "values": [1, NaN]}'
    r = client.post("/api/agents/dst-deadlines/sweep", content=raw, headers={"content-type": "application/json"})
    client_error(r, "values", 422)


def test_a_map_over_two_parameters_is_every_pair_row_by_row(client):
    r = post(client, "dst-deadlines", state=[0, 0], utility="dst-debt:debt=20,deadline=17",
             param="deadline", values=[15, 19], param2="debt", values2=[10, 20, 22])
    assert r.status_code == 200, r.text
    sweep = r.json()
    assert (sweep["param2"], sweep["values"], sweep["values2"]) == ("debt", [15, 19], [10, 20, 22])
    assert [(p["value"], p["value2"]) for p in sweep["points"]] == [(15, 10), (19, 10), (15, 20), (19, 20), (15, 22), (19, 22)]
    for p in sweep["points"]:
        one = client.post("/api/agents/dst-deadlines/distribution", json={
            "state": [0, 0], "utility": {"name": "dst-debt", "params": {"debt": p["value2"], "deadline": p["value"]}}}).json()
        assert p["utility_spec"] == one["utility_spec"] and p["greedy_action"] == one["greedy_action"]
        assert p["optimum_value"] == pytest.approx(one["optimum"]["value"])


@pytest.mark.parametrize("body, field, words", [
    ({"param2": "deadline"}, "param2", "must differ"),
    ({"param2": "debt"}, "values2", "needs its values"),
    ({"values2": [1]}, "param2", "without param2"),
    ({"param2": "nope", "values2": [1]}, "param2", "allowed: debt, deadline"),
    ({"param2": "debt", "values": list(range(22)), "values2": list(range(21))}, "values2", "more than 441"),
])
def test_map_refusals_name_the_field(client, client_error, body, field, words):
    r = post(client, "dst-deadlines", **{"state": [0, 0], "param": "deadline", "values": [15, 16], **body})
    detail = client_error(r, field, 422)["detail"]
    assert words in detail, detail
