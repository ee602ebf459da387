"""Issue #6.5, limits, against the live server: at most ``max_concurrent_runs`` training runs (2 here);
the next is refused with 429 naming the limit; ended runs are kept, with their logs, until they are
deleted through the API, which removes their record, folder and agent.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from benchmarks.load import wait_run

import mocdqn
from mocdqn.io.metrics import read_eval_csv

from ..sse import parse_sse
from .helpers import ENDED, TOY, child_pids, client_error, run_dir

SETTINGS = {"max_concurrent_runs": 2}
LONG = {**TOY, "steps": 100_000}       # trains for minutes unless cancelled


def _freeze(run) -> None:
    """SIGSTOP a run's worker while it does not hold its stop Event's lock (it polls the Event every step):
    the server must still be able to set it."""
    for _ in range(20):
        os.kill(run.pid, signal.SIGSTOP)
        while Path(f"/proc/{run.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "T":
            time.sleep(0.01)
        if run.stop._cond.acquire(timeout=1.0):       # multiprocessing.Event has no public try-lock
            run.stop._cond.release()
            return
        os.kill(run.pid, signal.SIGCONT)
    raise AssertionError("could not freeze the worker outside its stop Event's lock")


def _wait_ended(api, run_id: str) -> dict:
    """Until the worker has gone: the event stream replays to its ``done``."""
    return parse_sse(api.get(f"/api/runs/{run_id}/events").text)[-1][1]


def test_the_run_over_the_limit_is_refused_until_a_slot_frees(api, live):
    first, second = (api.post("/api/runs", json=LONG) for _ in range(2))
    assert first.status_code == second.status_code == 202, (first.text, second.text)
    first, second = first.json(), second.json()
    workers = child_pids()
    body = client_error(api.post("/api/runs", json=LONG), 429, "runs")
    assert "at most 2 runs may train at once (max_concurrent_runs)" in body["detail"]
    assert len(api.get("/api/runs").json()) == 2 and child_pids() == workers      # refused: nothing started

    # a cancelled run keeps its slot while its worker still saves (frozen here with SIGSTOP) ...
    wait_run(api, first["id"], lambda i: i["steps_done"] > 0)
    run = live.app.state.runs.get(first["id"])
    _freeze(run)
    try:
        assert api.delete(f"/api/runs/{first['id']}").json()["status"] == "cancelled"
        client_error(api.post("/api/runs", json=LONG), 429, "runs")
        body = client_error(api.delete(f"/api/runs/{first['id']}"), 409, "run")     # nor can it be deleted yet
        assert "still stopping" in body["detail"]
    finally:
        os.kill(run.pid, signal.SIGCONT)
    # ... and frees it once the worker has gone
    assert _wait_ended(api, first["id"])["status"] == "cancelled"
    third = api.post("/api/runs", json=LONG)
    assert third.status_code == 202, third.text
    for run_id in (second["id"], third.json()["id"]):
        api.delete(f"/api/runs/{run_id}")
        assert _wait_ended(api, run_id)["status"] == "cancelled"


def test_ended_runs_are_kept_with_their_logs_until_deleted(api, checkpoints):
    info = api.post("/api/runs", json={**TOY, "steps": 300}).json()
    final = wait_run(api, info["id"], lambda i: i["status"] in ENDED, timeout=180)
    assert final["status"] == "finished", final
    folder = run_dir(checkpoints, info["id"])
    # kept: the record with its evaluations, the logs and checkpoint, the agent it produced
    assert api.get(f"/api/runs/{info['id']}").json() == final
    assert final in api.get("/api/runs").json()
    rows = read_eval_csv(folder / "eval.csv")
    assert [r["step"] for r in rows] == [e["steps"] for e in final["evaluations"]]
    assert mocdqn.load(folder).steps == 300
    agent_id = final["agent_id"]
    assert api.get(f"/api/agents/{agent_id}/states").status_code == 200

    # runs that ended otherwise are kept too (the cancelled ones of the test above)
    cancelled = [r for r in api.get("/api/runs").json() if r["status"] == "cancelled"]
    assert len(cancelled) == 3 and all(run_dir(checkpoints, r["id"]).is_dir() for r in cancelled)

    # deleted through the API: the answer is the record as it was; then record, folder and agent are gone
    for run in [final, *cancelled]:
        r = api.delete(f"/api/runs/{run['id']}")
        assert r.status_code == 200 and r.json() == run
        client_error(api.get(f"/api/runs/{run['id']}"), 404, "run")
        client_error(api.delete(f"/api/runs/{run['id']}"), 404, "run")
        assert not run_dir(checkpoints, run["id"]).exists()
    client_error(api.get(f"/api/agents/{agent_id}/states"), 404, "agent")
    assert api.get("/api/runs").json() == []
