"""POST /api/runs/{id}/resume: a failed or cancelled run trains on from its last checkpoint, under its id and
in its folder, up to its budget; every refusal names what is wrong (404 unknown run, 409 not resumable, 403 a
folder leading out of the runs directory, 429 the concurrency limit).

Real app (TestClient), real spawned workers and files. The runs that a previous server would have left
(no checkpoint yet, a checkpoint without the trainer's state, one already at its budget, a folder that is a
symbolic link) are written as records on disk before the app starts, as `run.json` files with specs made by
the server's own `build_spec`; tests/reliability/test_server_killed.py resumes a run whose server was killed.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

import mocdqn
from app.services.runs import RECORD_NAME, RECORD_VERSION, build_spec

from ...sse import parse_sse
from .test_runs_api import wait as wait_run

REPO = Path(__file__).resolve().parents[3]
TOY = {"env": "toy", "utility": "product", "seed": 0}
LONG = {**TOY, "steps": 100_000}
ENDED = ("finished", "failed", "cancelled")


def _record(folder: Path, run_id: str, status: str, steps_total: int, steps_done: int = 0) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    record = {"version": RECORD_VERSION, "spec": build_spec({**TOY, "steps": steps_total}, 100_000), "id": run_id,
              "status": status, "steps_done": steps_done, "steps_total": steps_total, "evaluations": [],
              "agent_id": None, "error": None, "created": "2024-01-01T00:00:00+00:00"}
    (folder / RECORD_NAME).write_text(json.dumps(record))


@pytest.fixture(scope="module")
def resume_client(settings, tmp_path_factory):
    """An app of its own (one run at a time), over a runs folder holding what earlier servers left."""
    checkpoints = tmp_path_factory.mktemp("resume-checkpoints")
    runs = checkpoints / "dashboard-runs"
    _record(runs / "no-checkpoint", "no-checkpoint", "running", 100_000, steps_done=40)
    # the shipped toy agent: a checkpoint of 2,500 steps without the trainer's state (as runs saved before)
    shutil.copytree(REPO / "agents" / "toy-product", runs / "no-trainer-state")
    _record(runs / "no-trainer-state", "no-trainer-state", "failed", 100_000, steps_done=2500)
    shutil.copytree(REPO / "agents" / "toy-product", runs / "complete")
    _record(runs / "complete", "complete", "cancelled", 2500, steps_done=2500)
    outside = tmp_path_factory.mktemp("outside") / "escape"
    _record(outside, "escape", "failed", 100_000)
    (runs / "escape").symlink_to(outside, target_is_directory=True)
    from app.main import create_app

    with TestClient(create_app(settings.model_copy(update={"checkpoints_dir": checkpoints}))) as c:
        yield c


def wait(client, run_id, until, timeout=180.0):
    return wait_run(client, run_id, until, timeout)


def test_unknown_run_is_404(resume_client, client_error):
    body = client_error(resume_client.post("/api/runs/nope/resume"), "run", 404)
    assert body["detail"] == "run: unknown run 'nope'"


@pytest.mark.parametrize("run_id,words", [
    ("no-checkpoint", "run: 'no-checkpoint' cannot be resumed: it has no checkpoint to resume from"),
    ("no-trainer-state", "run: 'no-trainer-state' cannot be resumed: its checkpoint (step 2,500) holds no trainer "
                         "state to resume from"),
    ("complete", "run: 'complete' cannot be resumed: its checkpoint is already complete (2,500 of 2,500 steps)"),
])
def test_what_an_earlier_server_left_that_cannot_be_resumed_is_409(resume_client, client_error, run_id, words):
    info = resume_client.get(f"/api/runs/{run_id}").json()
    assert info["status"] in ("failed", "cancelled") and info["resumable"] is False and info["resume_step"] is None
    body = client_error(resume_client.post(f"/api/runs/{run_id}/resume"), "run", 409)
    assert body["detail"].startswith(words), body
    assert resume_client.get(f"/api/runs/{run_id}").json() == info           # nothing changed


def test_a_run_folder_leading_out_of_the_runs_directory_is_not_trained_into(resume_client, client_error):
    info = resume_client.get("/api/runs/escape").json()
    assert info["resumable"] is False
    body = client_error(resume_client.post("/api/runs/escape/resume"), "run", 403)
    assert "leads outside the runs directory" in body["detail"]


def test_a_cancelled_run_resumes_from_its_checkpoint(resume_client, client_error):
    c = resume_client
    info = c.post("/api/runs", json=LONG).json()
    assert info["resumable"] is False and info["resume_step"] is None
    wait(c, info["id"], lambda i: i["steps_done"] > 0)
    body = client_error(c.post(f"/api/runs/{info['id']}/resume"), "run", 409)
    assert body["detail"] == f"run: {info['id']!r} is running; only a failed or cancelled run can be resumed"
    assert c.delete(f"/api/runs/{info['id']}").status_code == 200
    run = c.app.state.runs.get(info["id"])
    cancelled = wait(c, info["id"], lambda i: run.ended)
    assert cancelled["status"] == "cancelled" and cancelled["resumable"] is True, cancelled
    step = cancelled["resume_step"]
    out = Path(run.out)
    assert step == json.loads((out / "config.json").read_text())["steps"] and 0 < step < 100_000
    first_log = parse_sse(c.get(f"/api/runs/{info['id']}/events").text)

    # another run trains: the limit (one run at a time here) holds for a resume as for a start
    other = c.post("/api/runs", json=LONG).json()
    body = client_error(c.post(f"/api/runs/{info['id']}/resume"), "runs", 429)
    assert "at most 1" in body["detail"]
    assert c.delete(f"/api/runs/{other['id']}").status_code == 200
    other_run = c.app.state.runs.get(other["id"])
    wait(c, other["id"], lambda i: other_run.ended)
    assert c.delete(f"/api/runs/{other['id']}").status_code == 200

    r = c.post(f"/api/runs/{info['id']}/resume")
    assert r.status_code == 202, r.text
    resumed = r.json()
    assert resumed["id"] == info["id"] and resumed["status"] in ("queued", "running")
    assert resumed["steps_done"] == step and resumed["error"] is None and resumed["resumable"] is False
    assert all(e["steps"] <= step for e in resumed["evaluations"]) and resumed["evaluations"]
    # the limit counts the resumed run
    client_error(c.post("/api/runs", json=LONG), "runs", 429)
    # it trains on from its checkpoint's step (progress from there, not from 0)
    going = wait(c, info["id"], lambda i: i["steps_done"] > step)
    assert going["status"] == "running"
    client_error(c.post(f"/api/runs/{info['id']}/resume"), "run", 409)
    assert c.delete(f"/api/runs/{info['id']}").status_code == 200
    final = wait(c, info["id"], lambda i: run.ended)
    assert final["status"] == "cancelled" and final["resumable"] is True and final["resume_step"] > step, final
    assert mocdqn.load(out).steps == final["resume_step"]
    # the event log of the resumed attempt replays the curve so far, then goes on; its SSE ids go on
    # from the first attempt's
    text = c.get(f"/api/runs/{info['id']}/events").text
    second_log = parse_sse(text)
    ids = [int(line[len("id: "):]) for line in text.splitlines() if line.startswith("id: ")]
    assert ids == list(range(len(first_log), len(first_log) + len(second_log)))
    replayed = [d for _, d in second_log[:len(resumed["evaluations"])]]
    assert [k for k, _ in second_log[:len(replayed)]] == ["eval"] * len(replayed)
    assert replayed == resumed["evaluations"]
    trained = second_log[len(replayed):-1]          # progress (every 1 % of the budget) and evaluations
    assert trained and all(d.get("steps", d.get("steps_done")) > step for _, d in trained), trained
    assert second_log[-1][0] == "done" and second_log[-1][1]["status"] == "cancelled"
    assert c.get(f"/api/runs/{info['id']}/events", headers={"Last-Event-ID": str(ids[-2])}).text.count("event:") == 1
    # deleting it still removes its folder
    assert c.delete(f"/api/runs/{info['id']}").status_code == 200
    assert not out.exists()


def test_a_finished_run_is_not_resumed(resume_client, client_error):
    info = resume_client.post("/api/runs", json={**TOY, "steps": 300}).json()
    done = wait(resume_client, info["id"], lambda i: i["status"] in ENDED)
    assert done["status"] == "finished" and done["resumable"] is False and done["resume_step"] is None
    body = client_error(resume_client.post(f"/api/runs/{info['id']}/resume"), "run", 409)
    assert body["detail"] == f"run: {info['id']!r} is finished (300 of 300 steps); there is nothing to resume"
    assert resume_client.delete(f"/api/runs/{info['id']}").status_code == 200
