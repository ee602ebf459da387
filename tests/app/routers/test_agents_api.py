"""app.routers.agents: listing, loading checkpoints (and refusing paths), states and layouts."""
from __future__ import annotations

import numpy as np
import pytest

import mocdqn

EXPECTED = {"toy-product": ("toy", "mo-cdqn", 1), "dst-deadlines": ("deep-sea-treasure", "distributed", 5),
            "fruit-tree-3-product": ("fruit-tree", "mo-cdqn", 1)}


def test_list_agents(client):
    rows = {a["id"]: a for a in client.get("/api/agents").json()}
    assert set(rows) == set(EXPECTED)          # the half-written folder is skipped
    for agent_id, (env, algo, n) in EXPECTED.items():
        a = rows[agent_id]
        assert (a["env"], a["algorithm"], len(a["learners"]), a["source"]) == (env, algo, n, "shipped")
        assert a["has_timeline"] is True
        assert a["path"] == f"agents/{agent_id}"
    dst = rows["dst-deadlines"]
    assert dst["objectives"] == ["treasure", "time"] and dst["map"] == "default"
    assert [lr["utility"]["params"]["deadline"] for lr in dst["learners"]] == [15, 16, 17, 18, 19]
    assert rows["fruit-tree-3-product"]["objective_indices"] == [0, 1, 2]
    assert rows["fruit-tree-3-product"]["support"]["n_atoms"] == [11, 11, 11]
    assert rows["toy-product"]["steps"] > 0


def test_agents_appear_while_the_server_runs(client, layout_root):
    import shutil

    target = layout_root / "agents" / "late-arrival"
    shutil.copytree(layout_root / "agents" / "toy-product", target)
    try:
        ids = [a["id"] for a in client.get("/api/agents").json()]
        assert "late-arrival" in ids
    finally:
        shutil.rmtree(target)


def test_load_checkpoint(client):
    r = client.post("/api/agents/load", json={"path": "user/toy"})
    assert r.status_code == 200, r.text
    info = r.json()
    assert info["source"] == "checkpoint" and info["env"] == "toy" and info["path"] == "user/toy"
    assert info["id"] in [a["id"] for a in client.get("/api/agents").json()]


@pytest.mark.parametrize("path,status", [
    ("../agents/toy-product", 400),            # climbs out
    ("user/../../agents", 400),
    ("/etc", 400),                             # absolute
    ("escape", 403),                           # a symlink leading out
    ("escape/toy-product", 403),
    ("", 400),
    ("x" * 5000, 400),                         # longer than any file name
    ("a\x00b", 400),
])
def test_load_refuses_paths_outside(client, client_error, path, status):
    body = client_error(client.post("/api/agents/load", json={"path": path}), "path", status)
    assert "checkpoints folder" in body["detail"] or "characters" in body["detail"]


def test_load_missing_is_404(client, client_error):
    client_error(client.post("/api/agents/load", json={"path": "user/nothing"}), "path", 404)
    client_error(client.post("/api/agents/load", json={"path": "user"}), "path", 404)   # a folder, no config.json


def test_load_corrupt_names_the_file(client, client_error):
    body = client_error(client.post("/api/agents/load", json={"path": "broken"}), "path", 422)
    assert "weights-" in body["detail"] and ".safetensors" in body["detail"]
    assert str(client.app.state.settings.checkpoints_dir.resolve()) not in body["detail"]   # no server paths


def test_load_unknown_field(client, client_error):
    body = client_error(client.post("/api/agents/load", json={"path": "user/toy", "force": True}), "force", 422)
    assert "unknown field" in body["detail"]


def test_unknown_agent_is_404(client, client_error):
    body = client_error(client.get("/api/agents/nope/states"), "agent", 404)
    assert "dst-deadlines" in body["detail"]     # lists the known ones


def test_states_toy(client):
    body = client.get("/api/agents/toy-product/states").json()
    assert body["start"] == "0"
    rows = {r["id"]: r for r in body["states"]}
    assert set(rows) == {str(i) for i in range(6)}
    assert [rows[s]["terminal"] for s in "012345"] == [False, False, False, True, True, True]
    assert rows["0"]["on_greedy_path"] and rows["0"]["t"] == 0 and rows["0"]["accrued"] == [0.0, 0.0]
    assert rows["2"]["accrued"] == [1.0, 1.0] and rows["2"]["t"] == 1   # reached by a1: (1, 1)
    lay = body["layout"]
    assert lay["kind"] == "graph" and len(lay["nodes"]) == 6
    edges = {(e["from"], e["to"], e["action"]): e for e in lay["edges"]}
    assert edges[("2", "4", 0)]["prob"] == 0.5 and edges[("0", "1", 0)]["prob"] == 1.0
    assert ("1", "3", 1) not in edges          # s1 has one legal action


def test_states_dst_grid(client, agents):
    body = client.get("/api/agents/dst-deadlines/states").json()
    lay = body["layout"]
    assert (lay["kind"], lay["rows"], lay["cols"]) == ("grid", 11, 11)
    cells = {(c["row"], c["col"]): c for c in lay["cells"]}
    assert cells[(10, 9)] == {"row": 10, "col": 9, "type": "treasure", "value": pytest.approx(23.7)}
    assert cells[(2, 0)]["type"] == "rock" and cells[(0, 0)]["type"] == "sea"
    rows = {r["id"]: r for r in body["states"]}
    task = agents["dst-deadlines"].task
    assert len(rows) == len(task.states())
    assert rows["10,9"]["terminal"] and not rows["0,0"]["terminal"]
    # off the greedy path: the shortest path from the start, (0,0) -> (1,0) is one step down
    r = rows["1,0"]
    if not r["on_greedy_path"]:
        assert r["t"] == 1 and r["accrued"] == [pytest.approx(0.7), -1.0]
    path = mocdqn.greedy_path(agents["dst-deadlines"])
    for step in path:
        row = rows[",".join(map(str, step.state))]
        assert row["on_greedy_path"]


def test_states_fruit_tree(client):
    body = client.get("/api/agents/fruit-tree-3-product/states").json()
    lay = body["layout"]
    assert lay["kind"] == "tree" and lay["depth"] == 7
    leaves = [n for n in lay["nodes"] if n["leaf"]]
    assert len(leaves) == 128 and all(len(n["fruit"]) == 3 for n in leaves)
    assert len(lay["nodes"]) == 255 and len(lay["edges"]) == 254
    rows = {r["id"]: r for r in body["states"]}
    assert rows["7,0"]["t"] == 6   # clamped to the last decision time
    assert sum(r["on_greedy_path"] for r in body["states"]) == 8   # 7 decisions + the leaf
    assert np.isclose(sum(rows["0,0"]["accrued"]), 0.0)
