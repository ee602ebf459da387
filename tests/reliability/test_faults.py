"""Issue #6.4, faults, against the live server: a training worker SIGKILLed mid-run, a checkpoint save
killed half-way, damaged checkpoints, and a client leaving the progress stream.

Each fault is real: the worker is a spawned training process killed with SIGKILL; the interrupted
save is a separate process that SIGKILLs itself at a given point of ``mocdqn.save``
(``kill_during_save.py``); the damaged checkpoints are real files; the stream is a real TCP
connection that is closed. tests/test_checkpoint.py holds the in-process versions of the file
checks; here they go through POST /api/agents/load, as users meet them.
"""
from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys

import httpx
import numpy as np
import pytest
import torch
from benchmarks.load import wait_run
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

import mocdqn

from ..sse import parse_sse
from .helpers import ENDED, REPO, SHIPPED, TOY, client_error, run_dir
from .kill_during_save import STAGES

TOY_EVAL_EVERY = mocdqn.default_config("toy").eval_every      # a run writes a checkpoint at every evaluation


def _still_serving(api: httpx.Client) -> None:
    assert api.get("/healthz").json()["status"] == "ok"
    r = api.post("/api/agents/dst-deadlines/distribution", json={"state": [0, 0], "utility": "dst-debt:deadline=17.5"})
    assert r.status_code == 200, r.text


# ------------------------------------------------------------------------------ a killed worker
def test_killed_worker_fails_the_run_and_its_last_checkpoint_loads(api, live, checkpoints):
    info = api.post("/api/runs", json={**TOY, "steps": 50_000}).json()
    evaluated = wait_run(api, info["id"], lambda i: i["evaluations"] or i["status"] in ENDED, timeout=180)
    assert evaluated["status"] == "running", evaluated        # a checkpoint is written, training goes on
    os.kill(live.app.state.runs.get(info["id"]).pid, signal.SIGKILL)

    final = wait_run(api, info["id"], lambda i: i["status"] in ENDED, timeout=60)
    assert final["status"] == "failed" and final["agent_id"] is None
    assert "killed (SIGKILL" in final["error"], final["error"]
    done = parse_sse(api.get(f"/api/runs/{info['id']}/events").text)[-1]
    assert done == ("done", final)
    _still_serving(api)
    # its last complete checkpoint (written at an evaluation) loads, directly and through the API
    agent = mocdqn.load(run_dir(checkpoints, info["id"]))
    assert agent.steps >= evaluated["evaluations"][0]["steps"] and agent.steps % TOY_EVAL_EVERY == 0
    r = api.post("/api/agents/load", json={"path": f"dashboard-runs/{info['id']}"})
    assert r.status_code == 200, r.text
    assert r.json()["steps"] == agent.steps


