"""Runs outlive the server: their records are kept beside their logs (``run.json``) and come back after
a restart. A run that was still training when its server stopped comes back failed with the reason,
its last checkpoint kept; an unreadable record is skipped, never a failed start.

Real servers (uvicorn on 127.0.0.1, a free port), real workers and files, one checkpoints folder
shared by successive servers, as a dashboard restarted after days of use sees it.
"""
from __future__ import annotations

import json
import shutil

import httpx
from benchmarks.load import LiveServer, wait_run

import mocdqn
from app.main import create_app
from app.settings import Settings

from .helpers import ENDED, LIMITS, SHIPPED, TOY, client_error, run_dir


def _server(checkpoints) -> LiveServer:
    return LiveServer(create_app(Settings(checkpoints_dir=checkpoints, agents_dir=SHIPPED, **LIMITS)))


def test_runs_and_their_agents_come_back_after_a_restart(tmp_path):
    checkpoints = tmp_path / "checkpoints"
    checkpoints.mkdir()
    with _server(checkpoints) as first, httpx.Client(base_url=first.url, timeout=60) as api:
        info = api.post("/api/runs", json={**TOY, "steps": 300}).json()
        done = wait_run(api, info["id"], lambda i: i["status"] in ENDED, timeout=180)
        assert done["status"] == "finished", done
        # a long run, caught while training: its folder as it is on disk now is what a server that died
        # at this moment leaves behind
        long = api.post("/api/runs", json={**TOY, "steps": 100_000}).json()
        wait_run(api, long["id"], lambda i: len(i["evaluations"]) >= 1, timeout=180)
        died = tmp_path / "crashed" / "dashboard-runs" / long["id"]
        shutil.copytree(run_dir(checkpoints, long["id"]), died)
        api.delete(f"/api/runs/{long['id']}")
        cancelled = wait_run(api, long["id"], lambda i: i["status"] == "cancelled", timeout=60)
        states_before = api.get(f"/api/agents/{done['agent_id']}/states").json()
    assert json.loads((died / "run.json").read_text())["status"] == "running"
    (checkpoints / "dashboard-runs" / "not-a-run").mkdir()
    (checkpoints / "dashboard-runs" / "not-a-run" / "run.json").write_text("{broken")

    with _server(checkpoints) as second, httpx.Client(base_url=second.url, timeout=60) as api:
        runs = {r["id"]: r for r in api.get("/api/runs").json()}
        assert set(runs) == {info["id"], long["id"]}           # the broken record is skipped
        assert runs[info["id"]] == done                         # the same record, the agent registered again
        assert api.get(f"/api/agents/{done['agent_id']}/states").json() == states_before
        assert runs[long["id"]]["status"] == "cancelled" and runs[long["id"]]["steps_done"] >= cancelled["steps_done"]
        # deleting still removes record, folder and agent, and the next restart does not bring it back
        assert api.delete(f"/api/runs/{info['id']}").status_code == 200
        assert not run_dir(checkpoints, info["id"]).exists()
        client_error(api.get(f"/api/agents/{done['agent_id']}/states"), 404, "agent")
    with _server(checkpoints) as third, httpx.Client(base_url=third.url, timeout=60) as api:
        assert [r["id"] for r in api.get("/api/runs").json()] == [long["id"]]

    # the folder of the run whose server died mid-training
    with _server(tmp_path / "crashed") as fourth, httpx.Client(base_url=fourth.url, timeout=60) as api:
        (run,) = api.get("/api/runs").json()
        assert run["id"] == long["id"] and run["status"] == "failed"
        assert run["error"] == "run: the server stopped while this run was training; its last checkpoint is kept"
        assert run["evaluations"] and run["steps_done"] >= run["evaluations"][0]["steps"]
        assert api.get(f"/api/runs/{long['id']}/events").text.count("event: done") == 1
        assert mocdqn.load(died).steps >= run["evaluations"][0]["steps"]   # the last checkpoint loads
