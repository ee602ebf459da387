"""Session fixtures: real agents (trained or freshly initialised, never mocked) in a temporary layout

    root/agents/toy-product            trained by mocdqn.training.train_run (toy, product; has a timeline)
    root/agents/dst-deadlines          Distributed MO-CDQN, dst-debt:debt=20,deadline=15..19 (initialised, saved)
    root/agents/fruit-tree-3-product   Fruit-Tree objectives 0,1,2, product (initialised, saved)
    root/checkpoints/user/toy          a copy of the toy checkpoint (POST /api/agents/load)
    root/checkpoints/broken            the toy checkpoint with truncated weights
    root/checkpoints/escape -> root/agents   a symbolic link leading out of the checkpoints folder

The trained toy is kept in pytest's cache between sessions (retrained if it no longer loads).
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

import mocdqn
from mocdqn.io.checkpoint import save_timeline, timeline_snapshot
from mocdqn.utilities import expand_family

torch.set_num_threads(1)

TOY_STEPS = 600


def _trained_toy(cache_dir: Path) -> Path:
    out = cache_dir / "toy-product"
    try:
        agent = mocdqn.load(out)
        if agent.steps == TOY_STEPS and (out / "timeline.safetensors").is_file():
            return out
    except mocdqn.CheckpointError:
        pass
    shutil.rmtree(out, ignore_errors=True)
    from mocdqn.training import train_run

    train_run(mocdqn.make_task("toy"), ["product"], steps=TOY_STEPS, seed=0, config=mocdqn.default_config("toy"), out=out)
    return out


def _initialised(task: mocdqn.Task, utilities, out: Path, seed: int = 0) -> Path:
    from mocdqn.learn.trainer import new_agent

    agent = new_agent(task, utilities, mocdqn.default_config(task.name), seed=seed)
    mocdqn.save(agent, out)
    # two snapshots of the same network: a valid timeline written by the library's own writer
    snap = timeline_snapshot(agent)
    save_timeline(out, [0, 10], [snap, snap], task.initial_state())
    return out


@pytest.fixture(scope="session")
def layout_root(tmp_path_factory, request) -> Path:
    root = tmp_path_factory.mktemp("dashboard")
    agents = root / "agents"
    agents.mkdir()
    cache_provider = getattr(request.config, "cache", None)   # absent under -p no:cacheprovider
    cache = Path(cache_provider.mkdir("mocdqn-app-agents-v1")) if cache_provider else root / "cache"
    shutil.copytree(_trained_toy(cache), agents / "toy-product")
    dst = mocdqn.make_task("deep-sea-treasure")
    _initialised(dst, expand_family("dst-debt:debt=20,deadline=15..19", n_objectives=2), agents / "dst-deadlines")
    ft = mocdqn.make_task("fruit-tree", objectives=[0, 1, 2])
    _initialised(ft, [mocdqn.utility("product", n_objectives=3)], agents / "fruit-tree-3-product")
    (agents / "half-written").mkdir()          # a folder without config.json yet: skipped, not fatal
    ck = root / "checkpoints"
    (ck / "user").mkdir(parents=True)
    shutil.copytree(agents / "toy-product", ck / "user" / "toy")
    shutil.copytree(agents / "toy-product", ck / "broken")
    weights = next((ck / "broken").glob("weights-*.safetensors"))
    weights.write_bytes(weights.read_bytes()[:100])
    (ck / "escape").symlink_to(agents, target_is_directory=True)
    return root


@pytest.fixture(scope="session")
def settings(layout_root):
    from app.settings import Settings

    return Settings(agents_dir=layout_root / "agents", checkpoints_dir=layout_root / "checkpoints",
                    max_concurrent_runs=1, max_body_bytes=20_000, max_steps=100_000)


@pytest.fixture(scope="session")
def app(settings, viser_server):
    from app.main import create_app

    return create_app(settings, viser_server=viser_server)


@pytest.fixture(scope="session")
def client(app):
    from fastapi.testclient import TestClient

    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="session")
def agents(app):
    """id -> mocdqn.Agent, as the server loaded them."""
    return {e.id: e.agent for e in app.state.registry.list()}


def assert_client_error(response, field: str, status: int | tuple = (400, 403, 404, 413, 422, 429)):
    """A 4xx in the one error shape, naming ``field`` (the field path starts with it)."""
    statuses = (status,) if isinstance(status, int) else status
    assert response.status_code in statuses, (response.status_code, response.text)
    body = response.json()
    assert set(body) >= {"detail", "field"}, body
    assert body["field"] == field or body["field"].startswith(field + "."), body
    assert body["detail"].startswith(body["field"] + ":"), body
    return body


@pytest.fixture(scope="session")
def client_error():
    """``client_error(response, field, status=...)``: assert the one 4xx error shape naming ``field``."""
    return assert_client_error