# ------------------------------------------------------------------------ a save killed half-way
@pytest.fixture(scope="module")
def killed_saves(checkpoints) -> dict[str, subprocess.CompletedProcess]:
    """One copy of the toy checkpoint per stage, each re-saved by a process that dies at that stage (in parallel)."""
    procs = {}
    for stage in STAGES:
        shutil.copytree(checkpoints / "toy", checkpoints / f"save-{stage}")
        procs[stage] = subprocess.Popen([sys.executable, "-m", "tests.reliability.kill_during_save",
                                         str(checkpoints / f"save-{stage}"), stage], cwd=REPO,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return {stage: (p.wait(timeout=300), p.stdout.read()) for stage, p in procs.items()}


# stage -> the checkpoint that must load afterwards: the previous one until config.json is replaced
SAVE_OUTCOMES = {"weights-half-written": "previous", "weights-not-renamed": "previous",
                 "config-half-written": "previous", "config-not-renamed": "previous",
                 "old-weights-not-deleted": "new"}


@pytest.mark.parametrize("stage", list(SAVE_OUTCOMES))
def test_save_killed_midway_leaves_a_checkpoint_that_loads(api, checkpoints, killed_saves, stage):
    code, output = killed_saves[stage]
    assert code == -signal.SIGKILL, output            # it died where it was told to
    directory = checkpoints / f"save-{stage}"
    previous = mocdqn.load(checkpoints / "toy")
    agent = mocdqn.load(directory)
    want_steps = previous.steps + (SAVE_OUTCOMES[stage] == "new")
    assert agent.steps == want_steps
    obs = np.asarray(agent.task.observation(agent.task.initial_state()))
    same = np.array_equal(agent.return_distribution(obs, None, 0).probs, previous.return_distribution(obs, None, 0).probs)
    assert same == (SAVE_OUTCOMES[stage] == "previous")
    if STAGES[stage][0] != "unlink":
        assert list(directory.glob(".*.tmp")), "the kill left no temporary file: it did not land inside the save"
    r = api.post("/api/agents/load", json={"path": f"save-{stage}"})
    assert r.status_code == 200, r.text
    assert r.json()["steps"] == want_steps


# --------------------------------------------------------------------------- damaged checkpoints
def _weights(d):
    return next(d.glob("weights-*.safetensors"))


def _edit_config(d, change) -> None:
    cfg = json.loads((d / "config.json").read_text())
    change(cfg)
    (d / "config.json").write_text(json.dumps(cfg))


def _rehash(d) -> None:
    _edit_config(d, lambda c: c.update(weights_sha256=hashlib.sha256(_weights(d).read_bytes()).hexdigest()))


def _truncate(d):
    w = _weights(d)
    w.write_bytes(w.read_bytes()[: w.stat().st_size // 2])


def _flip_a_byte(d):
    w = _weights(d)
    data = bytearray(w.read_bytes())
    data[len(data) // 2] ^= 0xFF
    w.write_bytes(bytes(data))


def _garbage_unhashed(d):
    _edit_config(d, lambda c: c.pop("weights_sha256"))
    _weights(d).write_bytes(b"\x00garbage" * 100)


def _absurd_header(d):
    _edit_config(d, lambda c: c.pop("weights_sha256"))
    _weights(d).write_bytes((2**60).to_bytes(8, "little") + b"{}")       # claims an exabyte of header


def _nan_weights(d):
    w = _weights(d)
    tensors = st_load(w.read_bytes())
    name = min(tensors)
    tensors[name] = torch.full_like(tensors[name], float("nan"))
    w.write_bytes(st_save(tensors, metadata={"format": "mocdqn-checkpoint", "version": "1"}))
    _rehash(d)


def _network_larger_than_the_weights(d):
    """A config claiming a 6.7 GB network for 100 kB of weights: refused before it is built."""
    def change(cfg):
        cfg["config"]["hidden"] = cfg["network"]["hidden"] = [4096] * 100
    _edit_config(d, change)


def _other_layer_width(d):
    def change(cfg):
        cfg["config"]["hidden"] = cfg["network"]["hidden"] = [32, 32]
    _edit_config(d, change)


DAMAGES = {
    "truncated-weights": (_truncate, "weights-", "SHA-256 differs"),
    "flipped-byte": (_flip_a_byte, "weights-", "SHA-256 differs"),
    "garbage-weights": (_garbage_unhashed, "weights-", "not a readable safetensors file"),
    "absurd-header": (_absurd_header, "weights-", "not a readable safetensors file"),
    "nan-weights": (_nan_weights, "weights-", "holds non-finite values"),
    "config-claims-a-huge-network": (_network_larger_than_the_weights, "weights-", "tensors do not match config.json"),
    "config-other-widths": (_other_layer_width, "weights-", "config.json implies"),
    "newer-format": (lambda d: _edit_config(d, lambda c: c.update(version=99)), "config.json", "version 99 is newer"),
    "config-not-json": (lambda d: (d / "config.json").write_text("{\"format\": "), "config.json", "not valid JSON"),
    "weights-missing": (lambda d: _weights(d).unlink(), "weights-", "is missing"),
}


@pytest.fixture(scope="module")
def damaged(checkpoints) -> None:
    for name, (damage, _, _) in DAMAGES.items():
        shutil.copytree(SHIPPED / "toy-product", checkpoints / f"damaged-{name}")
        damage(checkpoints / f"damaged-{name}")


@pytest.mark.parametrize("name", list(DAMAGES))
def test_damaged_checkpoint_is_a_clear_error_naming_the_file(api, checkpoints, damaged, name):
    _, file, why = DAMAGES[name]
    peak_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    body = client_error(api.post("/api/agents/load", json={"path": f"damaged-{name}"}), 422, "path")
    assert f"damaged-{name}/{file}" in body["detail"] and why in body["detail"], body
    assert str(checkpoints) not in body["detail"]                         # no server paths
    grew_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak_before) / 1024
    assert grew_mb < 500, f"loading it took {grew_mb:.0f} MB"             # the server is this process
    _still_serving(api)


def test_the_intact_checkpoint_beside_them_loads(api, damaged):
    r = api.post("/api/agents/load", json={"path": "toy"})
    assert r.status_code == 200 and r.json()["steps"] == mocdqn.load(SHIPPED / "toy-product").steps


# ------------------------------------------------------------------- a client leaving the stream
def test_clients_leaving_the_progress_stream_do_not_stop_the_run(api, live):
    info = api.post("/api/runs", json={**TOY, "steps": 600}).json()
    for _ in range(3):        # each on its own connection, closed after the first progress event
        with httpx.Client(base_url=live.url, timeout=60) as client, \
                client.stream("GET", f"/api/runs/{info['id']}/events") as stream:
            assert next(line for line in stream.iter_lines() if line.startswith("event: ")) == "event: progress"
    final = wait_run(api, info["id"], lambda i: i["status"] in ENDED, timeout=180)
    assert final["status"] == "finished" and final["steps_done"] == 600 and final["error"] is None
    events = parse_sse(api.get(f"/api/runs/{info['id']}/events").text)
    progress = [e["steps_done"] for kind, e in events if kind == "progress"]
    assert progress == sorted(progress) and progress[-1] == 600
    assert events[-1] == ("done", final)
    _still_serving(api)
