"""Training runs through HTTP: start (202), limits, progress, SSE, cancel, a killed worker, the finished agent."""
from __future__ import annotations

import os
import signal
import time

import pytest
from fastapi.testclient import TestClient

from mocdqn.core.support import MAX_ATOMS

from ...sse import parse_sse

TOY = {"env": "toy", "utility": "product", "steps": 300, "seed": 0}


@pytest.fixture(scope="module")
def runs_settings(settings, tmp_path_factory):
    """The session's settings with a checkpoints folder of its own: the runs recorded here must not come
    back (runs survive a restart) in the apps other test files create in the same worker."""
    return settings.model_copy(update={"checkpoints_dir": tmp_path_factory.mktemp("runs-checkpoints")})


@pytest.fixture(scope="module")
def runs_client(runs_settings):
    """A separate app (one run at a time) so that run tests do not share state with the others."""
    from app.main import create_app

    with TestClient(create_app(runs_settings)) as c:
        yield c


def wait(client, run_id, until, timeout=90.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = client.get(f"/api/runs/{run_id}").json()
        if until(info):
            return info
        time.sleep(0.2)
    raise AssertionError(f"run {run_id} did not get there in {timeout}s: {info}")


@pytest.mark.parametrize("body,field,words", [
    ({**TOY, "steps": 10**9}, "steps", "100,000"),
    ({**TOY, "steps": 0}, "steps", ""),
    ({**TOY, "n_atoms": [1000, 1000]}, "n_atoms", f"{MAX_ATOMS:,}"),
    ({**TOY, "n_atoms": [12]}, "n_atoms", "needs 2"),
    ({**TOY, "env": "chess"}, "env", "allowed"),
    ({**TOY, "map": "concave"}, "map", "deep-sea-treasure"),
    ({**TOY, "utility": "nope"}, "utility.name", "allowed"),
    ({**TOY, "utility": None}, "utility", "give a utility"),
    ({**TOY, "utilities": ["product", "product"], "utility": None}, "utilities", "twice"),
    ({**TOY, "utilities": ["product", "bogus"], "utility": None}, "utilities.1", ""),
    ({**TOY, "family": "dst-debt:deadline=1..1000", "utility": None}, "family", "at most"),
    ({**TOY, "algo": "mo-cdqn", "utility": None, "utilities": ["product", "min"]}, "algo", "distributed"),
    ({**TOY, "algo": "ppo"}, "algo", ""),
    ({**TOY, "v_min": [5, 5], "v_max": [0, 0]}, "v_min", ""),
    ({**TOY, "values": [[0, 1, 1], None]}, "values", "strictly increasing"),
    ({**TOY, "values": [[0, 5]]}, "values", "needs 2 entries"),
    ({**TOY, "lr": 3}, "lr", "unknown field"),
])
def test_bad_run_requests(runs_client, client_error, body, field, words):
    r = runs_client.post("/api/runs", json=body)
    got = client_error(r, field, 422)
    assert words in got["detail"]
    assert runs_client.get("/api/runs").json() == [] or all(x["status"] != "running" for x in runs_client.get("/api/runs").json())


def test_run_finishes_and_registers_an_agent(runs_client, runs_settings, client_error):
    r = runs_client.post("/api/runs", json=TOY)
    assert r.status_code == 202, r.text
    info = r.json()
    assert info["status"] in ("queued", "running") and info["steps_total"] == 300 and info["agent_id"] is None
    # the limit is one run at a time here: the next one is refused, naming it
    body = client_error(runs_client.post("/api/runs", json=TOY), "runs", 429)
    assert "at most 1" in body["detail"]
    # the server answers while the worker trains (it trains in its own process; how fast the server
    # answers under load is measured in benchmarks/load.py, not asserted here)
    assert runs_client.get("/healthz").status_code == 200
    # follow the events until done (the stream ends itself)
    with runs_client.stream("GET", f"/api/runs/{info['id']}/events") as s:
        assert s.headers["content-type"].startswith("text/event-stream")
        text = "".join(s.iter_text())
    events = parse_sse(text)
    kinds = [k for k, _ in events]
    assert kinds[-1] == "done" and "progress" in kinds and "eval" in kinds
    progress = [d["steps_done"] for k, d in events if k == "progress"]
    # every ~1 % (3 steps), as often as the loop's passes of n_envs = 8 steps allow: one event a pass
    assert progress == sorted(progress) and progress[-1] == 300 and len(progress) >= 300 // 8
    evals = [d for k, d in events if k == "eval"]
    assert evals[-1]["steps"] == 300 and evals[-1]["learners"][0]["utility"].startswith("product")
    assert evals[-1]["learners"][0]["optimum"] == pytest.approx(15.0)
    done = events[-1][1]
    assert done["status"] == "finished" and done["steps_done"] == 300 and done["error"] is None
    assert done["agent_id"] == f"run-{info['id']}"
    assert (runs_settings.checkpoints_dir / "dashboard-runs" / info["id"] / "config.json").is_file()
    agents = {a["id"]: a for a in runs_client.get("/api/agents").json()}
    assert agents[done["agent_id"]]["source"] == "run" and agents[done["agent_id"]]["steps"] == 300
    r = runs_client.post(f"/api/agents/{done['agent_id']}/distribution", json={"state": [0]})
    assert r.status_code == 200
    # every event has its index as id; a client reconnecting with the last id it saw gets the rest only
    ids = [int(line[len("id: "):]) for line in text.splitlines() if line.startswith("id: ")]
    assert ids == list(range(len(events)))
    resumed = runs_client.get(f"/api/runs/{info['id']}/events", headers={"Last-Event-ID": str(ids[-3])}).text
    assert parse_sse(resumed) == events[-2:]
    # DELETE on a finished run removes its record
    assert runs_client.delete(f"/api/runs/{info['id']}").status_code == 200
    client_error(runs_client.get(f"/api/runs/{info['id']}"), "run", 404)


def test_cancel_a_running_run(runs_client):
    info = runs_client.post("/api/runs", json={**TOY, "steps": 100_000}).json()
    wait(runs_client, info["id"], lambda i: i["steps_done"] > 0)
    r = runs_client.delete(f"/api/runs/{info['id']}")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    run = runs_client.app.state.runs.get(info["id"])
    # the worker saves and leaves (or is terminated after a grace period); the watcher reaps it
    # before it sends "done" (joining the process here too would race the watcher's waitpid)
    final = wait(runs_client, info["id"], lambda i: run.events[-1][0] == "done", timeout=60)
    assert not run.process.is_alive()
    assert final["steps_done"] < 100_000
    assert final["status"] == "cancelled" and final["agent_id"] is None
    assert final["error"] is None            # it left by itself, within the grace period


def test_sse_client_leaving_does_not_stop_the_run(runs_client):
    info = runs_client.post("/api/runs", json={**TOY, "steps": 600}).json()
    with runs_client.stream("GET", f"/api/runs/{info['id']}/events") as s:
        for line in s.iter_lines():
            if line.startswith("event: progress"):
                break                      # leave after the first event
    final = wait(runs_client, info["id"], lambda i: i["status"] not in ("queued", "running"))
    assert final["status"] == "finished" and final["steps_done"] == 600


def test_killed_worker_is_marked_failed(runs_client):
    info = runs_client.post("/api/runs", json={**TOY, "steps": 100_000}).json()
    wait(runs_client, info["id"], lambda i: i["steps_done"] > 0)
    run = runs_client.app.state.runs.get(info["id"])
    os.kill(run.process.pid, signal.SIGKILL)
    final = wait(runs_client, info["id"], lambda i: i["status"] == "failed", timeout=30)
    assert "SIGKILL" in final["error"] and final["agent_id"] is None
    assert runs_client.get("/healthz").json()["status"] == "ok"
    events = parse_sse(runs_client.get(f"/api/runs/{info['id']}/events").text)
    assert events[-1][0] == "done" and events[-1][1]["status"] == "failed"


def test_unknown_run(runs_client, client_error):
    client_error(runs_client.get("/api/runs/nope"), "run", 404)
    client_error(runs_client.delete("/api/runs/nope"), "run", 404)
    client_error(runs_client.get("/api/runs/nope/events"), "run", 404)


@pytest.mark.parametrize("body,detail", [
    ({**TOY, "utility": None, "utilities": ["product", "product"]},
     "utilities: the same utility is given twice; every learner needs its own"),
    ({**TOY, "utilities": [f"expr:r0 + {i}" for i in range(64)]},
     "utilities: a run trains at most 64 learners (utility, utilities and family together), got 65"),
    ({**TOY, "utility": None, "utilities": ["product"] * 65},
     "utilities: a run trains at most 64 learners (utility, utilities and family together), got 65"),
])
def test_refusals_of_the_learners_name_their_field_once(runs_client, client_error, body, detail):
    assert client_error(runs_client.post("/api/runs", json=body), "utilities", 422)["detail"] == detail


def test_a_run_on_given_atoms_keeps_them_in_its_agent(runs_client):
    # the toy's first objective on atoms at 0, 2, 5, 11 (not evenly spaced), its second on the default grid
    body = {**TOY, "values": [[0, 2, 5, 11], None]}
    info = runs_client.post("/api/runs", json=body).json()
    final = wait(runs_client, info["id"], lambda i: i["status"] not in ("queued", "running"))
    assert final["status"] == "finished", final
    agents = {a["id"]: a for a in runs_client.get("/api/agents").json()}
    support = agents[final["agent_id"]]["support"]
    assert support["values"][0] == [0, 2, 5, 11] and support["values"][1] is None
    assert support["n_atoms"][0] == 4 and support["v_max"][0] == 11
    dist = runs_client.post(f"/api/agents/{final['agent_id']}/distribution", json={"state": [0]}).json()
    assert dist["axes"][0] == [0, 2, 5, 11]
    assert all(abs(sum(map(sum, a["joint"])) - 1) < 1e-6 for a in dist["actions"])
