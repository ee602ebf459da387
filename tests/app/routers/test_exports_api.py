"""POST /api/agents/{id}/export: CSV and JSON of exactly what the distribution endpoint returns."""
from __future__ import annotations

import csv
import io
import json

BODY = {"state": [0, 1], "accrued": [0.0, -1.0], "t": 1, "utility": "dst-debt:debt=20,deadline=17.5"}


def test_json_export_equals_distribution(client):
    shown = client.post("/api/agents/dst-deadlines/distribution", json=BODY).json()
    r = client.post("/api/agents/dst-deadlines/export?format=json", json=BODY)
    assert r.status_code == 200
    assert json.loads(r.content) == shown
    cd = r.headers["content-disposition"]
    assert cd.startswith("attachment;")
    # the page's scheme (static/js/download.js exportName): agent, learner (it has several), state, t, accrued, utility, panel
    prefix = f'filename="dst-deadlines_learner-{shown["learner"]}_state-0-1_t1_acc-0--1_dst-debt_debt=20,deadline=17.5'
    assert prefix in cd and cd.endswith('_distribution.json"')


def test_csv_export_rows(client):
    shown = client.post("/api/agents/dst-deadlines/distribution", json=BODY).json()
    r = client.post("/api/agents/dst-deadlines/export?format=csv", json=BODY)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"].endswith('.csv"')
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["kind", "action", "name", "treasure", "time", "probability", "utility"]
    joint = [row for row in rows[1:] if row[0] == "joint"]
    assert len(joint) == 4 * 25 * 51
    for row in joint[:: 97]:
        a, x, y, p, u = int(row[1]), float(row[3]), float(row[4]), float(row[5]), float(row[6])
        i, j = shown["axes"][0].index(x), shown["axes"][1].index(y)
        assert p == shown["actions"][a]["joint"][i][j]
        assert u == shown["utility_map"]["grid"][i][j]
        assert row[2] == shown["action_names"][a]
    assert [row[3] for row in rows if row[0] == "caveat"] == shown["caveats"]
    for a, true in enumerate(shown["truth"]["actions"]):     # DST is deterministic: one true point per action
        (z,) = true["points"]
        assert [r[3:6] for r in rows if r[0] == "truth" and int(r[1]) == a] == [[repr(z[0]), repr(z[1]), "1.0"]]
        assert [float(r[5]) for r in rows if r[0] == "truth_tv" and int(r[1]) == a] == [true["tv"]]
    eu = {int(row[1]): float(row[5]) for row in rows if row[0] == "expected_utility"}
    assert eu == {a["action"]: a["expected_utility"] for a in shown["actions"]}
    er = [(int(row[1]), row[3], float(row[5])) for row in rows if row[0] == "expected_return"]
    assert len(er) == 8
    for a, name, value in er:
        assert value == shown["actions"][a]["expected_return"][shown["objective_names"].index(name)]


def test_csv_export_of_three_objectives_has_the_conditional_utility(client):
    body = {"state": [0, 0], "objectives": [0, 2]}
    shown = client.post("/api/agents/fruit-tree-3-product/distribution", json=body).json()
    rows = list(csv.reader(io.StringIO(client.post("/api/agents/fruit-tree-3-product/export?format=csv", json=body).text)))
    assert rows[0][-1] == "utility_given_cell"
    joint = [row for row in rows[1:] if row[0] == "joint"]
    for row in joint:
        a, i, j = int(row[1]), shown["axes"][0].index(float(row[3])), shown["axes"][1].index(float(row[4]))
        want = shown["utility_map"]["per_action"][a][i][j]
        assert (row[6] == "") if want is None else (float(row[6]) == want)


def test_export_bad_format_and_bad_body(client, client_error):
    client_error(client.post("/api/agents/dst-deadlines/export?format=xlsx", json=BODY), "format", 422)
    client_error(client.post("/api/agents/dst-deadlines/export?format=csv", json={**BODY, "state": [5, 0]}), "state", 422)


def test_csv_export_carries_the_caveats(client):
    body = {**BODY, "utility": "dst-debt:debt=500,deadline=17.5"}
    shown = client.post("/api/agents/dst-deadlines/distribution", json=body).json()
    rows = list(csv.reader(io.StringIO(client.post("/api/agents/dst-deadlines/export?format=csv", json=body).text)))
    caveats = [row[3] for row in rows if row[0] == "caveat"]
    assert caveats == shown["caveats"] and len(caveats) == 1 and caveats[0].startswith("debt=500 is outside")
