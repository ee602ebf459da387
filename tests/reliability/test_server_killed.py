"""A run's worker ends with its server, however the server ends: SIGKILLed (no shutdown, no atexit), it
leaves no training process behind, and the run folder holds a complete, loadable checkpoint with the
trainer's state; the next server on the same runs directory lists the run as resumable and trains it on
from that checkpoint, through POST /api/runs/{id}/resume, up to its budget.

Real ``mocdqn serve`` processes (started as test_binding.py starts them: the CLI, port 0, the banner read
for the port), their real spawned workers, real files; every process the killed server started is found
in /proc (its descendants, and the worker as the process that holds its run folder's files open), never
mocked. Every wait is on the run's own progress or on those processes, with generous limits.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest

import mocdqn
from app.services.run_worker import EXIT_GRACE_S, LOCK_NAME
from mocdqn.io.checkpoint import load_trainer_state

from .helpers import ENDED, TOY, client_error, run_dir
from .test_binding import _banner, _start

pytestmark = [pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads Linux's /proc"),
              pytest.mark.timeout(1200)]

#: long enough to be in flight when its first checkpoint is there (250 steps), short enough to finish once resumed
BUDGET = 4_000
#: the worker stops within EXIT_GRACE_S of its server's end (plus one look at its parent); generous on a loaded machine
GONE_WITHIN_S = EXIT_GRACE_S + 25.0


def descendants(pid: int) -> set[int]:
    """The processes below ``pid``, read from /proc (``task/*/children``)."""
    found, todo = set(), [pid]
    while todo:
        for children in Path(f"/proc/{todo.pop()}/task").glob("*/children"):
            try:
                kids = {int(p) for p in children.read_text().split()}
            except OSError:            # that thread or process has just ended
                continue
            todo.extend(kids - found)
            found |= kids
    return found


def alive(pid: int) -> bool:
    """Running (a zombie, whose parent has not reaped it, has ended)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def holds_open(pid: int, folder: Path) -> bool:
    """Whether ``pid`` has a file of ``folder`` open (the worker holds its lock and stack files)."""
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    for fd in fds:
        try:
            if Path(os.readlink(fd)).parent == folder:
                return True
        except OSError:
            continue
    return False


def serve(checkpoints: Path, env: dict) -> tuple[subprocess.Popen, str]:
    process = _start([], env, checkpoints)
    try:
        return process, _banner(process).url
    except BaseException:
        process.kill()
        process.wait()
        raise


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def wait_for(what: str, check, timeout: float, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while not (result := check()):
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout:.0f} s")
        time.sleep(every)
    return result


def test_a_killed_servers_worker_ends_and_its_run_resumes_on_the_next_server(tmp_path):
    checkpoints = tmp_path / "checkpoints"
    checkpoints.mkdir()
    no_agents = tmp_path / "no-agents"            # nothing to load: the servers start fast
    no_agents.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOCDQN_")}
    env.update(MOCDQN_AGENTS_DIR=str(no_agents), MOCDQN_MAX_CONCURRENT_RUNS="1")
    started: set[int] = set()                     # every process the first server started, ended in any case
    first, url = serve(checkpoints, env)
    try:
        with httpx.Client(base_url=url, timeout=120) as api:
            r = api.post("/api/runs", json={**TOY, "steps": BUDGET})
            assert r.status_code == 202, r.text
            run_id = r.json()["id"]
            folder = run_dir(checkpoints, run_id)
            # its first checkpoint is written (the evaluation is reported after it is saved)
            info = wait_for("the run's first evaluation",
                            lambda: (i := api.get(f"/api/runs/{run_id}").json())["evaluations"] and i, timeout=600)
            assert info["status"] == "running" and info["steps_done"] < BUDGET, info
        started = descendants(first.pid)
        workers = {pid for pid in started if holds_open(pid, folder.resolve())}
        assert len(workers) == 1, (started, workers)
        started |= {p for w in workers for p in descendants(w)}
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=60)
        killed_at = time.monotonic()

        # no process of that server is left: the worker (and anything it started) ends by itself
        wait_for("every process the killed server started ends", lambda: not any(alive(p) for p in started),
                 timeout=GONE_WITHIN_S, every=0.1)
        assert time.monotonic() - killed_at < GONE_WITHIN_S
        # ... leaving its folder as its record says: a run in flight with a complete checkpoint,
        # holding the trainer's state, short of its budget
        record = json.loads((folder / "run.json").read_text())
        assert record["status"] == "running" and record["evaluations"]
        saved = mocdqn.load(folder).steps
        assert record["evaluations"][-1]["steps"] <= saved < BUDGET
        tensors, meta = load_trainer_state(folder)
        assert tensors and meta["file"] == f"trainer-{saved:09d}.safetensors"

        second, url = serve(checkpoints, env)
        try:
            with httpx.Client(base_url=url, timeout=120) as api:
                (run,) = api.get("/api/runs").json()
                assert run["id"] == run_id and run["status"] == "failed", run
                assert run["error"] == "run: the server stopped while this run was training; its last checkpoint is kept"
                assert run["resumable"] is True and run["resume_step"] == saved, run
                r = api.post(f"/api/runs/{run_id}/resume")
                assert r.status_code == 202, r.text
                resumed = r.json()
                assert resumed["status"] in ("queued", "running") and resumed["steps_done"] == saved
                assert resumed["resumable"] is False and resumed["error"] is None
                # it counts towards max_concurrent_runs (1 here) and cannot be resumed twice
                client_error(api.post("/api/runs", json={**TOY, "steps": 100}), 429, "runs")
                client_error(api.post(f"/api/runs/{run_id}/resume"), 409, "run")
                done = wait_for("the resumed run ends", lambda: (i := api.get(f"/api/runs/{run_id}").json())["status"]
                                in ENDED and i, timeout=900, every=0.5)
                assert done["status"] == "finished", done
                assert done["steps_done"] == BUDGET and done["evaluations"][-1]["steps"] == BUDGET
                assert done["agent_id"] == f"run-{run_id}" and done["resumable"] is False
                assert api.get(f"/api/agents/{done['agent_id']}/states").status_code == 200
                body = client_error(api.post(f"/api/runs/{run_id}/resume"), 409, "run")
                assert "is finished" in body["detail"]
        finally:
            stop(second)
        assert mocdqn.load(folder).steps == BUDGET          # the checkpoint reached its budget and loads
        steps = [int(line.split(",", 1)[0]) for line in (folder / "eval.csv").read_text().splitlines()[1:]]
        assert all(a < b for a, b in zip(steps, steps[1:])) and steps[-1] == BUDGET   # logs go on, none twice
        assert (folder / LOCK_NAME).is_file()
    finally:
        stop(first)
        for pid in started:                  # only if the test failed: none of them should be left
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
